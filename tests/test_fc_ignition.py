"""The boost filter's climb rate at burnout on a truth that is not ours.

Reference: the independent simulator (``tests/independent_sim.py``: its own motor reading, rail,
atmosphere, drag spline and DOP853 integrator), flown unbraked through the boost; the Python
flight computer (nominal RORO1 air-brake model) reads its height (a barometer of the 0.05 s lag
the flight computer assumes, noise 1 m) and axial specific force (noise 0.3 m/s^2) at 20 Hz after 3 s at rest on the rail, the samples' phase to the ignition
drawn per seed (the ignition falls anywhere between two samples). The ignition is dated from the
first sample above 2 g on the nominal thrust's rise and the boost filter starts from the climb on
the rail since; its climb rate at the hand-over to the coast EKF is compared with the truth's.
"""
from __future__ import annotations

import math

import numpy as np
import pytest

from apogee_ctl import FlightModel, load_rocket
from apogee_ctl.flight.computer import FlightComputer
from apogee_ctl.flight.sensors import Sample, SensorOptions

from conftest import MODELS
from independent_sim import Hidden, Rocket, _first_order, fly

RATE_HZ = 20.0
PAD_S = 3.0
SEEDS = range(10)


def burnout_errors(seeds=SEEDS, hidden: Hidden = Hidden()):
    """Per seed: the boost filter's climb-rate error at the hand-over to the coast [m/s], the
    dated ignition's error [s] and the climb-rate error 0.3 s after the launch [m/s]."""
    model = FlightModel.from_config(load_rocket(MODELS / "roro1_airbrakes.toml"))
    tr = fly(hidden, dt_out=1e-3)
    baro = _first_order(tr["t"], tr["z"], SensorOptions().baro_lag_s)
    t_lo, elev = tr["t_liftoff_s"], math.radians(Rocket().rail_elevation_deg)
    g_rail = 9.80665 * (6.371e6 / (6.371e6 + Rocket().pad_elevation_m)) ** 2 * math.sin(elev)
    dt = 1.0 / RATE_HZ
    out = []
    for seed in seeds:
        rng = np.random.default_rng(seed)
        phase = rng.uniform(0.0, dt)
        fc = FlightComputer(model)
        early = None
        for k in range(-int(PAD_S * RATE_HZ), int(10.0 * RATE_HZ)):
            t = phase + k * dt                       # since the ignition
            tl = t - t_lo                            # since the lift-off
            if tl < 0:
                z, a, path, vz = 0.0, g_rail, elev, 0.0
            else:
                a, vz = (float(np.interp(tl, tr["t"], tr[c])) for c in ("accel_axial", "vz"))
                z = float(np.interp(tl, tr["t"], baro))
                sp = float(np.interp(tl, tr["t"], tr["speed"]))
                path = elev if sp < 1.0 else math.asin(min(vz / sp, 1.0))
            fc.make_step(Sample(t, dt, z + rng.normal(0.0, 1.0), a + rng.normal(0.0, 0.3), path, np.zeros(3)))
            if fc.phase == "boost" and early is None and t - fc.t_launch >= 0.3:
                early = fc.boost.x[1] - vz
            if fc.phase == "coast":
                out.append((float(fc.ekf.x[2] - vz), fc.t_launch, early))
                break
    return np.array([o[0] for o in out]), np.array([o[1] for o in out]), np.array([o[2] for o in out])


@pytest.fixture(scope="module")
def errors():
    return burnout_errors()


def test_the_climb_rate_at_burnout_on_the_independent_truth(errors):
    """Reference: the independent simulator's climb rate at the hand-over and its ignition (the
    time 0 of its clock), 10 seeds, the samples' phase to the ignition uniform over a period.
    Tolerance: the ignition within 10 ms (a 3 % thrust error on the rise at 60 ms moves it 5-15
    ms; the accelerometer's noise 1-2 ms); the climb rate's median |error| 0.8 m/s and max 1.5 m/s
    (the barometer's 1 m noise alone moves it 0.3-0.7 m/s in the first 0.3 s; the accelerometer
    sampled at 20 Hz across the burnout's kink). Measured: the ignition -3.9 to +4.6 ms, the climb
    rate 0.47 / 0.88 m/s (median / max; 0.30 / 0.68 m/s 0.3 s after the launch); with the launch
    back-dated to the middle of the last gap and each sample held over the step before it: the
    ignition -8.7 to +38 ms, 3.02 / 3.62 m/s (1.03 / 1.61 m/s 0.3 s after the launch)."""
    dv, t_ign, _ = errors
    assert len(dv) == len(SEEDS)
    assert np.max(np.abs(t_ign)) < 0.010, t_ign
    assert np.median(np.abs(dv)) < 0.8, dv
    assert np.max(np.abs(dv)) < 1.5, dv
