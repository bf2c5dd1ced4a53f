"""Helpers that let one physics expression accept floats, NumPy arrays and CasADi symbols.

CasADi's own functions (``ca.sin``, ``ca.sqrt``, ``ca.fmax``, ...) already return floats for float
arguments; ``if_else``, ``clip``, ``interp_clamped`` and ``integral_clamped`` below do not, so they dispatch on the
argument type. Tables reach CasADi as linear interpolants (data, not an expression per row).
"""
from __future__ import annotations

import hashlib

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


_TABLES: dict = {}   #: hash of a table -> its CasADi lookup functions (one per table per process)


def _table(kind: str, *columns, uniform: bool = False) -> ca.Function:
    """A linear ``ca.interpolant`` over tabulated data, built once per table: compiled code reads
    the table as data (a binary search over the knots, or floored division over a ``uniform``
    grid), so its size does not grow with the rows."""
    digest = hashlib.sha256(kind.encode() + b"".join(c.tobytes() for c in columns)).hexdigest()
    fn = _TABLES.get(digest)
    if fn is None:
        grid, *values = columns
        data = np.column_stack(values).ravel() if len(values) > 1 else values[0]   # outputs fastest
        opts = {"lookup_mode": ["exact" if uniform else "binary"]} if grid.size > 8 else {}
        fn = ca.interpolant(f"table_{kind}_{digest[:12]}", "linear", [grid.tolist()], data.tolist(), opts)
        _TABLES[digest] = fn
    return fn


def interp_clamped(x, xs, ys):
    """Piecewise-linear table lookup, held constant outside the table (no extrapolation).

    For a symbol the table is a CasADi linear interpolant (data read by the compiled code, not
    code per row); its argument is clamped to the table because the interpolant extrapolates.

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
        return _table("lin", xs, ys)(xc)
    out = np.interp(x, xs, ys)
    return float(out) if np.ndim(out) == 0 else out


def integral_clamped(x, xs, ys, cumulative):
    """Exact integral from ``xs[0]`` to ``x`` of the piecewise-linear ``ys(xs)``, held constant outside
    the table: in segment ``k``, ``I_k + (y_k + y(x)) / 2 (x - x_k)``, the left knot's values looked
    up by index (for a symbol: interpolants over the knots and over the knot index, read as data).

    Parameters
    ----------
    x : float, array_like or casadi.SX
        Upper limit [the unit of ``xs``].
    xs, ys : array_like
        Strictly increasing abscissae and ordinates, at least two points.
    cumulative : array_like
        The integral at each knot, ``cumulative[0] = 0`` [unit of ``ys`` x unit of ``xs``].

    Returns
    -------
    float, ndarray or casadi.SX
        The integral [unit of ``ys`` x unit of ``xs``].
    """
    xs, ys = np.asarray(xs, dtype=float), np.asarray(ys, dtype=float)
    cum = np.asarray(cumulative, dtype=float)
    n = xs.size
    if is_symbolic(x):
        xc = ca.fmin(ca.fmax(x, xs[0]), xs[-1])
        index = _table("index", xs, np.arange(n, dtype=float))(xc)
        k = ca.fmin(ca.fmax(ca.floor(index), 0.0), n - 2.0)
        iota = np.arange(n, dtype=float)   # one table per column: compiled code shares the arrays
        x_k, y_k, c_k = (_table("knot", iota, v, uniform=True)(k) for v in (xs, ys, cum))
        return c_k + 0.5 * (y_k + interp_clamped(xc, xs, ys)) * (xc - x_k)
    xa = np.clip(np.asarray(x, dtype=float), xs[0], xs[-1])
    k = np.clip(np.searchsorted(xs, xa, side="right") - 1, 0, n - 2)
    out = cum[k] + 0.5 * (ys[k] + np.interp(xa, xs, ys)) * (xa - xs[k])
    return float(out) if np.ndim(out) == 0 else out
