"""``apogee-ctl design MODEL.toml --target 3048 --reachable 0.99``: the smallest change of plates,
ballast or motor that keeps the target inside the brake envelope of the rocket's dispersed flights."""
from __future__ import annotations

import math

from .simulate import add_unstable_option, check_count, checked_model, print_warnings, workers_max
from apogee_ctl.constants import TARGET_APOGEE_AGL_M
from apogee_ctl.design.envelope import Margins
from apogee_ctl.design.joint import joint_search
from apogee_ctl.design.search import VARIABLES, DesignOptions, describe, search, write_rocket
from apogee_ctl.errors import ModelError
from apogee_ctl.model.config import load_rocket
from apogee_ctl.output import write_json

__all__ = ["add_parser", "run", "format_table"]


def add_parser(sub):
    """Register the sub-command."""
    p = sub.add_parser("design", help="size the brakes, ballast or motor so the target stays reachable")
    p.add_argument("model", help="rocket TOML file with [air_brakes]")
    p.add_argument("--target", type=float, default=TARGET_APOGEE_AGL_M,
                   help=f"target apogee AGL [m] (default {TARGET_APOGEE_AGL_M:g})")
    p.add_argument("--reachable", type=float, default=0.99, help="requested share of reachable flights (default 0.99)")
    p.add_argument("--preset", default="realistic", help="structural errors of the flights (default realistic)")
    p.add_argument("--vary", default="plate_width,ballast",
                   help=f"what may change, comma-separated among {','.join(VARIABLES)} (default plate_width,ballast; "
                        "with motor or fin_span: the joint search, forward ballast and plates wider then taller)")
    p.add_argument("--exact-motors", action="store_true",
                   help="the joint search flies every motor on every flight (default: the file's motor; the others "
                        "predicted from their nominal flights, the recommendation verified)")
    p.add_argument("--runs", type=int, default=500, help="dispersed flights (default 500)")
    p.add_argument("--seed", type=int, default=0, help="seed of the dispersions (default 0: the closed-loop study's)")
    p.add_argument("--margin", type=float, default=10.0,
                   help="the controller's headroom at each end of the envelope [m] (default 10)")
    p.add_argument("--lighter", action="store_true", help="allow negative ballast (mass removed at the ballast's place; the joint search "
                        "takes it out of the fin can, 90 %% down the body)")
    p.add_argument("--ballast-at", type=float, metavar="M",
                   help="where ballast goes, from the nose tip [m] (default half-way down the nose cone)")
    p.add_argument("--workers", type=int, help="local processes (default: number of CPUs; 1 = this process)")
    p.add_argument("--write-model", metavar="OUT.toml", help="write the recommended rocket file")
    p.add_argument("--json", metavar="OUT", help="write the table as JSON")
    add_unstable_option(p)
    return p


def format_table(res) -> str:
    """The design table as text."""
    o = res.options
    lines = [res.sentence(), "",
             f"{'design':<72} {'reachable':>9} {'short':>6} {'weak':>6} {'failed':>6} {'added kg':>8} "
             f"{'margin p1 m':>11} {'plate load N':>12} {'fin dC_A':>8}"]
    rows = [("as designed", res.now)] + ([("recommended: " + describe(res.recommended, res.now), res.recommended)]
                                        if res.recommended else [])
    rows += [(f"motor {m.motor}: " + describe(m, res.now), m) for m in res.motors]
    for label, c in rows:
        mark = "" if c.verified else "*"
        lines.append(f"{label[:72]:<72} {100 * c.share:7.1f}%{mark:1} {100 * c.short_unbraked:5.1f}% "
                     f"{100 * c.brakes_too_weak:5.1f}% {100 * c.failed:5.1f}% {c.added_mass_kg:8.2f} "
                     f"{c.unbraked_margin_p1_m:11.1f} {c.plate_load_max_n:12.0f} {c.stowed_ca_delta:8.4f}")
    if any(not c.verified for _, c in rows):
        lines.append("* predicted by the tables (not flown again on every flight)")
    if res.failures:
        lines += ["", f"failed flights as designed ({len(res.failures)}): flight, cause, static margin at the rail's exit, "
                      "rail exit speed, wind, largest angle of attack in the second after the rail"]
        lines += [f"  {i:4d} {f.cause:<9} {f.static_margin_cal:6.2f} cal {f.v_rail_mps:5.1f} m/s {f.wind_mps:4.1f} m/s "
                  f"{f.alpha_max_deg:5.1f} deg" for i, f in res.failures]
    lines += ["", "share against the plates' drag area (file's ballast): " +
              ", ".join(f"x{k:g} {100 * s:.1f} %" for k, s in res.share_curve),
              f"margins {o.margins.top_m:g} m / {o.margins.bottom_m:g} m; flights without gusts (the closed-loop study "
              f"flies them); stowed plates add no drag in the plate law; {res.wall_s:.1f} s"]
    return "\n".join(lines + [f"note: {n}" for n in res.notes])


def run(args) -> int:
    """Run the sub-command."""
    check_count(args.runs, "--runs", 20, 100_000, "the search flies ~15 flights for each")
    if args.seed < 0:
        raise ModelError("command line", "--seed", "expected a non-negative integer")
    if args.workers is not None:
        check_count(args.workers, "--workers", 1, workers_max(), "4 processes per CPU of this machine")
    if not (math.isfinite(args.target) and args.target > 0):
        raise ModelError("command line", "--target", f"expected an apogee > 0 m, got {args.target}")
    if not (math.isfinite(args.margin) and 0 <= args.margin < 0.2 * args.target):
        raise ModelError("command line", "--margin", f"expected 0 to {0.2 * args.target:g} m, got {args.margin}")
    vary = tuple(v.strip() for v in args.vary.split(",") if v.strip())
    body = load_rocket(args.model).body.length_m
    if args.ballast_at is not None and not (math.isfinite(args.ballast_at) and 0 <= args.ballast_at <= body):
        raise ModelError("command line", "--ballast-at", f"expected 0 to {body:g} m from the nose tip, got {args.ballast_at}")
    model, warnings = checked_model(args)
    print_warnings(warnings)
    opts = DesignOptions(target=args.target, reachable=args.reachable, preset=args.preset, runs=args.runs, seed=args.seed,
                         margins=Margins(args.margin, args.margin), vary=vary, lighter=args.lighter,
                         ballast_at_m=args.ballast_at, exact_motors=args.exact_motors)
    joint = bool({"motor", "fin_span"} & set(vary))
    res = (joint_search(model.cfg, opts, args.workers, log=print) if joint else search(model.cfg, opts, args.workers))
    print(format_table(res))
    if args.write_model:
        if res.recommended is None:
            raise ModelError("command line", "--write-model", "no change reaches the requested share: nothing written")
        write_rocket(model.cfg, res.recommended, args.write_model, describe(res.recommended, res.now))
        print(f"wrote {args.write_model}")
    if args.json:
        write_json(args.json, res.to_dict())
    return 0
