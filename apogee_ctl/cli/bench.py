"""``apogee-ctl bench``: the performance figures, each beside its baseline in one process."""
from __future__ import annotations

import sys

__all__ = ["add_parser", "run"]
from apogee_ctl.output import write_json


def add_parser(sub):
    """Register the sub-command."""
    p = sub.add_parser("bench", help="speed figures: ours vs solve_ivp vs RocketPy, controller, Monte Carlo")
    p.add_argument("--json", metavar="OUT", help="write the figures as JSON")
    p.add_argument("--quick", action="store_true", help="few repetitions: checks that it runs, not a measurement")
    p.add_argument("--rocket", metavar="TOML", help="main rocket (default models/calisto.toml)")
    return p


def run(args) -> int:
    """Run the sub-command."""
    from apogee_ctl.bench.bench import format_report, run_bench

    if args.rocket:
        from apogee_ctl.model.config import load_rocket
        load_rocket(args.rocket)      # a bad file fails now, not after the RORO1 figures
    res = run_bench(quick=args.quick, rocket=args.rocket, log=lambda s: print(s, file=sys.stderr))
    print(format_report(res))
    if args.json:
        write_json(args.json, res)
    return 0
