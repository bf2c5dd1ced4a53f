"""Data in and out: flight logs and their options and checks, the comparison of a log with the
simulation, and the OpenRocket design import.

Layer 3. Imports :mod:`apogee_ctl.model`, :mod:`apogee_ctl.numerics` and the leaves; a
comparison's ``.plot()`` hands off to :mod:`apogee_ctl.plotting` inside the method.
"""

__all__: list[str] = []
