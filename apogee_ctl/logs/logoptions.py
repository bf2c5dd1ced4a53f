"""Command-line options for reading a flight log, shared by ``compare`` and ``identify``."""
from __future__ import annotations

from .flightlog import DUPLICATE_POLICIES, parse_window, read_log

__all__ = ["add_log_options", "log_from_args"]


def add_log_options(p, window_help="use only T0 <= t <= T1 [s after liftoff] of the log"):
    """``--duplicates`` and ``--window`` (``--columns`` is each command's own)."""
    p.add_argument("--duplicates", choices=DUPLICATE_POLICIES, default="first",
                   help="rows repeating a time stamp: keep the first of each (default), drop them all, "
                        "average them (mean), or refuse the log (error); the count is reported")
    p.add_argument("--window", metavar="T0:T1",
                   help=window_help + " (either side may be left open, e.g. '2:')")


def log_from_args(args, atmosphere):
    """The log the options describe (window applied), read with the site's ``atmosphere``."""
    log = read_log(args.log, columns=args.columns, atmosphere=atmosphere, duplicates=args.duplicates)
    if args.window:
        log = log.window(*parse_window(args.window))
    return log
