"""The flight computer's first plan: made during the lockout, kept by its check, well before the unlock.

The first plan (:meth:`apogee_ctl.control.mpc.Nmpc.seed_step`, ``seed_step`` in ``apc_fc.c``) is
Gauss-Newton iterations from a mid-angle guess, one a locked step, their QPs capped at
``MpcSettings.qp_seed_step_iter`` iterations a step; from the third iteration on each plan is
checked in the step after it, from the estimate its iteration was posed at. Truths: the offline
brake problem solved by IPOPT on its own collocation transcription (:class:`~apogee_ctl.control.ocp.BrakeOCP`),
the 6-DoF truth's apogee with the brakes fully open, and the Python flight computer for the C one.
"""
from __future__ import annotations

import shutil

import numpy as np
import pytest

from apogee_ctl.control.mpc import SEED_MIN_ITERATIONS, MpcSettings, Nmpc
from apogee_ctl.flight import dispersed_samples, fly, make_controller

TARGET = 3048.0
#: of 40 dispersed flights of seed 0 (nominal), the one that needs the brakes open from the unlock
#: (unbraked 3991 m, fully braked from the unlock 8 m above the target): its first plan's QPs need
#: 3-4 iterations each, so they are spread over steps at the default cap
FULL_RUN = 24
TYPICAL_RUN = 0            #: a flight of the same 40 inside the reachable band, unlocked 1.25 s after burnout

needs_cc = pytest.mark.skipif(shutil.which("make") is None or shutil.which("cc") is None, reason="needs make and cc")


@pytest.fixture(scope="module")
def samples(roro1_ab):
    return dispersed_samples(roro1_ab, 40, 0)


def _before_unlock_s(log) -> float:
    t, unlocked = log["t"], log["locked"] < 0.5
    t_unlock = t[np.nonzero(unlocked & (t > 0.0))[0][0]]
    return float(t_unlock - t[np.nonzero(log["has_plan"] > 0.5)[0][0]])


def test_the_first_plan_stops_at_its_check_near_the_offline_optimum(roro1_ab, monkeypatch):
    """Reference: the offline brake problem from the same unlock state (BrakeOCP: collocation,
    IPOPT, its own transcription of the same BrakeProblem). From a fixed estimate the first plan
    with one QP iteration a step (every QP spread over steps) is kept by the check after its
    third iteration, without IPOPT; its apogee rolled out from that state is the offline plan's to
    0.2 m, its time to apogee to 0.01 s and its nodes to 0.5 deg but the last (measured -0.03 m,
    0.001 s, 0.09 deg; the iterations converged to 40 meet 1e-3 m and 0.05 deg,
    tests/test_brakeproblem.py)."""
    from apogee_ctl.control.ocp import BrakeOCP
    from apogee_ctl.model.reduced import CORRECTED_PARAMS, PlanarCoast
    from apogee_ctl.control.optimize import burnout_state
    s = MpcSettings(time_budget_s=10.0, qp_seed_step_iter=1)
    problem = s.problem(roro1_ab)
    ocp = BrakeOCP(roro1_ab, n_intervals=s.n_intervals, substeps=s.substeps, grid_power=1.0, problem=problem)
    xb, tb, _ = burnout_state(roro1_ab)
    xu, tu = ocp.unlock(PlanarCoast.project(xb), tb)
    plan = ocp.solve(xu, TARGET, t0_s=tu)
    assert plan.feasible
    nm = Nmpc(roro1_ab, TARGET, s, problem=problem)
    pcorr = np.array([roro1_ab.p_default[roro1_ab.param_names.index(n)] for n in CORRECTED_PARAMS])
    monkeypatch.setattr(Nmpc, "_seed_ipopt", lambda *a: pytest.fail("the check refused the Gauss-Newton plan"))
    done, steps = None, 0
    while done is None:
        done = nm.seed_step(tu, xu, 0.0, pcorr)
        steps += 1
    _, tn, th, T, _ = nm.plan
    z = float(nm._roll(np.r_[xu, 0.0, pcorr], th[1:], T)[0])
    dth = np.degrees(np.max(np.abs(th[:-1] - plan.brake_angle_rad[:-1])))
    print(f"first plan after {nm._seed_k} iterations in {steps} steps ({nm.qp_resumed} held for a QP gone on): "
          f"apogee {z - plan.apogee_predicted_m:+.3f} m, T {tn[-1] - plan.t_apogee_s:+.4f} s, nodes {dth:.2f} deg "
          "from the offline plan")
    assert done and nm._seed_k == SEED_MIN_ITERATIONS and nm.qp_resumed > 0
    assert steps == SEED_MIN_ITERATIONS + nm.qp_resumed + 1
    assert abs(z - plan.apogee_predicted_m) < 0.2
    assert abs(tn[-1] - plan.t_apogee_s) < 0.01
    assert dth < 0.5


@needs_cc
def test_a_flight_needing_the_brakes_from_the_unlock_has_its_first_plan_well_before_it(roro1_ab, samples, monkeypatch):
    """Reference: the Python flight computer for the C one (the same commands to 1e-9 rad), the
    6-DoF truth for the flight. The flight needs the brakes fully open from the unlock (the
    truth's apogee with the brakes opened at their rate from its nominal unlock is within 10 m of
    the target, 3056 m; unbraked 3991 m): its
    first plan's QPs are spread over steps at the default cap and its last one is checked from
    the estimate it was posed at, so the check keeps it (Python needs no IPOPT; the C, which has
    none, does not shut the brakes), the first plan is made at least 1 s before the unlock
    (measured 1.95 s; 1.25 s at 8 QP iterations a step), its iterations go on while locked (the
    first unlocked step starts from a plan posed at most two steps before it) and the first
    unlocked command is the travel's end. Its true apogee is within 3 m of the target (measured 1.1 m; 8.3 m when the
    check took the estimate of the step the QP ended on, the brakes then opening a step late)."""
    from apogee_ctl.fc_export.loop import fly_loop
    from apogee_ctl.flight.baselines import full_brake_schedule
    from apogee_ctl.model.simulate import simulate
    p = samples[FULL_RUN]
    full, unbraked = full_brake_schedule(roro1_ab, p)
    lowest = simulate(roro1_ab, p=p, brake=full).apogee_agl_m
    assert abs(lowest - TARGET) < 10.0 and unbraked > TARGET + 500.0
    ipopt = []
    seed_ipopt = Nmpc._seed_ipopt
    monkeypatch.setattr(Nmpc, "_seed_ipopt", lambda self, *a: ipopt.append(1) or seed_ipopt(self, *a))
    unlock = []
    plan_step = Nmpc._plan_step

    def first_unlocked(self, t, *a):
        if not unlock:
            unlock.append((t, self.plan[0]))
        return plan_step(self, t, *a)
    monkeypatch.setattr(Nmpc, "_plan_step", first_unlocked)
    s = MpcSettings(time_budget_s=10.0)
    ctrl = make_controller("mpc", roro1_ab, TARGET, mpc_settings=s)
    ref = fly(roro1_ab, p, ctrl, TARGET, 20.0, seed=[0, FULL_RUN])
    assert not ipopt and ctrl.nmpc.qp_resumed > 0
    # the kept plan's iterations went on while locked: the unlock starts from a plan of its last steps
    assert unlock[0][0] - unlock[0][1] <= 0.1 + 1e-9
    loop = fly_loop(roro1_ab, p, TARGET, 20.0, seed=[0, FULL_RUN], mpc_settings=s)
    assert np.max(np.abs(loop.log["brake_angle_cmd_rad"] - ref.log["brake_angle_cmd_rad"])) < 1e-9
    before = _before_unlock_s(loop.log)
    first = loop.log["brake_angle_cmd_rad"][np.nonzero((loop.log["locked"] < 0.5) & (loop.log["t"] > 0))[0][0]]
    print(f"first plan {before:.2f} s before the unlock; first unlocked command {np.degrees(first):.1f} deg; "
          f"miss {loop.error_m:+.2f} m")
    assert before >= 1.0
    assert first == pytest.approx(roro1_ab.brake_angle_max_rad, abs=1e-9)
    assert abs(loop.error_m) < 3.0


@needs_cc
def test_a_typical_flight_has_its_first_plan_well_before_the_unlock(roro1_ab, samples):
    """Reference: the rule (the first plan kept by its check after three iterations, each QP at
    most ``qp_seed_step_iter`` iterations a step) and the 6-DoF truth's apogee. On a flight inside
    the reachable band the C flight computer's first plan is made at least 0.6 s before the
    unlock (measured 1.10 s; 0.65 s with twelve iterations at 8 QP iterations a step, 0.40 s on
    most of 40 flights) and the flight ends within 3 m of the target (measured 0.7 m)."""
    from apogee_ctl.fc_export.loop import fly_loop
    loop = fly_loop(roro1_ab, samples[TYPICAL_RUN], TARGET, 20.0, seed=[0, TYPICAL_RUN])
    before = _before_unlock_s(loop.log)
    print(f"first plan {before:.2f} s before the unlock; miss {loop.error_m:+.2f} m")
    assert before >= 0.6
    assert abs(loop.error_m) < 3.0



@needs_cc
def test_a_first_plan_whose_checks_keep_failing_ends_within_its_steps_as_python(roro1_ab, monkeypatch):
    """Reference: the Python flight computer for the C one, IPOPT refused in Python (the C has
    none), and the rule's count. A target at the edge of the band (3600 m, one of
    tests/bench_fc_steps.py's flights, seed 11: its plan's last nodes near a shut plate move
    slowly, so its checks fail on the target) stops after ``SEED_ITERATIONS`` iterations and failed
    checks together, failed checks among them; the brakes then shut and the C commands the same
    angles to 1e-9 rad, its first plan's steps over before the unlock (measured 1.20 s)."""
    from apogee_ctl.control.mpc import SEED_ITERATIONS
    from apogee_ctl.fc_export.loop import fly_loop
    target, p = 3600.0, dispersed_samples(roro1_ab, 8, 11)[2]
    monkeypatch.setattr(Nmpc, "_seed_ipopt", lambda self, *a: False)
    s = MpcSettings(time_budget_s=10.0)
    ctrl = make_controller("mpc", roro1_ab, target, mpc_settings=s)
    ref = fly(roro1_ab, p, ctrl, target, 20.0, seed=[11, 2])
    nm = ctrl.nmpc
    print(f"{nm._seed_k} iterations and {nm._seed_failed} failed checks; fallbacks {nm.fallbacks}")
    assert nm._seed_failed > 0 and nm._seed_k + nm._seed_failed == SEED_ITERATIONS and not nm._seed_kept
    loop = fly_loop(roro1_ab, p, target, 20.0, seed=[11, 2], mpc_settings=s)
    assert np.max(np.abs(loop.log["brake_angle_cmd_rad"] - ref.log["brake_angle_cmd_rad"])) < 1e-9
    before = _before_unlock_s(loop.log)
    print(f"the first plan's steps over {before:.2f} s before the unlock")
    assert before > 0.0
