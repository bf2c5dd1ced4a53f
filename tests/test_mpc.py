"""Closed-loop NMPC: EKF Jacobians, dispersed flights, faults, fallback counting, CLI.

Truth everywhere is the full 6-DoF simulator (``simulate``) flown with the flight's dispersed
parameters, which the flight computer never sees.
"""
from __future__ import annotations

import json
import math

import casadi as ca
import numpy as np
import pytest

from apogee_ctl.flight import Faults, StudyOptions, dispersed_samples, fly, make_controller, run_study
from apogee_ctl.control.estimator import NX, ekf_functions
from apogee_ctl.control.mpc import CORRECTED_PARAMS, MpcSettings
from apogee_ctl.model.reduced import PlanarCoast

TARGET = 3048.0
#: dispersed flights of seed 3 (the rocket file's spreads) whose target is well inside the reachable band
RUNS = (1, 2, 5)


@pytest.fixture(scope="module")
def samples(roro1_ab):
    return dispersed_samples(roro1_ab, 8, 3)


def _fly(model, p, name="mpc", faults=Faults(), settings=MpcSettings(), seed=(3, 0)):
    ctrl = make_controller(name, model, TARGET, mpc_settings=settings)
    return fly(model, p, ctrl, TARGET, 20.0, faults=faults, seed=list(seed)), ctrl


@pytest.mark.parametrize("accel, w", [(0.0, 0.0), (-20.0, 1.0)])
def test_ekf_jacobians_are_casadi_jacobians(roro1_ab, accel, w):
    """Reference: ``ca.jacobian`` of an RK4 step and of the measurements built here, independently,
    from ``PlanarCoast.from_model(model).f`` and ``model.y``: the model's acceleration (``w = 0``),
    or with its axial specific force replaced by the accelerometer's less the bias, along the
    flight direction (``w = 1``); tolerance 1e-9 relative, 1e-10 absolute (same expressions up to the
    code's 1e-6 m^2/s^2 speed floor, rounding otherwise). A
    central difference agrees to 1e-4 only, which is what finite differences would have given."""
    m = roro1_ab
    fns = ekf_functions(m)
    pc = PlanarCoast.from_model(m)
    x = ca.SX.sym("x", NX)
    th, dt = 0.4, 0.05
    p = ca.SX(m.p_default)
    for j, n in enumerate(CORRECTED_PARAMS):
        p[m.param_names.index(n)] = x[4 + j]

    def axial(xx):
        return m.y(m.motor.burn_time_s + 1.0, pc.embed(xx[0:3], p), ca.vertcat(th, 0), p)[m.out_index("accel_axial")]

    def rhs(xx):
        v = pc.f(xx[0:3], ca.vertcat(th, 0), p)
        e = xx[1:3] / ca.norm_2(xx[1:3])
        v = v + ca.vertcat(0, w * (accel - xx[6] - axial(xx)) * e)
        return ca.vertcat(v, (xx[0] - xx[3]) / xx[7], 0, 0, 0, 0, 0, 0)

    k1 = rhs(x)
    k2 = rhs(x + dt / 2 * k1)
    k3 = rhs(x + dt / 2 * k2)
    k4 = rhs(x + dt * k3)
    xn = x + dt / 6 * (k1 + 2 * k2 + 2 * k3 + k4)
    F_ref = ca.Function("F", [x], [ca.jacobian(xn, x)])
    yv = ca.vertcat(x[3] + x[8] * (x[1] ** 2 + x[2] ** 2) / (2 * 9.80665) + x[9] * th, axial(x) + x[6], ca.atan2(x[2], x[1]))
    H_ref = ca.Function("H", [x], [ca.jacobian(yv, x)])
    x0 = np.array([1500.0, 30.0, 200.0, 1495.0, 0.95, 1.05, 0.02, 0.08, 0.003, 5.0])
    F = np.array(fns["predict"](x0, th, dt, accel, w)[1])
    H = np.array(fns["measure"](x0, th)[1])
    np.testing.assert_allclose(F, np.array(F_ref(x0)), rtol=1e-9, atol=1e-10)
    np.testing.assert_allclose(H, np.array(H_ref(x0)), rtol=1e-9, atol=1e-12)
    def step(xx):
        return np.array(fns["predict"](xx, th, dt, accel, w)[0]).ravel()
    fd = np.column_stack([(step(x0 + h * e) - step(x0 - h * e)) / (2 * h)
                          for e, h in zip(np.eye(NX), 1e-4 * np.maximum(np.abs(x0), 1.0))])
    np.testing.assert_allclose(F, fd, rtol=1e-4, atol=1e-6)


def test_dispersed_flights_land_within_a_few_metres(roro1_ab, samples):
    """Reference: the true 6-DoF apogee of each dispersed flight flown with the NMPC + EKF in the
    loop (baro sigma 1 m, accel sigma 0.3 m/s^2, 20 Hz); tolerance 5 m (the study's p95 goal)."""
    errs, fbs = [], []
    for i in RUNS:
        fl, ctrl = _fly(roro1_ab, samples[i], seed=(3, i))
        errs.append(fl.error_m)
        fbs.append(fl.fallbacks)        # over-budget steps depend on the machine's load: reported only
    print("NMPC apogee errors [m]:", np.round(errs, 2), "fallbacks:", fbs)
    assert np.all(np.abs(errs) < 5.0), errs


@pytest.mark.parametrize("fault", ["dropout", "spikes", "stuck"])
def test_faults_do_not_crash(roro1_ab, samples, fault):
    """Reference: the flight reaches apogee with a finite error under each fault, and reports it.
    10 % NaN dropouts and 5 % baro spikes of 50-200 m (rejected by the EKF's 5-sigma gate):
    within 10 m of the target. A brake jammed at its position 6 s after ignition (the flight
    computer is not told): only a finite error is required; a lower bound on it is not
    asserted since the jam can land near the target by luck."""
    faults = {"dropout": Faults(dropout_prob=0.1), "spikes": Faults(spike_prob=0.05, spike_m=200.0),
              "stuck": Faults(stuck_at_s=6.0)}[fault]
    fl, ctrl = _fly(roro1_ab, samples[RUNS[0]], faults=faults, seed=(3, RUNS[0]))
    print(f"{fault}: apogee error {fl.error_m:+.2f} m, fallbacks {fl.fallbacks}")
    assert math.isfinite(fl.error_m)
    if fault == "spikes":
        assert np.nanmax(np.abs(fl.log["baro"] - fl.log["z"])) > 40.0      # spikes were injected
    if fault != "stuck":
        assert abs(fl.error_m) < 10.0
    else:
        th = fl.log["brake_angle_rad"][fl.log["t"] >= 6.0]
        assert np.ptp(th) == 0.0                                            # the brake did jam


def test_fallback_counting_with_zero_budget(roro1_ab, samples):
    """Reference: with a time budget of 0 s every real-time iteration overruns, so each re-plan
    falls back to the last feasible (first) plan and is counted: fallbacks == solves."""
    fl, ctrl = _fly(roro1_ab, samples[RUNS[0]], settings=MpcSettings(time_budget_s=0.0), seed=(3, RUNS[0]))
    n = len(ctrl.nmpc.solve_ms)
    assert n > 50
    assert fl.fallbacks == n
    assert math.isfinite(fl.apogee_agl_m)


@pytest.mark.slow   # (the mpc command's errors and its run: tests/test_hostile.py)
def test_cli_json_keys(tmp_path):
    """Reference: the documented JSON keys; a bad --rate is a one-line error, exit 2."""
    from apogee_ctl.cli import main
    from pathlib import Path
    model = str(Path(__file__).resolve().parents[1] / "models" / "roro1_airbrakes.toml")
    out = tmp_path / "mpc.json"
    assert main(["mpc", model, "--runs", "1", "--seed", "0", "--workers", "1", "--controllers", "mpc,pid",
                 "--json", str(out)]) == 0
    d = json.loads(out.read_text())
    for k in ("runs", "reachable", "mean_abs_error_m", "p95_abs_error_m", "max_abs_error_m", "step_ms_median",
              "step_ms_max", "fallbacks", "baselines"):
        assert k in d
    assert set(d["baselines"]) >= {"pid", "no_brakes"}
    assert d["reachable"] == 1 and d["max_abs_error_m"] < 5.0
    assert main(["mpc", model, "--rate", "30"]) == 2


def test_a_diverging_truth_is_a_failed_flight_not_a_crash(roro1_ab):
    """Reference: the open-loop simulator on the same parameters. Draw 87 of 500 (seed 0, the
    rocket file's spreads: CP 13 % forward, 6.6 m/s wind) diverges in the boost and ``simulate``
    stops with SolverError "the state became non-finite". Closed loop, the flight is recorded
    as failed and the study goes on: the sensors sample the last finite (but runaway) state and
    their reading must not raise; the truth stops at the state no rocket reaches ("diverged
    numerically", with the tumble named) or at the NaN, whichever it meets first."""
    from apogee_ctl.errors import SolverError
    from apogee_ctl.flight.baselines import nominal_baselines
    from apogee_ctl.flight.study import fly_one
    from apogee_ctl.model.simulate import simulate
    p = dispersed_samples(roro1_ab, 500, 0)[87]
    with pytest.raises(SolverError, match="non-finite"):
        simulate(roro1_ab, p=p)
    baselines, _ = nominal_baselines(roro1_ab, TARGET, StudyOptions().actuator, [])
    row = fly_one(roro1_ab, StudyOptions(controllers=("pid",)), baselines, 0, 87, p)
    assert math.isnan(row["pid"]["apogee_m"])
    assert "non-finite" in row["pid"]["error"] or "diverged numerically" in row["pid"]["error"]


@pytest.mark.slow
def test_benchmark_500_flights():
    """Benchmark (slow, prints; the figures go into the report): 500 dispersed flights of the
    rocket file's spreads at 20 Hz, every controller and baseline."""
    from pathlib import Path
    path = str(Path(__file__).resolve().parents[1] / "models" / "roro1_airbrakes.toml")
    res = run_study(path, 500, 0, StudyOptions())
    print(json.dumps(res.to_dict(), indent=2))


@pytest.mark.slow
def test_benchmark_step_times_and_50hz_flight(roro1_ab):
    """Benchmark (slow, prints): NMPC step times of single flights at 20 Hz, and one 50 Hz
    closed-loop flight's wall time against an open-loop flight in the same process."""
    import time
    from apogee_ctl.model.simulate import simulate
    P = dispersed_samples(roro1_ab, 8, 3)
    fly(roro1_ab, P[1], make_controller("mpc", roro1_ab, TARGET), TARGET, 20.0)      # warm caches
    steps = []
    for i in RUNS:
        fl = fly(roro1_ab, P[i], make_controller("mpc", roro1_ab, TARGET), TARGET, 20.0, seed=[3, i])
        steps.append(fl.step_ms)
    steps = np.concatenate(steps)
    t0 = time.perf_counter()
    simulate(roro1_ab, p=P[1])
    t_open = time.perf_counter() - t0
    fl = fly(roro1_ab, P[1], make_controller("mpc", roro1_ab, TARGET), TARGET, 50.0, seed=[3, 1])
    print(f"NMPC step at 20 Hz: median {np.median(steps):.2f} ms, max {steps.max():.2f} ms over {steps.size} steps")
    print(f"50 Hz closed-loop flight: {fl.wall_s:.2f} s wall = {fl.wall_s / t_open:.1f} x one open-loop flight "
          f"({t_open * 1e3:.0f} ms); error {fl.error_m:+.2f} m, fallbacks {fl.fallbacks}")


def test_planning_interval_is_the_brake_interval_at_the_corrected_parameters(roro1_ab):
    """Reference: :func:`~apogee_ctl.control.brakeproblem.brake_interval` (the generic interval,
    every parameter an input) at :func:`~apogee_ctl.model.reduced.corrected_params`; the MPC's
    interval folds the nominal parameters in as constants. Tolerance 1e-12 relative on 30 random
    coast states, angles, steps and corrections (the same expression less its neutral terms: only
    rounding may differ). It must also be smaller: fewer operations and no ``pow`` left."""
    from apogee_ctl.control.brakeproblem import brake_interval
    from apogee_ctl.control.mpc import _planning_interval
    from apogee_ctl.model.reduced import corrected_params
    ns = MpcSettings().substeps
    generic, folded = brake_interval(roro1_ab, ns), _planning_interval(roro1_ab, ns)
    rng = np.random.default_rng(4)
    for _ in range(30):
        x = [rng.uniform(300, 2500), rng.uniform(2, 40), rng.uniform(20, 250)]
        a0, a1, h = rng.uniform(0, 0.7), rng.uniform(0, 0.7), rng.uniform(0.1, 1.5)
        pc = rng.uniform(0.8, 1.2, len(CORRECTED_PARAMS))
        ref = np.asarray(generic(x, a0, a1, h, ca.evalf(corrected_params(roro1_ab, pc)))).ravel()
        got = np.asarray(folded(x, a0, a1, h, pc)).ravel()
        np.testing.assert_allclose(got, ref, rtol=1e-12, atol=1e-9)

    def count(f, op=None):
        return sum(1 for k in range(f.n_instructions()) if op is None or f.instruction_id(k) == op)
    assert count(folded) < 0.8 * count(generic)
    assert count(folded, ca.OP_POW) == 0 < count(generic, ca.OP_POW)
