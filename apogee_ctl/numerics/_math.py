"""Helpers that let one physics expression accept floats, NumPy arrays and CasADi symbols.

CasADi's own functions (``ca.sin``, ``ca.sqrt``, ``ca.fmax``, ...) already return floats for float
arguments; ``if_else``, ``clip`` and ``interp_clamped`` below do not, so they dispatch on the argument type.
"""
from __future__ import annotations

import casadi as ca
import numpy as np

_SYMBOLIC = (ca.SX, ca.MX, ca.DM)


def is_symbolic(*args) -> bool:
    """True when any argument is a CasADi matrix (SX, MX or DM)."""
    return any(isinstance(a, _SYMBOLIC) for a in args)


def if_else(cond, a, b):
    """``a`` where ``cond`` holds, else ``b``; CasADi ``if_else`` for symbols, ``np.where`` else."""
    if is_symbolic(cond, a, b):
        return ca.if_else(cond, a, b)
    out = np.where(cond, a, b)
    return float(out) if np.ndim(out) == 0 else out


def clip(x, lo, hi):
    """``x`` held to ``[lo, hi]``: ``fmin(fmax(...))`` for symbols, ``np.clip`` else.

    Parameters
    ----------
    x : float, array_like or casadi.SX/MX
        Value [any unit].
    lo, hi : float
        Bounds [the unit of ``x``]; ``math.inf`` for none.

    Returns
    -------
    float, ndarray or casadi.SX/MX
        The clipped value (a float for a scalar).
    """
    if is_symbolic(x):
        return ca.fmin(ca.fmax(x, lo), hi)
    out = np.clip(x, lo, hi)
    return float(out) if np.ndim(out) == 0 else out


def as_real(x):
    """A symbol as it is, a number as a float and an array as a float array.

    Parameters
    ----------
    x : float, array_like or casadi.SX/MX
        Value [any unit].

    Returns
    -------
    float, ndarray or casadi.SX/MX
        The same value.
    """
    if is_symbolic(x):
        return x
    x = np.asarray(x, dtype=float)
    return float(x) if x.ndim == 0 else x


def interp_clamped(x, xs, ys):
    """Piecewise-linear table lookup, held constant outside the table (no extrapolation).

    Parameters
    ----------
    x : float or casadi.SX
        Abscissa.
    xs, ys : array_like
        Strictly increasing abscissae and ordinates, at least two points.
    """
    xs = np.asarray(xs, dtype=float)
    ys = np.asarray(ys, dtype=float)
    if is_symbolic(x):
        xc = ca.fmin(ca.fmax(x, xs[0]), xs[-1])
        return ca.pw_lin(xc, ca.DM(xs), ca.DM(ys))
    out = np.interp(x, xs, ys)
    return float(out) if np.ndim(out) == 0 else out
