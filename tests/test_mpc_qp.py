"""The real-time iteration's QP: its warm start, its iteration caps and a QP spread over steps.

Truth is the full 6-DoF simulator flown with a dispersed flight's parameters (the flight
computer never sees them), the NMPC (:class:`apogee_ctl.control.mpc.Nmpc`) in Python.
"""
from __future__ import annotations

import math

import casadi as ca
import numpy as np
import pytest

from apogee_ctl.control.mpc import MpcSettings, Nmpc, shift_multipliers
from apogee_ctl.control.qp import iteration_operations, qp_constraint_sparsity
from apogee_ctl.flight import dispersed_samples, fly, make_controller

TARGET = 3048.0
RUN = 1                       #: a dispersed flight of seed 3 well inside the reachable band
#: no time budget: a loaded test machine must not make a step fall back
SETTINGS = MpcSettings(time_budget_s=10.0)


@pytest.fixture(scope="module")
def sample(roro1_ab):
    return dispersed_samples(roro1_ab, 8, 3)[RUN]


def _fly(model, p, settings):
    ctrl = make_controller("mpc", model, TARGET, mpc_settings=settings)
    return fly(model, p, ctrl, TARGET, 20.0, seed=[3, RUN]), ctrl.nmpc


def test_shift_multipliers_takes_the_nearest_old_node():
    """Reference: hand-worked grids. Old nodes at 0, 1, 2, 3, 4 s (N = 4); new nodes at
    0.6 + 0.6 k s: the nearest old nodes of new nodes 1..4 (1.2, 1.8, 2.4, 3.0 s) are 1, 2, 2, 3;
    each node's bound and rate row go with it; T's bound and the apogee's rows (first and last,
    here a hard terminal) keep their own."""
    lam_x = np.array([10.0, 20.0, 30.0, 40.0, -5.0])
    lam_a = np.r_[7.0, 1.0, -2.0, 3.0, -4.0, 9.0]
    lx, la = shift_multipliers(np.linspace(0, 4, 5), 0.6 + np.linspace(0, 2.4, 5), lam_x, lam_a)
    np.testing.assert_array_equal(lx, [10.0, 20.0, 20.0, 30.0, -5.0])
    np.testing.assert_array_equal(la, [7.0, 1.0, -2.0, -2.0, 3.0, 9.0])


@pytest.mark.slow  # the warm start is off by default
def test_warm_started_qp_takes_fewer_iterations_for_the_same_commands(roro1_ab, sample):
    """Reference: the QP is strictly convex (a Gauss-Newton Hessian with a ridge), so its
    minimiser does not depend on the active set it starts from: the cold QPs' flight is the
    truth of the warm-started one's commands (to 1e-6 rad, qrqp's tolerances 1e-8 carried
    through a closed loop) and apogee (1 mm). The warm start must save QP iterations over the
    flight (measured 1.13 against 1.23 a QP over 4 flights, max 8 against 10)."""
    cold, n_cold = _fly(roro1_ab, sample, SETTINGS)
    warm, n_warm = _fly(roro1_ab, sample, MpcSettings(time_budget_s=10.0, qp_warm_start=True))
    assert len(n_warm.qp_iters) == len(n_cold.qp_iters) > 100
    print(f"QP iterations: cold {sum(n_cold.qp_iters)} (max {max(n_cold.qp_iters)}), "
          f"warm {sum(n_warm.qp_iters)} (max {max(n_warm.qp_iters)})")
    assert sum(n_warm.qp_iters) < sum(n_cold.qp_iters)
    assert n_warm.fallbacks == n_cold.fallbacks == 0
    assert np.max(np.abs(warm.log["brake_angle_cmd_rad"] - cold.log["brake_angle_cmd_rad"])) < 1e-6
    assert abs(warm.apogee_agl_m - cold.apogee_agl_m) < 1e-3


def test_a_qp_at_its_cap_falls_back_to_the_last_plan_shifted(roro1_ab, sample, monkeypatch):
    """Reference: the fallback rule. With the cap at 2 iterations the QPs that need more stop
    there; each such step commands the last feasible plan at the next period
    (``plan_next_node(t + dt)``) and leaves that plan as it was, is counted in ``qp_capped`` and
    ``fallbacks``, and the next QP starts cold; the commands stay within the brakes' travel and
    the flight still ends within 10 m of the target (the true 6-DoF apogee)."""
    ctrl = make_controller("mpc", roro1_ab, TARGET, mpc_settings=MpcSettings(time_budget_s=10.0, qp_max_iter=2))
    nm = ctrl.nmpc
    seen = []
    step = Nmpc._plan_step

    def recorded(self, t, xr, theta, pcorr, dt):
        plan, want = self.plan, (self.plan_next_node(t + dt) if self.plan is not None else None)
        st = step(self, t, xr, theta, pcorr, dt)
        seen.append((st, plan, self.plan, want, self._lam))
        return st
    monkeypatch.setattr(Nmpc, "_plan_step", recorded)
    fl = fly(roro1_ab, sample, ctrl, TARGET, 20.0, seed=[3, RUN])
    capped = [s for s in seen if s[0].status.startswith("QP at its iteration cap")]
    assert len(capped) == nm.qp_capped == nm.fallbacks > 5
    for st, before, after, want, lam in capped:
        assert st.fell_back and after is before and st.brake_angle_cmd_rad == want and lam is None
    cmd = fl.log["brake_angle_cmd_rad"]
    assert np.all((cmd >= 0) & (cmd <= roro1_ab.brake_angle_max_rad))
    print(f"{nm.qp_capped} QPs capped of {len(nm.qp_iters)}; miss {fl.error_m:.2f} m")
    assert math.isfinite(fl.apogee_agl_m) and abs(fl.error_m) < 10.0


@pytest.mark.slow  # the warm start is off by default
def test_a_warm_started_plan_at_the_travel_still_skips_the_qp(roro1_ab, sample):
    """Reference: the truth's apogee with the brakes fully open from burnout
    (``full_brake_schedule`` flown by the 6-DoF simulator) is above a 2000 m target, so it is out of
    reach: once a QP has put every node at the brakes' travel the plan sits exactly there (a node
    at its active bound is the bound, not a rounding under it) and every later step skips the QP
    (status ``saturated``), as the cold-started controller's did: at most the first plan's
    iterations and one QP on the control path."""
    from apogee_ctl.flight.baselines import full_brake_schedule
    from apogee_ctl.model.simulate import simulate
    full, _ = full_brake_schedule(roro1_ab, sample)
    assert simulate(roro1_ab, p=sample, brake=full).apogee_agl_m > 2000.0
    ctrl = make_controller("mpc", roro1_ab, 2000.0, mpc_settings=MpcSettings(time_budget_s=10.0, qp_warm_start=True))
    statuses = []
    step = ctrl.nmpc._plan_step

    def kept(*a, **k):
        st = step(*a, **k)
        statuses.append(st.status)
        return st
    ctrl.nmpc._plan_step = kept
    fly(roro1_ab, sample, ctrl, 2000.0, 20.0, seed=[3, RUN])
    control = [s for s in statuses if s not in ("seeding", "seeded", "hold")]
    assert len(control) > 100 and control.count("ok") <= 1 and set(control) <= {"ok", "saturated"}
    assert np.all(ctrl.nmpc.plan[2][1:] == roro1_ab.brake_angle_max_rad)


@pytest.mark.parametrize("bad", [0, -3, 2.5, True])
def test_a_qp_cap_that_is_not_a_whole_positive_count_is_refused(bad):
    """Reference: the cap's meaning (at least one QP iteration a step); a bad value is refused
    with the field named, never clamped."""
    with pytest.raises(ValueError, match="qp_max_iter"):
        MpcSettings(qp_max_iter=bad)


def test_a_qp_spread_over_steps_reaches_the_minimiser_of_the_same_qp_solved_at_once(roro1_ab, sample):
    """Reference: the QP is strictly convex (a Gauss-Newton Hessian with a ridge), so its minimiser
    is unique: a QP stopped at a step's cap (2 iterations here) and gone on with over the next
    steps from its iterate and multipliers must end where the same QP (the same inputs) solved
    in one call with no step cap ends, to 1e-9 rad and 1e-9 s (qrqp's tolerances 1e-8 on a
    well-scaled problem). Each held step is a fallback (the last plan commanded) and no call
    takes more than 2 iterations; the flight still ends within 10 m of the target (the true
    6-DoF apogee)."""
    ctrl = make_controller("mpc", roro1_ab, TARGET, mpc_settings=MpcSettings(time_budget_s=10.0, qp_step_iter=2))
    nm = ctrl.nmpc
    whole = Nmpc(roro1_ab, TARGET, MpcSettings(time_budget_s=10.0, qp_step_iter=40, qp_max_iter=40, qp_seed_step_iter=40))
    done = []
    gn = Nmpc._gauss_newton

    def recorded(self, pv, th, T, resume=None, t=None):
        out = gn(self, pv, th, T, resume, t)
        if self is nm and resume is not None and out[0] is not None:
            done.append((out[0], gn(whole, pv, th, T, None, resume["t"])[0], resume["calls"]))
        return out
    mp = pytest.MonkeyPatch()
    mp.setattr(Nmpc, "_gauss_newton", recorded)
    try:
        fl = fly(roro1_ab, sample, ctrl, TARGET, 20.0, seed=[3, RUN])
    finally:
        mp.undo()
    assert len(done) > 5 and max(nm.qp_iters) <= 2 and nm.fallbacks == nm.qp_resumed + nm.qp_capped
    for (th, T, _), (th_ref, T_ref, _), _ in done:
        assert np.max(np.abs(th - th_ref)) < 1e-9 and abs(T - T_ref) < 1e-9
    print(f"{len(done)} QPs spread over up to {1 + max(c for *_, c in done)} steps; {nm.qp_resumed} steps held; "
          f"miss {fl.error_m:.2f} m")
    assert abs(fl.error_m) < 10.0


def test_the_worst_step_counts_at_most_twice_the_operations_of_a_step_without_a_qp(roro1_ab, monkeypatch):
    """Reference: operation counts, the same on any host (not timings): CasADi's instructions of
    the expanded functions a planning step computes (the coast filter's predict and update, the
    roll-out with its Jacobian; a step of a target out of reach, which skips the QP, computes
    nothing else: the cheapest planning step), the residuals with their Jacobian, and one ``qrqp``
    iteration as the operations of its KKT matrix's sparse QR and solves
    (control.qp.iteration_operations). The worst step is all of these and the step's cap of QP
    iterations: at most twice the cheapest planning step (measured 1.86x: 34.3k + 199.6k + 0.6k +
    8 x 25.2k against 34.3k + 199.6k). Before, with a QP's whole cap of 20 in one step and a row
    for each side of each rate limit (33 rows: 146k operations an iteration), it counted 13.5x.
    A step of the first plan (locked: the air filter's predict and update besides) takes at most
    ``qp_seed_step_iter`` = 2 iterations: it counts less than the worst step (1.22x).
    What the count leaves out is ``qrqp``'s bookkeeping (its residuals, line search and active-set
    checks each iteration, its set-up each solve): timed (tests/bench_fc_steps.py) a C iteration
    costs about 1.5x its count's share and a solve about 0.06 ms more, so a first plan's step at 8
    iterations against a step without a QP timed 2.6x, not the 1.86x it counts."""
    from apogee_ctl.control.estimator import EkfSettings, ekf_functions
    from apogee_ctl.control.mpc import _plan_functions, _roll_function
    from apogee_ctl.control.air import AirSettings
    from apogee_ctl.fc_export.functions import air_conversion_functions, ekf_predict_function, ekf_update_function
    from apogee_ctl.model.dynamics import FlightModel
    s = MpcSettings()
    monkeypatch.setenv("APOGEE_CTL_NO_COMPILE", "1")
    sym = FlightModel.from_config(roro1_ab.cfg)          # a fresh model: its functions symbolic
    ekf = ekf_functions(sym)
    filt = (ekf_predict_function(ekf["predict"], EkfSettings(), sym).expand().n_instructions()
            + ekf_update_function(ekf["measure"], EkfSettings()).expand().n_instructions())
    roll = _roll_function(sym, s.n_intervals, s.substeps)[0].expand().n_instructions()
    res = _plan_functions(sym, s.n_intervals, s.substeps, s.problem(sym))["residuals"].n_instructions()
    it = iteration_operations(qp_constraint_sparsity(s.n_intervals, False))
    air = sum(f.expand().n_instructions() for f in air_conversion_functions(sym, AirSettings(), EkfSettings(), TARGET)
              if f.name() in ("apc_air_predict", "apc_air_update"))
    least, worst = filt + roll, filt + roll + res + s.qp_step_cap() * it
    seed = filt + air + roll + res + s.qp_step_cap(seeding=True) * it
    print(f"filter {filt}, roll-out with its Jacobian {roll}, residuals {res}, a QP iteration {it} operations: "
          f"worst step {worst / least:.2f}x a step without a QP; a step of the first plan (air filter {air}) "
          f"{seed / least:.2f}x")
    assert worst <= 2 * least
    assert seed < worst
    # the old rows (each side of each rate limit a row, with the time to apogee's step) and cap
    N = s.n_intervals
    rate = np.hstack([np.eye(N) - np.eye(N, k=-1), np.ones((N, 1))]) != 0
    old = ca.sparsify(ca.DM(np.vstack([np.ones((1, N + 1), bool), rate, rate]).astype(float))).sparsity()
    assert filt + roll + res + 20 * iteration_operations(old) > 10 * least
