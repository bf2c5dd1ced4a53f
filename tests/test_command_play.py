"""The brake command through a play sized in apogee: fewer reversals and less servo travel.

References: the play's rule worked by hand on the plate law (a command held inside the band, moved
to the edge where holding it would shift the plan's apogee by exactly the play, a node at the
brakes' travel too), and the 6-DoF truth of dispersed flights flown by the generated C
flight computer in the C loop with the play and without it (the same flights, the same noise):
command reversals (any change of direction of the command) and servo travel (the sum of the
brake's moves) per flight, and the true apogee's miss.
"""
from __future__ import annotations

import math
import shutil

import numpy as np
import pytest

from apogee_ctl.control.mpc import MpcSettings, command_play, plan_can_absorb, plate_law_function

needs_cc = pytest.mark.skipif(shutil.which("make") is None or shutil.which("cc") is None, reason="needs make and cc")
TH_MAX = math.radians(60.0)
PLAY_M = 10.0         #: the play flown (MpcSettings.command_play_m; 0 by default, see the README) [m]


def _shift(dz, lin, last, plan):
    law = plate_law_function()
    return dz / float(law(lin)[1]) * (float(law(last)[0]) - float(law(plan)[0]))


def test_the_play_holds_inside_its_band_and_stops_at_its_edge():
    """Reference: the plate law (aero.brake_plate_cd, sin^3): a held command moves the apogee by
    dz/du (u(last) - u(plan)); inside 2 m it is kept, beyond it lands where the shift is 2 m (to
    1e-6 m, Newton on the law from the last command), also for a plan's node at 0 (where the
    law's slope vanishes) or at the travel: a node there is not sent through (a plan touching 0
    on its noise was then held shut); a first command and a play of 0 pass the node."""
    dz, lin, plan = -800.0, math.radians(25.0), math.radians(25.0)
    near = plan + math.radians(0.05)
    assert abs(_shift(dz, lin, near, plan)) < 2.0
    assert command_play(near, plan, dz, lin, 2.0) == near
    far = plan + math.radians(5.0)
    c = command_play(far, plan, dz, lin, 2.0)
    assert plan < c < far and abs(abs(_shift(dz, lin, c, plan)) - 2.0) < 1e-6
    for end, last in ((0.0, far), (TH_MAX, plan)):
        c = command_play(last, end, dz, lin, 2.0)
        assert min(end, last) < c < max(end, last) and abs(abs(_shift(dz, lin, c, end)) - 2.0) < 1e-6
    shut = math.radians(0.5)           # within the play of a node at 0: held
    assert command_play(shut, 0.0, dz, lin, 2.0) == shut
    assert command_play(None, plan, dz, lin, 2.0) == plan
    assert command_play(far, plan, dz, lin, 0.0) == plan


def test_a_plan_at_the_travel_over_its_horizon_cannot_make_up_for_a_hold():
    """Reference: the statement of plan_can_absorb worked by hand: a command held above a plan
    whose every node is shut (or below one whose every node is at the travel) cannot be made up
    for by any later node, so the play lets the node through; one node off the bound, or a
    hold on the side the plan can still move to, can be; a command on the node needs nothing."""
    shut, open_ = np.zeros(16), np.full(16, TH_MAX)
    assert not plan_can_absorb(0.2, shut, TH_MAX) and not plan_can_absorb(0.2, open_, TH_MAX)
    assert plan_can_absorb(0.2, np.r_[0.0, np.full(15, 1e-3)], TH_MAX)       # a later node can still close
    assert plan_can_absorb(0.0, shut, TH_MAX) and plan_can_absorb(TH_MAX, open_, TH_MAX)
    assert plan_can_absorb(0.1, np.r_[TH_MAX, np.full(15, 0.5)], TH_MAX)
    assert plan_can_absorb(1.0, np.full(16, 0.3), TH_MAX) and plan_can_absorb(0.1, np.full(16, 0.3), TH_MAX)


def test_the_play_counts_the_offset_held_to_apogee_by_default():
    """Reference: MpcSettings' statement: 0 nodes (the default) counts the command's offset as held
    over every node of the plan (to apogee), a count within the plan is kept, more is the plan."""
    assert MpcSettings().play_nodes() == MpcSettings().n_intervals == 16
    assert MpcSettings(command_play_nodes=1).play_nodes() == 1
    assert MpcSettings(command_play_nodes=40).play_nodes() == 16


def _reversals(c):
    d = np.diff(c)
    s = np.sign(d[np.abs(d) > 1e-7])
    return int(np.sum(s[1:] != s[:-1]))


@pytest.mark.slow
@needs_cc
def test_the_play_cuts_reversals_and_servo_travel_at_no_cost_in_accuracy(roro1_ab):
    """Reference: the 6-DoF truth (our own model: consistency; tests/bench_fc_foreign.py flies the
    same computer on the independent simulator), 8 dispersed flights (seed 0) at 20 Hz flown by
    the C flight computer in the C loop without a play (the default, 0) and with a play of 10 m
    held to apogee (0.5 m a second of time to apogee, 0.4 m at the floor); and with the play of
    2 m over the plan's first node (one interval, which shortens as apogee nears: a command held
    ever further from the plan), which costs accuracy. Measured on these eight (README, 40
    flights: 200.5 -> 8.9 reversals, 357 -> 88 deg, mean |miss| 0.84 -> 0.85 m, p95 2.29 -> 1.93 m):
    reversals 212.8 -> 11.8 a flight (max 18; the first-node play 12.0), servo travel 373 -> 98 deg,
    mean |miss| 0.68 -> 0.72 m, p95 2.19 -> 1.32 m (the first-node play 1.07 / 1.98 m). Tolerances: reversals <= 10 % of the play-free count and <= 12 a flight on
    average, servo travel <= 35 % of the play-free, the mean |miss| at most 0.3 m worse (the
    issue's budget) and the p95 at most 0.3 m worse; the first-node play of 2 m fails the mean."""
    from apogee_ctl.fc_export.loop import fly_loop
    from apogee_ctl.flight import dispersed_samples
    samples = dispersed_samples(roro1_ab, 8, 0)
    plays = {"free": MpcSettings(), "held to apogee": MpcSettings(command_play_m=PLAY_M),
             "first node": MpcSettings(command_play_m=2.0, command_play_nodes=1, command_play_t_ref_s=10.0,
                                       command_play_floor=0.15)}
    rows = {}
    for name, st in plays.items():
        out = []
        for i, p in enumerate(samples):
            f = fly_loop(roro1_ab, p, 3048.0, 20.0, seed=[0, i], mpc_settings=st)
            out.append((f.error_m, _reversals(f.log["brake_angle_cmd_rad"]),
                        math.degrees(np.sum(np.abs(np.diff(f.log["brake_angle_rad"]))))))
        rows[name] = np.array(out)
    free, played, first = rows["free"], rows["held to apogee"], rows["first node"]
    for name, r in rows.items():
        print(f"{name}: reversals {r[:, 1].mean():.1f} (max {r[:, 1].max():.0f}), servo travel {r[:, 2].mean():.0f} deg, "
              f"|miss| mean {np.abs(r[:, 0]).mean():.2f} m, p95 {np.percentile(np.abs(r[:, 0]), 95):.2f} m")
    assert played[:, 1].mean() <= 12 and played[:, 1].mean() <= 0.1 * free[:, 1].mean()
    assert played[:, 2].mean() <= 0.35 * free[:, 2].mean()
    assert np.abs(played[:, 0]).mean() <= np.abs(free[:, 0]).mean() + 0.3
    assert np.percentile(np.abs(played[:, 0]), 95) <= np.percentile(np.abs(free[:, 0]), 95) + 0.3
    assert np.abs(first[:, 0]).mean() > np.abs(free[:, 0]).mean() + 0.3         # the accuracy a first-node play costs


@pytest.mark.slow
@needs_cc
@pytest.mark.parametrize("run, wake", [(1, 0.0), (0, 1.0)], ids=["nominal", "barometer in the wake"])
def test_the_c_flight_computer_plays_the_command_as_the_python_one(roro1_ab, run, wake):
    """Reference: the Python closed loop (flight.fly, the Python flight computer and Nmpc) on a
    dispersed flight with the 10 m play held to apogee: the C loop (the generated C flight
    computer, command_play and plan_can_absorb in apc_fc.c) sends the same commands to 1e-8 rad
    at every call and reaches the same apogee to 1e-6 m (consistency of the two implementations
    by design), and the play held the command (at most 20 reversals; about 200 without it). The
    second flight has the barometer in the brakes' wake (1 m/deg; tests/test_faults.py's first):
    its plan goes shut at 9 s with the target out of reach from below, and the command follows it
    to 0 (held at 10.6 deg to apogee before plan_can_absorb)."""
    from apogee_ctl.fc_export.loop import fly_loop
    from apogee_ctl.flight import dispersed_samples, fly, make_controller
    from apogee_ctl.flight.sensors import Faults, axial_accelerometer
    st = MpcSettings(command_play_m=PLAY_M, time_budget_s=10.0)
    fa = Faults(baro_brake_bias_m_per_deg=wake)
    p = dispersed_samples(roro1_ab, 2, 0)[run]
    ref = fly(roro1_ab, p, make_controller("mpc", roro1_ab, 3048.0, mpc_settings=st), 3048.0, 20.0, faults=fa,
              seed=[0, run], accelerometer=axial_accelerometer(roro1_ab))
    loop = fly_loop(roro1_ab, p, 3048.0, 20.0, faults=fa, seed=[0, run], mpc_settings=st)
    c = ref.log["brake_angle_cmd_rad"]
    assert np.array_equal(loop.log["t"], ref.log["t"]) and np.max(c) > 0.1
    assert np.max(np.abs(loop.log["brake_angle_cmd_rad"] - c)) < 1e-8
    assert abs(loop.apogee_agl_m - ref.apogee_agl_m) < 1e-6
    assert _reversals(c) <= 20, _reversals(c)
    if wake:
        assert c[-1] == 0.0 and np.max(c[ref.log["t"] > 10.0]) == 0.0


def test_export_fc_play_is_written_or_refused(tmp_path, capsys):
    # reference: the option itself; --play 10 writes APC_COMMAND_PLAY_M 10 into the exported
    # constants (the C flight computer's play), a negative or non-finite play is refused: exit 2,
    # one line naming --play, nothing written
    from conftest import MODELS
    from apogee_ctl.cli import main
    rocket = str(MODELS / "roro1_airbrakes.toml")
    for bad in ("-1", "nan"):
        out = tmp_path / f"bad{bad}"
        assert main(["export-fc", rocket, "--play", bad, "--out", str(out), "--no-build"]) == 2
        err = capsys.readouterr().err.strip()
        assert len(err.splitlines()) == 1 and "--play" in err and "Traceback" not in err
        assert not out.exists()
    out = tmp_path / "play10"
    assert main(["export-fc", rocket, "--play", "10", "--out", str(out), "--no-build"]) == 0
    assert "command play +-10 m" in capsys.readouterr().out
    line = next(x for x in (out / "apc_constants.h").read_text().splitlines() if "APC_COMMAND_PLAY_M" in x)
    assert float(line.split("/*")[0].split(")")[-2].strip()) == 10.0     # #define APC_COMMAND_PLAY_M ((double) 10.0)
