"""Helpers that let one physics expression accept floats, NumPy arrays and CasADi symbols.

CasADi's own functions (``ca.sin``, ``ca.sqrt``, ``ca.fmax``, ...) already return floats for float
arguments; the two below do not, so they dispatch on the argument type.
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
