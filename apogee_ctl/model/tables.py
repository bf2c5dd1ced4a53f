"""Tables read from files: a TOML file's tables, strictly, and numeric tables (CSV or inline);
and the text of every input file, read one way: UTF-8 or a one-line error naming the byte
(:func:`read_text`; a binary file or a Latin-1 export is bad input, not a ``UnicodeDecodeError``).

A leaf module: the rocket file (:mod:`apogee_ctl.model.config`), the dispersion files
(:mod:`apogee_ctl.model.dispersion`) and the weather profiles (:mod:`apogee_ctl.model.weather`) all read
through it without importing one another.
"""
from __future__ import annotations

import io
import tomllib
from dataclasses import dataclass
from pathlib import Path

from apogee_ctl.errors import ModelError

__all__ = ["Table", "read_toml", "read_text", "open_text"]


@dataclass(frozen=True)
class Table:
    """A numeric table read from CSV or inline: ``columns`` names, ``rows`` of floats."""

    columns: tuple[str, ...]
    rows: tuple[tuple[float, ...], ...]
    source: str

    def column(self, name: str) -> tuple[float, ...]:
        """The named column as a tuple."""
        i = self.columns.index(name)
        return tuple(r[i] for r in self.rows)


def read_toml(path) -> dict:
    """Parse a TOML file; a missing file or a syntax error is a one-line :class:`ModelError`."""
    src = str(path)
    p = Path(path)
    if not p.is_file():
        raise ModelError(src, "file", "not found")
    try:
        return tomllib.loads(read_text(p, "TOML file"))
    except tomllib.TOMLDecodeError as exc:
        raise ModelError(src, "TOML", str(exc).replace("\n", " ")) from None


def read_text(path, what: str = "text file") -> str:
    """The file's text (UTF-8, a BOM allowed); :class:`ModelError` if it is not UTF-8 text."""
    p = Path(path)
    try:
        data = p.read_bytes()
    except IsADirectoryError:
        raise ModelError(str(path), "file", f"is a folder: expected a {what}") from None
    except OSError as exc:
        raise ModelError(str(path), "file", f"cannot read: {exc.strerror}") from None
    nul = data.find(b"\x00")
    try:
        text = data.decode("utf-8-sig")
    except UnicodeDecodeError as exc:
        raise ModelError(str(path), f"byte {exc.start}",
                         f"not UTF-8 text (byte 0x{data[exc.start]:02x}): expected a {what} saved as UTF-8") from None
    if nul >= 0:
        raise ModelError(str(path), f"byte {nul}", f"a NUL byte: this is a binary file, expected a {what}")
    return text


def open_text(path, what: str = "text file") -> io.StringIO:
    """:func:`read_text` as a file object (for ``csv.reader``), newlines kept as in the file."""
    return io.StringIO(read_text(path, what), newline="")
