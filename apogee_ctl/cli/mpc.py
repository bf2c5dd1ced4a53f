"""``apogee-ctl mpc MODEL.toml``: closed-loop NMPC on dispersed flights, against the baselines."""
from __future__ import annotations

import math
import sys

from .simulate import add_unstable_option, check_count, checked_model, print_warnings, workers_max
from apogee_ctl.studies.cluster import validate_address
from apogee_ctl.constants import TARGET_APOGEE_AGL_M
from apogee_ctl.errors import ModelError
from apogee_ctl.flight import CONTROLLERS, Faults, StudyOptions, run_study
from apogee_ctl.output import write_json
from apogee_ctl.model.plausibility import flight_warnings
from apogee_ctl.flight.presets import load_preset
from apogee_ctl.model.simulate import simulate

__all__ = ["RATES_HZ", "add_parser", "run"]

SENSORS_THAT_DIE = ("baro", "accel")

RATES_HZ = (20, 50, 100)
RUNS_MAX = 100_000   #: closed-loop flights of one study on the command line


def add_parser(sub):
    """Register the sub-command."""
    p = sub.add_parser("mpc", help="closed-loop NMPC with sensors, servo and EKF on dispersed flights")
    p.add_argument("model", help="rocket TOML file (with [air_brakes])")
    p.add_argument("--target", type=float, default=TARGET_APOGEE_AGL_M,
                   help=f"target apogee AGL [m] (default {TARGET_APOGEE_AGL_M:g})")
    p.add_argument("--runs", type=int, default=20, help="dispersed flights (default 20)")
    p.add_argument("--seed", type=int, default=0, help="seed of dispersions and sensor noise (default 0)")
    p.add_argument("--rate", type=float, default=20.0, help="controller rate [Hz]: 20, 50 or 100 (default 20)")
    p.add_argument("--scheduler", metavar="ADDR", help="Dask scheduler address tcp://HOST:PORT")
    p.add_argument("--workers", type=int, default=None, help="local worker processes (default: CPU count)")
    p.add_argument("--controllers", default=",".join(CONTROLLERS),
                   help=f"comma-separated subset of {','.join(CONTROLLERS)} (default all)")
    p.add_argument("--fc", choices=("python", "c", "c-float32"), default="python",
                   help="the MPC's flight computer: python, or the generated C library with the whole loop in C "
                        "(c: float64, c-float32) (default python)")
    p.add_argument("--json", metavar="OUT", help="write the figures as JSON")
    p.add_argument("--plot", metavar="DIR", help="write histograms and one flight's plots into DIR")
    p.add_argument("--preset", default="nominal", metavar="NAME",
                   help="structural errors of the flown rockets: nominal (default: parameter spreads only), "
                        "realistic, or a preset file (models/presets/*.toml)")
    p.add_argument("--sensitivity", action="store_true",
                   help="also fly each of the preset's errors alone (MPC and PID) and print where the metres go")
    f = p.add_argument_group("faults injected in every closed-loop flight")
    f.add_argument("--dropout", type=float, default=0.0, metavar="P", help="probability that a sample is lost, per sensor")
    f.add_argument("--spikes", type=float, default=0.0, metavar="P", help="probability of a baro spike (50-200 m) per sample")
    f.add_argument("--stuck-brake", type=float, default=None, metavar="T", help="the brake mechanism jams at T s after ignition")
    f.add_argument("--baro-brake-bias", type=float, default=0.0, metavar="M_PER_DEG",
                   help="baro height error per degree of brake [m/deg]")
    f.add_argument("--sensor-death", default="", metavar="SENSOR@T[,...]",
                   help=f"a sensor gives no sample from T s on: {', '.join(SENSORS_THAT_DIE)} (e.g. baro@8,accel@10)")
    add_unstable_option(p)
    return p


def _faults(args) -> Faults:
    """The faults of the command line, checked."""
    for name, v in (("--dropout", args.dropout), ("--spikes", args.spikes)):
        if not (math.isfinite(v) and 0.0 <= v <= 1.0):
            raise ModelError("command line", name, f"expected a probability in [0, 1], got {v}")
    if args.stuck_brake is not None and not (math.isfinite(args.stuck_brake) and args.stuck_brake >= 0):
        raise ModelError("command line", "--stuck-brake", f"expected a time >= 0 s, got {args.stuck_brake}")
    if not math.isfinite(args.baro_brake_bias):
        raise ModelError("command line", "--baro-brake-bias", f"expected a finite number, got {args.baro_brake_bias}")
    dead = {}
    for item in (s.strip() for s in args.sensor_death.split(",") if s.strip()):
        sensor, _, t = item.partition("@")
        try:
            t_s = float(t)
        except ValueError:
            t_s = float("nan")
        if sensor not in SENSORS_THAT_DIE or not (math.isfinite(t_s) and t_s >= 0) or sensor in dead:
            raise ModelError("command line", "--sensor-death",
                             f"expected SENSOR@T with SENSOR one of {', '.join(SENSORS_THAT_DIE)} (once each) and T >= 0 s, got {item!r}")
        dead[sensor] = t_s
    return Faults(dropout_prob=args.dropout, spike_prob=args.spikes, stuck_at_s=args.stuck_brake,
                  baro_brake_bias_m_per_deg=args.baro_brake_bias, baro_dead_at_s=dead.get("baro"),
                  accel_dead_at_s=dead.get("accel"))


def _figure(v) -> str:
    """A table cell: the error [m], or '-' when no flight reached the target band."""
    return f"{v:>12.2f}" if isinstance(v, (int, float)) and math.isfinite(v) else f"{'-':>12}"


def run(args) -> int:
    """Run the sub-command."""
    check_count(args.runs, "--runs", 1, RUNS_MAX, f"a closed-loop flight costs ~1-2 CPU-s: {RUNS_MAX:,} flights "
                "are a CPU-day; split larger studies by --seed")
    if args.seed < 0:
        raise ModelError("command line", "--seed", f"expected a non-negative integer, got {args.seed}")
    if args.rate not in RATES_HZ:
        raise ModelError("command line", "--rate", f"expected one of {', '.join(map(str, RATES_HZ))} Hz, got {args.rate:g}")
    if not (math.isfinite(args.target) and args.target > 0):
        raise ModelError("command line", "--target", f"expected an apogee > 0 m, got {args.target}")
    if args.workers is not None:
        check_count(args.workers, "--workers", 1, workers_max(), "4 processes per CPU of this machine")
    if args.scheduler:
        validate_address(args.scheduler, "--scheduler")
    ctrls = tuple(c.strip() for c in args.controllers.split(",") if c.strip())
    bad = [c for c in ctrls if c not in CONTROLLERS]
    if bad or not ctrls:
        raise ModelError("command line", "--controllers", f"expected names from {', '.join(CONTROLLERS)}, got {args.controllers!r}")
    if "no_brakes" not in ctrls:
        ctrls = ctrls + ("no_brakes",)                 # the upper edge of the reachable band
    model, warnings = checked_model(args)
    warnings = warnings + [f"nominal flight: {w}" for w in flight_warnings(simulate(model))]
    cfg = model.cfg
    if cfg.air_brakes is None:
        raise ModelError(args.model, "air_brakes", "the mpc command needs a rocket with [air_brakes]")
    faults = _faults(args)
    preset = load_preset(args.preset)
    if args.sensitivity and not preset.errors:
        raise ModelError("command line", "--sensitivity", f"the {preset.name} preset has no structural errors to weigh (try --preset realistic)")
    opts = StudyOptions(target=args.target, rate_hz=args.rate, controllers=ctrls, keep_logs=bool(args.plot),
                        preset=preset, faults=faults, fc=args.fc)
    res = run_study(args.model, args.runs, args.seed, opts, workers=args.workers, scheduler=args.scheduler)
    d = {**res.to_dict(), "warnings": warnings}
    print_warnings(warnings)
    print(f"runs {d['runs']}, reachable {d['reachable']}, target {args.target:g} m, {args.rate:g} Hz, "
          f"preset {preset.name}" + (f" ({', '.join(preset.error_names)})" if preset.errors else ""))
    head = f"{'controller':<12} {'mean |err| m':>12} {'p95 |err| m':>12} {'max |err| m':>12}"
    print(head)
    rows = ([("mpc", d)] if "mpc" in ctrls else []) + list(d["baselines"].items())
    for name, f in rows:
        print(f"{name:<12} " + " ".join(_figure(f.get(k)) for k in ("mean_abs_error_m", "p95_abs_error_m", "max_abs_error_m")))
    if "mpc" in ctrls:
        def ms(key, fmt):       # no step timed (e.g. no flight reached the coast): said, not printed as nan
            v = d.get(key)
            return f"{v:{fmt}} ms" if v is not None and math.isfinite(v) else "none timed"

        print(f"mpc step: median {ms('step_ms_median', '.2f')}, max {ms('step_ms_max', '.2f')}; "
              f"first plan (during lockout) median {ms('seed_ms_median', '.1f')}; fallbacks {d['fallbacks']}")
    for name, acc in d["faults"].items():
        for line in _account_lines(name, acc):
            print(line)
    for k, v in d["failed_flights"].items():
        print(f"note: {k}: {v}", file=sys.stderr)
    if args.sensitivity:
        from apogee_ctl.flight.sensitivity import sensitivity
        table = sensitivity(args.model, preset, args.runs, args.seed, opts, workers=args.workers, scheduler=args.scheduler)
        print(f"where the metres go: each error of the {preset.name} preset alone, {args.runs} flights each")
        for line in table.lines():
            print(line)
        d["sensitivity"] = table.to_dict()
    if args.json:
        write_json(args.json, d)   # NaN (no reachable run) is written as null
    if args.plot:
        for path in res.plot(args.plot):
            print(f"wrote {path}")
    return 0


def _account_lines(name: str, acc: dict) -> list[str]:
    """A controller's flight-computer account over the study, as printed lines."""
    if not acc["flights"]:
        return []
    out = [f"{name}: faults injected: {'; '.join(acc['faults_injected']) or 'none'}"]
    n = acc["flights"]
    seen = ", ".join(f"{k} in {v}/{n} flights" for k, v in acc["faults_seen"].items()) or "none"
    out.append(f"{name}: faults seen: {seen}")
    out.append(f"{name}: modes flown: " + ", ".join(f"{k} in {v}/{n}" for k, v in acc["modes_flown"].items()))
    c = {k: v for k, v in acc["counts"].items() if v}
    out.append(f"{name}: fallbacks and unused samples: " + (", ".join(f"{k} {v}" for k, v in c.items()) or "none"))
    return out

