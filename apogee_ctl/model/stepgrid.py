"""The flight's step grid: where every RK4 step of a flight starts and how long it is.

One grid for every consumer that steps the flight model from the pad (the simulator, the batch of
flights, the generated C truth, identification's rollouts): the boost is cut at the thrust
curve's knots, each knot interval into equal steps no longer than the boost step, so that no step
straddles a kink of the thrust (RK4 sees a piecewise-linear thrust as smooth inside each step:
its fourth order holds, where a knot inside a step costs it to second order); the boost ends
at burnout (or at the end of a stretched burn), in a micro step across it (below); the coast follows in equal steps.

Burnout switches the drag (the power-on table or the base less the jet's area gives way to the
power-off one): a jump in the right-hand side at the boost's end. A step ending exactly there
would evaluate its last stage past the jump, a first-order error in the step (tens of millimetres
at a 10 ms boost step on a build-up whose base drag jumps); the boost therefore ends in a micro
step of :data:`BURNOUT_STRADDLE_S` either side of burnout, so no ordinary step sees the switch.

Two events of the launch fall inside a step at a time that is the flight's own: the liftoff (the
thrust overcomes the weight: a kink) and the rail's end (the rail's reaction vanishes: a jump in
the acceleration, which costs RK4 to first order in the step). Around their times in the nominal
flight the grid steps finely (``windows``, :func:`refine`), wide enough for a dispersed flight's.

Knots closer together than a small fraction of the step (:data:`KNOT_MERGE`, a finely sampled
curve) are passed over, so a 100,000-row curve does not make 100,000 steps.
"""
from __future__ import annotations

import math
from dataclasses import dataclass
from functools import cached_property

import numpy as np

__all__ = ["BURNOUT_STRADDLE_S", "KNOT_MERGE", "knot_steps", "kinks", "refine", "StepGrid", "step_grid"]


#: knots closer than this fraction of the longest step to the last boundary are passed over (a
#: finely sampled curve's kinks are small; a 100,000-row curve must not make 100,000 steps)
KNOT_MERGE = 0.05

#: half-length of the micro step that straddles burnout, the boost's last [s]
BURNOUT_STRADDLE_S = 1e-6


def knot_steps(knots, t_end: float, h_max: float, h_min: float | None = None) -> np.ndarray:
    """Step boundaries from 0 to ``t_end`` [s] through the knots, each step at most ``h_max``.

    From each boundary the next is the first knot at least ``h_min`` beyond it (a knot closer
    than that is passed over: a finely sampled curve), the span to it cut into equal steps of at
    most ``h_max``.

    Parameters
    ----------
    knots : array_like
        Times where the right-hand side has a kink [s] (the thrust curve's points); those outside
        ``(0, t_end)`` are ignored.
    t_end : float
        End of the grid [s] (burnout).
    h_max : float
        Longest step [s].
    h_min : float, optional
        Knots closer than this to the last boundary are passed over [s]; default
        :data:`KNOT_MERGE` times ``h_max``.

    Returns
    -------
    ndarray
        Boundaries ``0 = t_0 < t_1 < ... < t_n = t_end`` [s].

    Raises
    ------
    ValueError
        ``t_end`` or ``h_max`` not positive and finite.
    """
    if not (math.isfinite(t_end) and t_end > 0 and math.isfinite(h_max) and h_max > 0):
        raise ValueError(f"expected a positive end and step, got t_end = {t_end}, h_max = {h_max}")
    h_min = KNOT_MERGE * h_max if h_min is None else h_min
    k = np.unique(np.asarray(knots, dtype=float))
    tol = 1e-9 * max(1.0, t_end)
    k = np.r_[k[(k > tol) & (k < t_end - tol)], t_end]
    out, t = [0.0], 0.0
    while t < t_end:
        i = min(int(np.searchsorted(k, t + h_min, side="left")), len(k) - 1)   # the first knot far enough
        nxt = float(k[i])
        n = int(math.ceil((nxt - t) / h_max - 1e-9))
        h = (nxt - t) / n
        out.extend(t + h * np.arange(1, n))
        out.append(nxt)
        t = nxt
    return np.asarray(out, dtype=float)


@dataclass(frozen=True)
class StepGrid:
    """The step grid of a flight: the boost's boundaries, then equal coast steps.

    Attributes
    ----------
    boost_times : tuple
        Boost step boundaries from ignition to the end of the full model's span [s]
        (:func:`knot_steps`).
    h_coast : float
        Coast step [s].
    rail_steps : tuple
        ``(k0, k1)``: the boost steps ``k0 <= k < k1`` may leave the rail (the simulator splits
        such a step where it leaves); all of them when the rail's end was not located.
    """

    boost_times: tuple
    h_coast: float
    rail_steps: tuple = (0, 2**31 - 1)

    @cached_property
    def boost(self) -> np.ndarray:
        """The boost boundaries as a contiguous array [s] (what the generated C reads)."""
        return np.ascontiguousarray(self.boost_times, dtype=float)

    @cached_property
    def boost_steps(self) -> np.ndarray:
        """Length of each boost step [s], ``(n_boost,)``."""
        return np.diff(self.boost)

    @property
    def n_boost(self) -> int:
        """Boost steps [-]."""
        return len(self.boost_times) - 1

    @property
    def t_boost(self) -> float:
        """End of the boost [s since ignition]."""
        return self.boost_times[-1]

    def time(self, k):
        """Start of step ``k`` [s since ignition] (0 = ignition; ``n_boost`` = the coast's first).

        Parameters
        ----------
        k : int or array_like
            Step index [-].

        Returns
        -------
        float or ndarray
            Time [s].
        """
        nb, tb = self.n_boost, self.t_boost
        if isinstance(k, (int, np.integer)):   # the closed loop asks once per step: skip numpy
            return self.boost_times[k] if k <= nb else tb + (k - nb) * self.h_coast
        k = np.asarray(k)
        return np.where(k <= nb, self.boost[np.minimum(k, nb)], tb + (k - nb) * self.h_coast)

    def step(self, k):
        """Length of step ``k`` [s].

        Parameters
        ----------
        k : int or array_like
            Step index [-].

        Returns
        -------
        float or ndarray
            Step [s].
        """
        nb = self.n_boost
        if isinstance(k, (int, np.integer)):
            return float(self.boost_steps[k]) if k < nb else self.h_coast
        k = np.asarray(k)
        return np.where(k < nb, self.boost_steps[np.minimum(k, max(nb - 1, 0))], self.h_coast)

    def step_at(self, t: float) -> float:
        """Length of the step that starts at ``t`` [s] (a time of the grid).

        Parameters
        ----------
        t : float
            Start of a step [s since ignition].

        Returns
        -------
        float
            Its length [s].
        """
        if t >= self.t_boost - 1e-12:
            return self.h_coast
        k = int(np.searchsorted(self.boost, t, side="right")) - 1
        return float(self.boost_steps[min(max(k, 0), self.n_boost - 1)])

    def index(self, t: float) -> int:
        """The step that contains ``t`` [s since ignition] (``t`` on a boundary: the step starting there).

        Parameters
        ----------
        t : float
            Time [s].

        Returns
        -------
        int
            Step index [-].
        """
        if t >= self.t_boost:
            return self.n_boost + int(math.floor((t - self.t_boost) / self.h_coast + 1e-9))
        return max(int(np.searchsorted(self.boost, t + 1e-12, side="right")) - 1, 0)


def kinks(t, f, rtol: float = 1e-6) -> np.ndarray:
    """The points of a piecewise-linear curve where its slope changes (a point on the line
    through its neighbours is no kink: a curve resampled through its own points keeps its grid).

    Parameters
    ----------
    t : array_like
        Abscissae, increasing [s].
    f : array_like
        Values [unit of the curve].
    rtol : float
        A slope change below this fraction of the curve's largest slope is none [-] (a file's rounding;
        such a kink inside a step costs RK4 nothing measurable).

    Returns
    -------
    ndarray
        The abscissae of the kinks [s], the ends included.
    """
    t, f = np.asarray(t, dtype=float), np.asarray(f, dtype=float)
    if t.size < 3:
        return t
    dt = np.diff(t)
    slope = np.diff(f) / np.where(dt > 0, dt, np.inf)
    scale = max(float(np.max(np.abs(slope))), 1e-300)
    keep = np.r_[True, np.abs(np.diff(slope)) > rtol * scale, True]
    return t[keep]


def refine(bounds, windows) -> np.ndarray:
    """``bounds`` with each step inside a window cut into equal steps of at most the window's step.

    Parameters
    ----------
    bounds : array_like
        Step boundaries [s], increasing.
    windows : sequence of tuple
        ``(t_start [s], t_end [s], h [s])``: where the steps are at most ``h``.

    Returns
    -------
    ndarray
        The refined boundaries [s].
    """
    b = np.asarray(bounds, dtype=float)
    for t0, t1, h in windows:
        b = np.unique(np.r_[b, [v for v in (t0, t1) if b[0] < v < b[-1]]])
    out = [b[0]]
    for a, c in zip(b[:-1], b[1:]):
        mid = 0.5 * (a + c)
        h = min([w[2] for w in windows if w[0] <= mid <= w[1]], default=c - a)
        n = max(1, int(math.ceil((c - a) / h - 1e-9)))
        out.extend(a + (c - a) / n * np.arange(1, n))
        out.append(c)
    return np.asarray(out, dtype=float)


def step_grid(model, h_boost: float, h_coast: float, boost_s: float | None = None, windows=(),
              rail=None) -> StepGrid:
    """The step grid of ``model``: boost steps of at most ``h_boost`` through the thrust curve's
    kinks (:func:`kinks`, :func:`knot_steps`) up to burnout, or up to ``boost_s`` for a stretched burn, then
    coast steps of ``h_coast``.

    Parameters
    ----------
    model : FlightModel
        The rocket (its motor's thrust curve).
    h_boost : float
        Longest boost step [s].
    h_coast : float
        Coast step [s].
    boost_s : float, optional
        End of the full model's span [s since ignition]; None: the burn time.
    windows : sequence of tuple
        ``(t_start [s], t_end [s], h [s])``: spans of the boost stepped at most ``h`` (where an
        event falls whose time is the flight's own: the liftoff, the rail's end; :func:`refine`).
    rail : tuple, optional
        ``(t_start [s], t_end [s])`` where the flights leave the rail (:attr:`StepGrid.rail_steps`);
        None: anywhere in the boost.

    Returns
    -------
    StepGrid
    """
    tb = model.motor.burn_time_s
    end = tb if boost_s is None else float(boost_s)
    knots = kinks(model.motor.eng.time_s, model.motor.eng.thrust_N)
    if end > tb:   # a stretched burn: the file's knots no longer lie where the thrust's do
        b = np.r_[knot_steps(knots, tb, h_boost), tb + knot_steps((), end - tb, h_boost)[1:]]
    else:
        b = knot_steps(knots, end, h_boost)
    if windows:
        b = refine(b, [w for w in windows if w[2] < h_boost])
    b = np.r_[b[:-1], b[-1] - BURNOUT_STRADDLE_S, b[-1] + BURNOUT_STRADDLE_S]
    ks = (0, 2**31 - 1)
    if rail is not None:
        inside = np.nonzero((b[1:] > rail[0]) & (b[:-1] < rail[1]))[0]
        if len(inside):
            ks = (int(inside[0]), int(inside[-1]) + 1)
    return StepGrid(tuple(float(v) for v in b), float(h_coast), ks)
