"""The flight computer flown in a truth that is not ours: ``python tests/bench_fc_independent.py [SEEDS]``.

The truth is the independent simulator (:mod:`independent_sim`: its own 3-DoF equations,
troposphere, gravity, drag spline, motor reading, DOP853 integrator); the flight computer is
apogee_ctl's Python one (the generated C one commands the same angles to 1e-9 rad,
tests/test_fc_export.py), NMPC at 20 Hz, from 3 s at rest on the rail (its pad calibration), fed the truth's height (or a barometer's reading of its
pressure), axial specific force and flight path with noise (1 m, 0.3 m/s^2). One row per case over
the noise seeds: |miss| median / p95 / max [m], command reversals per flight (any change of
direction of the command), the largest step (the thread's CPU time) [ms]. The barometer cases
read the truth's pressure converted with the rocket file's air (``model.atmosphere``'s exact
inverse, zeroed on the pad) or with the standard atmosphere (an altimeter zeroed on the pad).
Slow (minutes): not part of the test run.
"""
from __future__ import annotations

import math
import sys
from pathlib import Path

import numpy as np

HERE = Path(__file__).resolve().parent
sys.path.insert(0, str(HERE))
sys.path.insert(0, str(HERE.parent))

import independent_sim as isim  # noqa: E402
from independent_sim import Hidden, fly  # noqa: E402

from apogee_ctl import FlightModel, load_rocket  # noqa: E402
from apogee_ctl.flight import make_controller  # noqa: E402
from apogee_ctl.flight.computer import FlightComputer  # noqa: E402
from apogee_ctl.flight.sensors import Sample  # noqa: E402
from apogee_ctl.model.atmosphere import Atmosphere  # noqa: E402

RATE_HZ = 20.0
PAD_S = 3.0          #: the flight computer samples the rocket at rest on the rail this long first [s]
MODEL = FlightModel.from_config(load_rocket(HERE.parent / "models" / "roro1_airbrakes.toml"))
STANDARD = Atmosphere.standard(MODEL.cfg.site.elevation_m)

#: case -> (the truth's departures, the sensors' and target's options)
CASES = {
    "nominal": (Hidden(), {}),
    "air +10 K (file's air)": (Hidden(air_temp_delta_K=10.0), {"baro": "file"}),
    "air -10 K (file's air)": (Hidden(air_temp_delta_K=-10.0), {"baro": "file"}),
    "standard-atmosphere altimeter": (Hidden(), {"baro": "standard"}),
    "accel bias 0.3 m/s^2": (Hidden(), {"accel_bias": 0.3}),
    "baro lag 0.2 s": (Hidden(), {"baro_lag": 0.2}),
    "drag x1.08": (Hidden(drag_scale=1.08), {}),
    "drag x0.92": (Hidden(drag_scale=0.92), {}),
    "brake C_D x0.8": (Hidden(brake_cd0_scale=0.8), {}),
    "thrust x0.96": (Hidden(thrust_scale=0.96), {}),
    "mass x1.05": (Hidden(mass_scale=1.05), {}),
    "unreachable (target 2000 m)": (Hidden(), {"target": 2000.0}),
    "unreachable (target 3600 m)": (Hidden(), {"target": 3600.0}),
}


def one(hidden: Hidden, seed: int, baro: str = "geometric", target: float = 3048.0, accel_bias: float = 0.0,
        baro_lag: float = 0.0):
    """One flight: (miss [m], command reversals, largest step [ms])."""
    fc = FlightComputer(MODEL)
    ctrl = make_controller("mpc", MODEL, target, RATE_HZ)
    rng = np.random.default_rng(seed)
    atm = isim.Atmosphere(isim.Rocket(), hidden.air_temp_delta_K)
    p_pad = atm.state(0.0)[2]
    lagged = [None]

    def computer(t, z, path, accel):
        if baro == "geometric":
            h = z
        elif baro == "file":
            h = float(MODEL.atmosphere.height_from_pressure(atm.state(z)[2] * float(MODEL.atmosphere.pressure(0.0)) / p_pad))
        else:
            h = float(STANDARD.height_from_pressure(atm.state(z)[2])) - float(STANDARD.height_from_pressure(p_pad))
        if baro_lag > 0:
            lagged[0] = h if lagged[0] is None else lagged[0] + (h - lagged[0]) * (1 - math.exp(-1 / RATE_HZ / baro_lag))
            h = lagged[0]
        s = Sample(t, 1.0 / RATE_HZ, h + rng.normal(0.0, 1.0), accel + accel_bias + rng.normal(0.0, 0.3), path, np.zeros(3))
        return fc.send(t, ctrl.make_step(fc.make_step(s)), s.dt_s)

    r = fly(hidden, controller=computer, rate_hz=RATE_HZ, pad_s=PAD_S)
    d = np.diff(r["commands"])
    sign = np.sign(d[np.abs(d) > 1e-7])
    return r["apogee_m"] - target, int(np.sum(sign[1:] != sign[:-1])), max(ctrl.step_ms, default=0.0)


def main(seeds: int = 10):
    for name, (hidden, kw) in CASES.items():
        rows = [one(hidden, k, **kw) for k in range(seeds)]
        e = np.abs([r[0] for r in rows])
        print(f"{name:32s} |miss| median {np.median(e):7.1f} p95 {np.percentile(e, 95):7.1f} max {e.max():7.1f} m  "
              f"reversals {np.mean([r[1] for r in rows]):6.0f}  step max {max(r[2] for r in rows):5.2f} ms", flush=True)


if __name__ == "__main__":
    main(int(sys.argv[1]) if len(sys.argv) > 1 else 10)
