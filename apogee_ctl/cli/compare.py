"""``apogee-ctl compare MODEL.toml LOG.csv``: a simulated flight against a measured log."""
from __future__ import annotations

from .simulate import add_unstable_option, check_dt, checked_model, print_warnings
from apogee_ctl.logs.compare import compare
from apogee_ctl.logs.flightlog import parse_window, read_log
from apogee_ctl.logs.logcheck import consistency_warnings
from apogee_ctl.logs.logoptions import add_log_options
from apogee_ctl.output import write_json
from apogee_ctl.model.plausibility import flight_warnings
from apogee_ctl.model.simulate import SCHEDULE_HELP, BrakeSchedule

__all__ = ["add_parser", "run"]


def add_parser(sub):
    """Register the sub-command."""
    p = sub.add_parser("compare", help="simulate a flight as planned and compare it with a measured log")
    p.add_argument("model", help="rocket TOML file")
    p.add_argument("log", help="flight log CSV")
    p.add_argument("--columns", metavar="SPEC",
                   help="log columns, e.g. 'time=t:s,altitude_agl=Altitude:ft,accel_axial=Accel:g' "
                        "(time2=... starts a second time base); default: known files or 'name [unit]' headers")
    add_log_options(p, "residuals only for T0 <= t <= T1 [s after liftoff]")
    p.add_argument("--brake-schedule", metavar="CSV",
                   help=SCHEDULE_HELP + "; default: the log's brake_angle channel when it deploys the brakes, else shut")
    p.add_argument("--dt", type=float, default=0.01, help="RK4 step [s] (default 0.01)")
    p.add_argument("--json", metavar="OUT", help="write the figures as JSON")
    p.add_argument("--plot", metavar="DIR", help="write the overlay plot into DIR")
    add_unstable_option(p)
    return p


def run(args) -> int:
    """Run the sub-command."""
    check_dt(args.dt)
    model, warnings = checked_model(args)
    log = read_log(args.log, columns=args.columns, atmosphere=model.atmosphere, duplicates=args.duplicates)
    window = parse_window(args.window) if args.window else None
    brake = None
    if args.brake_schedule:
        brake = BrakeSchedule.from_csv(args.brake_schedule)
        brake.check(model)
        for note in brake.notes:
            print(f"schedule: {note}")
    comp = compare(model, log, dt=args.dt, brake=brake, window=window)
    if comp.brake_schedule is not None and (warn := comp.brake_schedule.boost_warning(model)):
        warnings.append(warn)
    warnings = warnings + flight_warnings(comp.result) + consistency_warnings(model, log, comp.result, comp.t_liftoff_sim_s)
    if comp.apogee_note:
        warnings.append(comp.apogee_note)
    d = {**comp.to_dict(), "warnings": warnings}
    print_warnings(warnings)
    for note in log.notes:
        print(f"log: {note}")
    print(f"brakes            {comp.brakes}")
    if comp.apogee_note:
        print(f"apogee measured   none: {comp.apogee_note}")
    else:
        print(f"apogee measured   {comp.apogee_measured_m:10.2f} m  at {comp.t_apogee_measured_s:7.2f} s after liftoff")
    print(f"apogee simulated  {comp.apogee_sim_m:10.2f} m  at {comp.t_apogee_sim_s:7.2f} s")
    if not comp.apogee_note:
        print(f"apogee error      {comp.apogee_error_m:+10.2f} m  ({comp.apogee_error_pct:+.2f} %), "
              f"time to apogee {comp.t_apogee_error_s:+.2f} s")
    for r in comp.residuals.values():
        print(f"RMS {r.name:<13} {r.rms:10.3f} {r.unit}  (bias {r.bias:+.3f}, {r.n} samples, "
              f"{r.t0_s:.2f}-{r.t1_s:.2f} s)")
    if args.json:
        write_json(args.json, d)
    if args.plot:
        for path in comp.plot(args.plot):
            print(f"wrote {path}")
    return 0
