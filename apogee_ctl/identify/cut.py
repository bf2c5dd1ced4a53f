"""A fit window: the early part of a log, the rest of the flight and the measured apogee held out.

Leaf of the identification: the sweep (:mod:`.select`) fits inside a window when asked, and
:mod:`.windows` compares the answers of several windows.
"""
from __future__ import annotations

from dataclasses import replace

from apogee_ctl.errors import ModelError
from .fit import Data

__all__ = ["truncated", "window_base"]


def truncated(data: Data, fraction: float) -> Data:
    """``data`` up to ``fraction`` of its time from lift-off to apogee, the apogee held out.

    The rollout grid and the logged brake command stay whole: the window's model is flown to
    apogee with the brakes as they were commanded.

    Parameters
    ----------
    data : Data
        The whole log on the model's clock (:func:`~apogee_ctl.identify.fit.prepare`).
    fraction : float
        Share of the time to apogee kept [-], in (0, 1].

    Returns
    -------
    Data
        The samples before the window's end, no measured apogee, and a note saying so.

    Raises
    ------
    ModelError
        ``fraction`` outside (0, 1], or a window that leaves no channel 10 samples.
    """
    if not 0.0 < fraction <= 1.0:
        raise ModelError(data.source, "windows", f"expected a share of the time to apogee in (0, 1], found {fraction!r}")
    t_end = data.t_offset + fraction * (window_base(data) - data.t_offset)
    keep = {c: data.t[c] < t_end for c in data.channels}
    chans = tuple(c for c in data.channels if int(keep[c].sum()) >= 10)
    if not chans:
        raise ModelError(data.source, "windows", f"the {fraction:.0%} window (t < {t_end - data.t_offset:.2f} s "
                                                 "after lift-off) leaves no channel 10 samples")
    note = (f"fitted on the first {fraction:.0%} of the time to apogee (t < {t_end - data.t_offset:.2f} s after "
            f"lift-off); the rest of the flight and the measured apogee are held out")
    return replace(data, channels=chans, t={c: data.t[c][keep[c]] for c in chans},
                   y={c: data.y[c][keep[c]] for c in chans}, sigma={c: data.sigma[c] for c in chans},
                   apogee_measured_m=None, t_apogee_measured=None, notes=data.notes + (note,))


def window_base(data: Data) -> float:
    """The model time the windows are shares of: the measured apogee, else the last sample.

    Parameters
    ----------
    data : Data
        The log on the model's clock.

    Returns
    -------
    float
        The time of the measured apogee, else of the last sample [s on the model's clock].
    """
    return data.t_apogee_measured if data.t_apogee_measured is not None else max(data.t[c][-1] for c in data.channels)
