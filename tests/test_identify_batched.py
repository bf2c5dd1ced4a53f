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
    from apogee_ctl.identify.select import Candidate, _apogee, _relevance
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
    ap0 = _apogee(data, Evaluator(data, ()), np.zeros(1)).apogee_agl_m        # the log's brake command flown
    nom = SimpleNamespace(data=data, result=SimpleNamespace(apogee_agl_m=ap0))
    after = _apogee(data, Evaluator(data, effs), theta).apogee_agl_m
    rel = _relevance(nom, chosen, after, fit)
    assert rel["verdict"] == "cause"
    assert rel["members"]["drag_scale"]["verdict"] == "cause"
    assert rel["members"]["thrust_scale"]["verdict"] == "negligible"
    assert abs(rel["members"]["thrust_scale"]["apogee_change_m"]) < rel["band_m"]
