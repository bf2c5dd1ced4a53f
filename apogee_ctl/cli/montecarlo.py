"""``apogee-ctl montecarlo MODEL.toml --runs N --seed S``: dispersed flights and apogee statistics."""
from __future__ import annotations

from .simulate import (add_brake_options, add_unstable_option, brake_from_args, check_count, check_dt, checked_model,
    print_summary, workers_max)
from apogee_ctl.studies.cluster import validate_address
from apogee_ctl.model.dispersion import load_dispersion
from apogee_ctl.errors import ModelError
from apogee_ctl.studies.montecarlo import run_montecarlo
from apogee_ctl.output import write_json
from apogee_ctl.model.plausibility import flight_warnings
from apogee_ctl.model.simulate import simulate

RUNS_MAX = 1_000_000   #: flights of one study on the command line

__all__ = ["add_parser", "print_landing", "run"]


def add_parser(sub):
    """Register the sub-command."""
    p = sub.add_parser("montecarlo", help="Monte Carlo flights with dispersed parameters")
    p.add_argument("model", help="rocket TOML file (its [dispersion] table is used unless --dispersion)")
    p.add_argument("--dispersion", metavar="TOML", help="dispersion file holding a [dispersion] table")
    p.add_argument("--runs", type=int, default=100, help="number of flights (default 100)")
    p.add_argument("--seed", type=int, default=0, help="random seed (default 0)")
    p.add_argument("--workers", type=int, help="local processes (default: number of CPUs; 1 = this process)")
    p.add_argument("--scheduler", metavar="ADDR", help="Dask scheduler tcp://HOST:PORT instead of local processes")
    add_brake_options(p)
    p.add_argument("--json", metavar="OUT", help="write the statistics as JSON")
    p.add_argument("--csv", metavar="OUT", help="write one row per flight as CSV")
    p.add_argument("--parquet", metavar="OUT", help="write one row per flight as Parquet (needs pyarrow)")
    p.add_argument("--plot", metavar="DIR", help="write the apogee scatter and histogram (and the landing points with their ellipses) into DIR")
    p.add_argument("--no-progress", action="store_true", help="no progress bar")
    add_unstable_option(p)
    return p


def print_landing(L: dict) -> None:
    """The landing points' figures: drift, each ellipse and its distance to the range's edge."""
    print(f"landing: {L['landed']} flights flown to the ground")
    if not L["landed"]:
        return
    print(f"  drift from the pad: mean {L['drift_mean_m']:.1f} m, 95 % {L['drift_p95_m']:.1f} m, max {L['drift_max_m']:.1f} m")
    for e in L.get("ellipses", []):
        edge = f", {e['edge_distance_m']:.1f} m inside the range's edge" if "edge_distance_m" in e else ""
        if "edge_distance_m" in e and e["edge_distance_m"] < 0:
            edge = f", {-e['edge_distance_m']:.1f} m beyond the range's edge"
        print(f"  {100 * e['probability']:g} % ellipse: centre ({e['centre_east_m']:.1f} E, {e['centre_north_m']:.1f} N) m, "
              f"semi-axes {e['semi_major_m']:.1f} x {e['semi_minor_m']:.1f} m, major axis {e['major_azimuth_deg']:.0f} deg"
              + edge)
    if "outside_range_n" in L:
        print(f"  landings outside the range: {L['outside_range_n']}")


def run(args) -> int:
    """Run the sub-command."""

    check_count(args.runs, "--runs", 1, RUNS_MAX, f"{RUNS_MAX:,} flights take about a CPU-day and their table "
                "is held in memory; split larger studies by --seed")
    if args.seed < 0:
        raise ModelError("command line", "--seed", "expected a non-negative integer")
    if args.workers is not None:
        check_count(args.workers, "--workers", 1, workers_max(), "4 processes per CPU of this machine")
    if args.scheduler and args.workers is not None:
        raise ModelError("command line", "--scheduler", "give --scheduler or --workers, not both")
    check_dt(args.dt)
    if args.scheduler:
        validate_address(args.scheduler, "--scheduler")
    model, warnings = checked_model(args)
    cfg = model.cfg
    disp = load_dispersion(args.dispersion) if args.dispersion else None
    if disp is None and cfg.dispersion is None:
        raise ModelError(cfg.source, "dispersion", "no [dispersion] table in the rocket file and no --dispersion file given")
    brake = None
    if args.brake_schedule or args.brake_angle is not None or args.brake_at is not None:
        brake = brake_from_args(args, model)
    nominal = simulate(model, brake=brake, dt=args.dt)
    warnings = warnings + [f"nominal flight: {w}" for w in flight_warnings(nominal)]
    res = run_montecarlo(model, disp, runs=args.runs, seed=args.seed, workers=args.workers,
                         scheduler=args.scheduler, brake=brake, dt=args.dt, progress=not args.no_progress)
    summ = {**res.summary(), "warnings": warnings}
    print_summary({k: v for k, v in summ.items() if k != "landing"}, warnings, digits=3)
    if "landing" in summ:
        print_landing(summ["landing"])
    if args.json:
        write_json(args.json, summ)
    if args.csv:
        res.to_csv(args.csv)
    if args.parquet:
        res.to_parquet(args.parquet)
    if args.plot:
        for path in res.plot(args.plot):
            print(f"wrote {path}")
    return 0
