"""The closed-loop study with the whole loop in C flies the study's own truth, and the same
flights on two processes as in one.

Reference: the Python closed loop (:func:`apogee_ctl.flight.fly`: the simulator as the truth with
the gust field, the drawn sensors and servo, the Python flight computer), flown on a dispersed
RORO1 flight of the realistic preset whose burn is stretched past the nominal burnout, with
turbulence, and with the preset's sensor and servo errors. The C loop must be that flight, not
another rocket: the same commands to 1e-8 rad at every call and the same apogee to 1e-6 m
(measured: 3e-10 rad, 9e-10 m). This is consistency between the two implementations of one loop by
design; the simulator's truth against the world is tested in test_simulate.py and
test_loop_independent.py. The study's flights on two processes must be the ones flown in one,
bit for bit (each process loads its own copy of the library; the noise of a flight depends on its
seed and index only).
"""
from __future__ import annotations

import shutil
from dataclasses import replace

import numpy as np
import pytest

from apogee_ctl.errors import ModelError
from apogee_ctl.fc_export.loop import fly_loop
from apogee_ctl.flight import StudyOptions, dispersed_samples, fly, make_controller, run_study
from apogee_ctl.flight.presets import load_preset
from apogee_ctl.flight.sensors import axial_accelerometer
from apogee_ctl.flight.servo import ServoOptions
from apogee_ctl.control.mpc import MpcSettings
from apogee_ctl.model.dynamics import FlightModel
from apogee_ctl.model.simulate import boost_span

TARGET = 3048.0
RUNS, RUN = 40, 8             #: the realistic draws of seed 0; run 8's burn is stretched by 7 %
#: no time budget: a loaded test machine must not make the Python reference fall back
SETTINGS = MpcSettings(time_budget_s=10.0)

needs_cc = pytest.mark.skipif(shutil.which("make") is None or shutil.which("cc") is None, reason="needs make and cc")


@pytest.fixture(scope="module")
def realistic(roro1_ab):
    preset = load_preset("realistic")
    p = dispersed_samples(roro1_ab, RUNS, 0, preset)[RUN]
    draws = {g: {k: float(v[RUN]) for k, v in preset.option_draws(g, RUNS, 0).items()} for g in ("sensors", "servo")}
    opts = StudyOptions(preset=preset, mpc=SETTINGS)
    return p, replace(opts.sensors, **draws["sensors"]), replace(ServoOptions(), **draws["servo"]), opts


@pytest.mark.slow
@needs_cc
def test_c_loop_flies_the_realistic_truth(roro1_ab, realistic):
    p, sensors, servo, opts = realistic
    truth = FlightModel.from_config(roro1_ab.cfg, gusts=True)
    assert boost_span(truth, p) is not None                       # the motor burns on past its nominal burnout
    assert p[roro1_ab.param_names.index("turbulence")] > 0.5
    assert servo.backlash_deg > 0.5 and sensors.baro_lag_s > opts.sensors.baro_lag_s
    ref = fly(roro1_ab, p, make_controller("mpc", roro1_ab, TARGET, mpc_settings=SETTINGS), TARGET, 20.0, sensors,
              seed=[0, RUN], accelerometer=axial_accelerometer(truth), servo=servo, truth=truth,
              computer_sensors=opts.sensors)
    loop = fly_loop(roro1_ab, p, TARGET, 20.0, opts.sensors, seed=[0, RUN], mpc_settings=SETTINGS, true_sensors=sensors,
                    servo=servo, truth=truth)
    assert np.array_equal(loop.log["t"], ref.log["t"])
    assert np.max(ref.log["brake_angle_cmd_rad"]) > 0.1          # the brakes did move
    assert np.max(np.abs(loop.log["brake_angle_cmd_rad"] - ref.log["brake_angle_cmd_rad"])) < 1e-8
    assert np.max(np.abs(loop.log["brake_angle_rad"] - ref.log["brake_angle_rad"])) < 1e-8
    assert abs(loop.apogee_agl_m - ref.apogee_agl_m) < 1e-6


@needs_cc
def test_c_loop_without_the_gust_field_refuses_turbulence(roro1_ab, realistic):
    p, sensors, servo, opts = realistic
    with pytest.raises(ModelError, match="gust field"):
        fly_loop(roro1_ab, p, TARGET, 20.0, opts.sensors, seed=[0, RUN], mpc_settings=SETTINGS, true_sensors=sensors)


@pytest.mark.slow
@needs_cc
def test_study_on_two_processes_equals_one(roro1_ab):
    opts = StudyOptions(target=TARGET, controllers=("mpc", "no_brakes", "timer"), preset=load_preset("realistic"), fc="c")
    one = run_study(roro1_ab.cfg, 6, 5, opts, workers=1)
    two = run_study(roro1_ab.cfg, 6, 5, opts, workers=2)
    for name in ("mpc", "no_brakes", "timer"):
        assert np.isfinite(one.apogee[name]).sum() >= 5
        assert np.array_equal(one.apogee[name], two.apogee[name], equal_nan=True), name
    assert np.array_equal(one.full_brakes_m, two.full_brakes_m, equal_nan=True)
    assert one.step_ms.size == two.step_ms.size


def test_a_tumbling_flight_fails_in_the_c_loop_instead_of_reaching_an_apogee(roro1_ab):
    """Reference: the simulator's own verdict on the same dispersed parameters (the rocket file's
    spreads, seed 0, draw 87: the centre of pressure 13 % forward, 7 m/s of wind): the flight
    tumbles in the boost and ``simulate`` refuses it. The closed loop in C, its open-loop flights
    and the batched flights must fail the same way with the divergence named, never report an
    apogee (a tumbling state's speed grows without becoming non-finite: before, the loop returned
    3.8e49 m and the batch "no apogee within t_max")."""
    from apogee_ctl.errors import SolverError
    from apogee_ctl.fc_export.loop import OpenFlight
    from apogee_ctl.model.simulate import simulate
    p = dispersed_samples(roro1_ab, 88, 0, load_preset("nominal"))[87]
    with pytest.raises(SolverError, match="non-finite|diverged"):
        simulate(roro1_ab, p=p)
    with pytest.raises(SolverError, match="diverged numerically"):
        fly_loop(roro1_ab, p, 3048.0, 20.0, seed=[0, 87])
    flight = OpenFlight(roro1_ab)
    with pytest.raises(SolverError, match="diverged numerically|non-finite"):
        flight(p, 0.0)
    with pytest.raises(SolverError, match="non-finite|diverged"):
        flight.unbraked(p)
    from apogee_ctl.model.batch import STATUS, fly_batch
    batch = fly_batch(roro1_ab, np.vstack([p, roro1_ab.p_default]), np.zeros(2))
    assert "diverged" in STATUS[int(batch.status[0])] and np.isnan(batch.apogee_agl_m[0])
    assert batch.status[1] == 0 and np.isfinite(batch.apogee_agl_m[1])
