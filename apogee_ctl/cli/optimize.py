"""``apogee-ctl optimize MODEL.toml --target M``: the brake schedule to a target apogee."""
from __future__ import annotations

import math

from .simulate import add_unstable_option, checked_model, print_warnings
from apogee_ctl.errors import ModelError
from apogee_ctl.control.optimize import BrakeOCP, envelope, marginal_apogee, optimize_schedule
from apogee_ctl.output import write_json
from apogee_ctl.model.plausibility import flight_warnings

INTERVALS_MAX = 200   #: shooting intervals offered on the command line
RETARGET_MAX = 20     #: re-targeting iterations offered on the command line

__all__ = ["add_parser", "run"]


def _mach(text):
    if text.lower() == "none":
        return None
    try:
        v = float(text)
    except ValueError:
        raise ModelError("command line", "--mach-limit", f"expected a Mach number or 'none', got {text!r}") from None
    if not (math.isfinite(v) and v > 0):
        raise ModelError("command line", "--mach-limit", f"expected a Mach number > 0, got {text}")
    return v


def add_parser(sub):
    """Register the sub-command."""
    p = sub.add_parser("optimize", help="optimise the brake schedule to a target apogee")
    p.add_argument("model", help="rocket TOML file (with [air_brakes])")
    p.add_argument("--target", type=float, required=True, metavar="M", help="apogee AGL [m]")
    p.add_argument("--json", metavar="OUT", help="write the result as JSON")
    p.add_argument("--schedule-csv", metavar="OUT", help="write the schedule (t_s, angle_deg) for simulate --brake-schedule")
    p.add_argument("--plot", metavar="DIR", help="write the schedule, envelope and marginal plots into DIR")
    p.add_argument("--mach-limit", default="0.8", metavar="M",
                   help="brakes shut above this Mach number ('none': only during boost; default 0.8)")
    p.add_argument("--intervals", type=int, default=20, help="shooting intervals (default 20)")
    p.add_argument("--w-mid", type=float, default=1.0, help="weight of keeping the brakes at mid-travel")
    p.add_argument("--w-rate", type=float, default=0.1, help="weight of the brake rate")
    p.add_argument("--w-chatter", type=float, default=1.0, help="weight of rate changes (chatter)")
    p.add_argument("--retarget", type=int, default=3, help="re-targeting iterations on the 6-DoF (default 3)")
    add_unstable_option(p)
    return p


def run(args) -> int:
    """Run the sub-command."""

    if not (math.isfinite(args.target) and args.target > 0):
        raise ModelError("command line", "--target", "expected an apogee > 0 m")
    if not 2 <= args.intervals <= INTERVALS_MAX:
        raise ModelError("command line", "--intervals", f"expected 2 to {INTERVALS_MAX} (got {args.intervals}): the schedule "
                         f"is a few brake moves; {INTERVALS_MAX} intervals already resolve it to ~0.1 s and the NLP "
                         "grows with the square of the count")
    if not 0 <= args.retarget <= RETARGET_MAX:
        raise ModelError("command line", "--retarget", f"expected 0 to {RETARGET_MAX} (got {args.retarget}): "
                         "re-targeting converges in 2-3 iterations")
    for name in ("w_mid", "w_rate", "w_chatter"):
        v = getattr(args, name)
        if not (math.isfinite(v) and v >= 0):
            raise ModelError("command line", "--" + name.replace("_", "-"), f"expected a finite weight >= 0, got {v}")
    model, warnings = checked_model(args)
    ocp = BrakeOCP(model, n_intervals=args.intervals, mach_limit=_mach(args.mach_limit),
                   w_mid=args.w_mid, w_rate=args.w_rate, w_chatter=args.w_chatter)
    res = optimize_schedule(model, args.target, ocp=ocp, retarget_iters=args.retarget)
    warnings = warnings + flight_warnings(res.flight)
    out = {**res.to_dict(), "warnings": warnings}
    print_warnings(warnings)
    for k in ("target_m", "apogee_predicted_m", "apogee_verified_m", "feasible", "shortfall_m", "excess_m",
              "solver_status", "solve_s", "unbraked_apogee_m", "full_brakes_apogee_m", "reduced_gap_m"):
        v = out[k]
        print(f"{k:<22}  {v:.4f}" if isinstance(v, float) else f"{k:<22}  {v}")
    if not res.feasible:
        print("target not reachable: " + (f"shortfall {res.shortfall_m:.2f} m with the brakes shut"
                                          if res.shortfall_m > 0 else f"excess {res.excess_m:.2f} m with full brakes"))
    if args.json:
        write_json(args.json, out)
    if args.schedule_csv:
        res.schedule.to_csv(args.schedule_csv)
    if args.plot:
        from apogee_ctl.plotting.optimize import plot_envelope, plot_marginal
        paths = res.plot(args.plot)
        paths += plot_envelope(envelope(model), args.plot, args.target)
        paths += plot_marginal(marginal_apogee(model, base=res.schedule), args.plot)
        for path in paths:
            print(f"wrote {path}")
    return 0
