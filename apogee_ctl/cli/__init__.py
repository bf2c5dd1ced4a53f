"""The ``apogee-ctl`` command line.

Each sub-command lives in its own module ``apogee_ctl/cli/<name>.py`` exposing
``add_parser(subparsers)`` and ``run(args) -> int``. Bad input raises
:class:`~apogee_ctl.errors.ModelError`; this module prints its one line and exits 2, with no
traceback. A solver failure (:class:`~apogee_ctl.errors.SolverError`) exits 3.
"""
from __future__ import annotations

import argparse
import importlib
import os
import signal
import sys
import warnings

from apogee_ctl.errors import Interrupted, ModelError, ModelWarning, SolverError
from apogee_ctl.output import check_output_paths

__all__ = ["COMMANDS", "build_parser", "main"]

_default_showwarning = warnings.showwarning

COMMANDS = ("simulate", "optimize", "stability", "compare", "montecarlo", "mpc", "identify", "bench", "report", "models", "import",
            "export_fc", "design")

#: sub-command -> its module, where the command is not a Python name
_MODULES = {"import": "import_design"}


class _Parser(argparse.ArgumentParser):
    def error(self, message):  # one line, exit 2, like every other bad input
        self.exit(2, f"{self.prog}: error: {message}\n")


def build_parser(argv=None) -> argparse.ArgumentParser:
    """The parser with every sub-command whose module is present.

    Parameters
    ----------
    argv : list of str, optional
        The command line. When its first word names a sub-command, only that sub-command's module
        is imported (each pulls in its own machinery: python-control, the report, RocketPy, ...);
        otherwise (no command, ``--help``, a misspelt command) every one is, so that the usage lists them all.

    Returns
    -------
    argparse.ArgumentParser
        The parser.
    """
    parser = _Parser(prog="apogee-ctl", description="Hit a target apogee with air brakes.")
    sub = parser.add_subparsers(dest="command", required=True, parser_class=_Parser)
    first = argv[0].replace("-", "_") if argv else None
    for name in (first,) if first in COMMANDS else COMMANDS:
        try:
            mod = importlib.import_module(f"apogee_ctl.cli.{_MODULES.get(name, name)}")
        except ModuleNotFoundError as exc:
            if exc.name == f"apogee_ctl.cli.{_MODULES.get(name, name)}":
                continue
            raise
        p = mod.add_parser(sub)
        p.set_defaults(_run=mod.run)
    return parser


def _show_warning(message, category, filename, lineno, file=None, line=None):
    if issubclass(category, ModelWarning):
        print(f"warning: {message}", file=sys.stderr)
    else:
        _default_showwarning(message, category, filename, lineno, file, line)


def main(argv=None) -> int:
    """Entry point of the console script."""
    warnings.showwarning = _show_warning   # a model warning is one line, like an error
    previous = _watch_sigint(console=argv is None)
    try:
        words = sys.argv[1:] if argv is None else list(argv)
        args = build_parser(words).parse_args(words)
        check_output_paths(args)         # before any work: a bad --json never costs a whole study
        return int(args._run(args) or 0)
    except (ModelError, SolverError) as exc:
        if _SIGINT:      # a solver that caught the Ctrl-C (IPOPT does) and failed because of it
            print("interrupted", file=sys.stderr)
            return _interrupted_exit(argv)
        if isinstance(exc, SolverError):
            print(f"solver failed: {exc}", file=sys.stderr)
            return 3
        print(f"error: {exc}", file=sys.stderr)
        return 2
    except KeyboardInterrupt as exc:
        print(f"interrupted: {exc}" if isinstance(exc, Interrupted) else "interrupted", file=sys.stderr)
        return _interrupted_exit(argv)
    except BrokenPipeError:  # output piped into e.g. `head`, which closed early
        os.dup2(os.open(os.devnull, os.O_WRONLY), sys.stdout.fileno())
        return 1
    finally:
        if previous is not None:
            signal.signal(signal.SIGINT, previous)


_SIGINT: list = []   #: set when Ctrl-C arrived during this command
_CONSOLE: list = []
STOP_WITHIN_S = 1.5  #: from the console, a command still running this long after Ctrl-C is ended


def _on_sigint(signum, frame):
    first = not _SIGINT
    _SIGINT.append(signum)
    if first and _CONSOLE:
        import threading
        threading.Thread(target=_stop_later, daemon=True).start()
    raise KeyboardInterrupt


def _stop_later():
    """A solver may catch the KeyboardInterrupt (IPOPT does) and go on: end the process anyway."""
    import os
    import time
    time.sleep(STOP_WITHIN_S)
    sys.stderr.write("interrupted\n")
    sys.stderr.flush()
    os._exit(130)


def _watch_sigint(console: bool):
    """Record Ctrl-C (then raise KeyboardInterrupt as Python does); returns the previous handler."""
    import threading
    _SIGINT.clear()
    _CONSOLE[:] = [True] if console else []
    if threading.current_thread() is not threading.main_thread():
        return None
    return signal.signal(signal.SIGINT, _on_sigint)


def _interrupted_exit(argv) -> int:
    """Exit code 130 after Ctrl-C. From the console (``argv`` None) the process ends at once:
    tearing down the CasADi expression graphs and the worker pools' threads takes seconds, and
    the user asked to stop now (every file written so far is closed)."""
    if argv is None:
        import os
        sys.stdout.flush()
        sys.stderr.flush()
        os._exit(130)
    return 130


if __name__ == "__main__":
    sys.exit(main())
