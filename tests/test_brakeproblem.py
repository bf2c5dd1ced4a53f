"""One brake problem, two transcriptions: the offline NLP (multiple shooting, IPOPT) and the
real-time iteration (single shooting, Gauss-Newton SQP with qrqp) must find the same plan.

Reference for the agreement: each other, from the same state on the same grid (uniform, 16
intervals, 2 RK4 substeps) with the same :class:`BrakeProblem`; the NLP's optimum is checked
against the 6-DoF elsewhere (tests/test_optimize.py). Tolerances: planned apogee 1e-3 m, time to
apogee 1e-3 s, node angles 0.05 deg (measured: 6e-8 m, 3e-7 s, 0.011 deg; the angles differ by
IPOPT's tolerance 1e-8 and the 1e-6 ridge of the Gauss-Newton Hessian).
"""
from __future__ import annotations

import math

import numpy as np
import pytest

from apogee_ctl.control.brakeproblem import BrakeProblem
from apogee_ctl.errors import ModelError
from apogee_ctl.control.mpc import CORRECTED_PARAMS, MpcSettings, Nmpc
import apogee_ctl.control.mpc as mpc_module
from apogee_ctl.control.ocp import BrakeOCP
from apogee_ctl.control.optimize import burnout_state
from apogee_ctl.model.reduced import PlanarCoast

TARGET_M = 3046.0


def test_both_transcriptions_agree(roro1_ab, monkeypatch):
    m = roro1_ab
    settings = MpcSettings()
    problem = settings.problem(m)
    ocp = BrakeOCP(m, n_intervals=settings.n_intervals, substeps=settings.substeps, grid_power=1.0,
                   problem=problem)
    xb, tb, _ = burnout_state(m)
    xu, tu = ocp.unlock(PlanarCoast.project(xb), tb)   # the MPC plans once the lockout ends
    plan = ocp.solve(xu, TARGET_M, t0_s=tu)
    assert plan.feasible and plan.solver_status in ("Solve_Succeeded", "Solved_To_Acceptable_Level")

    nmpc = Nmpc(m, TARGET_M, settings, problem=problem)
    pcorr = np.array([m.p_default[m.param_names.index(n)] for n in CORRECTED_PARAMS])
    monkeypatch.setattr(mpc_module, "SEED_ITERATIONS", 40)     # the first plan converged, one iteration a step
    monkeypatch.setattr(mpc_module, "SEED_MIN_ITERATIONS", 40)  # (its check only after the last)
    done = None
    while done is None:
        done = nmpc.seed_step(tu, xu, 0.0, pcorr)
    assert done
    _, t_nodes, th_nodes, T, _ = nmpc.plan
    z_end = float(nmpc._roll(np.r_[xu, 0.0, pcorr], th_nodes[1:], T)[0])

    assert abs(z_end - plan.apogee_predicted_m) < 1e-3, (z_end, plan.apogee_predicted_m)
    assert abs(t_nodes[-1] - plan.t_apogee_s) < 1e-3
    # every node to 0.05 deg but the last: the angle at apogee moves the apogee by nothing, so only the
    # solvers' tolerances fix it (0.053 deg apart since the tables became interpolants)
    np.testing.assert_allclose(np.degrees(th_nodes[:-1]), np.degrees(plan.brake_angle_rad[:-1]), atol=0.05)
    assert abs(np.degrees(th_nodes[-1] - plan.brake_angle_rad[-1])) < 0.2


def test_problem_checks_its_fields(roro1_ab):
    """A bad weight or bound is a one-line ModelError naming the field."""
    with pytest.raises(ModelError, match="w_rate"):
        BrakeProblem(1.0, 2.0, w_rate=-1.0)
    with pytest.raises(ModelError, match="w_apogee"):
        BrakeProblem(1.0, 2.0, w_apogee=0.0)
    with pytest.raises(ModelError, match="theta_max_rad"):
        BrakeProblem.for_model(roro1_ab, theta_max_rad=math.radians(80.0))


def test_cost_is_the_stated_sum():
    """The residuals' sum of squares is the stated cost, term by term (hand-computed)."""
    prob = BrakeProblem(1.0, 2.0, mach_limit=None, w_mid=0.5, w_rate=0.2, w_chatter=3.0, w_apogee=1e-2)
    th, om, h = np.array([0.1, 0.7]), np.array([1.0, -0.5]), np.array([0.3, 0.4])
    want = 0.5 * np.sum(h * (th - 0.5) ** 2) + 0.2 * np.sum(h * (om / 2.0) ** 2) \
        + 3.0 * ((om[1] - om[0]) / 2.0) ** 2 + 1e-2 * (3050.0 - 3048.0) ** 2
    assert abs(float(prob.cost(th, om, h, 3050.0, 3048.0)) - want) < 1e-12
