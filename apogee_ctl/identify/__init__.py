"""Identification: what the simulation gets wrong in a log, why, the extended model, the gain.

- :mod:`~apogee_ctl.identify.effects`: the effect library and its registry;
- :mod:`~apogee_ctl.identify.rollout`: single shooting with CasADi forward sensitivities;
- :mod:`~apogee_ctl.identify.fit`: log preparation, noise, weighted least squares, intervals;
- :mod:`~apogee_ctl.identify.select`: :func:`identify` (residuals, sweep, selection, held-out);
- :mod:`~apogee_ctl.identify.windows`: the answer per fit window and whether it holds across them;
- :mod:`~apogee_ctl.identify.tunnel`: the wind-tunnel path (seed section 6.1, eq. 73);
- :mod:`~apogee_ctl.identify.logs`: log types and simulator-made logs with hidden effects.
"""
from .effects import REGISTRY, Effect, get, register
from .logs import synthetic_log
from .result import Candidate, Identification
from .select import identify
from .windows import Stability, identify_windows

__all__ = ["REGISTRY", "Effect", "get", "register", "synthetic_log", "Candidate", "Identification", "identify",
           "Stability", "identify_windows"]
