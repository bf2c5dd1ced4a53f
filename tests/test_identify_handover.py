"""The instruments stage's lags handed to the airframe fit, on logs of a simulator that is not ours.

Reference: tests/independent_sim.py (its own equations, atmosphere, gravity and first-order
filters of the logged channels), each log with a lag hidden in its own terms, alone or beside an
airframe effect. The instruments stage measures the lag from kinematics and the boost's edges; the
airframe fit then lags its predictions of that channel by it (``Data.known_lags``) and no longer
fits a lag of its own there. Before, the airframe fit named the lag a second time (``accel_lag+
altitude_lag``), or leaned on another effect beside it (a 5 % thrust deficit with a lagged
accelerometer answered ``undecided: wind``). Each measured lag is a nuisance of every airframe fit
with the instruments' interval as its prior (``Evaluator.lags``): held to its point estimate, a lag
measured 4 % short left 5-9 m of altitude for an airframe effect to take.
"""
from __future__ import annotations

import sys
from pathlib import Path

import pytest

sys.path.insert(0, str(Path(__file__).resolve().parent))
from independent_sim import BRAKE, Hidden, fly, make_log, to_flightlog  # noqa: E402

ROOT = Path(__file__).resolve().parents[1]
LAG_NAMES = {"altitude_lag", "accel_lag", "altitude_average", "accel_average"}


@pytest.fixture(scope="module")
def model():
    from apogee_ctl.model.config import load_rocket
    from apogee_ctl.model.dynamics import FlightModel
    return FlightModel.from_config(load_rocket(ROOT / "models" / "roro1_airbrakes.toml"))


def _identify(model, hidden, channels, rate_hz):
    from apogee_ctl.identify import identify
    cols, _ = make_log(hidden, BRAKE, rate_hz=rate_hz, seed=3, truth=fly(hidden, BRAKE), channels=channels)
    return identify(model, to_flightlog(cols, "<independent>"))


def test_a_shared_lag_is_named_once_by_the_instruments(model):
    # reference: one 0.3 s first-order filter on the altitude and the accelerometer alike (20 Hz,
    # 2 s of pad) in the independent simulator, no airframe effect. The instruments stage names
    # the shared lag (within 0.03 s) and hands it over on both channels; the airframe answer names
    # nothing (the code before answered accel_lag+altitude_lag beside it)
    res = _identify(model, Hidden(shared_lag_s=0.3, pad_s=2.0), ("altitude_agl", "accel_axial"), 20)
    ins = res.instruments
    assert ins["named"] == ["shared_lag_s"], ins["summary"]
    handed = dict(ins["lags_handed_over"])
    assert set(handed) == {"altitude_agl", "accel_axial"}
    assert all(v == pytest.approx(0.3, abs=0.03) for v in handed.values())
    assert res.verdict in ("none", "negligible"), res.answer
    assert not set(res.effects) & LAG_NAMES
    assert any("predictions lagged by what the instruments stage named" in n for n in res.notes)
    assert not any(k.startswith("instruments:") for k in res.params), res.params   # a nuisance, not an effect


@pytest.mark.parametrize("hidden, channels, rate_hz, cause, name, value, tol", [
    # a 5 % thrust deficit with a 0.14 s accelerometer filter, barometer and accelerometer at 20 Hz
    # (the code before: `undecided: wind` on a drawn rocket, `rail_angle` on this one once the lag
    # was handed over without its pad state); thrust_scale within 0.01
    (Hidden(thrust_scale=0.95, accel_lag_s=0.14), ("pressure", "accel_axial"), 20, "thrust_scale", "thrust_scale",
     0.95, 0.01),
    # 8 % more drag with a 0.3 s filter on every channel, 50 Hz; drag_scale within 0.02
    # (slow: a lag on every channel named once is also test_a_shared_lag_is_named_once_by_the_instruments)
    pytest.param(Hidden(drag_scale=1.08, shared_lag_s=0.3, pad_s=2.0), ("altitude_agl", "accel_axial"), 50,
                 "drag_scale", "drag_scale", 1.08, 0.02, marks=pytest.mark.slow),
])
def test_an_airframe_effect_beside_a_measured_lag_is_the_one_named(model, hidden, channels, rate_hz, cause, name,
                                                                    value, tol):
    # reference: the independent simulator's flight with the airframe effect and the lag hidden
    # (sizes as given); the instruments stage names a lag, the airframe fit names the hidden
    # effect alone, sized within the tolerance, and no lag of its own
    res = _identify(model, hidden, channels, rate_hz)
    assert any(n.endswith("lag_s") for n in res.instruments["named"]), res.instruments["summary"]
    assert res.instruments["lags_handed_over"]
    assert tuple(res.effects) == (cause,), res.answer
    assert res.params[name] == pytest.approx(value, abs=tol)


@pytest.mark.parametrize("clock_offset_s", [
    pytest.param(0.0, marks=pytest.mark.slow),   # (slow: the offset case below holds it, and more)
    # the log's zero 0.092 s after lift-off: the fitted clock offset moves the logged brake command
    # with the channels' samples (before, the command stayed on the log's time, the model's plates
    # opened 0.092 s late and the residual of that timing, 1.2 x the floor, was answered with an
    # airframe effect)
    0.092,
])
def test_an_altitude_lag_without_a_pad_is_the_instruments_and_nothing_else(model, clock_offset_s):
    # reference: a 0.16 s first-order filter on the independent simulator's altitude alone, 100 Hz
    # altitude and accelerometer, no pad segment (the log from lift-off of filters that ran on the
    # pad). The instruments stage names the height's lag (within 0.01 s) and hands it over; the
    # airframe answer is `none` or `negligible` (not `unexplained`) and names no lag of its own
    # (the fit's lag effects of that channel withdrawn). Without the hand-over the lagged altitude
    # stays in the residual or is named a second time
    hidden = Hidden(altitude_lag_s=0.16, pad_s=0.0, clock_offset_s=clock_offset_s)
    res = _identify(model, hidden, ("altitude_agl", "accel_axial"), 100)
    ins = res.instruments
    assert "height_lag_s" in ins["named"], ins["summary"]
    handed = dict(ins["lags_handed_over"])
    assert set(handed) == {"altitude_agl"}
    assert handed["altitude_agl"] == pytest.approx(0.16, abs=0.01)
    assert res.verdict in ("none", "negligible"), res.answer
    assert not set(res.effects) & LAG_NAMES


#: the benchmark's drawn rocket of seed 2026, log 2 (AeroTech M2400T, 17.03 kg, a 1358 m, 26.5 C site,
#: 88.7 deg rail), where a 0.16 s altitude lag handed over answered `unexplained` at 1.03 x the floor
DRAWN = {"dry_mass_kg": 17.032, "motor": "AeroTech_M2400T.eng", "site_elevation_m": 1357.7, "site_temperature_C": 26.54,
         "pad_pressure_Pa": 85525.2, "rail_angle_deg": 88.7}


@pytest.mark.slow
def test_the_residual_left_beside_a_handed_over_lag_is_the_models_on_that_rocket(tmp_path):
    # reference: the independent simulator flying the drawn rocket, the same log (100 Hz altitude
    # and accelerometer, no pad, clock 0.092 s, noise x1) with the 0.16 s altitude lag and without
    # it. The residual left with the lag handed over is the one the same log leaves without any lag
    # (within 0.05 of the floor, not the lag's remainder; the log's 0.092 s clock offset, which the
    # fit finds and moves the samples and the brake command by, is common to both); no lag is named
    # by the airframe fit
    sys.path.insert(0, str(ROOT / "tests"))
    import bench_identify_untunable as bench
    from apogee_ctl.identify import identify
    from apogee_ctl.model.config import load_rocket
    from apogee_ctl.model.dynamics import FlightModel
    model = FlightModel.from_config(load_rocket(bench._toml(DRAWN, tmp_path)))
    truth = bench.fly_truth("independent", Hidden(), bench._truth_rocket(DRAWN))

    def left(**hid):
        cols, _ = make_log(Hidden(clock_offset_s=0.092, **hid), BRAKE, rate_hz=100, seed=3, truth=truth,
                           channels=("altitude_agl", "accel_axial"))
        res = identify(model, to_flightlog(cols, "<independent, drawn rocket>"))
        return res, float(res.floor["left_excess"])
    lagged, l_lag = left(altitude_lag_s=0.16)
    _, l_clean = left()
    assert dict(lagged.instruments["lags_handed_over"])["altitude_agl"] == pytest.approx(0.16, abs=0.01)
    assert l_lag == pytest.approx(l_clean, abs=0.05), (l_lag, l_clean)
    assert not set(lagged.effects) & LAG_NAMES


def test_a_measured_lags_column_is_the_derivative_of_the_predictions(model):
    # reference: central differences of the Evaluator's own predictions (step 1e-4 s) on a 20 Hz
    # altitude and accelerometer log of our simulator; the Jacobian's column of a measured lag
    # shared by both channels agrees within 1e-4 of the column's largest value, and the prior's
    # row is (lag - its value) / its standard deviation
    import dataclasses

    import numpy as np

    from apogee_ctl.identify import synthetic_log
    from apogee_ctl.identify.fit import KNOWN_LAG, Evaluator, prepare
    log, _ = synthetic_log(model, rate_hz=20, channels=("altitude_agl", "accel_axial"), seed=1)
    chans = ("altitude_agl", "accel_axial")
    data = dataclasses.replace(prepare(model, log), known_lags=(("shared_lag_s", 0.3, 0.02, chans),))
    ev = Evaluator(data, ())
    assert ev.names() == [KNOWN_LAG + "shared_lag_s", "clock_offset_s"]
    theta, h = np.array([0.31, 0.01]), 1e-4
    pred = ev.predict(theta)
    for c in chans:
        up, dn = ev.predict(theta + [h, 0.0])[c][0], ev.predict(theta - [h, 0.0])[c][0]
        fd = (up - dn) / (2 * h)
        col = pred[c][1][:, 0]
        assert np.max(np.abs(col - fd)) <= 1e-4 * np.max(np.abs(col)), c
    r, J = ev.residuals(theta)
    assert r[-1] == pytest.approx((0.31 - 0.3) / 0.02)
    assert J[-1].tolist() == pytest.approx([1 / 0.02, 0.0])
    # a lag the instruments gave no finite interval is handed over held at its value, and said so
    # (not dropped); a lag on a channel the log does not have is not handed over
    from apogee_ctl.identify.select import LAG_HELD_SD, _handed_over
    bare = prepare(model, log)
    held = _handed_over(bare, (("height_lag_s", 0.2, 0.0, ("altitude_agl",)), ("accel_lag_s", 0.1, 0.01, ("pressure",))))
    assert held.known_lags == (("height_lag_s", 0.2, LAG_HELD_SD, ("altitude_agl",)),)
    assert "height_lag_s held at its value" in held.notes[-1], held.notes[-1]


#: the benchmark's drawn rocket of seed 2026, independent log 88 (AeroTech M2400T, a 268 m, 17.2 C
#: site, 87.1 deg rail), 50 Hz altitude and accelerometer, 2 s of pad
DRAWN_88 = {"dry_mass_kg": 18.42, "motor": "AeroTech_M2400T.eng", "site_elevation_m": 268.4,
            "site_temperature_C": 17.23, "pad_pressure_Pa": 97714.9, "rail_angle_deg": 87.11}


@pytest.mark.slow
def test_a_lag_measured_short_is_fitted_not_left_to_the_airframe(tmp_path):
    # reference: the independent simulator flying a drawn rocket with one 0.449 s first-order
    # filter on every logged channel (the benchmark's log: clock -0.078 s, noise x0.7), nothing
    # else. The kinematics measure 0.430 s [0.404, 0.456]; held to 0.430 the airframe fit was left
    # 5-9 m of altitude and answered `undecided: wind` (3.1 m/s). With the lag a nuisance under its
    # prior the airframe fit takes it within 0.01 s of the truth and names nothing outside its band
    sys.path.insert(0, str(ROOT / "tests"))
    import bench_identify_untunable as bench
    from apogee_ctl.identify import identify
    from apogee_ctl.model.config import load_rocket
    from apogee_ctl.model.dynamics import FlightModel
    rocket = DRAWN_88
    model = FlightModel.from_config(load_rocket(bench._toml(rocket, tmp_path)))
    hidden = Hidden(shared_lag_s=0.449073, pad_s=2.0, clock_offset_s=-0.078)
    truth = bench.fly_truth("independent", hidden, bench._truth_rocket(rocket))
    noise = {k: v * 0.702 for k, v in bench.NOISE.items()}
    cols, _ = make_log(hidden, BRAKE, rate_hz=50, seed=555668823, noise=noise, truth=truth,
                       channels=("altitude_agl", "accel_axial"))
    res = identify(model, to_flightlog(cols, "<independent, drawn rocket>"))
    assert res.instruments["named"] == ["shared_lag_s"], res.instruments["summary"]
    took = next(n for n in res.notes if "as the airframe fit took them" in n)
    fitted = float(took.split("shared_lag_s ")[1].split(" s")[0])
    assert fitted == pytest.approx(0.449, abs=0.01), took
    assert res.verdict in ("none", "negligible"), res.answer

