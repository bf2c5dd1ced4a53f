"""The candidate fits' roll-outs batched in one compiled call change no number.

References: each roll-out computed alone (CasADi's ``mapaccum`` of the compiled step, no ``map``)
and each fit run alone (:func:`~apogee_ctl.identify.fit.fit_effects`, one evaluation after the
other), on a log of the independent simulator (tests/independent_sim.py, a drag rise it hides);
tolerance: bit for bit (``array_equal``), on one thread and on two.
"""
from __future__ import annotations

import sys
from pathlib import Path

import numpy as np
import pytest

sys.path.insert(0, str(Path(__file__).resolve().parent))
from independent_sim import BRAKE, Hidden, make_log, to_flightlog  # noqa: E402


def _inputs(model, ro, K, rng, n):
    out = []
    for i in range(n):
        p = np.asarray(model.p_default, float).copy()
        p[model.param_names.index("drag_scale")] *= 1 + 0.02 * rng.standard_normal()
        dP = rng.standard_normal((model.np_, ro.ns)) * 1e-3
        U = np.zeros((model.nu, K))
        U[0, 700 + 50 * i:] = 0.3 + 0.1 * i
        dU = rng.standard_normal((K, model.nu, ro.ns)) * 1e-3
        out.append((p, dP, U, dU))
    return out


@pytest.mark.parametrize("ns,long_burn", [(1, False), (2, True)])
def test_batched_rollouts_are_the_rollouts_alone(roro1_ab, ns, long_burn):
    from apogee_ctl.identify.rollout import BATCH_MAX, sensitivity_rollout
    ro = sensitivity_rollout(roro1_ab, 0.01, ns, long_burn)
    K = ro.n_steps(12.0)
    ins = _inputs(roro1_ab, ro, K, np.random.default_rng(3), BATCH_MAX + 2)   # two calls: a full one and the rest
    alone = [ro._run([a], 1)[0] for a in ins]
    for threads in (1, 2):
        ro._done.clear()
        many = ro.run_many(ins + ins[:1], threads=threads)                       # a repeat is computed once
        assert many[-1] is many[0]
        for a, b in zip(alone, many):
            assert np.array_equal(a.y, b.y) and np.array_equal(a.dy, b.dy) and np.array_equal(a.t, b.t)


def test_fits_together_are_the_fits_alone(roro1_ab):
    from apogee_ctl.identify.effects import get
    from apogee_ctl.identify.fit import fit_effects, fit_many, prepare
    cols, _ = make_log(Hidden(drag_scale=1.05), BRAKE, seed=1)
    data = prepare(roro1_ab, to_flightlog(cols))
    specs = [{"effects": (get("drag_scale"),)}, {"effects": (get("thrust_scale"),), "max_iter": 4},
             {"effects": (get("drag_scale"), get("mass"))}, {"effects": ()},
             {"effects": (get("brake_lag"),), "mask": {c: data.t[c] < data.t[c][len(data.t[c]) // 2]
                                                        for c in data.channels}}]
    alone = [fit_effects(data, **sp) for sp in specs]
    together = fit_many(data, specs, threads=2)
    assert [f.name for f in together] == [f.name for f in alone]
    for a, b in zip(alone, together):
        assert np.array_equal(a.theta, b.theta) and a.chi2 == b.chi2 and a.status == b.status
        assert np.array_equal(a.cov, b.cov, equal_nan=True)
    assert together[0].param_dict()["drag_scale"] == pytest.approx(1.05, abs=0.02)


def test_brake_lag_is_the_first_order_response():
    # reference: the analytic step response of a first-order lag, 1 - exp(-(t - t0) / tau), exact at
    # the grid's points for a command held over each step (the recursion's discretisation: the command
    # of sample k acts from sample k - 1 on); 1e-12,
    # on a grid of two step sizes (the boost's and the coast's), the lag symbolic and a number
    import casadi as ca
    from apogee_ctl.identify.effects import first_order_lag
    t = np.concatenate([np.arange(0.0, 3.0, 0.0095), 3.0 + np.arange(1, 400) * 0.01])
    u = (t >= 1.0).astype(float)
    k0 = int(np.argmax(u))
    want = np.where(t >= t[k0], 1 - np.exp(-(t - t[k0 - 1]) / 0.3), 0.0)
    tau = ca.SX.sym("tau")
    got = np.array(ca.Function("lag", [tau], [first_order_lag([tau], u, t)])(0.3)).ravel()
    assert np.max(np.abs(got - want)) < 1e-12
    assert np.max(np.abs(np.array(ca.DM(first_order_lag([0.3], u, t))).ravel() - want)) < 1e-12


def test_each_airframe_effect_of_a_pair_is_judged_against_the_band(roro1_ab):
    # reference: the negligible band's rule (an effect is named only when its apogee interval lies
    # outside the band), applied to each airframe effect of a pair alone: a drag rise of 6 % moves the
    # apogee by tens of metres (a cause), a thrust 0.05 % high by well under the band (negligible);
    # the consequences are our model's own apogees (the rule, not the physics, is under test)
    from types import SimpleNamespace
    from apogee_ctl.identify.effects import get
    from apogee_ctl.identify.fit import Evaluator, Fit, prepare
    from apogee_ctl.identify.relevance import fit_flight, relevance
    from apogee_ctl.identify.result import Candidate
    cols, _ = make_log(Hidden(), BRAKE, seed=1)
    data = prepare(roro1_ab, to_flightlog(cols))
    effs = (get("drag_scale"), get("thrust_scale"))
    theta = np.array([1.06, 1.0005, 0.0])
    params = {"drag_scale": 1.06, "thrust_scale": 1.0005}
    ci = {"drag_scale": [1.055, 1.065], "thrust_scale": [1.0003, 1.0007]}
    chosen = Candidate("drag_scale+thrust_scale", ("drag_scale", "thrust_scale"), params, ci, 0.0, 0.0, 0.0, 0.0, 0.0,
                       True, "converged")
    fit = Fit(chosen.name, effs, ("drag_scale", "thrust_scale", "clock_offset_s"), theta, np.eye(3), 0.0, 100, 3,
              "converged", True)
    ap0 = fit_flight(data, Evaluator(data, ()), np.zeros(1)).apogee_agl_m        # the log's brake command flown
    nom = SimpleNamespace(data=data, result=SimpleNamespace(apogee_agl_m=ap0))
    after = fit_flight(data, Evaluator(data, effs), theta).apogee_agl_m
    rel = relevance(nom, chosen, after, fit)
    assert rel["verdict"] == "cause"
    assert rel["members"]["drag_scale"]["verdict"] == "cause"
    assert rel["members"]["thrust_scale"]["verdict"] == "negligible"
    assert abs(rel["members"]["thrust_scale"]["apogee_change_m"]) < rel["band_m"]


def _coast_inputs(model, ro, K, ns):
    """The shipped rocket's inputs with a brake step at 8 s and a ramp at 12-12.5 s, one theta
    (drag_scale) in the first sensitivity column."""
    p = np.asarray(model.p_default, float).copy()
    dP = np.zeros((model.np_, ns))
    dP[model.param_names.index("drag_scale"), 0] = 1.0
    t = ro.times(K)[:-1]
    U = np.zeros((model.nu, K))
    U[0] = np.where(t >= 8.0, 0.3, 0.0) + np.clip((t - 12.0) / 0.5, 0.0, 1.0) * 0.2
    return p, dP, U, np.zeros((K, model.nu, ns))


def test_long_coast_steps_are_the_grid_steps(roro1_ab, monkeypatch):
    # reference: the same roll-out with every coast step one grid step of 0.01 s (the simulator's
    # flight sample for sample); tolerance: 1 mm in altitude, 1e-3 m/s^2 in axial specific force,
    # 1e-4 rad/s in the body rates (a tenth or less of the shipped logs' noise), 1e-3 relative on the
    # sensitivity of altitude and specific force to the drag
    from apogee_ctl.identify import rollout
    from apogee_ctl.identify.rollout import OBS, SensitivityRollout
    long = SensitivityRollout(roro1_ab, 0.01, 1)
    monkeypatch.setattr(rollout, "COAST_STEP_S", 0.01)
    grid = SensitivityRollout(roro1_ab, 0.01, 1)
    assert long.coast_max > 1 and grid.coast_max == 1
    K = long.n_steps(16.0)
    a = _coast_inputs(roro1_ab, long, K, 1)
    first, length = long.coast_plan(a[2], a[3], long.grid.grid.n_boost, K)
    assert length.max() == long.coast_max and np.sum(length == 1) >= 50     # single steps on the ramp
    got, ref = long.run(*a), grid.run(*a)
    for c, tol in (("altitude_agl", 1e-3), ("accel_axial", 1e-3), ("gyro_x", 1e-4), ("gyro_y", 1e-4),
                   ("gyro_z", 1e-4)):
        j = OBS.index(c)
        assert np.max(np.abs(got.y[:, j] - ref.y[:, j])) < tol, c
    for c in ("altitude_agl", "accel_axial"):
        j = OBS.index(c)
        assert np.max(np.abs(got.dy[:, j, 0] - ref.dy[:, j, 0])) < 1e-3 * np.max(np.abs(ref.dy[:, j, 0])), c


def test_long_coast_steps_never_span_an_input_change(roro1_ab):
    # reference: the inputs themselves; tolerance: exact (a step holds one input and its derivative)
    from apogee_ctl.identify.rollout import SensitivityRollout
    ro = SensitivityRollout(roro1_ab, 0.01, 1)
    K = ro.n_steps(16.0)
    _, _, U, dU = _coast_inputs(roro1_ab, ro, K, 1)
    dU[900:905, 0, 0] = 1.0
    first, length = ro.coast_plan(U, dU, ro.grid.grid.n_boost, K)
    assert first[0] == ro.grid.grid.n_boost and first[-1] + length[-1] == K and np.all(first[1:] == first[:-1] + length[:-1])
    for f, n in zip(first, length):
        assert np.all(U[:, f:f + n] == U[:, f:f + 1]) and np.all(dU[f:f + n] == dU[f])


def test_long_coast_sensitivities_are_the_derivative_of_the_observations(roro1_ab):
    # reference: central finite differences of the interpolated roll-out itself in drag_scale
    # (+-1e-5); tolerance 1e-4 relative to the largest sensitivity: the Hermite interpolation of
    # the sensitivities is the derivative of that of the states
    from apogee_ctl.identify.rollout import OBS, SensitivityRollout
    ro = SensitivityRollout(roro1_ab, 0.01, 1)
    K = ro.n_steps(16.0)
    p, dP, U, dU = _coast_inputs(roro1_ab, ro, K, 1)
    i = roro1_ab.param_names.index("drag_scale")
    base = ro.run(p, dP, U, dU)
    ys = []
    for e in (1e-5, -1e-5):
        q = p.copy()
        q[i] += e
        ys.append(ro.run(q, dP, U, dU).y)
    fd = (ys[0] - ys[1]) / 2e-5
    for c in ("altitude_agl", "accel_axial", "vz"):
        j = OBS.index(c)
        assert np.max(np.abs(base.dy[:, j, 0] - fd[:, j])) < 1e-4 * np.max(np.abs(fd[:, j])), c


@pytest.mark.parametrize("thrust_scale,outside", [(1.0, False), (0.6, True), (1.5, True)])
def test_boost_in_the_simulators_runs(roro1_ab, monkeypatch, thrust_scale, outside):
    # reference: the boost stepped all through with the step split where it leaves the rail (the
    # simulator's step at the rail's end, there and everywhere else its plain step's value);
    # tolerance: bit for bit for a roll-out leaving the rail outside the rail's window (stepped
    # again that way), 1e-9 of each observation's range within it
    from apogee_ctl.identify.rollout import SensitivityRollout
    ro = SensitivityRollout(roro1_ab, 0.01, 1)
    K = ro.n_steps(6.0)
    p = np.asarray(roro1_ab.p_default, float).copy()
    p[roro1_ab.param_names.index("thrust_scale")] = thrust_scale
    dP = np.zeros((roro1_ab.np_, 1))
    dP[roro1_ab.param_names.index("thrust_scale"), 0] = 1.0
    a = (p, dP, np.zeros((roro1_ab.nu, K)), np.zeros((K, roro1_ab.nu, 1)))
    x0 = np.array(ro._x0(p)[0]).ravel()
    got = ro._run([a], 1)[0]
    Xb = ro._steps([a], ro._boost_runs(ro.grid.grid.n_boost), x0[:, None], np.array(ro._x0(p)[1]) @ dP, p[:, None],
                   [dP], 1)[0]
    assert bool(ro._off_the_window([x0], Xb, ro.grid.grid.n_boost)[0]) is outside
    monkeypatch.setattr(SensitivityRollout, "_boost_runs", lambda self, nb: [(False, 0, nb, self.grid.grid.n_boost)])
    ref = ro._run([a], 1)[0]
    if outside:
        assert np.array_equal(got.y, ref.y) and np.array_equal(got.dy, ref.dy)
    else:
        span = np.ptp(ref.y, axis=0) + 1e-300
        assert np.all(np.max(np.abs(got.y - ref.y), axis=0) <= 1e-9 * span)
        assert np.all(np.max(np.abs(got.dy - ref.dy), axis=0) <= 1e-9 * (np.ptp(ref.dy, axis=0) + 1e-300))


def test_long_coast_steps_do_not_move_with_theta(roro1_ab):
    # reference: the plan at the brake lag's start; tolerance: exact (the same steps at a lag 1e-6 s
    # longer or shorter, so that the predictions are smooth in theta), on a log of the independent
    # simulator; and long steps before the first brake command
    from apogee_ctl.identify.effects import get
    from apogee_ctl.identify.fit import Evaluator, prepare
    cols, _ = make_log(Hidden(brake_lag_s=0.2), BRAKE, seed=4)
    data = prepare(roro1_ab, to_flightlog(cols))
    ev = Evaluator(data, (get("brake_lag"),))
    th = ev.theta0()
    plans = []
    for d in (0.0, 1e-6, -1e-6):
        _, _, U, dU = ev.rollout_inputs(th + np.r_[d, 0.0])
        plans.append(ev.rollout.coast_plan(U, dU, ev.rollout.grid.grid.n_boost, data.K))
    for f, n in plans[1:]:
        assert np.array_equal(f, plans[0][0]) and np.array_equal(n, plans[0][1])
    assert plans[0][1].max() == ev.rollout.coast_max


@pytest.mark.parametrize("ns,long_burn", [(1, False), (4, True)])
def test_calls_of_any_length_are_the_same_rollouts(roro1_ab, monkeypatch, ns, long_burn):
    # reference: the same roll-outs in compiled calls of CHUNK (128) steps each, the fixed chunk
    # it replaces (the padding of a run's last call thrown away as there); tolerance: bit for bit
    # (``array_equal``): the calls' lengths change the Python around the steps, never a step
    from apogee_ctl.identify import rollout
    from apogee_ctl.identify.rollout import chunks, sensitivity_rollout
    assert chunks(1) == [(0, 64)] and chunks(1500) == [(0, 1024), (1024, 256), (1280, 128), (1408, 64), (1472, 64)]
    ro = sensitivity_rollout(roro1_ab, 0.01, ns, long_burn)
    K = ro.n_steps(30.0)
    ins = _inputs(roro1_ab, ro, K, np.random.default_rng(5), 2)
    ins.append(_coast_inputs(roro1_ab, ro, K, ns))
    new = [ro._run([a], 1)[0] for a in ins] + ro._run(ins[:2], 2)
    monkeypatch.setattr(rollout, "CHUNK_SIZES", None)
    old = [ro._run([a], 1)[0] for a in ins] + ro._run(ins[:2], 2)
    for a, b in zip(old, new):
        assert np.array_equal(a.y, b.y) and np.array_equal(a.dy, b.dy) and np.array_equal(a.t, b.t)
