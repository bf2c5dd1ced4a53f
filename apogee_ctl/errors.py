"""The one exception type for bad input, and how it is worded.

Every message is one line: ``<source>: <field or line>: <what was expected>``, so the CLI can
print it as it is and exit non-zero without a traceback. A message never quotes what it could
not parse (:func:`unparsed`): a rocket file may name any file as its motor or weather, and an
error is often shown where that file's content should not be.
"""
from __future__ import annotations

__all__ = ["ModelError", "SolverError", "ModelWarning", "unparsed"]


def unparsed(text: str, sep: str | None = None) -> str:
    """How a piece of a file that could not be read looks, without its content: its fields and
    characters (``sep``: the field separator, default white space)."""
    n = len([c for c in (text.split(sep) if sep else text.split()) if c.strip()])
    return f"{n} field{'s' if n != 1 else ''}, {len(text)} characters"


class ModelError(ValueError):
    """Bad input: a model file, motor file, log, schedule or option.

    Parameters
    ----------
    source : str
        The file (or option) the bad value came from.
    where : str
        The field, key path or ``line N`` inside it.
    what : str
        What was found and what was expected.
    """

    def __init__(self, source: str, where: str, what: str):
        self.source, self.where, self.what = str(source), str(where), str(what)
        super().__init__(f"{self.source}: {self.where}: {self.what}".replace("\n", " "))


class SolverError(RuntimeError):
    """A numerical solver failed; the message names the solver and its status."""


class Interrupted(KeyboardInterrupt):
    """Ctrl-C during a study: the message says what had finished (e.g. "12 of 200 flights")."""
class ModelWarning(UserWarning):
    """Input that is read but deserves a look (e.g. a brake table whose closed row is not zero);
    the CLI prints it as one ``warning:`` line."""
