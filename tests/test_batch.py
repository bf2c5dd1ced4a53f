"""Many open-loop flights in one compiled call (apogee_ctl.model.batch).

Reference: the simulator flying each flight alone (:func:`apogee_ctl.model.simulate.simulate`
with the brakes commanded shut in the boost and at the flight's angle after burnout, at the coast
step), whose apogee and time must be equal bit for bit (tolerance 0: the same compiled steps on
the same time grid), on one thread and on two; and the brake envelope must bracket the
simulator's half-open apogee (a monotone drag: more brake, lower apogee).
"""
from __future__ import annotations

import numpy as np
import pytest

from apogee_ctl.flight import dispersed_samples
from apogee_ctl.model.batch import brake_envelope, fly_batch
from apogee_ctl.model.simulate import open_loop_steps, simulate


@pytest.fixture(scope="module")
def dispersed(roro1_ab):
    return np.array(dispersed_samples(roro1_ab, 6, 11))


def _alone(model, p, angle):
    tb = model.motor.burn_time_s
    dt, hc = open_loop_steps(model)     # the batch's steps: the rocket's own, chosen from its error
    return simulate(model, p=p, brake=lambda t, x: angle if t >= tb - 1e-9 else 0.0, dt=dt, dt_coast=hc,
                    control_rate_hz=1.0 / hc)


@pytest.mark.parametrize("threads", [1, 2])
def test_batch_equals_the_flights_flown_alone(roro1_ab, dispersed, threads):
    """Six dispersed RORO1 flights, each with its own brake angle: the batch's apogees and times
    equal the simulator's flight by flight, exactly, on one thread and on two."""
    angles = np.linspace(0.0, roro1_ab.brake_angle_max_rad, len(dispersed))
    res = fly_batch(roro1_ab, dispersed, angles, threads=threads)
    assert res.threads == threads and np.all(res.status == 0)
    for i, (p, a) in enumerate(zip(dispersed, angles)):
        ref = _alone(roro1_ab, p, a)
        assert res.apogee_agl_m[i] == ref.apogee_agl_m
        assert res.t_apogee_s[i] == ref.t_apogee_s
    assert res.steps >= len(_alone(roro1_ab, dispersed[0], 0.0).t) - 2


def test_brake_envelope_brackets_a_half_open_flight(roro1_ab, dispersed):
    """The envelope's shut and open apogees are the simulator's (exactly) and bracket the flight
    with the brakes half open, by more than 100 m on RORO1 with air brakes."""
    shut, open_ = brake_envelope(roro1_ab, dispersed[:3])
    half = 0.5 * roro1_ab.brake_angle_max_rad
    for i, p in enumerate(dispersed[:3]):
        assert shut[i] == _alone(roro1_ab, p, 0.0).apogee_agl_m
        assert open_[i] == _alone(roro1_ab, p, roro1_ab.brake_angle_max_rad).apogee_agl_m
        assert open_[i] < _alone(roro1_ab, p, half).apogee_agl_m < shut[i] and shut[i] - open_[i] > 100.0


def test_batch_reports_a_flight_without_apogee(roro1_ab, dispersed):
    """Flights given too little time (t_max 5 s) have status 4 and a NaN apogee, not an error;
    parameter vectors of the wrong length are a ValueError."""
    res = fly_batch(roro1_ab, dispersed[:2], 0.0, t_max=5.0)
    assert list(res.status) == [4, 4] and np.all(np.isnan(res.apogee_agl_m))
    with pytest.raises(ValueError, match="parameters per flight"):
        fly_batch(roro1_ab, dispersed[:, :3])


def test_montecarlo_flies_its_flights_batched_as_one_by_one():
    """The Monte Carlo (no brake command) flies each chunk batched: every output column of 12
    dispersed Calisto flights equals the simulator's flight alone (apogee, its time and place, the
    rail exit speed, the largest speed), exactly."""
    from apogee_ctl import load_rocket
    from apogee_ctl.studies import montecarlo as mc
    from apogee_ctl.studies.runner import worker_model
    from conftest import MODELS
    cfg = load_rocket(MODELS / "calisto.toml")
    res = mc.run_montecarlo(cfg, runs=12, seed=5, workers=1, progress=False)
    model = worker_model(cfg)
    alone = np.array([mc._fly(model, p, None, None, None)[0] for p in res.P])
    assert set(res.errors) == {""}
    np.testing.assert_array_equal(res.out, alone)
