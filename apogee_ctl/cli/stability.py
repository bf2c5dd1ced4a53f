"""``apogee-ctl stability MODEL.toml``: static margin, pitch mode and roll-loop margins along a flight."""
from __future__ import annotations

import math

from .simulate import add_unstable_option, checked_model, print_warnings
from apogee_ctl.errors import ModelError
from apogee_ctl.jsonsafe import json_safe
from apogee_ctl.control.linear import OperatingPoint, default_instants, linearise, stability_at
from apogee_ctl.output import write_json
from apogee_ctl.model.plausibility import flight_warnings
from apogee_ctl.control.roll_control import design_roll_controller
from apogee_ctl.model.simulate import simulate

__all__ = ["add_parser", "run"]


AT_MAX = 1000   #: instants of one stability table


def add_parser(sub):
    """Register the sub-command."""
    p = sub.add_parser("stability", help="linear pitch/roll stability and the aileron roll loop along a flight")
    p.add_argument("model", help="rocket TOML file")
    p.add_argument("--at", type=float, nargs="+", metavar="T", help="instants [s after ignition] (default: 10 from rail exit to apogee)")
    p.add_argument("--crossover", type=float, default=30.0, help="roll-loop crossover [rad/s] (default 30)")
    p.add_argument("--design-effectiveness", type=float, default=1.0,
                   help="aileron effectiveness scale the roll design assumes (default 1; the seed's tunnel: 3)")
    p.add_argument("--json", metavar="OUT", help="write one record per instant as JSON")
    p.add_argument("--plot", metavar="DIR", help="write stability and Bode plots into DIR")
    add_unstable_option(p)
    return p


def run(args) -> int:
    """Run the sub-command."""
    for name, v in (("--crossover", args.crossover), ("--design-effectiveness", args.design_effectiveness)):
        if not (math.isfinite(v) and v > 0):
            raise ModelError("command line", name, "expected a positive number")
    if args.at and len(args.at) > AT_MAX:
        raise ModelError("command line", "--at", f"{len(args.at):,} instants: expected at most {AT_MAX} (each is a "
                         "linearisation and a table row)")
    model, warnings = checked_model(args)
    res = simulate(model)
    warnings = warnings + flight_warnings(res)
    print_warnings(warnings)
    times = args.at if args.at else default_instants(res)
    for t in times:
        if not (math.isfinite(t) and 0 <= t <= res.t_apogee_s):
            raise ModelError("command line", "--at", f"{t} s outside the flight [0, {res.t_apogee_s:.2f}] s")
    ctrl = None
    if model.cfg.ailerons is not None:
        ctrl = design_roll_controller(model, res, crossover_rad_s=args.crossover,
                                      design_effectiveness_scale=args.design_effectiveness)
    records, lins, points = [], [], []
    for t in times:
        op = OperatingPoint.from_flight(res, t)
        sp = stability_at(model, op)
        lin = linearise(model, op)
        points.append(sp)
        lins.append(lin)
        rec = {"t_s": sp.t_s, "static_margin_cal": sp.static_margin_cal,
               "static_margin_cal_mach0": sp.static_margin_cal_mach0,
               "static_margin_cal_no_body_lift": sp.static_margin_cal_no_body_lift,
               "wn_rad_s": sp.wn_rad_s, "zeta": sp.zeta, "zeta_closed_form": sp.zeta_closed_form,
               "wn_closed_form_rad_s": json_safe(sp.wn_closed_form_rad_s), "zeta_rotational": sp.zeta_rotational,
               "zeta_closed_form_plunge": sp.zeta_closed_form_plunge,
               "dynamic_pressure_Pa": sp.dynamic_pressure_Pa, "mach": sp.mach,
               "gain_margin_db": None, "phase_margin_deg": None}
        if ctrl is not None:
            for scale, suffix in ((1.0, ""), (3.0, "_eff_x3"), (1 / 3, "_eff_div3")):
                mg = ctrl.margins(lin, scale)
                rec["gain_margin_db" + suffix] = json_safe(mg.gain_margin_db)
                rec["phase_margin_deg" + suffix] = json_safe(mg.phase_margin_deg)
        records.append(rec)
    print("static margin SM at the flight's Mach and SM M0 at Mach 0 (RocketPy's and OpenRocket's convention)")
    head = f"{'t [s]':>7} {'SM [cal]':>8} {'SM M0':>7} {'SM nbl':>7} {'wn [r/s]':>8} {'zeta':>6} {'zeta cf':>7} {'GM [dB]':>7} {'PM [deg]':>8}"
    print(head)
    for r in records:
        gm = f"{r['gain_margin_db']:7.1f}" if r["gain_margin_db"] is not None else f"{'-':>7}"
        pm = f"{r['phase_margin_deg']:8.1f}" if r["phase_margin_deg"] is not None else f"{'-':>8}"
        print(f"{r['t_s']:7.2f} {r['static_margin_cal']:8.3f} {r['static_margin_cal_mach0']:7.3f} "
              f"{r['static_margin_cal_no_body_lift']:7.3f} "
              f"{r['wn_rad_s']:8.3f} {r['zeta']:6.3f} {r['zeta_closed_form']:7.3f} {gm} {pm}")
    if args.json:
        write_json(args.json, {"rocket": model.cfg.name, "instants": records, "warnings": warnings})
    if args.plot:
        from apogee_ctl.plotting.stability import plot_bode, plot_stability_along
        paths = [plot_stability_along(points, args.plot)] + plot_bode(lins[:: max(1, len(lins) // 4)], args.plot)
        for path in paths:
            print(f"wrote {path}")
    return 0
