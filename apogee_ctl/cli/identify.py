"""``apogee-ctl identify MODEL.toml LOG.csv``: what the simulation gets wrong in a log, and why.

Reads the log (:func:`apogee_ctl.logs.flightlog.read_log`, ``--columns`` SPEC as there), runs the
candidate sweep of :func:`apogee_ctl.identify.identify` with a progress bar, prints the cause, the
fitted parameters with 95 % intervals and the RMSE / apogee before and after, and optionally
writes the JSON, the residual plots and the extended model as TOML that ``simulate`` runs.
"""
from __future__ import annotations

import math
import tomllib
from pathlib import Path

from .simulate import add_unstable_option, checked_model, print_warnings
from apogee_ctl.logs.compare import sim_liftoff_time
from apogee_ctl.model.dispersion import compose
from apogee_ctl.errors import ModelError
from apogee_ctl.logs.logcheck import consistency_warnings, measured_apogee
from apogee_ctl.logs.logoptions import add_log_options, log_from_args
from apogee_ctl.output import write_json
from apogee_ctl.model.shipped import resolve_rocket
from apogee_ctl.model.rocketfile import absolute_paths, dumps_toml, toml_comment
from apogee_ctl.model.signals import PARAMS
from apogee_ctl.model.simulate import simulate

__all__ = ["add_parser", "run", "write_model", "dumps_toml"]


def add_parser(sub):
    """Register the sub-command."""
    p = sub.add_parser("identify", help="find what the simulation gets wrong in a flight log, and why")
    p.add_argument("model", help="rocket TOML file")
    p.add_argument("log", help="flight log CSV (time column and any of altitude, pressure, accel, gyro, brake angle)")
    p.add_argument("--columns", metavar="SPEC", help="column SPEC, e.g. 'time=t:s,altitude_agl=Alt:ft'")
    add_log_options(p)
    p.add_argument("--effects", metavar="LIST", help="comma-separated candidate effects (default: all that apply)")
    p.add_argument("--channels", metavar="LIST", help="comma-separated channels to fit (default: all present)")
    p.add_argument("--json", metavar="OUT", help="write the result as JSON")
    p.add_argument("--plot", metavar="DIR", help="write residual plots (before/after, per channel) into DIR")
    p.add_argument("--write-model", metavar="OUT.toml", help="write the extended model as TOML")
    p.add_argument("--floor", metavar="LIST", help="the model's accuracy per channel, RMS in SI units, e.g. "
                   "'altitude_agl=3,accel_axial=0.8' (default: the rocket file's [identify], else the built-in floor)")
    p.add_argument("--no-extension", action="store_true", help="do not fit a correction beyond the library")
    p.add_argument("--temperature-spread", metavar="K", type=float, default=5.0,
                   help="spread of the site's air temperature [K] (a barometric height's gain; default 5)")
    p.add_argument("--windows", metavar="LIST", help="also identify from each early part of the flight on its own, "
                   "as shares of the time to apogee, e.g. '0.5,0.6,0.7', and say whether the cause and its values "
                   "hold across them")
    p.add_argument("--no-progress", action="store_true", help="no progress bar")
    add_unstable_option(p)
    return p


def run(args) -> int:
    """Run the sub-command."""
    from apogee_ctl.identify import REGISTRY, identify
    model, warnings = checked_model(args)
    effects = None
    if args.effects:
        effects = [e.strip() for e in args.effects.split(",") if e.strip()]
        bad = [e for e in effects if e not in REGISTRY]
        if bad:
            raise ModelError("command line", "--effects", f"unknown effect {bad[0]!r} (known: {', '.join(REGISTRY)})")
    fractions = _windows_arg(args.windows) if args.windows else None
    log = log_from_args(args, model.atmosphere)
    for note in log.notes:   # what the reader did to the log (repeated stamps, gravity, descent ...)
        print(f"log: {note}")
    # an altitude without lift-off is an error before any fit (a log may have no altitude at all)
    apogee_note = measured_apogee(log)[2] if log.has("altitude_agl") else ""
    nominal = simulate(model)
    warnings = (warnings + consistency_warnings(model, log, nominal, sim_liftoff_time(nominal))
                + ([apogee_note] if apogee_note else []))
    print_warnings(warnings)                                 # before the fit: it may take minutes
    channels = [c.strip() for c in args.channels.split(",") if c.strip()] if args.channels else None
    floor = _floor_arg(args.floor) if args.floor else None
    if not (args.temperature_spread >= 0 and math.isfinite(args.temperature_spread)):
        raise ModelError("command line", "--temperature-spread", f"expected >= 0 K, found {args.temperature_spread}")
    res = identify(model, log, effects=effects, progress=not args.no_progress, channels=channels, floor=floor,
                   extend=not args.no_extension, temp_spread_K=args.temperature_spread)
    _print(res)
    extra = {}
    if fractions:
        from apogee_ctl.identify import identify_windows
        st = identify_windows(model, log, fractions, whole=res, effects=effects, channels=channels, floor=floor,
                              extend=False)
        _print_windows(st)
        extra["windows"] = st.to_json()
    if args.json:
        write_json(args.json, {**res.to_json(), **extra, "warnings": warnings}, default=str)
        print(f"wrote {args.json}")
    if args.plot:
        from apogee_ctl.plotting.identify import plot_identification
        for path in plot_identification(res, args.plot):
            print(f"wrote {path}")
    if args.write_model:
        for note in write_model(args.model, res, args.write_model):
            print(f"note: {note}")
        print(f"wrote {args.write_model}")
    return 0


def _floor_arg(text) -> dict:
    from apogee_ctl.identify.rollout import OBS
    out = {}
    for item in text.split(","):
        name, _, val = item.partition("=")
        name = name.strip()
        if name not in OBS or name == "brake_angle":
            raise ModelError("command line", "--floor", f"unknown channel {name!r} (expected one of "
                                                        f"{', '.join(o for o in OBS if o != 'brake_angle')})")
        try:
            v = float(val)
        except ValueError:
            raise ModelError("command line", "--floor", f"{name}: expected a number, found {val!r}") from None
        if not (v > 0 and math.isfinite(v)):
            raise ModelError("command line", "--floor", f"{name}: expected > 0, found {val!r}")
        out[name] = v
    return out


def _windows_arg(text) -> tuple:
    out = []
    for item in text.split(","):
        try:
            v = float(item)
        except ValueError:
            raise ModelError("command line", "--windows", f"expected shares of the time to apogee, e.g. "
                                                          f"'0.5,0.6,0.7', found {item.strip()!r}") from None
        if not 0.0 < v <= 1.0:
            raise ModelError("command line", "--windows", f"expected a share in (0, 1], found {item.strip()!r}")
        out.append(v)
    return tuple(sorted(set(out)))


def _print_windows(st):
    print("fit windows (each identified on its own, the rest of the flight and the apogee held out):")
    for w in st.windows:
        vals = ", ".join(f"{k} {v:.4g} [{w.ci95[k][0]:.4g}, {w.ci95[k][1]:.4g}]" for k, v in w.params.items())
        err = "" if w.apogee_error_m is None else f" ({w.apogee_error_m:+.1f} m)"
        print(f"  {w.fraction:>4.0%} t < {w.t_end_s:5.2f} s  {w.cause:<28} {vals or '-'}; apogee {w.apogee_m:.1f} m{err}")
    print(f"windows        {st.verdict}")


def _print_instruments(ins: dict):
    if not ins:
        return
    print(f"instruments    {ins['summary']}  (kinematics only, before the airframe)")
    for e in ins["estimates"]:
        def num(v):     # a quantity not estimated is null in the JSON
            return "-" if v is None else f"{v:.4g}"
        lo, hi = e["ci95"]
        sp = "" if e["speed_error_mps"] is None else f"; {e['speed_error_mps']:+.2f} m/s of speed by apogee"
        print(f"  {e['name']:<22} {num(e['value'])} {e['unit']}  95 % [{num(lo)}, {num(hi)}]  {e['verdict']}{sp}")
    for u in ins["unchecked"]:
        print(f"  not checked: {u}")


def _print(res):
    print(f"log            {res.source}")
    _print_instruments(res.instruments)
    print(f"answer         {res.answer}")
    print(f"verdict        {res.verdict}" + (f"  ({res.relevance['text']})" if res.relevance else ""))
    sens = res.floor.get("sensitivity", {})
    if sens:
        print(f"floor test     {sens['text']} (the floor stands for: {res.floor.get('stands_for', '')})")
    print(f"cause          {res.cause}  (significant: {res.significant}; the library's best explanation)")
    for k, v in res.params.items():
        lo, hi = res.ci95[k]
        print(f"  {k:<24} {v:.6g}  95 % [{lo:.6g}, {hi:.6g}]")
    print(f"clock offset   {res.clock_offset_s * 1e3:.2f} ms")
    for c in res.rmse_before:
        print(f"rmse {c:<14} {res.rmse_before[c]:.4g} -> {res.rmse_after[c]:.4g}  (noise {res.noise[c]:.3g})")
    if res.apogee_measured_m is not None:
        print(f"apogee         measured {res.apogee_measured_m:.1f} m, model {res.apogee_before_m:.1f} -> "
              f"{res.apogee_after_m:.1f} m" + (
                  f" (as the log's altimeter reads it: {res.apogee_after_as_logged_m:.1f} m)"
                  if abs(res.apogee_after_as_logged_m - res.apogee_after_m) > 0.05 else ""))
        if res.apogee_standard_m is not None:
            print(f"apogee         {res.apogee_measured_m:.1f} m in the site's weather, {res.apogee_standard_m:.1f} m "
                  "as a standard-atmosphere altimeter reads it (the official reading)")
        print(f"held-out apogee error  {res.heldout_apogee_error_before_m:+.1f} -> "
              f"{res.heldout_apogee_error_after_m:+.1f} m (mean of fits on t < "
              f"{', '.join(f'{t:.1f}' for t in res.t_split_s)} s)")
    best = sorted((c for c in res.candidates if c.bic_gain == c.bic_gain), key=lambda c: -c.bic_gain)[:5]
    print("candidates (BIC gain, x floor): " + ", ".join(f"{c.name} {c.bic_gain:.1f} {c.above_floor:.2f}" for c in best))
    fl = res.floor.get("rms", {})
    if fl:
        print("floor          " + ", ".join(f"{c} {v:.3g}" for c, v in fl.items()) + " (RMS the model is allowed; "
              + "; ".join(sorted(set(res.floor.get("how", {}).values()))) + ")")
    loc = res.localisation
    if loc:
        print("where (nominal residual RMS by phase):")
        for ph, r in loc["phase_rms_before"].items():
            after = loc["phase_rms_after"].get(ph, {})
            print(f"  {ph:<26} " + ", ".join(f"{c} {v:.3g} -> {after.get(c, float('nan')):.3g}" for c, v in r.items()))
        print("how (share of the nominal chi-square one linear step removes): " + ", ".join(
            f"{k} {v['share']:.2f} ({v['effect']})" for k, v in loc["signature"].items()))
        if loc.get("pruned"):
            print(f"  not fitted (cannot reach the floor): {', '.join(loc['pruned'])}")
    for a in res.ambiguity:
        figs = "; ".join(f"{m}: " + (", ".join(f"{k} {v:.4g}" for k, v in (f or {}).get("params", {}).items())
                                     if (f or {}).get("converged", True) else f"its own fit did not converge ({f['status']})")
                         for m, f in a["figures"].items())
        print(f"ambiguous      {' or '.join(a['alias'])} (|cos| {a['cos']:.4f}): {figs}; separated by {a['separated_by']}")
    if res.extension.get("summary"):
        e = res.extension
        print(f"extension      {e['summary']}")
        if e.get("heldout_apogee_error_m") is not None:
            lib = ("" if e.get("reference") in (None, "nominal") else
                   f", {e['reference']} |{e['heldout_apogee_abs_error_reference_m']:.1f}| m")
            print(f"               held-out apogee error: nominal {e['heldout_apogee_error_before_m']:+.1f} m{lib}, "
                  f"correction {e['heldout_apogee_error_m']:+.1f} m ({'accepted' if e['accepted'] else 'not accepted'})")
    for n in res.notes:
        print(f"note: {n}")


# ------------------------------------------------------------------------------ --write-model
#: library effects that are one of the model's parameters of the same name in ``[effects]``
_FILE_EFFECTS = {"drag_scale": "drag_scale", "drag_mach": "drag_mach_k", "thrust_scale": "thrust_scale",
                 "burn_time": "burn_time_scale", "thrust_warp": "thrust_warp", "brake_cd0_scale": "brake_cd0_scale",
                 "brake_exponent": "brake_exponent_delta", "brake_mach": "brake_mach_k",
                 "brake_cd_angle": "brake_angle_k"}
_PARAM_DEFAULT = {s.name: s.default for s in PARAMS}


def write_model(model_path, res, out_path) -> list[str]:
    """Write the model of ``model_path`` extended with the identified effects of ``res`` as
    TOML (the file's own keys where it has them: mass, wind, rail angle; else ``[effects]``).
    Returns notes on effects a simulation cannot carry (sensor-side, brake lag)."""
    from apogee_ctl.identify import REGISTRY
    model_path = resolve_rocket(model_path)       # a shipped rocket by name too
    data = tomllib.loads(Path(model_path).read_text())
    base = Path(model_path).resolve().parent
    notes = []
    p = res.params
    eff = dict(data.get("effects", {}))
    ext = getattr(res, "extension", {}) or {}
    names = res.effects
    if ext.get("accepted") and res.effects:
        notes.append(f"the {ext['variable']} correction explains the log better than {ext.get('reference', res.cause)}: "
                     "written instead of it")
        names = ()
    for name in names:
        if name == "mass":
            s = p["dry_mass_scale"]
            m = data["mass"]
            for k in ("mass_kg", "ixx_kg_m2", "iyy_kg_m2"):
                m[k] = float(m[k]) * s
        elif name == "wind":
            w = data.setdefault("wind", {})
            w["u_mps"] = float(w.get("u_mps", 0.0)) + p["wind_u"]
            w["v_mps"] = float(w.get("v_mps", 0.0)) + p["wind_v"]
            if "profile" in w:
                notes.append("wind: the file's wind profile replaces u_mps/v_mps; the identified steady wind was "
                             f"({p['wind_u']:.2f}, {p['wind_v']:.2f}) m/s")
        elif name == "rail_angle":
            data["site"]["rail_angle_deg"] = float(data["site"]["rail_angle_deg"]) + math.degrees(p["rail_angle_delta"])
        elif name in _FILE_EFFECTS:    # one of the model's own parameters, composed with the file's value
            k = _FILE_EFFECTS[name]
            eff[k] = compose(k, float(eff.get(k, _PARAM_DEFAULT[k])), p[k])
        elif name == "thrust_tilt":   # at the same impulse: the thrust scale that goes with the tilt
            from apogee_ctl.model.config import load_rocket
            from apogee_ctl.model.dynamics import build_motor
            from apogee_ctl.identify.effects import same_impulse_scale
            k = p["thrust_tilt"]
            eff["thrust_tilt"] = compose("thrust_tilt", float(eff.get("thrust_tilt", 0.0)), k)
            eff["thrust_scale"] = compose("thrust_scale", float(eff.get("thrust_scale", 1.0)),
                                          same_impulse_scale(build_motor(load_rocket(model_path)), k))
        elif name == "air_temperature":   # the day's weather, not the rocket's
            data["site"]["temperature_C"] = float(data["site"].get("temperature_C", 15.0)) + p["air_temp_delta"]
        elif "filter" in REGISTRY[name].extra:
            ch, kind = REGISTRY[name].extra["filter"]
            notes.append(f"{name} {p[name + '_s']:.3f} s: the logged {ch} went through a {kind.replace('_', ' ')} "
                         "filter (the sensor's, not the flight's): not in the model")
        elif name == "thrust_misalignment":
            y, z = p["thrust_misalign_y"], p["thrust_misalign_z"]
            if eff.get("thrust_misalign_deg", 0.0):
                notes.append("thrust_misalignment: the file already had a misalignment; it is replaced")
            eff["thrust_misalign_deg"] = math.degrees(math.hypot(y, z))
            eff["thrust_misalign_azimuth_deg"] = math.degrees(math.atan2(z, y))
        elif REGISTRY[name].sensor is not None:
            vals = ", ".join(f"{k} {p[k]:.4g}" for k in REGISTRY[name].params)
            notes.append(f"{name} ({vals}) is the sensor's, not the flight's: not in the model")
        elif name == "brake_lag":
            notes.append(f"brake_lag {p['brake_lag_s']:.3f} s: simulate flies the commanded angle; "
                         "filter the brake command with this time constant")
        else:
            notes.append(f"{name}: no TOML key; parameters {p}")
    if ext.get("accepted") and ext.get("table") is None:
        notes.append(f"{ext['variable']}: the sensor's, not the flight's: not in the model; " + ext["summary"])
    elif ext.get("accepted"):
        key = ext["table"]
        old = eff.get(key)
        if old is not None:
            notes.append(f"{key}: the file's table is replaced by the identified one times the old one at the knots")
        rows = []
        for x, f in zip(ext["knots"], ext["factor_at_knots"]):
            f_old = 1.0
            if isinstance(old, list) and old:
                import numpy as np
                f_old = float(np.interp(x, [r[0] for r in old], [r[1] for r in old]))
            rows.append([float(x), float(f) * f_old])
        eff[key] = rows
        notes.append(f"{key}: " + ext["summary"])
    if eff:
        data["effects"] = eff
    absolute_paths(data, base)
    head = f"# {toml_comment(data.get('name', ''))} extended by apogee-ctl identify: cause {toml_comment(res.cause)}\n"
    head += "".join(f"# note: {toml_comment(n)}\n" for n in notes)
    Path(out_path).write_text(head + dumps_toml(data))
    return notes


