"""The flight computer as generated C, in the loop.

Reference: the Python flight computer (:class:`apogee_ctl.flight.FlightComputer` with the
NMPC), flown on the same dispersed RORO1 flight with the same sensor noise and injected faults
(baro dropouts and spikes). The C library must be the same flight computer, not a new one: the
float64 build commands the same brake angles to 1e-9 rad and the flight reaches the same apogee
to 1 mm; the float32 build (a Cortex-M4F's arithmetic) reaches it within 0.5 m. This is
consistency with our own controller by design; the controller's correctness against the truth is
tested in test_mpc.py. The generated folder must build with ``make`` and a bare C compiler, and
hold no heap allocation.
"""
from __future__ import annotations

import shutil
import subprocess
from dataclasses import replace

import numpy as np
import pytest
from conftest import MODELS

from apogee_ctl.cli import main
from apogee_ctl.flight import Faults, dispersed_samples, fly, make_controller
from apogee_ctl.fc_export.loop import fly_loop
from apogee_ctl.fc_export.sil import fly_c, library_path
from apogee_ctl.control.mpc import MpcSettings

TARGET = 3048.0
RUN = 1                       #: a dispersed flight of seed 3 well inside the reachable band
FAULTS = Faults(dropout_prob=0.05, spike_prob=0.02)
#: no time budget: a loaded test machine must not make the Python reference fall back
SETTINGS = MpcSettings(time_budget_s=10.0)

needs_cc = pytest.mark.skipif(shutil.which("make") is None or shutil.which("cc") is None, reason="needs make and cc")


@pytest.fixture(scope="module")
def flight(roro1_ab):
    p = dispersed_samples(roro1_ab, 8, 3)[RUN]
    ctrl = make_controller("mpc", roro1_ab, TARGET, mpc_settings=SETTINGS)
    ref = fly(roro1_ab, p, ctrl, TARGET, 20.0, faults=FAULTS, seed=[3, RUN])
    return p, ref


@needs_cc
def test_c_flight_computer_in_the_loop_equals_python(roro1_ab, flight):
    p, ref = flight
    sil = fly_c(roro1_ab, p, TARGET, 20.0, faults=FAULTS, seed=[3, RUN], mpc_settings=SETTINGS).flight
    cmd_py, cmd_c = ref.log["brake_angle_cmd_rad"], sil.log["brake_angle_cmd_rad"]
    assert len(cmd_c) == len(cmd_py)
    assert np.max(np.abs(cmd_c - cmd_py)) < 1e-9
    assert np.max(cmd_py) > 0.1                      # the brakes did move
    assert abs(sil.apogee_agl_m - ref.apogee_agl_m) < 1e-3
    assert np.nanmax(np.abs(sil.log["z_est"] - ref.log["z_est"])) < 1e-6
    # the ignition dated on the thrust's rise and the boost through the baro's gaps alike
    assert np.nanmax(np.abs(sil.log["vz_est"] - ref.log["vz_est"])) < 1e-6
    # the whole loop in C (truth, sensors, servo too) flies the same flight
    loop = fly_loop(roro1_ab, p, TARGET, 20.0, faults=FAULTS, seed=[3, RUN], mpc_settings=SETTINGS)
    assert np.array_equal(loop.log["t"], ref.log["t"])
    assert np.max(np.abs(loop.log["brake_angle_cmd_rad"] - cmd_py)) < 1e-9
    assert abs(loop.apogee_agl_m - ref.apogee_agl_m) < 1e-3


@pytest.mark.slow  # a C build of its own for settings off by default (the per-step cap is checked by the spread test)
@needs_cc
def test_c_qp_cap_and_warm_start_equal_python(roro1_ab, flight):
    """Reference: the Python flight computer with its QP capped at 3 iterations (control.mpc:
    a QP stopped there falls back to the last plan, counted, the next QP cold) and warm-started
    from the last QP's shifted multipliers. Which QPs reach the cap depends on the active set each
    starts from (measured: 10 capped warm, 14 cold), so the C flight computer
    commanding the same angles to 1e-9 rad with the same fallbacks has the same cap, fallback and
    warm start; cold-started (the default) too. The step times are printed (thread CPU time), not asserted."""
    p, _ = flight
    capped = MpcSettings(time_budget_s=10.0, qp_max_iter=3, qp_warm_start=True)
    fl = {}
    for warm in (True, False):
        ctrl = make_controller("mpc", roro1_ab, TARGET, mpc_settings=replace(capped, qp_warm_start=warm))
        fl[warm] = fly(roro1_ab, p, ctrl, TARGET, 20.0, faults=FAULTS, seed=[3, RUN]), ctrl.nmpc.qp_capped
    (ref, n_capped), (cold, n_cold) = fl[True], fl[False]
    assert ref.fallbacks == n_capped > 5 and n_cold != n_capped
    assert np.max(np.abs(cold.log["brake_angle_cmd_rad"] - ref.log["brake_angle_cmd_rad"])) > 1e-6
    loop = fly_loop(roro1_ab, p, TARGET, 20.0, faults=FAULTS, seed=[3, RUN], mpc_settings=capped)
    assert loop.fallbacks == ref.fallbacks
    assert np.max(np.abs(loop.log["brake_angle_cmd_rad"] - ref.log["brake_angle_cmd_rad"])) < 1e-9
    # and cold-started (the default), the cap's fallback alone
    loop_cold = fly_loop(roro1_ab, p, TARGET, 20.0, faults=FAULTS, seed=[3, RUN],
                         mpc_settings=replace(capped, qp_warm_start=False))
    assert loop_cold.fallbacks == cold.fallbacks == n_cold
    assert np.max(np.abs(loop_cold.log["brake_angle_cmd_rad"] - cold.log["brake_angle_cmd_rad"])) < 1e-9
    print(f"QP capped at 3: {n_capped} fallbacks warm ({n_cold} cold); C step median "
          f"{np.median(loop.step_ms):.3f} ms, max {loop.step_ms.max():.3f} ms")


@needs_cc
def test_c_spreads_a_qp_over_steps_as_python(roro1_ab, flight):
    """Reference: the Python flight computer with at most 2 QP iterations a step (control.mpc: a
    QP that needs more holds the plan for the step, counted as a fallback, and the next step goes
    on with the same QP from its iterate and multipliers). The C flight computer commanding the
    same angles to 1e-9 rad with the same fallbacks spreads the same QPs over the same steps
    (the iterate and the multipliers of a stopped QP reach its state)."""
    p, _ = flight
    spread = MpcSettings(time_budget_s=10.0, qp_step_iter=2)
    ctrl = make_controller("mpc", roro1_ab, TARGET, mpc_settings=spread)
    ref = fly(roro1_ab, p, ctrl, TARGET, 20.0, faults=FAULTS, seed=[3, RUN])
    nm = ctrl.nmpc
    assert nm.qp_resumed > 5 and ref.fallbacks == nm.qp_resumed + nm.qp_capped and max(nm.qp_iters) <= 2
    loop = fly_loop(roro1_ab, p, TARGET, 20.0, faults=FAULTS, seed=[3, RUN], mpc_settings=spread)
    assert loop.fallbacks == ref.fallbacks
    assert np.max(np.abs(loop.log["brake_angle_cmd_rad"] - ref.log["brake_angle_cmd_rad"])) < 1e-9
    print(f"at most 2 QP iterations a step: {nm.qp_resumed} steps held for a QP gone on, {nm.qp_capped} at the cap")


@pytest.mark.slow  # a C build of its own for settings off by default (the per-step cap is checked by the spread test)
@needs_cc
def test_c_spreads_the_first_plans_qps_over_locked_steps_as_python(roro1_ab, flight):
    """Reference: the Python flight computer with at most 1 QP iteration a step of the first
    plan (``MpcSettings.qp_seed_step_iter``; made while the brakes are locked out, each QP that
    needs more gone on with the next step). The C flight computer spreads the same QPs over the
    same steps: the same commands to 1e-9 rad and the same fallbacks."""
    p, _ = flight
    spread = MpcSettings(time_budget_s=10.0, qp_seed_step_iter=1)
    ctrl = make_controller("mpc", roro1_ab, TARGET, mpc_settings=spread)
    ref = fly(roro1_ab, p, ctrl, TARGET, 20.0, faults=FAULTS, seed=[3, RUN])
    nm = ctrl.nmpc
    assert nm.qp_resumed >= 1             # (measured: 1; the first plan's QPs are mostly 1 iteration)
    loop = fly_loop(roro1_ab, p, TARGET, 20.0, faults=FAULTS, seed=[3, RUN], mpc_settings=spread)
    assert loop.fallbacks == ref.fallbacks
    assert np.max(np.abs(loop.log["brake_angle_cmd_rad"] - ref.log["brake_angle_cmd_rad"])) < 1e-9
    print(f"at most 1 QP iteration a step of the first plan: {nm.qp_resumed} steps held for a QP gone on")


@needs_cc
@pytest.mark.slow   # (the float32 flight below and the float64 caps above in the default run)
def test_float32_c_holds_the_same_qp_iteration_caps_as_float64(roro1_ab, flight):
    """Reference: the float64 C flight computer at most 2 QP iterations a step (itself equal to
    the Python one, the test above). The float32 build must cap its QP the same (the cap is the
    controller's, not the solver's own): it holds the plan for a QP gone on with the next step
    on as many steps, within 15 % or 2 steps (float32's tolerances 1e-3 against 1e-8 may move a
    QP's count by an iteration, and each such QP holds one step fewer or more: 13 against 11
    measured). A float32 QP that ran to its own 200 iterations would hold none."""
    p, _ = flight
    spread = MpcSettings(time_budget_s=10.0, qp_step_iter=2)
    f64 = fly_loop(roro1_ab, p, TARGET, 20.0, faults=FAULTS, seed=[3, RUN], mpc_settings=spread)
    f32 = fly_loop(roro1_ab, p, TARGET, 20.0, faults=FAULTS, seed=[3, RUN], mpc_settings=spread, precision="float32")
    print(f"at most 2 QP iterations a step: fallbacks float64 {f64.fallbacks}, float32 {f32.fallbacks}")
    assert f64.fallbacks > 5
    assert abs(f32.fallbacks - f64.fallbacks) <= max(2, 0.15 * f64.fallbacks)


@needs_cc
def test_c_sensor_health_equals_python(roro1_ab, flight):
    """Reference: the Python flight computer's sensor health (apogee_ctl.control.health) on one flight
    whose brake jams, whose barometer then dies (accelerometer only) and whose accelerometer
    dies last (brakes closed): the C flight computer flies the same modes, the same commands
    to 1e-9 rad and counts the same samples not used."""
    p, _ = flight
    faults = Faults(dropout_prob=0.05, spike_prob=0.02, stuck_at_s=9.0, baro_dead_at_s=11.0, accel_dead_at_s=16.0)
    ref = fly(roro1_ab, p, make_controller("mpc", roro1_ab, TARGET, mpc_settings=SETTINGS), TARGET, 20.0,
              faults=faults, seed=[3, RUN])
    sil = fly_c(roro1_ab, p, TARGET, 20.0, faults=faults, seed=[3, RUN], mpc_settings=SETTINGS).flight
    modes = ref.log["mode"]
    assert {0, 2, 3} <= set(modes.astype(int))            # full, accel only, brakes closed
    assert np.array_equal(sil.log["mode"], modes)
    assert np.max(np.abs(sil.log["brake_angle_cmd_rad"] - ref.log["brake_angle_cmd_rad"])) < 1e-9
    assert sil.account["counts"] == {k: v for k, v in ref.account["counts"].items() if k in sil.account["counts"]}
    assert sil.account["sensors"] == ref.account["sensors"] == {"baro": "dead", "accel": "dead"}
    assert ref.account["brake_stuck_deg"] is not None
    assert abs(sil.account["brake_stuck_deg"] - ref.account["brake_stuck_deg"]) < 1e-9


@pytest.mark.slow
@needs_cc
def test_float32_flight_computer_apogee_within_half_a_metre(roro1_ab, flight):
    p, ref = flight
    f32 = fly_loop(roro1_ab, p, TARGET, 20.0, faults=FAULTS, seed=[3, RUN], precision="float32", mpc_settings=SETTINGS)
    assert abs(f32.apogee_agl_m - ref.apogee_agl_m) < 0.5
    assert f32.fallbacks <= ref.fallbacks + 2


@needs_cc
def test_generated_folder_builds_with_make_and_allocates_nothing(roro1_ab, tmp_path):
    src = library_path(roro1_ab, TARGET, 20.0, "float32", mpc_settings=SETTINGS).parent
    for f in ("apc_casadi.c", "apc_casadi.h", "apc_constants.h", "apc_fc.c", "apc_fc.h", "Makefile"):
        shutil.copy(src / f, tmp_path / f)
    res = subprocess.run(["make", "-j2", "lib", "CFLAGS=-O0"], cwd=tmp_path, capture_output=True, text=True)
    assert res.returncode == 0, res.stderr[-500:]
    undefined = subprocess.run(["nm", "-u", "libapc_fc.a"], cwd=tmp_path, capture_output=True, text=True).stdout
    assert not {"malloc", "calloc", "realloc", "free"} & {w.split()[-1] for w in undefined.splitlines() if w.strip()}
    header = (tmp_path / "apc_constants.h").read_text()
    assert "#define APC_SZ_W" in header and "typedef float apc_real;" in header


@needs_cc
def test_open_loop_flight_in_one_call_equals_the_simulator(roro1_ab, flight):
    from apogee_ctl.fc_export.loop import OpenFlight, coast_step
    from apogee_ctl.model.simulate import simulate
    p, _ = flight
    h = coast_step(20.0)[0]
    one = OpenFlight(roro1_ab, h, library=library_path(roro1_ab, TARGET, 20.0, "float64", mpc_settings=SETTINGS))
    for brake in (0.0, 0.5):
        ref = simulate(roro1_ab, p=p, brake=lambda t, x: brake if t > roro1_ab.motor.burn_time_s - 1e-6 else 0.0,
                       control_rate_hz=1.0 / h)
        apogee, t_apogee = one(p, brake)
        assert abs(apogee - ref.apogee_agl_m) < 1e-3 and abs(t_apogee - ref.t_apogee_s) < 1e-6


@needs_cc
def test_brake_tables_in_one_call_equal_the_simulator(roro1_ab):
    """The closed-loop study's band edges and baselines flown in C (``OpenFlight.unbraked`` and
    ``.schedule``: the coast's substeps at burnout, the angle linear across each coast step, the
    first sample the brakes may open at) against :func:`~apogee_ctl.model.simulate.simulate` and
    :func:`~apogee_ctl.flight.baselines.deployment_time` on dispersed flights. Reference: the
    simulator (the same model stepped by its own code: consistency); tolerance 5e-5 m of apogee
    (measured <= 1.6e-5 m: the two builds' compiler flags; the coast without its substeps 6e-5 to 1e-4 m off) and
    the same opening instant. A table that
    moves the brakes in the boost is flown by the simulator itself: the same number."""
    from apogee_ctl.fc_export.loop import OpenFlight
    from apogee_ctl.flight.baselines import deployment_time, full_brake_ramp
    from apogee_ctl.flight.servo import ActuatorOptions
    from apogee_ctl.model.simulate import BrakeSchedule, BrakeStep, simulate
    ao = ActuatorOptions()
    of = OpenFlight(roro1_ab, library=library_path(roro1_ab, TARGET, 20.0, "float64", mpc_settings=SETTINGS))
    burn = roro1_ab.motor.burn_time_s
    tables = (BrakeSchedule((0.0, 9.0, 10.5, 14.0), (0.0, 0.0, 35.0, 20.0)), BrakeStep(40.0, 12.3),
              BrakeSchedule((0.0, burn - 0.5, burn + 2.0), (0.0, 10.0, 0.0)))       # the last opens in the boost
    for p in dispersed_samples(roro1_ab, 4, 11):
        ref = simulate(roro1_ab, p=p)
        apogee, t_open = of.unbraked(p, ao)
        assert abs(apogee - ref.apogee_agl_m) < 5e-5 and t_open == deployment_time(roro1_ab, ref, ao)
        for table in (full_brake_ramp(roro1_ab, t_open, ao),) + tables:
            assert abs(of.schedule(p, table) - simulate(roro1_ab, p=p, brake=table).apogee_agl_m) < 5e-5
    assert of.schedule(p, tables[-1]) == simulate(roro1_ab, p=p, brake=tables[-1]).apogee_agl_m


def test_export_fc_needs_air_brakes(tmp_path, capsys):
    assert main(["export-fc", str(MODELS / "roro1.toml"), "--out", str(tmp_path / "fc"), "--no-build"]) == 2
    assert "air_brakes" in capsys.readouterr().err


@pytest.mark.slow
@pytest.mark.skipif(shutil.which("arm-none-eabi-gcc") is None or shutil.which("qemu-system-arm") is None,
                    reason="needs arm-none-eabi-gcc and qemu-system-arm")
def test_float32_flight_computer_on_an_emulated_cortex_m4f(roro1_ab, flight, tmp_path):
    """Reference: the host's float32 build on the same recorded inputs. The board's libm (newlib)
    differs from glibc's in the last bits, which the filter and the QP carry on: identical through
    the boost, then within half a degree (measured 0.12-0.24 deg; a servo's resolution)."""
    from apogee_ctl.fc_export.replay import record_samples, run_replay, write_replay
    p, _ = flight
    samples, host = record_samples(roro1_ab, p, TARGET, seed=[3, RUN], faults=FAULTS)
    folder = write_replay(library_path(roro1_ab, TARGET, 20.0, "float32").parent, samples, tmp_path / "m4")
    board = run_replay(folder)
    assert len(board) == len(host)
    assert np.max(np.abs(board.astype(float) - host)) < np.radians(0.5)


@pytest.mark.slow
@needs_cc
@pytest.mark.parametrize("target", [2500.0, 3800.0], ids=["below full brakes", "above no brakes"])
def test_unreachable_target_is_held_at_its_bound_in_python_and_c(roro1_ab, flight, target):
    """Reference: the truth's own bounds of the flight (the 6-DoF apogee with the brakes shut and
    with them fully open from burnout, ``full_brake_schedule``): a target outside them is flown at
    the bound that side (the brakes fully open below, shut above) from the second unlocked step
    on; the plan sits on that bound and each step skips the QP (status ``saturated``: one roll-out
    and a Newton step on the time to apogee), the first plan made once; the C flight computer
    commands the same angles to 1e-9 rad. Step times (this thread's CPU time) are printed, not
    asserted."""
    import apogee_ctl.control.mpc as mpc_mod
    from apogee_ctl.flight.baselines import full_brake_schedule
    from apogee_ctl.model.simulate import simulate
    p, _ = flight
    full, unbraked = full_brake_schedule(roro1_ab, p)
    lowest = simulate(roro1_ab, p=p, brake=full).apogee_agl_m
    assert not lowest <= target <= unbraked
    ctrl = make_controller("mpc", roro1_ab, target, mpc_settings=SETTINGS)
    statuses = []
    step = ctrl.nmpc.step

    def kept(*a, **k):
        st = step(*a, **k)
        statuses.append(st.status)
        return st
    mp = pytest.MonkeyPatch()
    mp.setattr(ctrl.nmpc, "step", kept)
    try:
        ref = fly(roro1_ab, p, ctrl, target, 20.0, faults=FAULTS, seed=[3, RUN])
    finally:
        mp.undo()
    sil = fly_c(roro1_ab, p, target, 20.0, faults=FAULTS, seed=[3, RUN], mpc_settings=SETTINGS).flight
    bound = roro1_ab.brake_angle_max_rad if target < lowest else 0.0
    unlocked = ref.log["locked"] < 0.5
    cmd = ref.log["brake_angle_cmd_rad"][unlocked]
    assert np.all(np.abs(cmd[1:] - bound) < 1e-12)
    assert len(ref.seed_ms) == 1 and statuses[2:] and all(s in ("saturated", "hold") for s in statuses[2:])
    assert np.max(np.abs(sil.log["brake_angle_cmd_rad"] - ref.log["brake_angle_cmd_rad"])) < 1e-9
    assert mpc_mod.saturated(np.full(4, bound), lowest if bound else unbraked, target, roro1_ab.brake_angle_max_rad,
                             SETTINGS.theta_guess_min_rad)
    print(f"target {target:g} m: Python step {np.median(ref.step_ms):.3f} / {ref.step_ms.max():.3f} ms, "
          f"C step {np.median(sil.step_ms):.3f} / {sil.step_ms.max():.3f} ms (median / max)")


def test_a_failed_first_plan_is_not_made_again_on_the_control_path(roro1_ab, flight):
    """Reference: the rule of the first plan (control.mpc.Nmpc.seed): when it fails (forced here:
    the Gauss-Newton iterations and IPOPT both refuse) the brakes are shut and every later step is
    one real-time iteration from there; the first plan's iterations are never run again (one
    entry in seed_ms), and the iterations, one a step, still bring the flight within 10 m of the
    target (the true 6-DoF apogee)."""
    from apogee_ctl.control.mpc import Nmpc
    p, _ = flight
    ctrl = make_controller("mpc", roro1_ab, TARGET, mpc_settings=SETTINGS)
    rti = Nmpc._rti
    mp = pytest.MonkeyPatch()
    mp.setattr(Nmpc, "_rti", lambda self, *a, iterations=None, **k: (None, "refused") if iterations else rti(self, *a, **k))
    mp.setattr(Nmpc, "_seed_ipopt", lambda self, *a, **k: False)
    try:
        fl = fly(roro1_ab, p, ctrl, TARGET, 20.0, faults=FAULTS, seed=[3, RUN])
    finally:
        mp.undo()
    print(f"miss {fl.error_m:.2f} m")
    assert len(fl.seed_ms) == 1 and len(fl.step_ms) > 100 and abs(fl.error_m) < 10.0


@needs_cc
def test_past_apogee_the_descent_phase_shuts_the_brakes_in_python_and_c(roro1_ab, flight):
    """Reference: a ballistic fall from the flight's apogee (z = z_a - g t^2 / 2, a small axial
    drag, no attitude): once the estimated climb rate is below -2 m/s (0.2 s of fall at g) both
    flight computers enter the descent phase and command the brakes shut for the rest of the
    flight (before, they kept commanding the last plan's angle); the C one enters it at the same
    sample as the Python one."""
    import apogee_ctl.flight.loop as loop
    from apogee_ctl.fc_export.sil import load_library
    from apogee_ctl.flight.computer import FlightComputer
    p, _ = flight
    made = []

    class Kept(FlightComputer):
        def __init__(self, *a, **k):
            super().__init__(*a, **k)
            made.append(self)

    ctrl = make_controller("mpc", roro1_ab, TARGET, mpc_settings=SETTINGS)
    mp = pytest.MonkeyPatch()
    mp.setattr(loop, "FlightComputer", Kept)
    try:
        ref = fly(roro1_ab, p, ctrl, TARGET, 20.0, seed=[3, RUN])
    finally:
        mp.undo()
    sil = fly_c(roro1_ab, p, TARGET, 20.0, seed=[3, RUN], mpc_settings=SETTINGS)
    lib = load_library(roro1_ab, target=TARGET, rate_hz=20.0, mpc_settings=SETTINGS)
    from apogee_ctl.flight.loop import PAD_S, pad_times
    assert lib.status.steps == len(sil.t_s) + len(pad_times(PAD_S, 20.0))   # the library that flew the flight
    fc, dt, g = made[-1], 0.05, 9.81
    t0, z0 = float(ref.log["t"][-1]), ref.apogee_agl_m
    phases_py, phases_c, cmd_py, cmd_c = [], [], [], []
    from apogee_ctl.flight.sensors import Sample
    for k in range(1, 41):
        t = t0 + k * dt
        z, acc = z0 - 0.5 * g * (k * dt) ** 2, -0.02 * (g * k * dt) ** 2 / g
        e = fc.make_step(Sample(t, dt, z, acc, float("nan"), np.zeros(3)))
        cmd_py.append(fc.send(t, ctrl.make_step(e), dt))
        phases_py.append(fc.phase)
        cmd_c.append(lib.step(t, z, acc, float("nan"), dt))
        phases_c.append(lib.status.phase)
    first = phases_py.index("descent")
    assert first * dt <= 1.0 and phases_c.index(3) == first
    assert set(phases_py[first:]) == {"descent"} and set(phases_c[first:]) == {3}
    assert np.all(np.array(cmd_py[first:]) == 0.0) and np.all(np.array(cmd_c[first:]) == 0.0)
