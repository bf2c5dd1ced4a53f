"""``apogee-ctl simulate MODEL.toml``: one flight, rail to apogee."""
from __future__ import annotations

import argparse
import math
import sys

from apogee_ctl.model.config import load_rocket
from apogee_ctl.model.dynamics import FlightModel
from apogee_ctl.errors import ModelError
from apogee_ctl.output import write_json
from apogee_ctl.model.plausibility import flight_warnings
from apogee_ctl.model.simulate import SCHEDULE_HELP, BrakeSchedule, BrakeStep, simulate
from apogee_ctl.model.descent import fly_descent

__all__ = ["DRAG_NOTES", "add_parser", "add_brake_options", "brake_from_args", "print_descent", "run"]


DRAG_NOTES = """\
drag: without [aero] drag tables the build-up of [aero] drag_buildup ("component" by default:
each part with its own Mach law; "seed": the seed's eq. 38). A Mach -> Cd table is linear in
Mach and held at its ends. A brake table (deployment level, Mach) -> Cd is bilinear in level
and Mach and held at its edges (never extrapolated); RocketPy interpolates a two-input table
by Shepard inverse-distance weighting (up to ~6 % apart between grid points) and, with
override_rocket_drag=False, adds it to the rocket's drag as we do; OpenRocket has no brake
tables. The summary's static margins are at the flight's Mach and at Mach 0 (*_mach0, the
RocketPy/OpenRocket convention). See models/README.md."""


DT_MIN_S = 1e-4   #: smallest RK4 step offered on the command line [s]


def check_dt(dt: float) -> None:
    """Raise :class:`ModelError` unless ``--dt`` is a step in [:data:`DT_MIN_S`, 0.05] s."""
    if not (DT_MIN_S <= dt <= 0.05):
        raise ModelError("command line", "--dt", f"expected a step in [{DT_MIN_S:g}, 0.05] s, got {dt:g} (below "
                         f"{DT_MIN_S:g} s the RK4 error is at round-off and a flight takes millions of steps)")


def print_summary(summary: dict, warnings, digits: int = 4) -> None:
    """The warnings on stderr, then one ``key  value`` line per figure of ``summary``."""
    print_warnings(warnings)
    width = max(len(k) for k in summary)
    for k, v in summary.items():
        if k != "warnings":
            print(f"{k:<{width}}  {v:.{digits}f}" if isinstance(v, float) else f"{k:<{width}}  {v}")


def check_count(value: int, option: str, lo: int, hi: int, why: str) -> None:
    """Raise :class:`ModelError` unless ``lo <= value <= hi``; ``why`` is the reason for ``hi``."""
    if not lo <= value <= hi:
        raise ModelError("command line", option, f"expected {lo} to {hi:,}, got {value:,}" + (f" ({why})" if value > hi else ""))


def workers_max() -> int:
    """Most local worker processes offered: 4 per CPU (each holds a flight model, ~100 MB)."""
    import os
    return 4 * (os.cpu_count() or 1)


def add_parser(sub):
    """Register the sub-command."""
    p = sub.add_parser("simulate", help="simulate one flight to apogee, and to the ground when the rocket has "
                       "[[recovery]] devices", epilog=DRAG_NOTES,
                       formatter_class=argparse.RawDescriptionHelpFormatter)
    p.add_argument("model", help="rocket TOML file")
    add_brake_options(p)
    add_unstable_option(p)
    p.add_argument("--json", metavar="OUT", help="write the summary as JSON")
    p.add_argument("--csv", metavar="OUT", help="write every sample as CSV")
    p.add_argument("--plot", metavar="DIR", help="write the flight plots into DIR")
    return p


def add_unstable_option(p):
    """``--allow-unstable``: fly a rocket whose static margin goes negative (a warning, not an error)."""
    p.add_argument("--allow-unstable", action="store_true",
                   help="fly a rocket whose static margin is negative at some instant (default: an error)")


def checked_model(args, path=None):
    """The flight model of ``args.model`` after the plausibility checks, and their warnings."""
    from apogee_ctl.model.plausibility import check_rocket
    model = FlightModel.from_config(load_rocket(path or args.model))
    return model, check_rocket(model, getattr(args, "allow_unstable", False))


def print_warnings(warnings):
    """Each warning on its own ``warning:`` line on stderr."""
    import sys
    for w in warnings:
        print(f"warning: {w}", file=sys.stderr)


def add_brake_options(p):
    """The brake-command and step options shared by the commands that fly a rocket."""
    p.add_argument("--brake-angle", type=float, metavar="DEG", help="deploy the brakes to DEG ...")
    p.add_argument("--brake-at", type=float, metavar="S", help="... at S seconds after ignition")
    p.add_argument("--brake-schedule", metavar="CSV", help=SCHEDULE_HELP)
    p.add_argument("--dt", type=float, default=0.01, help="RK4 step of the boost [s] (default 0.01)")


def brake_from_args(args, model):
    """The brake command the options describe (or None)."""
    if args.brake_schedule and (args.brake_angle is not None or args.brake_at is not None):
        raise ModelError("command line", "--brake-schedule", "give either a schedule or --brake-angle/--brake-at")
    if args.brake_schedule:
        sched = BrakeSchedule.from_csv(args.brake_schedule)
        for note in sched.notes:
            print(f"schedule: {note}")
        warn = sched.boost_warning(model)
        if warn:
            print(f"warning: {warn}", file=sys.stderr)
        return sched
    if (args.brake_angle is None) != (args.brake_at is None):
        raise ModelError("command line", "--brake-angle/--brake-at", "give both, or neither")
    if args.brake_angle is not None:
        if not math.isfinite(args.brake_angle):
            raise ModelError("command line", "--brake-angle", f"expected a finite angle in degrees, got {args.brake_angle}")
        if not math.isfinite(args.brake_at) or args.brake_at < 0:
            raise ModelError("command line", "--brake-at", "expected a time >= 0 s")
        cmd = BrakeStep(args.brake_angle, args.brake_at)
        cmd.check(model, "--brake-angle")
        return cmd
    return None


def print_descent(d) -> None:
    """The descent's figures: each deployment, the descent rate under each device, the landing."""
    print("recovery:")
    for e in d.deployments:
        if e.t_s == e.t_s:
            print(f"  {e.name} ({e.kind}, {e.event}) deployed at {e.t_s:.2f} s, {e.altitude_m:.1f} m AGL, "
                  f"air speed {e.speed_mps:.1f} m/s" + (f" ({e.note})" if e.note else ""))
        else:
            print(f"  {e.name} ({e.kind}, {e.event}): {e.note}")
    for ph in d.phases:
        under = "free fall from apogee" if ph.device == "none" else f"under {ph.device}"
        print(f"  descent rate {under}: {ph.rate_mps:.2f} m/s ({ph.t_start_s:.1f}-{ph.t_end_s:.1f} s; "
              f"{ph.rate_end_mps:.2f} m/s at its end)")
    print(f"  landing at {d.t_landing_s:.2f} s ({d.t_landing_s - d.t_apogee_s:.1f} s after apogee), "
          f"{d.landing_east_m:.1f} m east, {d.landing_north_m:.1f} m north: drift {d.drift_m:.1f} m, "
          f"{d.landing_rate_mps:.2f} m/s")
    for name, e in d.landing_energy_J().items():
        print(f"  kinetic energy at landing, {name}: {e:.1f} J")


def run(args) -> int:
    """Run the sub-command."""
    check_dt(args.dt)
    model, warnings = checked_model(args)
    res = simulate(model, brake=brake_from_args(args, model), dt=args.dt)
    warnings = warnings + flight_warnings(res)
    summ = {**res.summary(), "warnings": warnings}
    descent = fly_descent(res) if model.cfg.recovery else None
    print_summary(summ, warnings)
    if descent is not None:
        print_descent(descent)
        summ["descent"] = descent.summary()
    if args.json:
        write_json(args.json, summ)
    if args.csv:
        res.to_csv(args.csv)
    if args.plot:
        paths = res.plot(args.plot)
        if descent is not None:
            from apogee_ctl.plotting.descent import plot_descent
            paths += plot_descent(descent, args.plot, f"{model.cfg.name}: descent", ascent=res)
        for path in paths:
            print(f"wrote {path}")
    return 0
