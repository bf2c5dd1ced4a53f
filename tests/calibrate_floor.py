"""The model's accuracy on other rockets, measured: ``python tests/calibrate_floor.py``.

The identification's floor (:data:`apogee_ctl.identify.localise.FLOOR_ALTITUDE_SHARE`) and the
airframe's negligible band (:data:`apogee_ctl.identify.relevance.APOGEE_BAND_SHARE`) stand for how
closely our model, given a rocket's description, reproduces a flight of that rocket computed with
other modelling choices. This script measures it on rockets, motors and sites drawn from the
untunable benchmark's ranges (tests/bench_identify_untunable.py ``RANGES``) with a seed of their own
(not the benchmark's pool), on the independent simulator only (tests/independent_sim.py: its own
equations, atmosphere, gravity and spline drag); RocketPy and the third truth are never used here.

Per rocket, clean (nothing hidden), both flown with the benchmark's brake command from lift-off:

- ``rms_share``: the RMS of the altitude difference over the ascent, the clock aligned (the best
  shift within +-0.3 s, as the identification's clock offset), as a share of the apogee;
- ``apogee_share``: the apogee difference as a share of the apogee;
- ``accel_rms_coast_mps2``: the RMS of the axial specific force difference after burnout.

The rows and their quantiles are written as JSON (``--json``); the constants quote them.
"""
from __future__ import annotations

import argparse
import json
import sys
from pathlib import Path

import numpy as np

HERE = Path(__file__).resolve().parent
sys.path.insert(0, str(HERE))
sys.path.insert(0, str(HERE.parent))

from bench_identify_untunable import RANGES, _toml, _truth_rocket, draw_rocket, fly_truth  # noqa: E402
from independent_sim import BRAKE, Hidden  # noqa: E402

SEED = 9041  #: the calibration rockets' own seed (the benchmark draws its pool from 2026)


def gap(rocket: dict, folder: Path) -> dict:
    """Our model against the independent simulator on one clean rocket (module docstring)."""
    from apogee_ctl.identify.logs import liftoff_time
    from apogee_ctl.model.config import load_rocket
    from apogee_ctl.model.dynamics import FlightModel
    from apogee_ctl.model.simulate import BrakeSchedule, simulate
    model = FlightModel.from_config(load_rocket(_toml(rocket, folder)))
    tr = fly_truth("independent", Hidden(), _truth_rocket(rocket))
    r0 = simulate(model, dt=0.01, dt_coast=None)
    t_lo = liftoff_time(r0.t, r0.x, model)
    r = simulate(model, brake=BrakeSchedule(tuple(b[0] + t_lo for b in BRAKE), tuple(b[1] for b in BRAKE)),
                 dt=0.01, dt_coast=None)
    asc = (tr["t"] >= 0) & (tr["t"] <= tr["t_apogee_s"])
    t, z = tr["t"][asc], tr["z"][asc]
    best = min((float(np.sqrt(np.mean((np.interp(t + t_lo + s, r.t, r.series("z")) - z) ** 2))), s)
               for s in np.arange(-0.3, 0.3001, 0.005))
    # per phase, as the identification compares its residual with the floor: boost, unbraked coast,
    # each brake step (the benchmark's command)
    dz = np.interp(t + t_lo + best[1], r.t, r.series("z")) - z
    edges = [0.0, model.motor.burn_time_s] + [b[0] for b in BRAKE[2:]] + [np.inf]
    phase = [float(np.sqrt(np.mean(dz[(t >= a) & (t < b)] ** 2))) for a, b in zip(edges[:-1], edges[1:])
             if np.count_nonzero((t >= a) & (t < b)) > 10]
    coast = asc & (tr["t"] > model.motor.burn_time_s + 0.5)
    acc = np.interp(tr["t"][coast] + t_lo + best[1], r.t, r.series("accel_axial")) - tr["accel_axial"][coast]
    return {"rocket": rocket, "apogee_ours_m": float(r.apogee_agl_m), "apogee_truth_m": float(tr["apogee_m"]),
            "apogee_share": float(r.apogee_agl_m / tr["apogee_m"] - 1), "rms_m": best[0], "clock_s": float(best[1]),
            "rms_share": best[0] / float(tr["apogee_m"]), "phase_rms_max_share": max(phase) / float(tr["apogee_m"]),
            "accel_rms_coast_mps2": float(np.sqrt(np.mean(acc**2)))}


def main(argv=None):
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--rockets", type=int, default=8)
    ap.add_argument("--json", default=str(HERE / "data" / "calibrate_floor.json"))
    ap.add_argument("--rockets-folder", default="/tmp/calibrate_floor_rockets", help="where the drawn rocket files go")
    a = ap.parse_args(argv)
    rng = np.random.default_rng(SEED)
    path = Path(a.json)
    rows = json.loads(path.read_text())["rows"] if path.exists() else []
    folder = Path(a.rockets_folder)
    folder.mkdir(parents=True, exist_ok=True)
    rockets = [draw_rocket(rng) for _ in range(a.rockets)]
    for rk in rockets[len(rows):]:
        rows.append(gap(rk, folder))
        g = rows[-1]
        print(f"{rk['motor']:<22} {rk['dry_mass_kg']:6.2f} kg {rk['site_elevation_m']:6.0f} m {rk['site_temperature_C']:5.1f} C: "
              f"apogee {g['apogee_truth_m']:.0f} m, ours {100 * g['apogee_share']:+.3f} %, RMS {100 * g['rms_share']:.3f} % "
              f"({g['rms_m']:.2f} m, clock {g['clock_s']:+.3f} s; worst phase {100 * g['phase_rms_max_share']:.3f} %), accel coast {g['accel_rms_coast_mps2']:.3f} m/s^2", flush=True)
        summary = {k: {q: float(np.quantile([abs(r[k]) for r in rows], q)) for q in (0.5, 0.9, 1.0)}
                   for k in ("rms_share", "phase_rms_max_share", "apogee_share", "accel_rms_coast_mps2")}
        path.write_text(json.dumps({"truth": "independent", "seed": SEED, "ranges": {k: RANGES[k] for k in (
            "dry_mass_kg", "motor", "site_elevation_m", "site_temperature_C", "pad_pressure_share", "rail_angle_deg")},
            "rows": rows, "quantiles": summary}, indent=1))
    print(json.dumps(json.loads(path.read_text())["quantiles"], indent=1))


if __name__ == "__main__":
    main()
