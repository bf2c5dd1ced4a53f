"""The numerical layer under every consumer of the flight model: one RK4 and one crossing finder.

:func:`rk4_step` builds the classical fourth-order Runge-Kutta step of ``dx/dt = rhs(t, x, u)`` as
CasADi expressions (SX or MX, or plain floats): the step size may be a number or a symbol (a
partial step to locate an event, the free final time of an optimal-control problem), the input
held over the step or linear across it (:func:`rk4_step` with ``u_end``: exact for a piecewise
linear schedule between its knots, the rate-controlled brake angle of the optimiser and the MPC),
cut into ``substeps``, and followed by an optional ``projection`` that the caller supplies (the
flight model's quaternion normalisation, :func:`apogee_ctl.model.dynamics.normalise_attitude`).

:func:`find_crossing` is the one-dimensional root finder of every event: rail exit and apogee
inside their RK4 step, the end of the Mach lockout, the time to apogee of a planned schedule,
the timer of a fixed brake schedule. It is a safeguarded Newton iteration (secant when no
derivative is given) that keeps a bracket and bisects whenever a step would leave it
(Numerical Recipes, 3rd ed., section 9.4, ``rtsafe``; the Illinois variant of regula falsi for the
derivative-free case, Dowell & Jarratt, BIT 11, 1971).

Tolerance: a crossing is returned when ``|g| <= ftol`` or the last step is below ``xtol`` (in the
variable's unit); RK4's own error is ``O(h^4)`` (tests/test_integrators.py measures the order).
"""
from __future__ import annotations

import math
from typing import Callable

import numpy as np

__all__ = ["rk4_step", "rk4_amplification", "rk4_substeps", "RK4_STABILITY_MARGIN", "find_crossing", "Crossing"]

#: the step is sized so that every decaying mode stays inside RK4's stability region with this
#: factor to spare on ``h lambda`` (the spectrum is sampled at one state of a flight, and changes)
RK4_STABILITY_MARGIN = 1.25


def rk4_step(rhs: Callable, x, h, *, t=0.0, u=None, u_end=None, substeps: int = 1,
             projection: Callable | None = None):
    """One RK4 step of ``dx/dt = rhs(t, x, u)`` as an expression.

    Parameters
    ----------
    rhs : callable
        ``rhs(t, x, u) -> dx/dt`` accepting CasADi symbols (a wrapper of a ``ca.Function``).
    x : casadi.SX, casadi.MX or array_like
        State at the start of the step [state units].
    h : float or casadi.SX/MX
        Step size [s]; a symbol gives a partial step (events) or a free step (free final time).
    t : float or symbol
        Time at the start of the step [s].
    u : optional
        Input at the start of the step [input units], held over the step unless ``u_end`` is given.
    u_end : optional
        Input at the end of the step: the input is then linear from ``u`` to ``u_end`` across the
        step and each RK4 stage sees its value at the stage's time.
    substeps : int
        Equal RK4 steps the step is cut into [-].
    projection : callable, optional
        ``projection(x) -> x`` applied to the result of each substep (e.g. the quaternion's
        normalisation); None: no projection.

    Returns
    -------
    expression
        The state after ``h`` [state units].
    """
    if substeps < 1:
        raise ValueError("substeps must be >= 1")
    hs = h if substeps == 1 else h / substeps
    ramp = u_end is not None
    for j in range(substeps):
        tj = t if j == 0 else t + j * hs
        if ramp:
            ua = u if j == 0 else u + (u_end - u) * (j / substeps)
            ub = u_end if j == substeps - 1 else u + (u_end - u) * ((j + 1) / substeps)
            um = 0.5 * (ua + ub)
        else:
            ua = um = ub = u
        k1 = rhs(tj, x, ua)
        k2 = rhs(tj + hs / 2, x + hs / 2 * k1, um)
        k3 = rhs(tj + hs / 2, x + hs / 2 * k2, um)
        k4 = rhs(tj + hs, x + hs * k3, ub)
        x = x + hs / 6 * (k1 + 2 * k2 + 2 * k3 + k4)
        if projection is not None:
            x = projection(x)
    return x


def rk4_amplification(z):
    """RK4's growth factor per step on ``dx/dt = lambda x``, ``z = h lambda``:
    R(z) = 1 + z + z^2/2 + z^3/6 + z^4/24 (Hairer & Wanner, "Solving ODEs II", section IV.2).
    A decaying mode is damped by the step only where ``|R(z)| <= 1`` (on the real axis
    ``-2.785 <= z <= 0``); outside it round-off grows by ``|R|`` every step.

    Parameters
    ----------
    z : complex or array_like
        Step times eigenvalue [-].

    Returns
    -------
    complex or ndarray
        R(z) [-].
    """
    return 1 + z * (1 + z / 2 * (1 + z / 3 * (1 + z / 4)))


def rk4_substeps(eigenvalues, h: float, margin: float = RK4_STABILITY_MARGIN, max_substeps: int = 256) -> int:
    """Equal substeps an RK4 step ``h`` needs for every decaying mode to stay stable.

    The smallest ``s`` with ``|R(margin h lambda / s)| <= 1`` (:func:`rk4_amplification`) for
    every eigenvalue with a negative real part (growing or neutral modes grow in the true
    solution too and are left to accuracy, not stability).

    Parameters
    ----------
    eigenvalues : array_like
        Eigenvalues of the Jacobian of the right-hand side at a state [1/s].
    h : float
        Step [s].
    margin : float
        Factor on ``h lambda`` kept in hand [-].
    max_substeps : int
        Largest answer [-]; a mode that needs more raises.

    Returns
    -------
    int
        ``s >= 1``.

    Raises
    ------
    ValueError
        ``max_substeps`` substeps are not enough (a mode faster than the step can follow).
    """
    lam = np.asarray(eigenvalues, dtype=complex).ravel()
    lam = lam[np.isfinite(lam) & (lam.real < 0)]
    s = 1
    while lam.size and np.abs(rk4_amplification(margin * h * lam / s)).max() > 1.0:
        s += 1
        if s > max_substeps:
            fastest = lam[np.argmax(np.abs(lam))]
            raise ValueError(f"a mode at {fastest:.4g} 1/s needs more than {max_substeps} RK4 substeps of a "
                             f"{h} s step")
    return s


class Crossing(float):
    """The crossing found by :func:`find_crossing` (a float) with ``iterations`` and ``converged``."""

    iterations: int
    converged: bool

    def __new__(cls, value, iterations, converged):
        obj = super().__new__(cls, value)
        obj.iterations, obj.converged = int(iterations), bool(converged)
        return obj


def find_crossing(g: Callable, lo: float, hi: float, guess: float | None = None, *, rising: bool = True,
                  g_lo: float | None = None, g_hi: float | None = None, ftol: float = 1e-12,
                  xtol: float = 1e-12, max_iter: int = 50) -> Crossing:
    """The ``s`` in ``[lo, hi]`` where ``g(s)`` crosses zero: safeguarded Newton or secant.

    Parameters
    ----------
    g : callable
        ``g(s) -> value`` or ``g(s) -> (value, dvalue/ds)``; with a derivative the iteration is
        Newton's, without it the secant through the last two points (Illinois-weighted regula falsi
        when both bracket ends are known).
    lo, hi : float
        Bracket of the crossing [unit of ``s``]; its ends need not be evaluated (``g_lo``/``g_hi``
        give their values when known).
    guess : float, optional
        First iterate [unit of ``lo``]; the midpoint of the bracket when omitted.
    rising : bool
        True: ``g < 0`` below the crossing and ``g > 0`` above it; False: the reverse. The sign of
        each iterate's value narrows the bracket accordingly.
    g_lo, g_hi : float, optional
        ``g(lo)`` and ``g(hi)`` [unit of ``g``] when the caller has them (the derivative-free iteration starts from
        the regula falsi point of the bracket).
    ftol : float
        Stop when ``|g(s)| <= ftol`` [unit of ``g``].
    xtol : float
        Stop when the last step is shorter than this [unit of ``s``].
    max_iter : int
        Most evaluations of ``g`` [-].

    Returns
    -------
    Crossing
        The crossing [unit of ``s``] (a float; ``.iterations``, ``.converged``). A run that stops
        at ``max_iter`` returns its last iterate with ``converged = False``.
    """
    a, b = float(lo), float(hi)
    if not a <= b:
        raise ValueError(f"empty bracket [{lo}, {hi}]")
    sign = 1.0 if rising else -1.0
    fa = None if g_lo is None else sign * float(g_lo)
    fb = None if g_hi is None else sign * float(g_hi)
    if guess is not None:
        s = float(guess)
    elif fa is not None and fb is not None and fb != fa:
        s = b - fb * (b - a) / (fb - fa)
    else:
        s = 0.5 * (a + b)
    prev = None          # (s, sign * g) of the last iterate, for the secant
    side = 0             # which end the last two updates moved (Illinois weighting)
    for it in range(1, max_iter + 1):
        out = g(s)
        if isinstance(out, tuple):
            val, der = float(out[0]), float(out[1])
        else:
            val, der = float(out), None
        if abs(val) <= ftol:
            return Crossing(s, it, True)
        f = sign * val
        if f > 0:
            b, fb = s, f
            if side == +1 and fa is not None:
                fa *= 0.5
            side = +1
        else:
            a, fa = s, f
            if side == -1 and fb is not None:
                fb *= 0.5
            side = -1
        if der is not None:
            new = s - val / der if der != 0 else math.nan
        elif fa is not None and fb is not None and fb != fa:
            new = b - fb * (b - a) / (fb - fa)
        elif prev is not None and f != prev[1]:
            new = s - f * (s - prev[0]) / (f - prev[1])
        else:
            new = math.nan
        if not a < new < b:     # NaN included
            new = 0.5 * (a + b)
        prev = (s, f)
        if abs(new - s) < xtol:
            return Crossing(new, it, True)
        s = new
    return Crossing(s, max_iter, False)
