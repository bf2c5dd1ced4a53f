"""The brake command through a play sized in apogee: fewer reversals and less servo travel.

References: the play's rule worked by hand on the plate law (a command held inside the band, moved
to the edge where holding it would shift the plan's apogee by exactly the play, a node at the
brakes' travel passed through), and the 6-DoF truth of dispersed flights flown by the generated C
flight computer in the C loop with the play and without it (the same flights, the same noise):
command reversals (any change of direction of the command) and servo travel (the sum of the
brake's moves) per flight, and the true apogee's miss.
"""
from __future__ import annotations

import math
import shutil

import numpy as np
import pytest

from apogee_ctl.control.mpc import MpcSettings, command_play, plate_law_function

needs_cc = pytest.mark.skipif(shutil.which("make") is None or shutil.which("cc") is None, reason="needs make and cc")
TH_MAX = math.radians(60.0)
PLAY_M = 2.0          #: the play flown (MpcSettings.command_play_m; 0 by default, see the README) [m]


def _shift(dz, lin, last, plan):
    law = plate_law_function()
    return dz / float(law(lin)[1]) * (float(law(last)[0]) - float(law(plan)[0]))


def test_the_play_holds_inside_its_band_and_stops_at_its_edge():
    """Reference: the plate law (aero.brake_plate_cd, sin^3): a held command moves the apogee by
    dz/du (u(last) - u(plan)); inside 2 m it is kept, beyond it lands where the shift is 2 m (to
    1e-6 m, Newton on the law); a plan at 0 or at the travel and a first command pass through."""
    dz, lin, plan = -800.0, math.radians(25.0), math.radians(25.0)
    near = plan + math.radians(0.05)
    assert abs(_shift(dz, lin, near, plan)) < 2.0
    assert command_play(near, plan, dz, lin, 2.0, TH_MAX) == near
    far = plan + math.radians(5.0)
    c = command_play(far, plan, dz, lin, 2.0, TH_MAX)
    assert plan < c < far and abs(abs(_shift(dz, lin, c, plan)) - 2.0) < 1e-6
    assert command_play(far, 0.0, dz, lin, 2.0, TH_MAX) == 0.0
    assert command_play(far, TH_MAX, dz, lin, 2.0, TH_MAX) == TH_MAX
    assert command_play(None, plan, dz, lin, 2.0, TH_MAX) == plan
    assert command_play(far, plan, dz, lin, 0.0, TH_MAX) == plan


def _reversals(c):
    d = np.diff(c)
    s = np.sign(d[np.abs(d) > 1e-7])
    return int(np.sum(s[1:] != s[:-1]))


@pytest.mark.slow
@needs_cc
def test_the_play_cuts_reversals_and_servo_travel_at_little_accuracy(roro1_ab):
    """Reference: the 6-DoF truth (our own model: consistency; tests/bench_fc_independent.py flies
    the same computer on a truth that is not ours), 8 dispersed flights at 20 Hz flown by the C
    flight computer with a play of 2 m and without it (0, the default). Measured on these eight:
    reversals 174 -> 7.9 a flight, servo travel 324 -> 73 deg; the mean |miss| 6.9 -> 8.7 m (one
    flight out of reach, 51 m either way; the other seven 0.6 -> 2.6 m: the play costs about 2 m
    of accuracy with the coast filter's bias prior at 0.3 m/s^2, 0.5 m at 0.05). Tolerances:
    reversals <= 20 a flight on average (<= 10 % of the play-free count), servo travel <= 40 % of
    the play-free, the mean |miss| at most 2.5 m worse and each flight's at most 6 m worse."""
    from apogee_ctl.fc_export.loop import fly_loop
    from apogee_ctl.flight import dispersed_samples
    samples = dispersed_samples(roro1_ab, 8, 5)
    rows = {}
    for play in (0.0, PLAY_M):
        st = MpcSettings(command_play_m=play)
        out = []
        for i, p in enumerate(samples):
            f = fly_loop(roro1_ab, p, 3048.0, 20.0, seed=[5, i], mpc_settings=st)
            out.append((f.error_m, _reversals(f.log["brake_angle_cmd_rad"]),
                        math.degrees(np.sum(np.abs(np.diff(f.log["brake_angle_rad"]))))))
        rows[play] = np.array(out)
    free, played = rows[0.0], rows[PLAY_M]
    print(f"reversals {free[:, 1].mean():.1f} -> {played[:, 1].mean():.1f}, servo travel {free[:, 2].mean():.0f} -> "
          f"{played[:, 2].mean():.0f} deg, mean |miss| {np.abs(free[:, 0]).mean():.2f} -> {np.abs(played[:, 0]).mean():.2f} m")
    assert played[:, 1].mean() <= 20 and played[:, 1].mean() <= 0.1 * free[:, 1].mean()
    assert played[:, 2].mean() <= 0.4 * free[:, 2].mean()
    assert np.abs(played[:, 0]).mean() <= np.abs(free[:, 0]).mean() + 2.5
    assert np.all(np.abs(played[:, 0]) <= np.abs(free[:, 0]) + 6.0)
