"""compare on an air-brake flight: the brakes flown from a schedule or from the log's brake
channel, steps in schedules, and the warning for a schedule that opens during the boost.

Truth: a log written from a flight of the air-brake rocket (its altitude and its brake angle at
20 Hz since liftoff), so flying the same brakes must give back its apogee to the sampling
(20 Hz: the measured apogee is the highest sample, within 0.5 m of the true one at this climb
rate); the shut-brake figure is the error the issue reports (hundreds of metres).
"""
import numpy as np
import pytest

from apogee_ctl.cli import main
from apogee_ctl.logs.compare import compare
from apogee_ctl.errors import ModelError
from apogee_ctl.logs.flightlog import Channel, FlightLog, write_log
from apogee_ctl.model.simulate import BrakeSchedule, simulate

from conftest import MODELS


@pytest.fixture(scope="module")
def braked_flight(roro1_ab):
    sched = BrakeSchedule((0.0, 7.0, 7.0, 30.0), (0.0, 0.0, 45.0, 45.0), "step")
    res = simulate(roro1_ab, brake=sched)
    from apogee_ctl.logs.compare import sim_liftoff_time
    t_lo = sim_liftoff_time(res)
    t = np.arange(-1.0, res.t_apogee_s - t_lo, 0.05)
    h = np.interp(t + t_lo, res.t, res.series("altitude_agl"))
    b = sched.angles(t + t_lo)
    return sched, res, t, h, b


def test_schedule_step_is_right_continuous():
    """A time written twice is a step: the second angle from that instant on; linear between
    points, first/last angles held outside."""
    s = BrakeSchedule((1.0, 2.0, 2.0, 3.0), (0.0, 10.0, 40.0, 40.0))
    np.testing.assert_allclose(np.degrees(s.angles(np.array([0.0, 1.5, 1.999, 2.0, 2.5, 9.0]))),
                               [0.0, 5.0, 9.99, 40.0, 40.0, 40.0], atol=1e-9)


def test_schedule_csv_repeated_times(tmp_path):
    """Repeated times read as a step (of several rows at one time the first and last, counted); a
    time going back is an error."""
    p = tmp_path / "s.csv"
    p.write_text("t_s,angle_deg\n0,0\n5,0\n5,30\n9,30\n")
    assert BrakeSchedule.from_csv(p).t_s == (0.0, 5.0, 5.0, 9.0)
    p.write_text("t_s,angle_deg\n0,0\n5,0\n4,30\n")
    with pytest.raises(ModelError, match=r"s.csv: line 4: time 4 s before 5 s"):
        BrakeSchedule.from_csv(p)
    p.write_text("0,0\n5,0\n5,30\n5,40\n6,40\n6,40\n9,40\n")     # a deployment log's repeated rows
    s = BrakeSchedule.from_csv(p)
    assert (s.t_s, s.angle_deg) == ((0.0, 5.0, 5.0, 6.0, 9.0), (0.0, 0.0, 40.0, 40.0, 40.0))
    assert s.notes and s.notes[0].startswith("2 row(s) at a time already given merged")


def test_compare_flies_the_logs_brakes(tmp_path, roro1_ab, braked_flight, capsys):
    """With the log's brake_angle the apogee error is under 0.5 m; the same log without its brake
    channel, brakes shut, is off by more than 100 m; --brake-schedule gives the log's answer."""
    sched, res, t, h, b = braked_flight
    log = FlightLog("mem", {"altitude_agl": Channel(t, h, "m"), "brake_angle": Channel(t, b, "rad")}, 0.0)
    comp = compare(roro1_ab, log)
    assert comp.brakes == "log brake_angle"
    assert abs(comp.apogee_error_m) < 0.5
    assert comp.residuals["altitude_agl"].rms < 0.5
    labels = [e[0] for e in comp.events()]
    assert labels[:2] == ["rail exit", "burnout"] and "brakes 45 deg" in labels and labels[-1] == "apogee"
    assert any(lab.startswith("max Mach") for lab in labels)
    (png,) = comp.plot(tmp_path / "plots")
    assert png.stat().st_size > 10_000
    shut = compare(roro1_ab, FlightLog("mem", {"altitude_agl": Channel(t, h, "m")}, 0.0))
    assert shut.brakes == "shut" and shut.apogee_error_m > 100.0
    path = write_log(tmp_path / "braked.csv", FlightLog("mem", {"altitude_agl": Channel(t, h, "m")}, 0.0))
    csv = tmp_path / "sched.csv"
    sched.to_csv(csv)
    assert main(["compare", str(MODELS / "roro1_airbrakes.toml"), str(path), "--brake-schedule", str(csv),
                 "--json", str(tmp_path / "c.json")]) == 0
    import json
    d = json.loads((tmp_path / "c.json").read_text())
    assert abs(d["apogee_error_m"]) < 0.5 and d["brakes"] == str(csv)


def test_schedule_opening_in_the_boost_is_flagged(tmp_path, roro1_ab, capsys):
    """A deployment log taken with its clock since power-on as the schedule opens the brakes
    before burnout: compare and simulate print a warning naming the burnout time."""
    p = tmp_path / "naive.csv"
    p.write_text("t_s,angle_deg\n0,0\n1.0,0\n1.0,30\n20,30\n")
    sched = BrakeSchedule.from_csv(p)
    w = sched.boost_warning(roro1_ab)
    assert w and "open (30 deg) at 1 s after ignition, before burnout" in w
    assert BrakeSchedule((0.0, 7.0, 7.0), (0.0, 0.0, 30.0)).boost_warning(roro1_ab) is None
    assert main(["simulate", str(MODELS / "roro1_airbrakes.toml"), "--brake-schedule", str(p)]) == 0
    assert "warning:" in capsys.readouterr().err


def test_help_states_interpolation_and_hold(capsys):
    """--help of simulate and compare says how a schedule is read: linear, held, steps."""
    for cmd in ("simulate", "compare"):
        with pytest.raises(SystemExit):
            main([cmd, "--help"])
        out = " ".join(capsys.readouterr().out.split())
        assert "linear between points" in out and "held after the last" in out and "step" in out
