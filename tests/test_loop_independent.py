"""The flight computer in the loop of a simulator that is not ours.

The truth is ``tests/independent_sim.py`` (its own 3-DoF equations, atmosphere, gravity, drag-table
spline, motor reading, DOP853 integrator and brake actuator); the flight computer is apogee_ctl's
(boost filter, coast EKF, MPC or PID on the nominal RORO1 air-brake model), fed the truth's altitude
and axial specific force with sensor noise at 20 Hz. The truth carries 5 % more drag than the rocket
file and a 0.1 s brake actuator the flight computer does not know.
"""
from __future__ import annotations

import numpy as np
import pytest

from apogee_ctl import FlightModel, load_rocket
from apogee_ctl.constants import TARGET_APOGEE_AGL_M
from apogee_ctl.flight import make_controller
from apogee_ctl.flight.computer import FlightComputer
from apogee_ctl.flight.sensors import Sample

from conftest import MODELS
from independent_sim import Hidden, fly

pytestmark = pytest.mark.slow     # long: flown in full with `-m slow`

RATE_HZ = 20.0
TRUTH = Hidden(drag_scale=1.05, brake_lag_s=0.1)


def _in_the_loop(name, seed=0):
    model = FlightModel.from_config(load_rocket(MODELS / "roro1_airbrakes.toml"))
    fc = FlightComputer(model)
    ctrl = make_controller(name, model, TARGET_APOGEE_AGL_M, RATE_HZ)
    rng = np.random.default_rng(seed)

    def computer(t, z, path, accel):
        s = Sample(t, 1.0 / RATE_HZ, z + rng.normal(0.0, 1.0), accel + rng.normal(0.0, 0.3), path, np.zeros(3))
        estimate = fc.make_step(s)
        return fc.send(t, ctrl.make_step(estimate), s.dt_s)

    return fly(TRUTH, controller=computer, rate_hz=RATE_HZ)


SEEDS = range(6)


@pytest.fixture(scope="module")
def unbraked():
    return fly(TRUTH)["apogee_m"]


@pytest.fixture(scope="module")
def misses():
    """Apogee - target [m] of each controller over the noise seeds, and the brakes' largest command [rad]."""
    out = {}
    for name in ("mpc", "pid"):
        runs = [_in_the_loop(name, k) for k in SEEDS]
        out[name] = (np.array([r["apogee_m"] - TARGET_APOGEE_AGL_M for r in runs]),
                     min(float(np.max(r["commands"])) for r in runs))
    return out


@pytest.mark.parametrize("name, median_tol, worst_tol", [("mpc", 0.002, 0.005), ("pid", 0.004, 0.008)])
def test_flight_computer_hits_the_target_on_an_independent_truth(unbraked, misses, name, median_tol, worst_tol):
    """Reference: the independent simulator's apogee over 6 noise seeds; tolerance for the MPC
    0.2 % of the target on the median |miss| and 0.5 % on the worst (the two codes' nominal gap
    alone is 0.08 % of apogee, 2.6 m; the sensors' noise 1 m and 0.3 m/s^2), for the PID 0.4 % and
    0.8 %. The unbraked truth flies 230 m above the target, so the brakes did the work."""
    assert unbraked > TARGET_APOGEE_AGL_M + 100.0
    err, opened = misses[name]
    assert opened > 0.1                                        # the brakes opened on every flight
    assert np.median(np.abs(err)) < median_tol * TARGET_APOGEE_AGL_M, err
    assert np.max(np.abs(err)) < worst_tol * TARGET_APOGEE_AGL_M, err


def test_the_mpc_and_the_pid_within_two_metres_on_the_independent_truth(misses):
    """Reference: the same flights; each controller's median |miss| below 2 m (0.07 % of the
    target). Measured: MPC 1.3 m, PID 0.8 m; before the boost predicted through its gaps, launch
    was back-dated and the EKF estimated the barometer's error per brake angle, 2.2 m and 7.5 m
    (the MPC was then ahead of the PID; the PID gained most, 2.1 m of it from the wake state)."""
    for name in ("mpc", "pid"):
        assert np.median(np.abs(misses[name][0])) < 2.0, (name, misses[name][0])
