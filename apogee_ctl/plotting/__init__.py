"""All plotting lives in this package, one module per subject; nothing else imports matplotlib.

``plot_flight`` (flight time series) is in :mod:`apogee_ctl.plotting.flight`.
"""
from .flight import plot_flight

__all__ = ["plot_flight"]
