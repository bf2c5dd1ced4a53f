"""Identification on logs it was not built from: ``python tests/bench_identify_foreign.py``.

Logs of the air-brake rocket made by the independent simulator (:mod:`independent_sim`, its own
equations, atmosphere, gravity, drag interpolation and integrator), one hidden effect each, over
noise seeds; identified by :func:`apogee_ctl.identify.identify`. Prints one row per log: case,
hidden effect and size, the answer and its values, altitude RMSE before/after, held-out apogee
error, seconds; then the scores (exact cause or its ambiguity set; ``none`` on clean logs).
Slow (minutes): not part of the test run.
"""
from __future__ import annotations

import argparse
import json
import sys
import time
from pathlib import Path

HERE = Path(__file__).resolve().parent
sys.path.insert(0, str(HERE))
sys.path.insert(0, str(HERE.parent))

from independent_sim import BRAKE, BRAKE_SWEEP, Hidden, fly, make_log, to_flightlog  # noqa: E402

BARO = {"channels": ("pressure",)}  #: a barometer-only log
#: case -> (hidden effect of the independent simulator, the library's name for it, or None
#: when the effect is outside the library: then the extension should explain it[, options: the
#: log's channels, the brake schedule])
CASES = {
    "clean": (Hidden(), ""),
    "clean_baro": (Hidden(), "", BARO),
    "drag_scale": (Hidden(drag_scale=1.10), "drag_scale"),
    "drag_mach": (Hidden(drag_mach_k=0.5), "drag_mach"),
    "thrust_scale": (Hidden(thrust_scale=1.05), "thrust_scale"),
    "thrust_shape": (Hidden(thrust_shape=0.3), "thrust_warp"),
    "mass": (Hidden(mass_scale=1.08), "mass"),
    "brake_lag": (Hidden(brake_lag_s=0.3), "brake_lag"),
    "brake_exponent": (Hidden(brake_exponent=2.0), "brake_exponent"),
    "brake_cd0_scale": (Hidden(brake_cd0_scale=0.8), "brake_cd0_scale"),
    "brake_mach": (Hidden(brake_mach_k=1.5), "brake_mach"),
    "accel_bias": (Hidden(accel_bias=1.0), "accel_bias"),
    "altimeter_offset": (Hidden(altimeter_offset_m=3.0), "altimeter_offset"),
    "altitude_lag": (Hidden(altitude_lag_s=0.3), "altitude_lag"),
    "accel_lag": (Hidden(accel_lag_s=0.15), "accel_lag"),
    "burn_stretch": (Hidden(burn_stretch=1.15), "burn_time"),
    "clock_offset": (Hidden(clock_offset_s=0.5), "clock_offset"),   # a nuisance: found, nothing named
    "air_temperature": (Hidden(air_temp_delta_K=10.0), "air_temperature", BARO),
    "drag_bump": (Hidden(drag_bump=(0.3, 0.8, 0.08)), None),
    "brake_saturation": (Hidden(brake_saturation=0.4), None),
    "drag_bump_07": (Hidden(drag_bump=(0.3, 0.7, 0.08)), None),
    "thrust_hump": (Hidden(thrust_hump=(0.25, 0.4, 0.12)), None),
    "plate_stall": (Hidden(plate_stall_deg=30.0), None, {"brake": BRAKE_SWEEP}),
    "altitude_filter2": (Hidden(altitude_lag2_s=0.3), None),
}


def describe(h: Hidden) -> str:
    d = Hidden()
    out = [f"{k}={getattr(h, k)}" for k in h.__dataclass_fields__ if getattr(h, k) != getattr(d, k)]
    return ", ".join(out) or "nothing"


_TRUTH = {}


#: what the instruments stage calls each sensor effect of the library it may name first
INSTRUMENT_ALIASES = {"accel_bias": {"accel_bias", "accel_one_g_error"}, "altitude_lag": {"height_lag_s", "altitude_lag"},
                      "accel_lag": {"accel_lag_s", "accel_lag"}}


def run_case(model, name, seed, say=print, truth="independent"):
    from apogee_ctl.identify import identify
    hidden, expect = CASES[name][:2]
    opts = CASES[name][2] if len(CASES[name]) > 2 else {}
    channels = opts.get("channels", ("altitude_agl", "accel_axial"))
    brake = opts.get("brake", BRAKE)
    key = (truth, name)
    if key not in _TRUTH:   # one flight, several noise seeds
        if truth == "rocketpy":
            from rocketpy_sim import fly_rocketpy
            _TRUTH[key] = fly_rocketpy(hidden, brake)
        else:
            _TRUTH[key] = fly(hidden, brake)
    cols, tr = make_log(hidden, brake, seed=seed, truth=_TRUTH[key], channels=channels)
    log = to_flightlog(cols, f"<{truth}: {name} seed {seed}>")
    t0 = time.perf_counter()
    res = identify(model, log)
    sec = time.perf_counter() - t0
    # the instruments stage names the sensors' errors before the airframe fit: its names count
    ins_named = set((getattr(res, "instruments", None) or {}).get("named", []))
    named = set(res.effects) | {e for e, aliases in INSTRUMENT_ALIASES.items() if aliases & ins_named}
    amb = [set(a["effects"]) for a in getattr(res, "ambiguity", []) or []]
    if expect is None:
        ok = None
    elif expect == "":
        ok = not named
    elif expect == "clock_offset":   # found (model time = log time - offset), nothing else named
        ok = not named and abs(res.clock_offset_s + hidden.clock_offset_s) < 0.05
    else:
        ok = named == {expect} or any(expect in s and named <= s for s in amb)
    ap = tr["apogee_m"]
    ext = getattr(res, "extension", None) or {}
    ch = channels[0]
    row = {"truth": truth, "case": name, "seed": seed, "hidden": describe(hidden), "named": res.cause, "answer": res.answer,
           "params": {**{k: round(v, 5) for k, v in res.params.items()}, "clock_s": round(res.clock_offset_s, 4)},
           "ok": ok, "channel": ch, "noise": res.noise.get(ch), "expect": expect, "ambiguity": [sorted(x) for x in amb],
           "rmse_alt_before": res.rmse_before.get(ch), "rmse_alt_after": res.rmse_after.get(ch),
           "apogee_standard_m": getattr(res, "apogee_standard_m", None),
           "heldout_before_m": res.heldout_apogee_error_before_m, "heldout_after_m": res.heldout_apogee_error_after_m,
           "heldout_after_pct": None if res.heldout_apogee_error_after_m is None else 100 * abs(res.heldout_apogee_error_after_m) / ap,
           "extension": ext.get("summary") if isinstance(ext, dict) else None,
           "extension_heldout_m": ext.get("heldout_apogee_error_m") if isinstance(ext, dict) else None,
           "extension_variable": ext.get("variable"), "extension_accepted": ext.get("accepted"),
           "extension_knots": ext.get("knots"), "extension_factor_at_knots": ext.get("factor_at_knots"),
           "extension_criteria": ext.get("criteria"),
           "extension_reference_abs_m": ext.get("heldout_apogee_abs_error_reference_m"),
           "floor_altitude_m": (res.floor.get("rms") or {}).get("altitude_agl"),
           "seconds": sec, "apogee_m": ap}
    unit = "Pa" if ch == "pressure" else "m"
    say(f"{truth[:4]} {name:<17} s{seed} {row['hidden']:<28} -> {res.cause:<28} "
        f"{json.dumps(row['params'])[:60]:<60} {ch[:4]} {row['rmse_alt_before']:7.2f}->{row['rmse_alt_after']:6.2f} {unit} "
        f"held-out {row['heldout_before_m']:+7.1f}->{row['heldout_after_m']:+7.1f} m "
        f"({row['heldout_after_pct']:.2f} %) {sec:5.1f} s {'' if ok is None else ('OK' if ok else 'MISS')}", flush=True)
    return row


def main(argv=None):
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--cases", default=",".join(CASES))
    ap.add_argument("--seeds", type=int, default=5)
    ap.add_argument("--json", help="write the rows as JSON")
    ap.add_argument("--truth", default="independent", help="independent (tests/independent_sim.py) or rocketpy")
    ap.add_argument("--seed0", type=int, default=0, help="first noise seed")
    a = ap.parse_args(argv)
    from apogee_ctl.model.config import load_rocket
    from apogee_ctl.model.dynamics import FlightModel
    model = FlightModel.from_config(load_rocket(HERE.parent / "models" / "roro1_airbrakes.toml"))
    rows = []
    for c in a.cases.split(","):
        for s in range(a.seed0, a.seed0 + a.seeds):
            rows.append(run_case(model, c, s, truth=a.truth))
            if a.json:   # after every log: a long run that is cut off keeps what it measured
                Path(a.json).write_text(json.dumps(rows, indent=1, default=float))
    summarise(rows)
    return rows


def summarise(rows, say=print):
    """The goal figures over ``rows``: exact cause, ``none`` on clean logs, RMSE after against the
    noise, held-out apogee error against the apogee."""
    lib = [r for r in rows if r["ok"] is not None and not r["case"].startswith("clean")]
    clean = [r for r in rows if r["case"].startswith("clean")]
    if lib:
        say(f"library effects: exact cause (or its ambiguity set) in {sum(r['ok'] for r in lib)}/{len(lib)} "
            f"({100 * sum(r['ok'] for r in lib) / len(lib):.0f} %, goal 90 %)")
        miss = sorted({r["case"] for r in lib if not r["ok"]})
        if miss:
            say("  missed in: " + ", ".join(f"{c} {sum(not r['ok'] for r in lib if r['case'] == c)}/"
                                            f"{sum(r['case'] == c for r in lib)}" for c in miss))
        fit = [r for r in lib if r["rmse_alt_after"] is not None and r["noise"]]
        k = sum(r["rmse_alt_after"] <= 1.5 * r["noise"] for r in fit)
        say(f"altitude (pressure) RMSE after the fit <= 1.5 x noise: {k}/{len(fit)}")
        ho = [r for r in lib if r["heldout_after_pct"] is not None]
        k = sum(r["heldout_after_pct"] <= 0.3 for r in ho)
        say(f"held-out apogee error <= 0.3 % of apogee: {k}/{len(ho)} (largest {max(r['heldout_after_pct'] for r in ho):.2f} %)")
    if clean:
        say(f"clean logs: none in {sum(r['ok'] for r in clean)}/{len(clean)} (goal 95 %)")
    out = [r for r in rows if r["ok"] is None]
    for r in out:
        ext = r["extension_heldout_m"]
        say(f"outside the library: {r['case']} s{r['seed']}: {r['named']}; extension: {r['extension']}; held-out apogee "
            f"error: nominal {r['heldout_before_m']:+.1f} m, library {r['heldout_after_m']:+.1f} m, correction "
            f"{'-' if ext is None else f'{ext:+.1f}'} m ({'accepted' if r['extension_accepted'] else 'not accepted'})")


if __name__ == "__main__":
    main()
