"""Identification on logs from a simulator that is not ours (tests/independent_sim.py).

References: the independent simulator's own equations (checked here against ``ambiance`` for its
atmosphere), its hidden effects; the model-form floor of apogee_ctl.identify.localise.
"""
from __future__ import annotations

import sys
from pathlib import Path

import numpy as np
import pytest

sys.path.insert(0, str(Path(__file__).resolve().parent))
from independent_sim import BRAKE, Atmosphere, Hidden, Rocket, fly, make_log, to_flightlog  # noqa: E402

ROOT = Path(__file__).resolve().parents[1]


@pytest.fixture(scope="module")
def model():
    from apogee_ctl.model.config import load_rocket
    from apogee_ctl.model.dynamics import FlightModel
    return FlightModel.from_config(load_rocket(ROOT / "models" / "roro1_airbrakes.toml"))


def test_independent_atmosphere_against_ambiance():
    # reference: ambiance (ISA); the simulator's troposphere from ISA sea-level pad values; 0.1 %
    # (ambiance integrates in geopotential height, the simulator with the pad's gravity: 0.06 % at 6 km)
    ambiance = pytest.importorskip("ambiance")
    atm = Atmosphere(Rocket(pad_elevation_m=0.0, pad_temperature_K=288.15, pad_pressure_Pa=101325.0))
    for h in (0.0, 1000.0, 3000.0, 6000.0):
        rho, a, p = atm.state(h)
        ref = ambiance.Atmosphere(h)
        assert rho == pytest.approx(float(ref.density[0]), rel=1e-3)
        assert a == pytest.approx(float(ref.speed_of_sound[0]), rel=1e-3)
        assert p == pytest.approx(float(ref.pressure[0]), rel=1e-3)


def test_nominal_gap_within_the_floor(model):
    # reference: the independent simulator's nominal braked flight; our model may differ by the
    # floor (FLOOR_ALTITUDE_SHARE of apogee RMS in altitude) and 0.3 % in apogee, not more (on this rocket
    # the two codes differ by about 0.06 % RMS)
    from apogee_ctl.identify.logs import liftoff_time
    from apogee_ctl.identify.localise import FLOOR_ALTITUDE_SHARE
    from apogee_ctl.model.simulate import BrakeSchedule, simulate
    tr = fly(Hidden(), BRAKE)
    r0 = simulate(model, dt=0.01, dt_coast=None)
    t_lo = liftoff_time(r0.t, r0.x, model)
    r = simulate(model, brake=BrakeSchedule(tuple(b[0] + t_lo for b in BRAKE), tuple(b[1] for b in BRAKE)),
                 dt=0.01, dt_coast=None)
    z = np.interp(tr["t"] + t_lo, r.t, r.series("z"))
    assert abs(r.apogee_agl_m / tr["apogee_m"] - 1) < 3e-3
    assert np.sqrt(np.mean((z - tr["z"]) ** 2)) < FLOOR_ALTITUDE_SHARE * tr["apogee_m"]


@pytest.mark.parametrize("kind", ["first_order", "moving_average"])
def test_channel_filter_derivative(kind):
    # reference: central finite differences of the filter itself; 1e-6 relative
    from apogee_ctl.identify.effects import channel_filter
    t = np.arange(0.0, 5.0, 0.02)
    y = np.sin(t) * t**2
    _, _, d = channel_filter(kind, 0.37, t, y, np.zeros((len(t), 0)))
    e = 1e-6
    fd = (channel_filter(kind, 0.37 + e, t, y, np.zeros((len(t), 0)))[0]
          - channel_filter(kind, 0.37 - e, t, y, np.zeros((len(t), 0)))[0]) / (2 * e)
    assert np.max(np.abs(fd - d)) < 1e-6 * np.max(np.abs(y))
    # and the filter against the independent simulator's own first-order filter / window mean
    from independent_sim import _first_order, _moving_average
    ref = _first_order(t, y, 0.37) if kind == "first_order" else _moving_average(t, y, 0.37)
    assert np.max(np.abs(channel_filter(kind, 0.37, t, y, np.zeros((len(t), 0)))[0] - ref)[20:]) < 2e-3 * np.max(np.abs(y))


def test_floor_from_rocket_file_and_command_line(tmp_path):
    # reference: the [identify] table and --floor as written; a bad value is a one-line error
    from apogee_ctl.cli.identify import _floor_arg
    from apogee_ctl.model.config import load_rocket
    from apogee_ctl.errors import ModelError
    text = (ROOT / "models" / "roro1_airbrakes.toml").read_text().replace(
        'file = "motors/', f'file = "{ROOT}/models/motors/').replace("floor_altitude_m = 2.0", "floor_altitude_m = 4.5")
    (tmp_path / "r.toml").write_text(text)
    assert load_rocket(tmp_path / "r.toml").identify.floor_altitude_m == 4.5
    assert _floor_arg("altitude_agl=3,accel_axial=0.8") == {"altitude_agl": 3.0, "accel_axial": 0.8}
    for bad in ("altitude=3", "altitude_agl=x", "altitude_agl=-1"):
        with pytest.raises(ModelError, match="--floor"):
            _floor_arg(bad)


@pytest.mark.slow   # (the written correction table is flown in tests/test_identify_extend.py)
def test_drag_correction_table_is_read_by_the_model(model, tmp_path):
    # reference: a constant correction factor 1.1 is a drag_scale of 1.1 (same equations); 1e-6
    from apogee_ctl.model.config import load_rocket
    from apogee_ctl.model.dynamics import FlightModel
    from apogee_ctl.model.simulate import simulate
    text = (ROOT / "models" / "roro1_airbrakes.toml").read_text().replace(
        'file = "motors/', f'file = "{ROOT}/models/motors/')
    (tmp_path / "b.toml").write_text(text + "\n[effects]\ndrag_correction = [[0.1, 1.1], [0.5, 1.1], [1.0, 1.1]]\n")
    p = np.array(model.p_default, float)
    p[model.param_names.index("drag_scale")] = 1.1
    ra = simulate(model, p, compile=False)   # interpreted: no compile of a one-off model
    rb = simulate(FlightModel.from_config(load_rocket(tmp_path / "b.toml")), compile=False)
    assert rb.apogee_agl_m == pytest.approx(ra.apogee_agl_m, rel=1e-6)


def _identify(model, hidden, seed=0, **kw):
    from apogee_ctl.identify import identify
    cols, tr = make_log(hidden, BRAKE, seed=seed)
    return identify(model, to_flightlog(cols), **kw), tr


def test_clean_foreign_log_is_none(model):
    # reference: the independent simulator with nothing hidden: the residual is the two codes'
    # model-form gap, within the floor: `none`, and the note says so
    res, _ = _identify(model, Hidden(), effects=["drag_scale", "thrust_scale", "altimeter_scale"])
    assert res.cause == "none"
    assert any("within the model's accuracy" in n for n in res.notes)
    assert set(res.floor["rms"]) == {"altitude_agl", "accel_axial"}
    assert "rail+boost" in res.localisation["phase_rms_before"]


@pytest.mark.slow
def test_foreign_brake_plate_law(model):
    # reference: plates flown with sin^2 instead of sin^3 by the independent simulator: the
    # brake_exponent effect (d = -1 +- 0.15: the two codes' brake models differ in their
    # boundary-layer factor) is named, in its ambiguity set with brake_mach on this one schedule
    res, _ = _identify(model, Hidden(brake_exponent=2.0), effects=["brake_exponent", "brake_cd0_scale",
                                                                     "brake_cd_angle", "drag_scale"])
    assert res.cause == "brake_exponent"
    assert res.params["brake_exponent_delta"] == pytest.approx(-1.0, abs=0.15)
    assert any(k.startswith("brake step") for k in res.localisation["phase_rms_before"])


#: a burn 15 % longer at the same impulse: our model keeps the lower base drag of a burning motor over
#: the longer burn, the independent simulator has one drag table for the whole flight (a model-form gap
#: between the two codes). It was a strict expected failure (burn_time alone predicted the held-out
#: apogee 7 m high and came with a 0.56 % drag scale); on the code since the instruments stage's
#: launch nuisance and the altitude gain's air band it is right on 4 of 5 seeds (burn_time, alone or
#: with a brake effect, within 0.01 of 1.15; seed 3 answers `none` with the clock at -0.21 s; which
#: change moved it was not traced)
LIBRARY = ["drag_scale", "drag_mach", "thrust_scale", "thrust_shape", "burn_stretch",
           "mass", "brake_lag", "brake_exponent", "brake_cd0_scale", "brake_mach", "accel_bias", "altimeter_offset",
           "altitude_lag", "accel_lag", "air_temperature", "clock_offset"]


@pytest.mark.slow
@pytest.mark.parametrize("case", LIBRARY + ["clean", "clean_baro"])
def test_foreign_hidden_effect_over_seeds(model, case):
    # reference: the independent simulator's hidden effect (tests/bench_identify_foreign.py's
    # cases: a front-loaded burn at the same impulse, a 15 % longer burn, a day 10 K warmer on a
    # barometer-only log, a log whose zero is 0.5 s before lift-off, ...); the exact cause (or an
    # ambiguity set holding it; for the clock, the offset found within 0.05 s and nothing named; a
    # sensor error named by the instruments stage, which runs first, counts) in at least 4 of 5
    # noise seeds; `none` in every clean seed (nothing named by either stage)
    from bench_identify_foreign import run_case
    rows = [run_case(model, case, s) for s in range(5)]
    need = 5 if case.startswith("clean") else 4
    assert sum(bool(r["ok"]) for r in rows) >= need, rows


@pytest.mark.parametrize("k, spread_K, verdict", [
    (0.008, 5.0, "negligible"),          # 2.5 K of air: within the day's +-5 K
    (-0.04, 5.0, "cause"),               # 12 K: outside it, the altimeter's
    # the air known (a sounding): the altimeter's; the kinematic check then reads the gain as the
    # accelerometer's scale (-1.0 % [-1.5, -0.5] named alone): on this 20 Hz log without a pad the
    # error at 1 g is measured -0.067 [-0.118, -0.015] m/s^2, which holds the scale's own (-0.099) and
    # excludes the gain's (none), so the data, not the rule, names the scale
    pytest.param(0.008, 0.3, "cause", marks=[pytest.mark.slow, pytest.mark.xfail(
        strict=True, reason="with a sounding the instruments stage names the accelerometer's scale for an altimeter "
                            "gain: the 1 g error it measures agrees with the scale, not with the gain")]),
])
def test_altitude_gain_judged_against_the_days_air(model, k, spread_K, verdict):
    # reference: the independent simulator's altitude channel read (1 + k) x its geometric height,
    # hidden from identify (20 Hz, altitude and accelerometer). A barometric altimeter's gain is the
    # day's air temperature (k = dT / T): with the site's +-5 K spread, a gain of +0.8 % is a day
    # 2.5 K warm, not an instrument fault (before, it was named a cause); -4 % lies outside any day
    # the spread allows. The gain is sized within 10 % either way
    res, _ = _identify_at(model, Hidden(altimeter_scale=k), rate_hz=20, temp_spread_K=spread_K)
    assert res.cause == "altimeter_scale", res.answer
    assert res.params["altimeter_scale"] == pytest.approx(k, rel=0.1)
    assert res.verdict == verdict, res.answer
    assert not set(res.instruments["named"]) & {"accel_bias", "accel_scale"}, res.answer   # the altimeter's, not these
    if verdict == "negligible":
        assert res.answer.startswith("none: altimeter_scale") and "day's air" in res.answer
        assert res.relevance["gain_of_air"] == pytest.approx(spread_K / 308.15, rel=0.02)


def _identify_at(model, hidden, rate_hz, seed=1, **kw):
    from apogee_ctl.identify import identify
    cols, tr = make_log(hidden, BRAKE, seed=seed, rate_hz=rate_hz)
    return identify(model, to_flightlog(cols), **kw), tr


@pytest.mark.parametrize("hidden, lag", [(Hidden(shared_lag_s=0.45), 0.45),
                                         pytest.param(Hidden(clock_offset_s=0.5), 0.5, marks=pytest.mark.slow),
                                         pytest.param(Hidden(clock_offset_s=-0.5), None, marks=pytest.mark.slow)])
def test_a_lag_on_the_one_channel_is_said_with_the_logs_zero(model, hidden, lag, capsys):
    # reference: the independent simulator's barometer-only log (50 Hz) with a 0.45 s first-order
    # filter on its one channel, or a log whose zero is 0.5 s before (or after) lift-off. To first
    # order a lag is a time shift (its second-order part, about 10 m through the boost's edges, is
    # under the model's accuracy): the log is moved, and the answer says both readings with the
    # size (within 0.06 s), except where the log's rise comes early, which no filter gives
    from apogee_ctl.identify import identify
    cols, _ = make_log(hidden, BRAKE, seed=1, rate_hz=50, channels=("pressure",))
    res = identify(model, to_flightlog(cols))
    readings = [e for e in res.instruments["estimates"] if e["name"] == "height_lag_s"]
    if lag is None:
        assert "lags by about" not in res.answer, res.answer
        assert not readings, readings
        return
    assert "its zero is not lift-off, or its one channel (pressure) lags by about" in res.answer, res.answer
    said = float(res.answer.split("lags by about ")[1].split(" s")[0])
    assert said == pytest.approx(lag, abs=0.06), res.answer
    # the same reading in the instruments section, undecided (one channel: not checked by kinematics)
    assert [e["verdict"] for e in readings] == ["undecided"], res.instruments["estimates"]
    assert readings[0]["value"] == pytest.approx(said, abs=0.005)
    assert "undecided: height_lag_s" in res.instruments["summary"]
    # and the command line prints it (no interval: "-")
    from apogee_ctl.cli.identify import _print_instruments
    _print_instruments(res.instruments)
    out = capsys.readouterr().out
    assert "height_lag_s" in out and "95 % [-, -]  undecided" in out, out
