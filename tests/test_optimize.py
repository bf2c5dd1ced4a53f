"""Tests of the brake-schedule NLP (apogee_ctl.control.ocp, apogee_ctl.control.optimize, cli_optimize).

Independent references: the 6-DoF simulator (``simulate`` and ``apogee-ctl simulate
--brake-schedule``) for every verified apogee and for the reachable band; for the NLP's own
accuracy, a plain step-by-step RK4 roll-out of the same reduced model written here with the
simulator's ``rk4`` helper. Limits are checked against the TOML's ``max_angle_deg`` and
``rate_deg_s``.
"""
from __future__ import annotations

import csv
import json

import casadi as ca
import numpy as np
import pytest

from apogee_ctl.cli import main
from apogee_ctl.errors import ModelError, SolverError
from apogee_ctl.control.ocp import BrakeOCP
from apogee_ctl.control.optimize import burnout_state, envelope, marginal_apogee, optimize_schedule
from apogee_ctl.model.simulate import BrakeSchedule, rk4, simulate

from conftest import MODELS

MODEL = str(MODELS / "roro1_airbrakes.toml")
TOML_MAX_DEG, TOML_RATE_DEG_S = 60.0, 120.0   # models/roro1_airbrakes.toml [air_brakes]


@pytest.fixture(scope="module")
def ocp(roro1_ab):
    return BrakeOCP(roro1_ab)


@pytest.fixture(scope="module")
def burnout(roro1_ab):
    return burnout_state(roro1_ab)


def _limits_hold(t, deg):
    t, deg = np.asarray(t), np.asarray(deg)
    rate = np.abs(np.diff(deg) / np.diff(t))
    assert deg.min() >= 0.0 and deg.max() <= TOML_MAX_DEG + 1e-9
    assert rate.max() <= TOML_RATE_DEG_S * (1 + 1e-6), rate.max()


def test_cli_schedule_resimulated_lands_on_3048(tmp_path):
    """The optimised schedule, written as CSV and flown by `apogee-ctl simulate --brake-schedule`
    (the 6-DoF), reaches 3048 m within 1 m; angle and rate limits hold at every CSV row."""
    out, csv_path, sim = tmp_path / "opt.json", tmp_path / "sched.csv", tmp_path / "sim.json"
    assert main(["optimize", MODEL, "--target", "3048", "--json", str(out), "--schedule-csv", str(csv_path)]) == 0
    res = json.loads(out.read_text())
    for key in ("target_m", "apogee_predicted_m", "apogee_verified_m", "feasible", "solver_status", "solve_s", "schedule"):
        assert key in res
    assert res["feasible"] and res["solver_status"] == "Solve_Succeeded"
    assert main(["simulate", MODEL, "--brake-schedule", str(csv_path), "--json", str(sim)]) == 0
    apogee = json.loads(sim.read_text())["apogee_agl_m"]
    assert abs(apogee - 3048.0) < 1.0, apogee
    assert abs(apogee - res["apogee_verified_m"]) < 1e-3      # the CSV round trip changes nothing
    with open(csv_path) as fh:
        rows = [list(map(float, r)) for r in list(csv.reader(fh))[1:]]
    t, deg = np.array(rows).T
    _limits_hold(t, deg)
    assert deg.max() > 5.0   # it does brake


@pytest.mark.parametrize("target", [2900.0, 3000.0, 3048.0, 3100.0, 3400.0])
def test_targets_reached_or_shortfall(roro1_ab, ocp, burnout, target):
    """Each target is reached within 1 m on the 6-DoF, or (3400 m, above the unbraked flight) answered
    infeasible with shortfall = target - unbraked 6-DoF apogee and the brakes shut."""
    res = optimize_schedule(roro1_ab, target, ocp=ocp)
    unbraked = burnout[2].apogee_agl_m
    if target < unbraked:
        assert res.feasible
        assert abs(res.apogee_verified_m - target) < 1.0
        assert abs(simulate(roro1_ab, brake=res.schedule).apogee_agl_m - target) < 1.0
        assert 1 <= len(res.iterations) <= 4
    else:
        assert not res.feasible and res.solver_status == "not_solved:above_unbraked"
        assert res.shortfall_m == pytest.approx(target - unbraked, abs=1e-6)
        assert max(res.schedule.angle_deg) == 0.0
        assert res.apogee_verified_m == pytest.approx(unbraked, abs=1e-6)
    _limits_hold(res.schedule.t_s, res.schedule.angle_deg)
    _limits_hold(res.plan.times, np.degrees(res.plan.brake_angle_rad))


def test_below_full_brakes_reports_excess(roro1_ab, ocp):
    """2500 m is below the full-brake flight: full brakes, excess = that flight's 6-DoF apogee - 2500
    (the flight at the optimiser's 0.01 s boost steps)."""
    res = optimize_schedule(roro1_ab, 2500.0, ocp=ocp)
    assert not res.feasible and res.solver_status == "not_solved:below_full_brakes"
    full = simulate(roro1_ab, brake=res.schedule, dt=0.01).apogee_agl_m
    assert res.excess_m == pytest.approx(full - 2500.0, abs=1e-6)
    assert max(res.schedule.angle_deg) == pytest.approx(TOML_MAX_DEG)
    assert full < 2900.0


def _reduced_rollout(ocp, xr, t0, sched, dt=0.01):
    """The reduced model flown like the simulator: rk4 from apogee_ctl.model.simulate, the angle sampled
    at each step start, apogee by linear interpolation of z in v_z over the last step (error
    ~ g dt^2 / 8 ~ 1e-4 m)."""
    m = ocp.model
    t, x, u, p = ca.SX.sym("t"), ca.SX.sym("x", 3), ca.SX.sym("u", m.nu), ca.SX.sym("p", m.np_)
    f = ca.Function("f", [t, x, u, p], [ocp.pc.f(x, u, p)])
    xs, ts, us, ps, xn = rk4(f, 3, m.nu, m.np_, dt, normalize_quat=False)
    step = ca.Function("step", [xs, us, ps], [xn])
    x, k = np.asarray(xr, float), 0
    while True:
        u = [float(sched.angles(np.array([t0 + k * dt]))[0]), 0.0]
        xn = np.array(step(x, u, m.p_default)).ravel()
        if xn[2] <= 0:
            return x[0] + (xn[0] - x[0]) * x[2] / (x[2] - xn[2])
        x, k = xn, k + 1


def test_nlp_apogee_matches_simulation_of_same_model(roro1_ab, ocp, burnout, capsys):
    """Reference: the NLP's schedule rolled out step by step on the same reduced model (above):
    apogees agree within 0.5 m. The reduced-vs-full gap is reported (printed), not asserted tight."""
    xb, tb, _ = burnout
    plan = ocp.solve(xb, 3048.0, t0_s=tb)
    ref = _reduced_rollout(ocp, ocp.pc.project(xb), tb, plan.schedule(tb))
    full = simulate(roro1_ab, brake=plan.schedule(tb)).apogee_agl_m
    with capsys.disabled():
        print(f"\nNLP {plan.apogee_predicted_m:.3f} m, reduced roll-out {ref:.3f} m "
              f"(diff {plan.apogee_predicted_m - ref:+.3f} m), full 6-DoF {full:.3f} m (gap {full - ref:+.3f} m)")
    assert abs(plan.apogee_predicted_m - 3048.0) < 1e-4
    assert abs(plan.apogee_predicted_m - ref) < 0.5
    assert abs(full - ref) < 5.0   # the reduction's missing trim lift: ~1.6 m measured


def test_plan_limits_and_lockout(roro1_ab, ocp, burnout):
    """Every grid point respects 0 <= theta <= theta_max and the rate limit; the brakes stay shut
    until the full flight's Mach number (model output) is below the 0.8 limit (to 0.01)."""
    xb, tb, unbraked = burnout
    plan = ocp.solve(xb, 3000.0, t0_s=tb)
    _limits_hold(plan.times, np.degrees(plan.brake_angle_rad))
    assert abs(plan.brake_angle_rad[0]) < 1e-12
    mach_at_unlock = np.interp(plan.t_unlock_s, unbraked.t, unbraked.series("mach"))
    assert abs(mach_at_unlock - 0.8) < 0.01
    assert abs(plan.states[-1, 2]) < 1e-6   # v_z = 0 at the final node


def test_warm_start_gives_same_optimum(roro1_ab, ocp, burnout):
    """A warm-started re-solve converges to the cold solve's optimum (same target)."""
    xb, tb, _ = burnout
    cold = ocp.solve(xb, 3010.0, t0_s=tb)
    warm = ocp.solve(xb, 3010.0, t0_s=tb, warm_start=ocp.solve(xb, 3020.0, t0_s=tb))
    assert np.allclose(cold.brake_angle_rad, warm.brake_angle_rad, atol=1e-4)
    assert warm.iterations <= cold.iterations


def test_solver_failure_raises_with_ipopt_status(roro1_ab, burnout):
    """One IPOPT iteration cannot converge: SolverError naming IPOPT's status, not a result."""
    xb, tb, _ = burnout
    ocp1 = BrakeOCP(roro1_ab, ipopt={"max_iter": 1})
    with pytest.raises(SolverError, match="Maximum_Iterations_Exceeded"):
        ocp1.solve(xb, 3048.0, t0_s=tb)


def test_bad_inputs(roro1, tmp_path):
    """No brakes -> ModelError; bad options -> ModelError / CLI exit 2."""
    with pytest.raises(ModelError, match="air_brakes"):
        BrakeOCP(roro1)
    assert main(["optimize", MODEL, "--target", "-5"]) == 2
    assert main(["optimize", MODEL, "--target", "3000", "--mach-limit", "fast"]) == 2
    assert main(["optimize", str(MODELS / "roro1.toml"), "--target", "3000"]) == 2


def test_envelope_and_marginal_are_monotone(roro1_ab, burnout):
    """Physics sanity on the 6-DoF: more angle or an earlier deployment lowers the apogee; every
    step deployment is below the unbraked flight; braking early removes more per degree-second."""
    _, tb, unbraked = burnout
    env = envelope(roro1_ab, t_on_s=[tb + 1, tb + 5, tb + 10], angle_deg=[20, 60])
    assert np.all(np.diff(env.apogee_m, axis=1) < 0)
    assert np.all(np.diff(env.apogee_m, axis=0) > 0)
    assert np.all(env.apogee_m < unbraked.apogee_agl_m)
    mg = marginal_apogee(roro1_ab, base=BrakeSchedule((tb,), (30.0,)), t_s=[tb + 2, tb + 8, tb + 15])
    assert np.all(mg.m_per_deg_s > 0) and np.all(np.diff(mg.m_per_deg_s) < 0)


@pytest.mark.slow
def test_other_weights_still_reach_target(roro1_ab):
    """Weights are options: with chatter-only and mid-only objectives the 6-DoF still lands within 1 m."""
    for w in ({"w_mid": 0.0, "w_rate": 0.1}, {"w_mid": 5.0, "w_chatter": 0.0}):
        res = optimize_schedule(roro1_ab, 3048.0, **w)
        assert abs(res.apogee_verified_m - 3048.0) < 1.0


def test_soft_terminal_option(roro1_ab, burnout):
    """With the apogee as a penalty (w_apogee, for an NMPC) the optimum still lands on the target
    (reference: the hard-constrained value, 3048 m) within 0.05 m of the reduced model."""
    xb, tb, _ = burnout
    plan = BrakeOCP(roro1_ab, w_apogee=100.0).solve(xb, 3048.0, t0_s=tb)
    assert abs(plan.apogee_predicted_m - 3048.0) < 0.05
    _limits_hold(plan.times, np.degrees(plan.brake_angle_rad))
