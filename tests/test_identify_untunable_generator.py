"""The untunable benchmark's logs: every truth's channel filters run from the pad.

Reference: the same truth's log with a pad segment, cut at lift-off (its first sample at the clock
offset). A flight computer's filters run on the pad before the log keeps anything; a log without a
pad segment is therefore the log from lift-off of filters that started at rest on the pad. A truth
whose first point is already past the start of the rise (RocketPy's flight begins where the rocket
first moves on the rail, the motor already at tens of m/s^2) must not start the filters there at
rest. The truth here is tests/independent_sim.py's flight with its first points removed, so that
it begins, as RocketPy's does, with the accelerometer at 43 m/s^2; the check is the logged
columns' equality to 1e-9 (noise off), which the generator that started the filters at the
truth's first point missed by up to 33 m/s^2 on a lagged accelerometer.
"""
from __future__ import annotations

import sys
from pathlib import Path

import numpy as np
import pytest

sys.path.insert(0, str(Path(__file__).resolve().parent))
from independent_sim import BRAKE, Hidden, fly, make_log  # noqa: E402

NO_NOISE = {"altitude_agl": 0.0, "accel_axial": 0.0, "pressure": 0.0}


@pytest.fixture(scope="module")
def truth_past_rise():
    tr = fly(Hidden(), BRAKE)
    k = int(np.argmax(tr["accel_axial"] > 40.0))    # the first point past the start of the rise
    cut = {c: (v[k:] if isinstance(v, np.ndarray) and len(v) == len(tr["t"]) else v) for c, v in tr.items()}
    cut["t"] = tr["t"][k:] - tr["t"][k]
    assert cut["accel_axial"][0] > 40.0
    return cut


@pytest.mark.parametrize("lags", [
    {"accel_lag_s": 0.2}, {"altitude_lag_s": 0.16}, {"shared_lag_s": 0.34}, {"altitude_ma_s": 0.1},
])
def test_a_log_without_a_pad_is_the_padded_log_from_lift_off(truth_past_rise, lags):
    # reference: the same truth, channels and filters logged with a 1 s pad and cut at lift-off
    # (samples at or after the clock offset); every column equal to 1e-9 (no noise), 50 Hz
    offset = 0.075
    kw = dict(rate_hz=50, seed=1, noise=NO_NOISE, truth=truth_past_rise, channels=("altitude_agl", "accel_axial"))
    bare, _ = make_log(Hidden(pad_s=0.0, clock_offset_s=offset, **lags), BRAKE, **kw)
    padded, _ = make_log(Hidden(pad_s=1.0, clock_offset_s=offset, **lags), BRAKE, **kw)
    keep = padded["time"] >= offset - 1e-6
    cut = {c: v[keep] for c, v in padded.items()}
    n = min(len(bare["time"]), len(cut["time"]))
    assert n > 100
    assert bare["time"][0] == pytest.approx(offset, abs=1e-12)
    for c in ("time", "altitude_agl", "accel_axial", "brake_angle"):
        np.testing.assert_allclose(bare[c][:n], cut[c][:n], rtol=0, atol=1e-9, err_msg=c)


def test_the_filters_start_at_rest_on_the_pad(truth_past_rise):
    # reference: a first-order filter at rest reads its input; on the pad the accelerometer reads
    # g along the rail (9.75 m/s^2 at the rail's 84 deg), not the truth's first point (43 m/s^2).
    # The lagged (0.3 s) log's first sample, at lift-off, is within 0.2 m/s^2 of it (one 1 ms step
    # of the filter toward 43 m/s^2 moves it 0.11); the filter started at the first point read 43
    cols, _ = make_log(Hidden(accel_lag_s=0.3), BRAKE, rate_hz=50, seed=1, noise=NO_NOISE, truth=truth_past_rise,
                       channels=("accel_axial",))
    assert cols["accel_axial"][0] == pytest.approx(9.75, abs=0.2)


def test_an_accelerometer_error_on_a_log_without_the_accelerometer_is_unseen():
    # reference: the log's own channels; a bias hidden in an accelerometer the log does not carry
    # changes nothing in it, so the right answer is the clean log's (nothing named); the same bias
    # in a log with the accelerometer must be found
    from bench_identify_untunable import score_answer
    draw = {"class": "instrument", "effects": ["accel_bias"], "small": False, "channels": ["pressure"]}
    assert score_answer(draw, "none", [], [], [])["ok"]
    assert not score_answer(draw, "none", [], [], ["accel_one_g_error"])["ok"]
    with_acc = dict(draw, channels=["pressure", "accel_axial"])
    assert not score_answer(with_acc, "none", [], [], [])["ok"]
    assert score_answer(with_acc, "none", [], [], ["accel_one_g_error"])["ok"]


def test_a_clock_read_undecided_is_found_where_hidden_and_a_false_alarm_elsewhere():
    # reference: the scorer's rule for the one instrument error kinematics can only read as the
    # height's gain (the day's air, an altimeter's gain, an accelerometer's scale with bias, or the
    # clock): the clock undecided is found on a log with a hidden clock rate, a miss on a clean log
    # or one with a lag hidden, and no miss where the hidden error is the accelerometer's scale
    # (another reading of the same gain) and its 1 g error is named
    from bench_identify_untunable import score_answer, score_instruments
    base = {"channels": ["altitude_agl", "accel_axial"], "small": False}
    clock = {**base, "class": "instrument", "effects": ["clock_rate"]}
    clean = {**base, "class": "clean", "effects": []}
    lag = {**base, "class": "instrument", "effects": ["altitude_lag"]}
    scale = {**base, "class": "instrument", "effects": ["accel_scale"]}
    assert score_answer(clock, "none", [], [], [], instruments_undecided=["clock_rate"])["ok"]
    assert not score_answer(clock, "none", [], [], [])["ok"]
    assert score_answer(clean, "none", [], [], [])["ok"]
    assert not score_answer(clean, "none", [], [], [], instruments_undecided=["clock_rate"])["ok"]
    assert not score_answer(lag, "none", [], [], ["height_lag_s"], instruments_undecided=["clock_rate"])["ok"]
    assert score_answer(lag, "none", [], [], ["height_lag_s"])["ok"]
    assert score_answer(scale, "none", [], [], ["accel_one_g_error"], instruments_undecided=["clock_rate"])["ok"]
    # the instruments stage alone: the same rule
    assert score_instruments({**clock, "class": "clock_rate"}, set(), {"clock_rate"})["alone"]
    assert not score_instruments({**clean}, set(), {"clock_rate"})["ok"]
    assert score_instruments({**scale, "class": "accel_scale"}, {"accel_one_g_error"}, {"clock_rate"})["alone"]


def test_a_one_channel_lag_read_undecided_is_found_where_a_lag_is_hidden():
    # reference: the scorer's rule for a one-channel log moved in time, which reads a lag of its one
    # channel or its zero off lift-off (``height_lag_s`` undecided): on one channel a lag shared by
    # every channel is that channel's, so a hidden shared lag (or the altitude's own) is found by it;
    # on a clean log, or one whose hidden error is the airframe's, the same reading is a false alarm
    from bench_identify_untunable import score_answer
    one = {"channels": ["pressure"], "small": False}
    shared = {**one, "class": "instrument", "effects": ["shared_lag"]}
    clean = {**one, "class": "clean", "effects": []}
    drag = {**one, "class": "airframe", "effects": ["drag_scale"]}
    assert score_answer(shared, "none", [], [], [], instruments_undecided=["height_lag_s"])["ok"]
    assert not score_answer(shared, "none", [], [], [])["ok"]
    assert not score_answer(clean, "none", [], [], [], instruments_undecided=["height_lag_s"])["ok"]
    assert not score_answer(drag, "cause", ["drag_scale"], [], [], instruments_undecided=["height_lag_s"])["ok"]
    assert score_answer(drag, "cause", ["drag_scale"], [], [])["ok"]
    # on two channels the kinematics check the lag shared by both: the one-channel reading does not stand for it
    two = {**shared, "channels": ["altitude_agl", "accel_axial"]}
    assert not score_answer(two, "none", [], [], [], instruments_undecided=["height_lag_s"])["ok"]
