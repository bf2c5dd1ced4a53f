"""The instruments stage (kinematics only) on logs of a simulator that is not ours.

Reference: tests/independent_sim.py (its own equations, atmosphere, gravity and filters), each log
with one instrument error hidden in its own terms; the stage must find it, name it (its 95 %
interval outside the negligible band of 1 m/s of the flight computer's speed) and size it. The
heights of these logs are geometric: the check is told so by a small temperature spread (0.3 K:
a sounding), since a barometric height's gain (+-5 K, 1.6 %) leaves bias and scale apart
undecided (only their sum at 1 g, bias + scale x g, is measured then).
"""
from __future__ import annotations

import sys
from pathlib import Path

import pytest

sys.path.insert(0, str(Path(__file__).resolve().parent))
from independent_sim import BRAKE, Hidden, fly, make_log, to_flightlog  # noqa: E402

ROOT = Path(__file__).resolve().parents[1]
SOUNDING_K = 0.3


@pytest.fixture(scope="module")
def model():
    from apogee_ctl.model.config import load_rocket
    from apogee_ctl.model.dynamics import FlightModel
    return FlightModel.from_config(load_rocket(ROOT / "models" / "roro1_airbrakes.toml"))


@pytest.fixture(scope="module")
def truth():
    return fly(Hidden(), BRAKE)


def _check(model, truth, hidden, seed=1, rate_hz=50.0, **kw):
    from apogee_ctl.identify.instruments import check_instruments
    cols, _ = make_log(hidden, BRAKE, seed=seed, truth=truth, rate_hz=rate_hz)
    return check_instruments(model, to_flightlog(cols), temp_spread_K=kw.pop("spread", SOUNDING_K), **kw)


def test_clean_foreign_log_names_no_instrument(model, truth):
    # reference: a clean independent-simulator log; nothing named (lags and the 1 g error inside their bands)
    ins = _check(model, truth, Hidden())
    assert ins.named == ()
    assert ins.get("accel_one_g_error").verdict == "negligible"
    assert ins.get("shared_lag_s").verdict == "negligible"


@pytest.mark.parametrize("hidden, name, size, tol", [
    (Hidden(accel_bias=0.3, pad_s=2.0), "accel_one_g_error", 0.3, 0.06),     # bias: 0.3 m/s^2 at 1 g
    (Hidden(accel_scale=0.03), "accel_one_g_error", 0.03 * 9.80, 0.06),       # scale 3 %: 0.29 m/s^2 at 1 g
    (Hidden(altitude_lag_s=0.3), "height_lag_s", 0.3, 0.03),
    (Hidden(accel_lag_s=0.15), "accel_lag_s", 0.15, 0.05),
])
def test_hidden_instrument_error_is_found_named_and_sized(model, truth, hidden, name, size, tol):
    # reference: the hidden error's size in the independent simulator; tolerance as given (m/s^2, s)
    # and nothing else named but what the same error is (bias and the 1 g error are one reading)
    ins = _check(model, truth, hidden)
    e = ins.get(name)
    assert e.verdict == "named", ins.summary()
    assert e.value == pytest.approx(size, abs=tol)
    assert {x.name for x in ins.named} <= {name, "accel_bias", "accel_scale"}


def test_a_lag_on_every_channel_is_named_shared(model, truth):
    # reference: one 0.4 s first-order filter on altitude and accelerometer alike in the independent
    # simulator; named as the shared lag (not one channel's), its size within 10 % (both edges of the
    # boost against the motor file read it 0.39 s)
    ins = _check(model, truth, Hidden(shared_lag_s=0.4))
    assert ins.get("shared_lag_s").verdict == "named"
    assert ins.get("shared_lag_s").value == pytest.approx(0.4, rel=0.1)
    assert ins.get("height_lag_s").verdict != "named" and ins.get("accel_lag_s").verdict != "named"


@pytest.fixture(scope="module")
def long_ascents():
    # a sleeker airframe (a third of the drag): a 27.6 s ascent to 4147 m in both truths
    from third_sim import fly_third
    return {"independent": fly(Hidden(drag_scale=0.35), BRAKE), "third": fly_third(Hidden(drag_scale=0.35), BRAKE)}


@pytest.mark.parametrize("sim, seed", [("independent", 3), ("third", 2), ("third", 4)])
def test_no_accelerometer_error_named_on_a_clean_long_ascent_with_a_barometric_gain(model, long_ascents, sim, seed):
    # reference: clean 100 Hz logs (no instrument error, no pad segment) of a 27.6 s ascent in the
    # independent simulator and the third truth; the height's gain has its +-5 K spread. These
    # seeds once had bias and scale named together (about +0.25 m/s^2 and -2.9 %, no error at
    # 1 g) along the line a height gain draws, and once with intervals 14x too tight from a stale
    # Jacobian; nothing may be named, and bias and scale apart are undecided (the air's temperature)
    from apogee_ctl.identify.instruments import check_instruments
    cols, _ = make_log(Hidden(), BRAKE, seed=seed, truth=long_ascents[sim], rate_hz=100)
    ins = check_instruments(model, to_flightlog(cols))
    assert ins.named == (), ins.summary()
    assert ins.get("accel_one_g_error").verdict != "named"
    assert "air temperature" in ins.get("accel_scale").meaning or ins.get("accel_scale").verdict == "negligible"


#: a drawn rocket of the untunable benchmark's ranges whose motor (Cesaroni M1670: a long, sloping
#: tail-off) the burnout edge alone, its time scale free, read as a lag of 0.7-1.0 s, undecided, for a
#: 0.25 s lag on every channel or on the accelerometer alone
DRAWN = {"dry_mass_kg": 18.2, "motor": "Cesaroni_M1670.eng", "site_elevation_m": 600.0, "site_temperature_C": 20.0,
         "pad_pressure_Pa": 94300.0, "rail_angle_deg": 86.0}


@pytest.fixture(scope="module")
def drawn(tmp_path_factory):
    from bench_identify_untunable import _toml, _truth_rocket
    from apogee_ctl.model.config import load_rocket
    from apogee_ctl.model.dynamics import FlightModel
    m = FlightModel.from_config(load_rocket(_toml(DRAWN, tmp_path_factory.mktemp("drawn"))))
    return m, _truth_rocket(DRAWN), {}


def _drawn_log(truth, hidden, rate_hz, channels=("altitude_agl", "accel_axial")):
    cols, _ = make_log(hidden, BRAKE, rate_hz=rate_hz, seed=7, truth=truth, channels=channels)
    return to_flightlog(cols)


@pytest.mark.parametrize("sim", ["independent", "rocketpy"])
@pytest.mark.parametrize("hidden, name, others", [
    (Hidden(shared_lag_s=0.25, pad_s=2.0), "shared_lag_s", ("accel_lag_s", "height_lag_s")),
    (Hidden(accel_lag_s=0.25, pad_s=2.0), "accel_lag_s", ("shared_lag_s", "height_lag_s")),
])
def test_shared_lag_told_from_the_accelerometers_own_on_a_drawn_rocket(drawn, sim, hidden, name, others):
    # reference: a 0.25 s first-order filter on every channel, or on the accelerometer alone, hidden
    # in a 20 Hz log of the independent simulator or RocketPy (their own equations; the motor file
    # flown as written); the stage names that lag and no other, its size within 0.03 s (12 %: RocketPy's
    # mass flow and thrust interpolation round the edges a little differently from the file)
    from apogee_ctl.identify.instruments import check_instruments
    model, rocket, flights = drawn
    if sim not in flights:
        if sim == "rocketpy":
            pytest.importorskip("rocketpy")
            from rocketpy_sim import fly_rocketpy
            flights[sim] = fly_rocketpy(Hidden(), BRAKE, rocket)
        else:
            flights[sim] = fly(Hidden(), BRAKE, rocket)
        flights[sim].setdefault("rail_elevation_deg", rocket.rail_elevation_deg)
    truth = flights[sim]
    ins = check_instruments(model, _drawn_log(truth, hidden, 20))
    e = ins.get(name)
    assert e.verdict == "named", ins.summary()
    assert e.value == pytest.approx(0.25, abs=0.03)
    assert all(ins.get(o).verdict != "named" for o in others), ins.summary()


def test_barometric_gain_leaves_bias_and_scale_apart_undecided(model, truth):
    # reference: kinematics (bias and scale enter pad and flight as bias + scale x g; apart only
    # through the height's gain): with the +-5 K spread the 1 g error is named, bias alone is not
    ins = _check(model, truth, Hidden(accel_scale=0.03), spread=5.0)
    assert ins.get("accel_one_g_error").verdict == "named"
    assert ins.get("accel_bias").verdict == "undecided"


def test_a_single_channel_says_what_it_cannot_check(model, truth):
    # reference: a barometer-only log has nothing to integrate against
    from apogee_ctl.identify.instruments import check_instruments
    cols, _ = make_log(Hidden(), BRAKE, seed=1, truth=truth, channels=("pressure",))
    ins = check_instruments(model, to_flightlog(cols))
    assert ins.estimates == ()
    assert any("single channel (pressure)" in u and "bias, scale" in u for u in ins.unchecked)


def test_an_accelerometer_alone_names_its_total_lag(model, truth):
    # reference: a 0.3 s filter on every channel of the independent simulator, the log holding only
    # the accelerometer (20 Hz): its total lag is named from the boost's edges within 0.03 s, and the
    # log says it cannot tell a shared lag from the accelerometer's own
    from apogee_ctl.identify.instruments import check_instruments
    cols, _ = make_log(Hidden(shared_lag_s=0.3), BRAKE, seed=1, truth=truth, channels=("accel_axial",), rate_hz=20)
    ins = check_instruments(model, to_flightlog(cols))
    e = ins.get("accel_lag_s")
    assert e.verdict == "named" and e.value == pytest.approx(0.3, abs=0.03)
    assert any("cannot be told from the accelerometer's own" in u for u in ins.unchecked)
    assert ins.to_json()["named"] == ["accel_lag_s"]


def test_identify_reports_instruments_first_and_honest_answers(model, truth):
    # reference: the independent simulator's log with a 0.3 m/s^2 bias and a pad segment; the
    # instruments stage leads the answer and the JSON; the verdict is one of the honest answers
    from apogee_ctl.identify import identify
    cols, _ = make_log(Hidden(accel_bias=0.3, pad_s=2.0), BRAKE, seed=1, truth=truth)
    res = identify(model, to_flightlog(cols))
    js = res.to_json()
    assert "accel_one_g_error" in js["instruments"]["named"]
    assert res.answer.startswith("instruments: ") and "accel_one_g_error" in res.answer.split(";")[0]
    assert res.verdict in ("none", "negligible", "undecided", "unexplained", "cause")
    assert set(js["floor"]["sensitivity"]) >= {"half", "twice", "depends"} and js["floor"]["stands_for"]


def test_window_open_ends_and_no_apogee_from_a_climbing_window(model, truth, tmp_path, capsys):
    # reference: the log as written; '2:' and ':12' are windows (either end open); a window ending at
    # 12 s (before apogee, 25 s) reports no measured apogee, no apogee error and no official reading
    import numpy as np
    cols, _ = make_log(Hidden(), BRAKE, seed=1, truth=truth)
    path = tmp_path / "log.csv"
    names = ["time", "altitude_agl", "accel_axial", "brake_angle"]
    header = "time [s],altitude_agl [m],accel_axial [m/s^2],brake_angle [rad]"
    np.savetxt(path, np.column_stack([cols[n] for n in names]), delimiter=",", header=header, comments="")
    from apogee_ctl.logs.flightlog import parse_window, read_log
    log = read_log(path)
    assert log.window(*parse_window("2:"))["altitude_agl"].t[0] >= 2.0
    w = log.window(*parse_window(":12"))
    assert w["altitude_agl"].t[-1] <= 12.0
    from apogee_ctl.identify.fit import prepare
    d = prepare(model, w)
    assert d.apogee_measured_m is None and any("still climbing" in n for n in d.notes)
    from apogee_ctl.cli import main
    rc = main(["identify", str(ROOT / "models" / "roro1_airbrakes.toml"), str(path), "--window", "2:", "--no-progress",
               "--effects", "drag_scale"])
    text = capsys.readouterr().out
    assert rc == 0
    assert "instruments" in text and "verdict" in text and "window 2 to the log's end" in text



def test_a_real_flight_from_a_vertical_rail_is_fitted_and_not_judged_when_it_does_not_close():
    # reference: NDRT 2020's measured log (models/logs, MIT; its file's rail vertical, 90 deg, no
    # pad segment). A gravity turn from exactly vertical jumps against any tilt once the
    # accelerometer's speed has gone (this accelerometer's path runs out before the altimeter's
    # apogee): the fit's finite differences in the rail's angle were 1e10 times the others', it
    # stalled at its start and reported every accelerometer error as 0 [-6e-23, 6e-23], negligible.
    # Now the fit leaves its start (its cost at least halved) and, the relation not closing
    # (the height residual over 100 x its noise), nothing resting on it is judged or named
    import numpy as np

    from apogee_ctl import FlightModel, load_rocket
    from apogee_ctl.identify.instruments import check_instruments
    from apogee_ctl.logs.flightlog import read_log
    model = FlightModel.from_config(load_rocket(ROOT / "models" / "ndrt_2020.toml"))
    ins = check_instruments(model, read_log(ROOT / "models" / "logs" / "ndrt_2020_flight_data.csv",
                                            atmosphere=model.atmosphere))
    chi2 = float(ins.notes[0].split("chi2/dof ")[1].split(",")[0])
    assert chi2 < 540.0 / 2, ins.notes
    assert any("does not close" in n for n in ins.notes), ins.notes
    assert ins.named == ()
    for name in ("accel_bias", "accel_scale", "accel_one_g_error", "height_lag_s"):
        e = ins.get(name)
        assert e.verdict == "not checked", (name, e)
        assert e.ci95[1] - e.ci95[0] > 1e-6 or not np.all(np.isfinite(e.ci95)), (name, e)
    assert "not checked (the kinematic relation does not close)" in ins.summary()


def test_rise_gap_is_the_uniform_phase_of_a_step_and_the_corners_of_a_ramp():
    # reference: the variance of a uniform distribution, w^2 / 12: a specific force stepping from
    # rest (g) to 97 m/s^2 at a uniformly drawn phase inside one 50 ms sample gap; the speed the
    # true step holds beyond the linear interpolation of the samples has mean 0 and spread
    # (97 - g) 0.05 / sqrt(12) = 1.27 m/s (within 2 %). And the trapezoid rule's error at a corner
    # whose slopes differ by ds, ds u (dt - u) / 2 for the sample u before it: a ramp of 1300 m/s^3
    # for 75 ms onto a plateau sampled at 20 Hz, 20 ms into the rise, gains 0.39 m/s at lift-off
    # and loses 0.146 at the plateau, -0.244 m/s in all (within 0.03), when its samples pin the
    # phase; over a uniform phase the two corners cancel (within 0.02)
    import numpy as np
    from apogee_ctl.identify.boost_edges import rise_gap
    ge, a1, dt = 9.8, 97.0, 0.05
    tm = np.arange(0.0, 2.0, 1e-5)
    step = np.where(tm < 1.0, 0.0, a1)
    mean, sd = rise_gap(tm, step, ge, dt)
    assert abs(mean) < 0.02 * sd
    assert sd == pytest.approx((a1 - ge) * dt / 12 ** 0.5, rel=0.02)
    ramp = np.clip(ge + 1300.0 * (tm - 1.0), 0.0, ge + 1300.0 * 0.075)
    assert abs(rise_gap(tm, ramp, ge, dt)[0]) < 0.02
    first = [ge, ge + 1300.0 * 0.02, ge + 1300.0 * 0.07, ge + 1300.0 * 0.075]
    mean, sd = rise_gap(tm, ramp, ge, dt, first, sigma_a=0.3)
    assert mean == pytest.approx(-0.39 + 0.14625, abs=0.03) and sd < 0.1, (mean, sd)


def test_liftoff_is_the_rises_foot_whatever_the_pads_noise(model):
    # reference: a 10 Hz accelerometer at rest on the rail for 2 s (g along the rail plus white
    # noise of 0.35 m/s^2), lift-off exactly at the sample at t = 0, 97 m/s^2 from the next sample
    # on. The reconstruction starts at the rise's foot, the rest sample at t = 0, in every one of
    # 200 noise seeds (to 1e-9 s); and its speed 1 s later is the noise-free log's within the
    # noise's own integral (4 sigma of 0.35 m/s^2 x sqrt(0.1 s x 1 s)). A walk back while a sample
    # merely exceeds g followed the pad's noise: half the seeds started 0.1-0.3 s early, and the
    # launch's speed prior, placed in the gap after the start, was given on the pad (a clock
    # reading biased by -0.0011 on 10 Hz logs of the independent simulator and the third truth)
    import math
    import numpy as np
    from apogee_ctl.identify.kinematics import gravity_line, path_elevation, reconstruct
    ge = gravity_line(model)[0] * math.sin(path_elevation(math.radians(model.cfg.site.rail_angle_deg)))
    t = np.round(np.arange(-2.0, 3.0, 0.1), 9)
    clean = np.where(t <= 0.0, ge, 97.0)
    theta = np.zeros(8)
    v_clean = reconstruct(model, t, clean, theta, 1.0, 0.35)
    assert v_clean["t_lift"] == pytest.approx(0.0, abs=1e-9)
    rng = np.random.default_rng(7)
    for seed in range(200):
        noisy = clean + rng.normal(0.0, 0.35, len(t))
        rec = reconstruct(model, t, noisy, theta, 1.0, 0.35)
        assert rec["t_lift"] == pytest.approx(0.0, abs=1e-9), (seed, rec["t_lift"])
        assert abs(rec["v"][-1] - v_clean["v"][-1]) < 4 * 0.35 * math.sqrt(0.1 * 1.0), seed
    # and a log at rest throughout has no lift-off: its path stays on the pad (no step is flown)
    rest = reconstruct(model, t, np.full(len(t), ge) + rng.normal(0.0, 0.35, len(t)), theta, 3.0, 0.35)
    assert not np.any(rest["h"]) and not np.any(rest["v"])


@pytest.mark.parametrize("sim", ["independent", "third"])
def test_no_one_g_error_named_on_clean_low_rate_logs(model, truth, sim):
    # reference: clean 10 Hz logs (altitude and accelerometer, no pad) of the independent simulator
    # and the third truth, noise seeds 1, 2 and 4. The thrust rises within one 0.1 s sample gap,
    # which the linear interpolation of the samples halves: before the launch's speed was a
    # nuisance with that gap's spread, these logs had a 1 g error of -0.13 to -0.15 m/s^2 named
    # (it fell to -0.03 at 50-100 Hz). Nothing may be named, the 1 g error within 0.08 m/s^2 of zero
    from apogee_ctl.identify.instruments import check_instruments
    from third_sim import fly_third
    tr = truth if sim == "independent" else fly_third(Hidden(), BRAKE)
    for seed in (1, 2, 4):
        cols, _ = make_log(Hidden(), BRAKE, seed=seed, truth=tr, rate_hz=10)
        ins = check_instruments(model, to_flightlog(cols))
        assert ins.named == (), (seed, ins.summary())
        assert abs(ins.get("accel_one_g_error").value) < 0.08, (seed, ins.summary())
        assert "rise's corner" in ins.get("launch_dv_mps").meaning


def test_a_bias_is_still_named_at_ten_hertz(model, truth):
    # reference: a 0.3 m/s^2 bias with a 2 s pad in a 10 Hz log of the independent simulator: the
    # launch's nuisance widens the flight's part, the pad's reading still names it (within 0.06 m/s^2)
    ins = _check(model, truth, Hidden(accel_bias=0.3, pad_s=2.0), rate_hz=10)
    e = ins.get("accel_one_g_error")
    assert e.verdict == "named", ins.summary()
    assert e.value == pytest.approx(0.3, abs=0.06)


@pytest.mark.parametrize("k", [-0.05, -0.04])
def test_an_altimeters_gain_is_not_named_the_accelerometers(model, truth, k):
    # reference: the independent simulator's altitude channel reading (1 + k) x its height (a
    # standard-atmosphere altimeter on this 35 C day reads about 5 % low), the accelerometer true,
    # 20 Hz. Kinematically that gain is an accelerometer of scale -k with bias k g (no error at 1 g);
    # outside the day's air spread it showed as bias -0.45 to -0.52 m/s^2 with scale +3.6 to +4.5 %,
    # both named. Neither may be named: both undecided, the height's gain said as the other reading
    # (within 0.01 of k), and the 1 g error not named
    ins = _check(model, truth, Hidden(altimeter_scale=k), rate_hz=20, spread=5.0)
    assert ins.named == (), ins.summary()
    for name in ("accel_bias", "accel_scale"):
        e = ins.get(name)
        assert e.verdict == "undecided" and "line a height gain draws" in e.meaning, e.meaning
    gain = float(ins.get("accel_scale").meaning.split("the height channel reading ")[1].split(" x")[0]) - 1
    assert gain == pytest.approx(k, abs=0.01)


@pytest.mark.parametrize("sim, rate", [("independent", 0.005), ("third", -0.004)])
def test_a_clock_rate_is_given_as_the_height_gains_reading(model, truth, sim, rate):
    # reference: the hidden clock of the independent simulator or the third truth (log time =
    # (1 + r) x true time), 50 Hz altitude and accelerometer, the site's +-5 K air spread; on the
    # log's clock the height reads (1 + r)^-2 x the accelerometer's, which a day's air or an
    # altimeter's gain also gives. The stage names nothing, gives the clock as an undecided reading
    # of that gain with the hidden rate inside its interval (and within 25 % of it), and on the same
    # flight logged on a true clock (noise seeds 1 and 2) gives no clock reading at all
    from apogee_ctl.identify.instruments import check_instruments
    from third_sim import fly_third
    tr = truth if sim == "independent" else fly_third(Hidden(), BRAKE)
    for hidden in (Hidden(clock_rate=rate), Hidden()):
        for seed in (1, 2):
            cols, _ = make_log(hidden, BRAKE, seed=seed, truth=tr, rate_hz=50)
            ins = check_instruments(model, to_flightlog(cols), temp_spread_K=5.0)
            clock = ins.get("clock_rate")
            assert ins.named == (), (seed, ins.summary())
            if hidden.clock_rate:
                assert clock.verdict == "undecided" and "true clock" in clock.meaning, (seed, clock)
                assert clock.ci95[0] <= rate <= clock.ci95[1] and clock.value == pytest.approx(rate, rel=0.25), clock
            else:
                assert clock.verdict != "undecided", (seed, clock)


@pytest.mark.parametrize("one_g, verdict", [
    ((0.0, -0.02, 0.02, "negligible"), "undecided"),   # the scale's own 1 g error (-0.098) excluded: the gain's line
    ((-0.07, -0.12, -0.02, "undecided"), "named"),     # it holds -0.098: the scale stands
    ((-0.10, -0.13, -0.07, "named"), "named"),         # a 1 g error measured: the scale stands
])
def test_a_scale_alone_whose_one_g_error_is_refuted_lies_on_the_gain_line(one_g, verdict):
    # reference: kinematics (a height gain c reads as scale -c with bias c g, no error at 1 g; an
    # accelerometer's own scale k errs by k g at 1 g). A scale of -1.0 % named alone is undecided
    # only when the measured 1 g error's interval excludes its own -0.098 m/s^2
    from apogee_ctl.identify.instruments import Estimate, _on_the_height_gain_line
    est = [Estimate("accel_bias", 0.03, (-0.02, 0.09), "m/s^2", 0.04, 0.0, (0.0, 0.0), "undecided"),
           Estimate("accel_scale", -0.010, (-0.015, -0.005), "-", 0.003, 0.0, (0.0, 0.0), "named"),
           Estimate("accel_one_g_error", one_g[0], one_g[1:3], "m/s^2", 0.04, 0.0, (0.0, 0.0), one_g[3])]
    out = {e.name: e for e in _on_the_height_gain_line(est, 0.010, 300.0)}
    assert out["accel_scale"].verdict == verdict
    assert out["accel_bias"].verdict == "undecided" and out["accel_one_g_error"].verdict == one_g[3]
    if verdict == "undecided":
        assert "line a height gain draws" in out["accel_scale"].meaning and "clock" in out["accel_scale"].meaning


def test_a_height_gain_reaching_minus_one_gives_no_clock_reading():
    # reference: a clock fast by r reads the height gain (1 + r)^-2 - 1 > -1 for every finite r: a
    # gain whose interval reaches -1 (a height that does not rise with the accelerometer's) has no
    # clock reading, and is said so rather than clamped to a 1000x clock
    import numpy as np
    from apogee_ctl.identify.instruments import Estimate, _clock_reading
    one_g = Estimate("accel_one_g_error", 0.0, (-0.02, 0.02), "m/s^2", 0.04, 0.0, (0.0, 0.0), "negligible")
    ta = np.linspace(0.0, 20.0, 401)
    aa = np.where(ta < 3.0, 100.0, -10.0)
    x = np.zeros(8)
    e = _clock_reading([one_g], -0.98, 0.02, ta, aa, x, 20.0, 1.0, "pressure", 300.0, 0.017)
    assert e.verdict == "not checked" and "reaches -1" in e.meaning and np.isnan(e.value)
    e = _clock_reading([one_g], 0.010, 0.001, ta, aa, x, 20.0, 1.0, "pressure", 300.0, 0.017)
    assert e.verdict == "undecided" and e.value == pytest.approx(1.01 ** -0.5 - 1.0, rel=1e-9)
