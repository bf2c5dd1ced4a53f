"""The flight computer's sensor health: states, modes and the account of a flight.

Reference: the rules of :mod:`apogee_ctl.control.health` worked by hand on scripted sample streams
(times exact to the 50 ms step).
"""
import math

import numpy as np

from apogee_ctl.control.health import HealthSettings, SensorHealth

DT = 0.05
P_OK = np.diag([4.0, 100.0, 1.0])


def _run(stream, health=None, P=P_OK):
    h = health or SensorHealth()
    modes = []
    for i, (baro, accel) in enumerate(stream):
        t = i * DT
        b, a = h.usable(baro, accel)
        h.update(t, DT, {"baro": math.isfinite(b), "accel": math.isfinite(a)})
        modes.append(h.choose_mode(t, DT, P))
    return h, modes


def test_a_silent_sensor_dies_after_half_a_second_and_comes_back_after_one():
    stream = [(100.0, 5.0)] * 10 + [(float("nan"), 5.0)] * 20 + [(100.0, 5.0)] * 30
    h, modes = _run(stream)
    assert modes[10 + 8] == "full" and modes[10 + 9] == "accel_only"      # 10 missing samples = 0.5 s
    assert modes[30 + 18] == "accel_only" and modes[30 + 19] == "full"    # 20 good samples = 1.0 s
    r = h.report()
    assert r["counts"]["baro_missing"] == 20 and r["counts"]["mode_changes"] == 2
    assert [w for _, w in r["faults_seen"]][0].startswith("baro dead")
    assert abs(r["modes_s"]["accel_only"] - 30 * DT) < 1e-9


def test_nothing_left_closes_the_brakes_and_implausible_samples_are_not_used():
    stream = [(1e6, float("nan"))] * 12
    h, modes = _run(stream)
    assert modes[-1] == "brakes_closed"
    assert h.counts["baro_implausible"] == 12 and h.counts["accel_missing"] == 12
    assert h.report()["sensors"] == {"baro": "dead", "accel": "dead"}


def test_an_uncertain_estimate_closes_the_brakes():
    """sigma_z 30 m > 25 m: brakes closed while it lasts, counted per step."""
    h, modes = _run([(100.0, 5.0)] * 4, P=np.diag([900.0, 1.0, 1.0]))
    assert set(modes) == {"brakes_closed"} and h.counts["untrusted_estimate_steps"] == 4


def test_a_jammed_brake_is_declared_stuck_a_slow_one_is_not():
    s = HealthSettings()
    h = SensorHealth(s)
    seen = []
    for i in range(10):
        h.brake_feedback(i * DT, DT, math.radians(20.0), math.radians(5.0))
        seen.append(h.stuck_at_rad)
    assert seen[4] is None and abs(math.degrees(seen[5]) - 5.0) < 1e-9     # 0.3 s = 6 steps
    assert h.counts["brake_stuck"] == 1 and "stuck at 5.0 deg" in h.events[-1][1]
    h2 = SensorHealth(s)                    # a slow servo: 10 deg behind, but moving 1 deg a step
    for i in range(20):
        h2.brake_feedback(i * DT, DT, math.radians(30.0), math.radians(5.0 + i))
    assert h2.stuck_at_rad is None


def test_a_frozen_barometer_while_climbing_is_dead():
    h = SensorHealth()
    for i in range(25):
        h.baro_frozen(i * DT, DT, 812.3, climb_mps=120.0)
    assert h.state["baro"] == "dead" and "frozen" in h.events[-1][1]
    h2 = SensorHealth()
    for i in range(40):
        h2.baro_frozen(i * DT, DT, 3001.0, climb_mps=2.0)                  # near apogee: legitimate
    assert h2.state["baro"] == "ok"
