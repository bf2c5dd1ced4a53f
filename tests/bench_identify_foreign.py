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

from independent_sim import BRAKE, Hidden, make_log, to_flightlog  # noqa: E402

#: case -> (hidden effect of the independent simulator, the library's name for it, or None
#: when the effect is outside the library: then the extension should explain it)
CASES = {
    "clean": (Hidden(), ""),
    "drag_scale": (Hidden(drag_scale=1.10), "drag_scale"),
    "drag_mach": (Hidden(drag_mach_k=0.5), "drag_mach"),
    "thrust_scale": (Hidden(thrust_scale=1.05), "thrust_scale"),
    "thrust_shape": (Hidden(thrust_shape=0.3), "thrust_tilt"),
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
    "clock_offset": (Hidden(clock_offset_s=0.5), "clock_offset"),
    "drag_bump": (Hidden(drag_bump=(0.3, 0.8, 0.08)), None),
    "brake_saturation": (Hidden(brake_saturation=0.4), None),
}


def describe(h: Hidden) -> str:
    d = Hidden()
    out = [f"{k}={getattr(h, k)}" for k in h.__dataclass_fields__ if getattr(h, k) != getattr(d, k)]
    return ", ".join(out) or "nothing"


_TRUTH = {}


def run_case(model, name, seed, say=print, truth="independent"):
    from apogee_ctl.identify import identify
    hidden, expect = CASES[name]
    if truth == "rocketpy":
        from rocketpy_sim import fly_rocketpy
        if name not in _TRUTH:
            _TRUTH[name] = fly_rocketpy(hidden)
        cols, tr = make_log(hidden, BRAKE, seed=seed, truth=_TRUTH[name])
    else:
        cols, tr = make_log(hidden, BRAKE, seed=seed)
    log = to_flightlog(cols, f"<{truth}: {name} seed {seed}>")
    t0 = time.perf_counter()
    res = identify(model, log)
    sec = time.perf_counter() - t0
    named = set(res.effects)
    amb = [set(a["effects"]) for a in getattr(res, "ambiguity", []) or []]
    if expect is None:
        ok = None
    elif expect == "":
        ok = not named
    else:
        ok = named == {expect} or any(expect in s and named <= s for s in amb)
    ap = tr["apogee_m"]
    ext = getattr(res, "extension", None) or {}
    row = {"truth": truth, "case": name, "seed": seed, "hidden": describe(hidden), "named": res.cause,
           "params": {k: round(v, 5) for k, v in res.params.items()}, "ok": ok,
           "rmse_alt_before": res.rmse_before.get("altitude_agl"), "rmse_alt_after": res.rmse_after.get("altitude_agl"),
           "heldout_before_m": res.heldout_apogee_error_before_m, "heldout_after_m": res.heldout_apogee_error_after_m,
           "heldout_after_pct": None if res.heldout_apogee_error_after_m is None else 100 * abs(res.heldout_apogee_error_after_m) / ap,
           "extension": ext.get("summary") if isinstance(ext, dict) else None,
           "extension_heldout_m": ext.get("heldout_apogee_error_m") if isinstance(ext, dict) else None,
           "seconds": sec, "apogee_m": ap}
    say(f"{truth[:4]} {name:<17} s{seed} {row['hidden']:<28} -> {res.cause:<28} "
        f"{json.dumps(row['params'])[:60]:<60} alt {row['rmse_alt_before']:7.2f}->{row['rmse_alt_after']:6.2f} m "
        f"held-out {row['heldout_before_m']:+7.1f}->{row['heldout_after_m']:+7.1f} m "
        f"({row['heldout_after_pct']:.2f} %) {sec:5.1f} s {'' if ok is None else ('OK' if ok else 'MISS')}", flush=True)
    return row


def main(argv=None):
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--cases", default=",".join(CASES))
    ap.add_argument("--seeds", type=int, default=5)
    ap.add_argument("--json", help="write the rows as JSON")
    ap.add_argument("--truth", default="independent", help="independent (tests/independent_sim.py) or rocketpy")
    a = ap.parse_args(argv)
    from apogee_ctl.config import load_rocket
    from apogee_ctl.dynamics import FlightModel
    model = FlightModel.from_config(load_rocket(HERE.parent / "models" / "roro1_airbrakes.toml"))
    rows = [run_case(model, c, s, truth=a.truth) for c in a.cases.split(",") for s in range(a.seeds)]
    lib = [r for r in rows if r["ok"] is not None and r["case"] != "clean"]
    clean = [r for r in rows if r["case"] == "clean"]
    if lib:
        print(f"library effects: exact cause (or its ambiguity set) in {sum(r['ok'] for r in lib)}/{len(lib)}")
    if clean:
        print(f"clean logs: none in {sum(r['ok'] for r in clean)}/{len(clean)}")
    out = [r for r in rows if r["ok"] is None]
    for r in out:
        print(f"outside the library: {r['case']}: {r['named']}; extension: {r['extension']}; held-out apogee error "
              f"{r['heldout_before_m']:+.1f} -> {r['extension_heldout_m']} m")
    if a.json:
        Path(a.json).write_text(json.dumps(rows, indent=1, default=float))
    return rows


if __name__ == "__main__":
    main()
