"""The flight computer on a barometer that gives pressure, flown in a truth that is not ours:
``python tests/bench_fc_air.py [SEEDS] [CASES] [SKIP]`` (CASES, SKIP: ``|``-separated parts of case names).

The truth is the independent simulator (:mod:`independent_sim`: its own 3-DoF equations,
troposphere, gravity, drag spline, motor reading, DOP853 integrator); the flight computer is
apogee_ctl's Python one (the generated C one commands the same angles to 1e-5 rad on these
samples, tests/test_fc_air.py), NMPC at 20 Hz, fed the truth's static pressure (10 Pa noise, 1 m at the
pad; or, where the case says, a standard-atmosphere altimeter's reading of it zeroed on the pad,
or the truth's height, 1 m noise), axial specific force (0.3 m/s^2) and flight path. The flight
computer converts the pressure with its own estimate of the day's air. One row per case over the
noise seeds: |miss| on the target's scale median / p95 / max [m], command reversals per flight
(any change of direction of the command), the largest step (the thread's CPU time) [ms], and the
mean apogee geometric and on a standard altimeter zeroed on the pad [m].
Slow (minutes): not part of the test run.
"""
from __future__ import annotations

import math
import sys
from pathlib import Path

import numpy as np

sys.path.insert(0, str(Path(__file__).resolve().parent))

# the rocket, the rate and the standard atmosphere of the independent bench
from bench_fc_independent import CASES as INDEPENDENT_CASES  # noqa: E402
from bench_fc_independent import MODEL, RATE_HZ, STANDARD, Hidden, fly, isim  # noqa: E402

from apogee_ctl.flight import make_controller  # noqa: E402
from apogee_ctl.flight.computer import FlightComputer  # noqa: E402
from apogee_ctl.flight.sensors import Sample  # noqa: E402

__all__ = ["MODEL", "CASES", "altimeter_reading", "one", "main"]

#: case -> (the truth's departures, the sensors' and target's options); the barometer gives
#: pressure unless the case says otherwise
CASES = {
    "nominal": (Hidden(), {}),
    "nominal (geometric height input)": (Hidden(), {"baro": "geometric"}),
    "air +10 K": (Hidden(air_temp_delta_K=10.0), {}),
    "air -10 K": (Hidden(air_temp_delta_K=-10.0), {}),
    "standard-atmosphere altimeter": (Hidden(), {"baro": "standard"}),
    "target on the altimeter's scale (2762 m)": (Hidden(), {"target": 2762.0, "scale": "standard_altimeter"}),
    "  the same, air +10 K": (Hidden(air_temp_delta_K=10.0), {"target": 2762.0, "scale": "standard_altimeter"}),
    # the independent bench's instrument and airframe cases, on pressure here
    **{k: v for k, v in INDEPENDENT_CASES.items() if k != "nominal" and not k.startswith(("air ", "standard"))},
}


def altimeter_reading(p_pa: float, p_pad_pa: float) -> float:
    """A standard-atmosphere altimeter zeroed on the pad at pressure ``p_pa`` [m]."""
    return float(STANDARD.height_from_pressure(p_pa)) - float(STANDARD.height_from_pressure(p_pad_pa))


def one(hidden: Hidden, seed: int, baro: str = "pressure", target: float = 3048.0, accel_bias: float = 0.0,
        baro_lag: float = 0.0, scale: str = "geometric", fc=None, noise: float = 1.0, mpc_settings=None, record=None):
    """One flight: (miss on the target's scale [m], command reversals, largest step [ms], apogee
    geometric [m], apogee on a standard altimeter zeroed on the pad [m]).

    The barometer (``baro``): ``"pressure"`` the truth's static pressure with 10 Pa of noise (1 m
    at the pad), ``"standard"`` a standard-atmosphere altimeter's reading of it zeroed on the pad,
    ``"geometric"`` the truth's height; with 1 m of noise, and a first-order lag ``baro_lag`` [s]
    of the sensor's own filter; ``noise`` scales every noise. ``fc``: a flight computer to fly
    (else the Python one); ``mpc_settings`` the controller's; ``record``: a list that gets each
    step's ``(sample, command)``.
    """
    if fc is None:
        fc = FlightComputer(MODEL, baro_height="standard_altimeter" if baro == "standard" else "geometric",
                            target_scale=scale, target_m=target)
    ctrl = make_controller("mpc", MODEL, target, RATE_HZ, **({} if mpc_settings is None else {"mpc_settings": mpc_settings}))
    rng = np.random.default_rng(seed)
    atm = isim.Atmosphere(isim.Rocket(), hidden.air_temp_delta_K)
    p_pad = atm.state(0.0)[2]
    lagged = [None]

    def computer(t, z, path, accel):
        v = {"geometric": z, "pressure": atm.state(z)[2], "standard": altimeter_reading(atm.state(z)[2], p_pad)}[baro]
        if baro_lag > 0:
            lagged[0] = v if lagged[0] is None else lagged[0] + (v - lagged[0]) * (1 - math.exp(-1 / RATE_HZ / baro_lag))
            v = lagged[0]
        v += noise * rng.normal(0.0, 10.0 if baro == "pressure" else 1.0)
        h, p = (math.nan, v) if baro == "pressure" else (v, math.nan)
        s = Sample(t, 1.0 / RATE_HZ, h, accel + accel_bias + noise * rng.normal(0.0, 0.3), path, np.zeros(3), p)
        command = fc.send(t, ctrl.make_step(fc.make_step(s)), s.dt_s)
        if record is not None:
            record.append((s, command))
        return command

    r = fly(hidden, controller=computer, rate_hz=RATE_HZ)
    d = np.diff(r["commands"])
    sign = np.sign(d[np.abs(d) > 1e-7])
    alt = altimeter_reading(atm.state(r["apogee_m"])[2], p_pad)
    miss = (alt if scale == "standard_altimeter" else r["apogee_m"]) - target
    return miss, int(np.sum(sign[1:] != sign[:-1])), max(ctrl.step_ms, default=0.0), r["apogee_m"], alt


def main(seeds: int = 10, only: str = "", skip: str = ""):
    for name, (hidden, kw) in CASES.items():
        if (only and not any(o in name for o in only.split("|"))) or (skip and any(o in name for o in skip.split("|"))):
            continue
        rows = [one(hidden, k, **kw) for k in range(seeds)]
        e = np.abs([r[0] for r in rows])
        print(f"{name:42s} |miss| median {np.median(e):7.1f} p95 {np.percentile(e, 95):7.1f} max {e.max():7.1f} m  "
              f"reversals {np.mean([r[1] for r in rows]):6.0f}  step max {max(r[2] for r in rows):5.2f} ms  "
              f"apogee {np.mean([r[3] for r in rows]):7.1f} m geometric, {np.mean([r[4] for r in rows]):7.1f} m altimeter",
              flush=True)


if __name__ == "__main__":
    main(int(sys.argv[1]) if len(sys.argv) > 1 else 10, sys.argv[2] if len(sys.argv) > 2 else "",
         sys.argv[3] if len(sys.argv) > 3 else "")
