"""``apogee-ctl report MODEL.toml``: one command from a rocket file to a flight-readiness report."""
from __future__ import annotations

import math
import time

from .simulate import check_count, workers_max
from apogee_ctl.model.config import load_rocket
from apogee_ctl.constants import REPORT_RUNS, TARGET_APOGEE_AGL_M
from apogee_ctl.model.dynamics import FlightModel
from apogee_ctl.errors import ModelError
from apogee_ctl.flight.presets import load_preset
from apogee_ctl.model.plausibility import check_geometry

RUNS_MAX = 100_000   #: Monte Carlo flights of one report

__all__ = ["add_parser", "run"]


def add_parser(sub):
    """Register the sub-command."""
    p = sub.add_parser("report", help="flight-readiness report: nominal flight, stability, brake schedule, Monte Carlo")
    p.add_argument("model", help="rocket TOML file")
    p.add_argument("--target", type=float, default=TARGET_APOGEE_AGL_M, metavar="M",
                   help=f"target apogee AGL [m] (default {TARGET_APOGEE_AGL_M:g} = 10,000 ft)")
    p.add_argument("--runs", type=int, default=REPORT_RUNS, metavar="N",
                   help=f"Monte Carlo flights (default {REPORT_RUNS}; 0 = no Monte Carlo)")
    p.add_argument("--seed", type=int, default=0, metavar="S", help="seed of the dispersions (default 0)")
    p.add_argument("--out", default="report", metavar="DIR", help="output folder (default ./report)")
    p.add_argument("--monte-carlo", choices=("auto", "closed_loop", "open_loop"), default="auto",
                   help="closed-loop MPC study when available (auto), or the open-loop optimal schedule and no brakes")
    p.add_argument("--workers", type=int, metavar="N", help="Monte Carlo processes (default: the CPU count)")
    p.add_argument("--preset", default="realistic", metavar="NAME",
                   help="structural errors of the closed-loop study: realistic (default), nominal, or a preset file")
    p.add_argument("--no-progress", action="store_true", help="no progress bar")
    p.add_argument("--no-design", action="store_true", help="leave out the design search for reachability")
    return p


def run(args) -> int:
    """Run the sub-command."""
    from apogee_ctl.report import build_report, write_report

    if not (math.isfinite(args.target) and args.target > 0):
        raise ModelError("command line", "--target", "expected an apogee > 0 m")
    if args.runs < 0:
        raise ModelError("command line", "--runs", "expected a number of flights >= 0")
    if args.seed < 0:
        raise ModelError("command line", "--seed", "expected a non-negative integer")
    check_count(args.runs, "--runs", 0, RUNS_MAX, f"the report's Monte Carlo flies each flight closed-loop "
                f"(~1-2 CPU-s); {RUNS_MAX:,} flights are a CPU-day")
    if args.workers is not None:
        check_count(args.workers, "--workers", 1, workers_max(), "4 processes per CPU of this machine")
    # geometry the schema cannot refuse is an error; an unstable rocket gets the report's UNSTABLE headline
    check_geometry(FlightModel.from_config(load_rocket(args.model)))
    t0 = time.perf_counter()
    rep = build_report(args.model, target_m=args.target, runs=args.runs, seed=args.seed, out_dir=args.out,
                       progress=not args.no_progress, monte_carlo=args.monte_carlo, workers=args.workers,
                       preset=load_preset(args.preset), design=not args.no_design)
    html_path, json_path = write_report(rep, args.out)
    for line in rep.summary_lines():
        print(line)
    print(f"wrote {html_path} and {json_path} in {time.perf_counter() - t0:.1f} s")
    return 0
