"""The logged brake command on the fitted clock: the offset between the log's zero and the model's
lift-off moves the command with the channels' samples, and is fitted jointly with the effects.

Reference: tests/independent_sim.py (its own equations, atmosphere and brake actuator), a log whose
zero is a given time after lift-off (``Hidden.clock_offset_s``: log time = true time + offset), the
brakes deploying after burnout; and finite differences of the roll-out itself for its sensitivity.
"""
from __future__ import annotations

import sys
from pathlib import Path

import numpy as np
import pytest

sys.path.insert(0, str(Path(__file__).resolve().parent))
from independent_sim import BRAKE, Hidden, fly, make_log, to_flightlog  # noqa: E402

ROOT = Path(__file__).resolve().parents[1]


@pytest.fixture(scope="module")
def model():
    from apogee_ctl.model.config import load_rocket
    from apogee_ctl.model.dynamics import FlightModel
    return FlightModel.from_config(load_rocket(ROOT / "models" / "roro1_airbrakes.toml"))


@pytest.fixture(scope="module")
def offset_log(model):
    from apogee_ctl.identify.fit import prepare
    hidden = Hidden(clock_offset_s=0.092)
    cols, _ = make_log(hidden, BRAKE, rate_hz=100, seed=3, truth=fly(hidden, BRAKE), channels=("altitude_agl", "accel_axial"))
    return prepare(model, to_flightlog(cols, "<independent, log zero 0.092 s after lift-off>"))


@pytest.mark.parametrize("effects", [(), ("brake_lag",)])
def test_chi_square_is_smooth_in_the_offset_and_its_column_is_its_derivative(offset_log, effects):
    # reference: central finite differences of the residuals in the clock offset (h = 1e-5 s, the
    # offset 0.0537 s off the grid's knots, where the linear interpolation of the samples is smooth);
    # tolerance: the column within 1e-6 of its norm, d chi2 / d offset within 1e-6 relative; with
    # the brake lag's filter between the command and the plates as well
    from apogee_ctl.identify.effects import get
    from apogee_ctl.identify.fit import Evaluator
    ev = Evaluator(offset_log, tuple(get(n) for n in effects))
    assert ev.clock_u and ev.rollout.ns >= ev.k_eff + 1
    th = ev.theta0()
    th[-1] = 0.0537
    r, J = ev.residuals(th)
    h = 1e-5
    rp, _ = ev.residuals(th + np.r_[np.zeros(ev.k_eff), h])
    rm, _ = ev.residuals(th - np.r_[np.zeros(ev.k_eff), h])
    fd = (rp - rm) / (2 * h)
    assert np.linalg.norm(fd - J[:, -1]) <= 1e-6 * np.linalg.norm(J[:, -1])
    d_chi2 = (rp @ rp - rm @ rm) / (2 * h)
    assert d_chi2 == pytest.approx(2 * r @ J[:, -1], rel=1e-6)


def test_the_brake_command_moves_with_the_offset(offset_log):
    # reference: numpy.interp of the logged command at the log's time of each grid step (model
    # time - lift-off - offset); its derivative the finite difference of that interpolation
    # (h = 1e-6 s, away from the logged samples' kinks); tolerance 1e-9 rad
    from apogee_ctl.identify.fit import brake_command
    d = offset_log
    fn = brake_command(d)
    for tau in (-0.2, -0.0537, 0.0, 0.13):
        U, dU = (np.array(v).ravel() for v in fn(tau))
        want = np.clip(np.interp(d.t_grid[:-1] - d.t_offset - tau, d.brake_t, d.brake_v), 0.0,
                       d.model.brake_angle_max_rad)
        assert np.max(np.abs(U - want)) <= 1e-9
        fd = [np.clip(np.interp(d.t_grid[:-1] - d.t_offset - tau - s, d.brake_t, d.brake_v), 0.0,
                      d.model.brake_angle_max_rad) for s in (1e-6, -1e-6)]
        kink = np.abs(((d.t_grid[:-1] - d.t_offset - tau)[:, None] - d.brake_t[None, :])).min(axis=1) < 2e-6
        assert np.max(np.abs((fd[0] - fd[1]) / 2e-6 - dU)[~kink]) <= 1e-6
    assert np.array_equal(np.array(fn(0.0)[0]).ravel() > 0, d.u_cmd > 0)


def test_the_coast_plan_is_the_same_for_every_offset(offset_log):
    # reference: the plan at offset 0; tolerance: exact, at offsets across the fit's interval
    # (+-clock_max_s) and 1e-6 s apart; long coast steps before the first brake command
    from apogee_ctl.identify.effects import get
    from apogee_ctl.identify.fit import Evaluator
    d = offset_log
    ev = Evaluator(d, (get("brake_lag"),))
    start = ev.rollout.grid.grid.n_boost
    plans = []
    for tau in (0.0, 1e-6, -1e-6, d.clock_max_s, -d.clock_max_s, 0.1234):
        _, _, U, dU, single_from = ev.rollout_request(np.r_[0.2, tau])
        plans.append(ev.rollout.coast_plan(U, dU, start, d.K, single_from))
    for f, n in plans[1:]:
        assert np.array_equal(f, plans[0][0]) and np.array_equal(n, plans[0][1])
    assert plans[0][1].max() == ev.rollout.coast_max


def test_a_hidden_offset_with_brakes_and_an_airframe_effect_is_found(model):
    # reference: the independent simulator's flight with 8 % more drag, the brakes deploying after
    # burnout (half, then full), logged from 0.12 s after lift-off (the log's zero late: the model's
    # offset -0.12 s), 50 Hz altitude and accelerometer. The answer names drag_scale alone (within
    # 0.02 of 1.08), and the fitted offset is -0.12 s within its 95 % interval of the drag fit
    # (and within 0.01 s); the nominal model's own offset is biased by the unmodelled drag
    from apogee_ctl.identify import identify
    from apogee_ctl.identify.effects import get
    from apogee_ctl.identify.fit import CLOCK, fit_effects, prepare
    hidden = Hidden(drag_scale=1.08, clock_offset_s=0.12)
    cols, _ = make_log(hidden, BRAKE, rate_hz=50, seed=5, truth=fly(hidden, BRAKE), channels=("altitude_agl", "accel_axial"))
    log = to_flightlog(cols, "<independent, drag 1.08, log zero 0.12 s after lift-off>")
    res = identify(model, log)
    assert tuple(res.effects) == ("drag_scale",), res.answer
    assert res.params["drag_scale"] == pytest.approx(1.08, abs=0.02)
    assert res.clock_offset_s == pytest.approx(-0.12, abs=0.01)
    fit = fit_effects(prepare(model, log), (get("drag_scale"),))
    lo, hi = fit.ci_dict(nuisance=True)[CLOCK]
    assert lo <= -0.12 <= hi, (lo, hi)


def test_a_fast_clock_is_not_answered_within_the_models_accuracy(model):
    # reference: the independent simulator's flight logged on a clock 0.4 % fast (log time =
    # 1.004 true time), the brakes deploying, 50 Hz altitude and accelerometer, nothing else hidden.
    # The instruments stage holds the rate true (an accelerometer scale 2r with bias -2rg is the
    # same to first order); the airframe sweep must not answer `none` (its residual is not the
    # model's accuracy): here it names the near-equal airframe and altimeter scales the stretched
    # time looks like, none of them the rate, which no effect of the library is
    from apogee_ctl.identify import identify
    hidden = Hidden(clock_rate=0.004)
    cols, _ = make_log(hidden, BRAKE, rate_hz=50, seed=3, truth=fly(hidden, BRAKE), channels=("altitude_agl", "accel_axial"))
    res = identify(model, to_flightlog(cols, "<independent, clock 0.4 % fast>"))
    assert res.verdict != "none", res.answer
