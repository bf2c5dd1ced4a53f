"""Faults in the loop, reported; the truth side's sensor and servo errors.

References: the flight computer's rules (:mod:`apogee_ctl.control.health`) on closed-loop flights of the
6-DoF truth with a fault injected at a known time; analytic sensor and servo laws (a static
pressure error ``dCp V^2 / 2g``, a latency as the state between two steps, a dead band, backlash,
a rate lost under load).
"""
from __future__ import annotations

import json
import math
from pathlib import Path

import numpy as np
import pytest

from apogee_ctl.flight import (ActuatorOptions, Faults, SensorOptions, Sensors, Servo, ServoOptions,
                               dispersed_samples, fly, make_controller)
from apogee_ctl.control.health import MODES
from apogee_ctl.flight.loop import PAD_S

TARGET = 3048.0
QUIET = SensorOptions(baro_sigma_m=0.0, baro_quantum_m=0.0, baro_lag_s=0.0, accel_sigma_mps2=0.0, accel_bias_mps2=0.0,
                      gyro_sigma_rad_s=0.0, attitude_sigma_rad=0.0, attitude_drift_rad_s=0.0)


@pytest.fixture(scope="module")
def p_flight(roro1_ab):
    return dispersed_samples(roro1_ab, 2, 3)[1]


def _fly(model, p, faults, name="mpc"):
    return fly(model, p, make_controller(name, model, TARGET), TARGET, 20.0, faults=faults, seed=[3, 1])


def test_every_sensor_dead_closes_the_brakes_and_says_so(roro1_ab, p_flight):
    """Baro and accelerometer dead from 9 s: after 0.5 s without a sample the computer flies
    brakes_closed; from then on it commands 0 (never opens on an untrusted estimate) and the
    brakes are shut within the servo's travel time; the result names both deaths and the mode."""
    fl = _fly(roro1_ab, p_flight, Faults(baro_dead_at_s=9.0, accel_dead_at_s=9.0))
    a, L = fl.account, fl.log
    kinds = [w for _, w in a["faults_seen"]]
    assert any(w.startswith("baro dead") for w in kinds) and any(w.startswith("accel dead") for w in kinds)
    assert "brakes_closed" in a["modes_s"] and a["sensors"] == {"baro": "dead", "accel": "dead"}
    assert a["faults_injected"] == ["baro dead from 9 s", "accelerometer dead from 9 s"]
    closed = L["mode"] == MODES.index("brakes_closed")
    t_closed = L["t"][closed][0]
    assert 9.45 <= t_closed <= 9.55                   # 0.5 s after the last sample (8.97 s)
    assert np.all(L["brake_angle_cmd_rad"][closed] == 0.0)
    assert np.all(L["brake_angle_rad"][L["t"] > t_closed + 1.0] < 1e-9)               # shut (the servo's lag)
    assert a["counts"]["brakes_closed_steps"] == int(closed.sum()) and math.isfinite(fl.apogee_agl_m)


@pytest.mark.parametrize("dead, mode", [("baro", "accel_only")])
def test_one_sensor_dead_degrades_and_still_lands_near_the_target(roro1_ab, p_flight, dead, mode):
    """One sensor dead from 9 s: the computer flies on the other (the mode in the result, its
    time from 9.5 s to apogee) within 10 m of the target."""
    fl = _fly(roro1_ab, p_flight, Faults(**{f"{dead}_dead_at_s": 9.0}))
    a = fl.account
    assert set(a["modes_s"]) == {"full", mode}
    assert abs(a["modes_s"]["full"] - (9.47 + PAD_S)) < 0.06         # the pad's 3 s at rest, then to 9.47 s
    assert abs(fl.error_m) < 10.0, fl.error_m


def test_stuck_brake_is_seen_and_counted(roro1_ab, p_flight):
    """A jam at 8 s: the position feedback stops following the computer's servo model; the
    result reports the stuck angle (the jam's) and counts it once."""
    fl = _fly(roro1_ab, p_flight, Faults(stuck_at_s=8.0))
    a, L = fl.account, fl.log
    jam = np.degrees(L["brake_angle_rad"][L["t"] >= 8.05][0])
    assert a["counts"]["brake_stuck"] == 1 and a["brake_stuck_deg"] == pytest.approx(jam, abs=0.5)
    assert any("brake stuck" in w for _, w in a["faults_seen"])


def test_static_port_errors_and_latency_are_the_laws(roro1_ab):
    """Reference: a pressure coefficient lost at the port reads dCp V^2 / (2 g) high (here the wake
    of 20 deg of brake at 2e-4/deg plus 0.01 M^2 at the state's airspeed), and a latency of half
    the step samples the height halfway between the two states; tolerance 1e-6 m."""
    m = roro1_ab
    x0 = m.x0(m.p_default).copy()
    x0[2], x0[5] = 1000.0, 200.0
    probe = Sensors(m, m.p_default, 20.0, QUIET, Faults(), seed=0)
    base = probe.make_step(0.0, x0, math.radians(20.0))
    acc, v, mach = (float(q) for q in np.array(probe.accel_fn(0.0, x0, [math.radians(20.0), 0.0], m.p_default)).ravel())
    wake = Sensors(m, m.p_default, 20.0, SensorOptions(**{**QUIET.__dict__, "baro_wake_cp_per_deg": 2e-4,
                                                         "static_port_cp_mach2": 0.01}), Faults(), seed=0)
    s = wake.make_step(0.0, x0, math.radians(20.0))
    g0 = float(m.atmosphere.gravity(0.0))
    assert s.baro_m - base.baro_m == pytest.approx((2e-4 * 20 + 0.01 * mach**2) * v**2 / (2 * g0), abs=1e-6)
    late = Sensors(m, m.p_default, 20.0, SensorOptions(**{**QUIET.__dict__, "latency_s": 0.025}), Faults(), seed=0)
    late.make_step(0.0, x0, 0.0)
    x1 = x0.copy()
    x1[2] += 10.0
    assert late.make_step(0.05, x1, 0.0).baro_m == pytest.approx(x0[2] + 5.0, abs=1e-6)


def test_servo_dead_band_backlash_latency_and_load(roro1_ab):
    """Reference: a command inside the dead band does not move the servo; after a reversal the
    plates stay put until the horn has taken up the backlash; with half a step of latency the
    servo moves for half the step; at 10 kPa with a 30 % loss the opening ramp is 0.7 x the rate."""
    act = ActuatorOptions(rate_deg_s=100.0, lag_s=0.0)
    dt = 0.05
    s = Servo(roro1_ab, act, options=ServoOptions(dead_band_deg=0.5))
    s.make_step(0.0, math.radians(0.4), dt)
    assert s.feedback() == 0.0
    s = Servo(roro1_ab, act, options=ServoOptions(backlash_deg=1.0))
    s.make_step(0.0, math.radians(4.0), dt)
    assert math.degrees(s.angle_rad) == pytest.approx(3.5) and math.degrees(s.feedback()) == pytest.approx(4.0)
    s.make_step(dt, math.radians(3.2), dt)                 # reversal inside the play: plates hold
    assert math.degrees(s.angle_rad) == pytest.approx(3.5)
    s = Servo(roro1_ab, act, options=ServoOptions(latency_s=0.025))
    s.make_step(0.0, math.radians(30.0), dt)
    assert math.degrees(s.feedback()) == pytest.approx(100.0 * 0.025)
    s = Servo(roro1_ab, act, options=ServoOptions(load_rate_loss=0.3))
    s.make_step(0.0, math.radians(30.0), dt, qdyn_pa=10e3)
    assert math.degrees(s.feedback()) == pytest.approx(0.7 * 100.0 * dt)


def test_study_account_is_the_union_of_its_flights():
    """Reference: the definition of a study's account (flight.results.account_summary): the faults
    injected in any flight, once each and sorted; per kind of event the flights that saw it; per
    mode the flights that flew it; counts summed; a failed flight (no account) left out."""
    from apogee_ctl.flight.results import account_summary
    both = Faults(baro_dead_at_s=9.0, accel_dead_at_s=9.0).describe()
    a = {"faults_injected": list(both), "faults_seen": [(9.5, "baro dead (no sample for 0.5 s)")],
         "modes_s": {"full": 9.5, "accel_only": 3.0}, "counts": {"baro_missing": 10}}
    b = {"faults_injected": ["brake stuck from 8 s"], "faults_seen": [], "modes_s": {"full": 20.0}, "counts": {"baro_missing": 5}}
    s = account_summary([a, None, b])
    assert s["faults_injected"] == ["accelerometer dead from 9 s", "baro dead from 9 s", "brake stuck from 8 s"]
    assert s["flights"] == 2 and s["flights_with_faults_seen"] == 1 and s["faults_seen"] == {"baro dead": 1}
    assert s["modes_flown"] == {"full": 2, "accel_only": 1} and s["counts"] == {"baro_missing": 15}


@pytest.mark.slow
def test_cli_fault_options_and_their_report(tmp_path, capsys):
    """The fault options reach every closed-loop flight and the JSON says what each controller's
    computer saw; a bad --sensor-death is a one-line error, exit 2."""
    from apogee_ctl.cli import main
    model = str(Path(__file__).resolve().parents[1] / "models" / "roro1_airbrakes.toml")
    out = tmp_path / "faults.json"
    assert main(["mpc", model, "--runs", "1", "--workers", "1", "--controllers", "pid", "--sensor-death", "baro@9",
                 "--json", str(out)]) == 0
    d = json.loads(out.read_text())["faults"]["pid"]
    assert d["faults_injected"] == ["baro dead from 9 s"] and d["faults_seen"]["baro dead"] == 1
    assert d["modes_flown"] == {"full": 1, "accel_only": 1} and d["counts"]["baro_missing"] > 100
    assert "pid: modes flown: full in 1/1, accel_only in 1/1" in capsys.readouterr().out
    assert main(["mpc", model, "--sensor-death", "gyro@3"]) == 2
    assert main(["mpc", model, "--dropout", "1.5"]) == 2
    assert main(["mpc", model, "--preset", "no_such_preset"]) == 2
    assert main(["mpc", model, "--sensitivity"]) == 2                # the nominal preset has nothing to weigh
    err = capsys.readouterr().err
    assert "known names: nominal, realistic" in err and "no structural errors" in err


@pytest.mark.slow
def test_fault_table_reports_every_scenario():
    """Benchmark (slow, prints the fault table): every scenario flown by MPC and PID on the same
    flights; each row's account names the injected faults, and brakes_closed is flown exactly
    where nothing is left to trust."""
    from apogee_ctl.flight.fault_table import SCENARIOS, fault_table
    model = str(Path(__file__).resolve().parents[1] / "models" / "roro1_airbrakes.toml")
    tab = fault_table(model, runs=4, seed=0, workers=1)
    print("\n".join(tab.lines()))
    assert {r["scenario"] for r in tab.rows} == set(SCENARIOS)
    for r in tab.rows:
        # a study's account is the union over its flights of each flight's injected faults, listed in
        # sorted order (flight.results.account_summary); a flight's own account keeps Faults.describe()'s order
        assert r["account"]["faults_injected"] == sorted(SCENARIOS[r["scenario"]].describe()), r["scenario"]
        assert ("brakes_closed" in r["account"]["modes_flown"]) == (r["scenario"] == "both dead at 9 s")


@pytest.mark.parametrize("faults, goal_m", [
    (Faults(dropout_prob=0.5), 10.0),
    # the wake's barometer error is learnt through a prior of 0.1 m/deg against the injected 1 m/deg:
    # every flight ends short; 9.9 m mean while the boost filter started 3 m/s slow at burnout (an
    # error that offset this one), 10.7 m since the climb at burnout is right
    pytest.param(Faults(baro_brake_bias_m_per_deg=1.0), 10.0, marks=pytest.mark.xfail(
        strict=True, reason="mean miss 10.7 m against the 10 m goal: the wake's prior is too narrow"))],
                         ids=["dropouts 50 %", "baro brake bias 1 m/deg"])
def test_degraded_sensors_keep_the_miss_small(roro1_ab, faults, goal_m):
    """Reference: the true 6-DoF apogee of the fault table's eight dispersed flights (seed 0) flown
    by the MPC with half of every sensor's samples lost, or with a barometer reading
    1 m high per degree of brake (a port in the plates' wake); goal: mean miss below 10 m each
    (before: 74 m and 44 m on the fault table's eight). The boost predicts through its gaps (the
    last attitude, the motor's thrust change on the clock of the ignition dated on the thrust's
    rise; a burnout in a gap seen by the prediction's sign), a short gap in the barometer keeps
    the coast EKF's accelerometer row masked (dropouts 50 %: mean 21.8 -> 1.0 m), and it estimates the barometer's error per brake angle (its state ``baro_brake``, prior
    0 +- 0.1 m/deg): between 0.3 and 1.3 m/deg of the injected 1 m/deg at apogee."""
    import apogee_ctl.flight.loop as loop
    from apogee_ctl.flight import dispersed_samples
    from apogee_ctl.flight.computer import FlightComputer
    made = []

    class Kept(FlightComputer):
        def __init__(self, *a, **k):
            super().__init__(*a, **k)
            made.append(self)

    P = dispersed_samples(roro1_ab, 8, 0)
    errs = []
    mp = pytest.MonkeyPatch()
    mp.setattr(loop, "FlightComputer", Kept)
    try:
        for i in range(8):
            fl = fly(roro1_ab, P[i], make_controller("mpc", roro1_ab, TARGET), TARGET, 20.0, faults=faults, seed=[0, i])
            errs.append(fl.error_m)
            if faults.baro_brake_bias_m_per_deg:
                assert 0.3 < math.radians(made[-1].ekf.x[9]) < 1.3     # towards the injected 1 m/deg [m/deg]
    finally:
        mp.undo()
    print("misses [m]:", np.round(errs, 1))
    assert np.mean(np.abs(errs)) < goal_m, errs
