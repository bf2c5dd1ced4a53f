"""What a rocket file says reaches generated C only through here: as an escaped string literal,
a comment-safe text, an identifier, or a number printed with round-trip precision.

Rocket files are shared between teams and come from OpenRocket imports, so their names and
descriptions are untrusted text. Nothing from them is pasted into C source as written: a name
holding ``*/``, a newline and a function would otherwise be compiled into the firmware.
"""
from __future__ import annotations

import math
import re

__all__ = ["c_string", "c_comment", "c_identifier", "c_real", "c_int"]

_PRINTABLE = {chr(c) for c in range(0x20, 0x7F)} - {'"', "\\", "?"}


def c_string(text: str, limit: int | None = None) -> str:
    """``text`` as a C string literal, quotes included: printable ASCII kept, every other byte of
    its UTF-8 encoding (quotes, backslashes, ``?`` (trigraphs), newlines, NUL, non-ASCII) as a
    three-digit octal escape.

    Parameters
    ----------
    text : str
        Any text.
    limit : int, optional
        Longest text kept [characters]; a longer one is cut and ends in ``...`` (default: whole).

    Returns
    -------
    str
        A literal that the C compiler reads back as exactly the UTF-8 bytes of ``text``.
    """
    text = str(text)
    if limit is not None and len(text) > limit:
        text = text[:limit] + "..."
    out = []
    for ch in text:
        if ch in _PRINTABLE:
            out.append(ch)
        else:
            out.extend(f"\\{b:03o}" for b in ch.encode("utf-8", "surrogatepass"))
    return '"' + "".join(out) + '"'


def c_comment(text: str, limit: int = 80) -> str:
    """``text`` reduced to what may stand inside a C block comment: printable ASCII but ``*``,
    ``\\`` and ``?``; every other run of characters (so any ``*/``, newline, NUL, trigraph or
    non-ASCII letter) becomes one space.

    Parameters
    ----------
    text : str
    limit : int
        Longest result [characters].

    Returns
    -------
    str
    """
    s = re.sub(r"[^\x20-\x29\x2b-\x3e\x40-\x5b\x5d-\x7e]+", " ", str(text))
    s = re.sub(r"\s+", " ", s).strip()
    return s[:limit]


def c_identifier(text: str, prefix: str = "apc_") -> str:
    """``text`` as a C identifier: ``prefix`` then its letters, digits and underscores (others
    become ``_``).

    Parameters
    ----------
    text : str
    prefix : str
        Starts the identifier (so it never begins with a digit nor collides with C's own names).

    Returns
    -------
    str
    """
    return prefix + re.sub(r"[^A-Za-z0-9_]", "_", str(text))[:60]


def c_real(value: float) -> str:
    """``value`` as a C floating literal with round-trip precision (``repr`` of a Python float
    reads back to the same double).

    Parameters
    ----------
    value : float
        A finite number.

    Returns
    -------
    str

    Raises
    ------
    ValueError
        For a non-finite value (C has no literal for it).
    """
    v = float(value)
    if not math.isfinite(v):
        raise ValueError(f"expected a finite number for generated C, found {v}")
    s = repr(v)
    return s if any(c in s for c in ".eE") else s + ".0"


def c_int(value) -> str:
    """``value`` as a C integer literal.

    Parameters
    ----------
    value : int
        An integral number.

    Returns
    -------
    str

    Raises
    ------
    ValueError
        When ``value`` is not integral.
    """
    if isinstance(value, bool) or int(value) != value:
        raise ValueError(f"expected an integer for generated C, found {value!r}")
    return str(int(value))
