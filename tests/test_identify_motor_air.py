"""The motor and air effects of the identification library: burn time and thrust shape at the
same impulse, the day's air temperature for a barometer, the standard-atmosphere apogee.

References: the motor file's thrust curve integrated here on a fine grid (not the library's
integral); the independent simulator's own atmosphere (tests/independent_sim.py) flown on a
warmer day; ``ambiance`` (ISA 1976) for the standard-atmosphere altimeter reading.
"""
from __future__ import annotations

import sys
from pathlib import Path

import numpy as np
import pytest

sys.path.insert(0, str(Path(__file__).resolve().parent))
from independent_sim import BRAKE, Atmosphere, Hidden, Rocket, make_log, read_eng, to_flightlog  # noqa: E402

ROOT = Path(__file__).resolve().parents[1]


@pytest.fixture(scope="module")
def model():
    from apogee_ctl.model.config import load_rocket
    from apogee_ctl.model.dynamics import FlightModel
    return FlightModel.from_config(load_rocket(ROOT / "models" / "roro1_airbrakes.toml"))


def _curve():
    t, f, _ = read_eng(ROOT / "models" / "motors" / "AeroTech_M2100G.eng")
    tt = np.linspace(0.0, t[-1], 200001)
    return tt, np.interp(tt, t, f)


def test_impulse_centroid_against_the_curve(model):
    # reference: int t F dt / int F dt of the .eng curve on a 20 us grid; 1e-6 relative
    tt, ff = _curve()
    ref = np.trapezoid(tt * ff, tt) / np.trapezoid(ff, tt)
    assert model.motor.impulse_centroid_s == pytest.approx(ref, rel=1e-6)


@pytest.mark.parametrize("k", [-0.4, 0.3])
def test_thrust_tilt_keeps_the_impulse(model, k):
    # reference: the impulse of the file's curve tilted by k (t/t_b - 1/2) and rescaled by the
    # effect, integrated here on a fine grid: equal to the file's impulse to 1e-6, while the shape
    # moves (the first half's impulse changes by more than 2 %)
    from apogee_ctl.identify.effects import REGISTRY, model_param_vector
    import casadi as ca
    p = np.array(ca.evalf(model_param_vector(model, (REGISTRY["thrust_tilt"],), [k]))).ravel()
    s = p[model.param_names.index("thrust_scale")]
    assert p[model.param_names.index("thrust_tilt")] == pytest.approx(k)
    tt, ff = _curve()
    tb = tt[-1]
    shaped = ff * s * (1 + k * (tt / tb - 0.5))
    assert np.trapezoid(shaped, tt) == pytest.approx(np.trapezoid(ff, tt), rel=1e-6)
    half = tt <= tb / 2
    assert abs(np.trapezoid(shaped[half], tt[half]) / np.trapezoid(ff[half], tt[half]) - 1) > 0.02


@pytest.mark.parametrize("a", [-0.3, 0.3])
def test_thrust_warp_against_the_curve(model, a):
    # reference: the file's curve on the warped clock, F(t_b w(u)) w'(u), w(u) = u + a u (1 - u),
    # evaluated here from the .eng points (the independent simulator's front-loaded burn), and its
    # integral on a 20 us grid: the model's thrust output agrees to 1e-9 relative at 60 times, the
    # impulse and the burn time are the file's, the first half's impulse moves by more than 10 %;
    # the propellant left follows the impulse delivered on the warped clock (1e-6 kg)
    import casadi as ca
    from apogee_ctl.identify.effects import REGISTRY, model_param_vector
    p = np.array(ca.evalf(model_param_vector(model, (REGISTRY["thrust_warp"],), [a]))).ravel()
    t, f, _ = read_eng(ROOT / "models" / "motors" / "AeroTech_M2100G.eng")
    tb = t[-1]

    def warped(tt):
        u = np.clip(tt / tb, 0.0, 1.0)
        return np.interp(tb * (u + a * u * (1 - u)), t, f) * (1 + a * (1 - 2 * u)) * (tt < tb)
    x0 = np.asarray(model.x0(p), float).ravel()
    k_thr, k_m = model.output_names.index("thrust"), model.output_names.index("mass")
    p0 = model.p_default
    for tt in np.linspace(0.05, tb - 0.05, 60):
        y = np.array(model.y(tt, x0, [0.0, 0.0], p)).ravel()
        assert y[k_thr] == pytest.approx(warped(tt), rel=1e-9, abs=1e-6)
    tt = np.linspace(0.0, tb, 200001)
    ff = warped(tt)
    assert np.trapezoid(ff, tt) == pytest.approx(np.trapezoid(np.interp(tt, t, f), tt), rel=1e-5)
    half = tt <= tb / 2
    assert abs(np.trapezoid(ff[half], tt[half]) / np.trapezoid(np.interp(tt[half], t, f), tt[half]) - 1) > 0.1
    # the propellant burnt by mid-burn is the nominal model's at the warped time
    tm = tb / 2
    y_w = np.array(model.y(tm, x0, [0.0, 0.0], p)).ravel()
    y_n = np.array(model.y(tb * (0.5 + a * 0.25), x0, [0.0, 0.0], p0)).ravel()
    assert y_w[k_m] == pytest.approx(y_n[k_m], abs=1e-6)
    # and after burnout nothing is left to warp
    assert abs(np.array(model.y(tb + 0.2, x0, [0.0, 0.0], p)).ravel()[k_thr]) < 1e-6


def test_day_air_against_the_independent_atmosphere(model):
    # reference: the independent simulator's troposphere on a day 10 K warmer than the file's site
    # (its own hydrostatics and gas law); the model's air on that day is its site atmosphere at the
    # scaled height: the change of pressure, density and speed of sound from the site's day agrees
    # to 3e-4 of the value (the two codes' atmospheres differ by ~1e-4 on the same day)
    from apogee_ctl.model.dynamics import day_air
    warm, same = Atmosphere(Rocket(), 10.0), Atmosphere(Rocket())
    atm = model.atmosphere
    for h in (0.0, 1000.0, 2000.0, 3200.0):
        ours, ours0 = day_air(atm, h, 10.0), atm.air(h)
        (rho, a, p), (rho0, a0, p0) = warm.state(h), same.state(h)
        assert abs((float(ours.pressure) - float(ours0.pressure)) - (p - p0)) < 3e-4 * p
        assert abs((float(ours.density) - float(ours0.density)) - (rho - rho0)) < 3e-4 * rho
        assert abs((float(ours.speed_of_sound) - float(ours0.speed_of_sound)) - (a - a0)) < 3e-4 * a
    assert (p - p0) / p > 5e-3 and (rho0 - rho) / rho > 0.02   # and the change itself is large
    # the site's own day is the atmosphere itself, exactly
    assert float(day_air(atm, 2500.0, 0.0).density) == float(atm.air(2500.0).density)


def test_standard_atmosphere_apogee_against_ambiance(model):
    # reference: ambiance (ISA 1976): the height of the apogee's pressure (site weather) above the
    # height of the pad's, as a standard-atmosphere altimeter zeroed on the pad reads; 0.5 m
    ambiance = pytest.importorskip("ambiance")
    from apogee_ctl.identify.checks import altimeter_scale_expected
    h = 3100.0
    p_pad, p_ap = float(model.atmosphere.pressure(0.0)), float(model.atmosphere.pressure(h))
    ref = float(ambiance.Atmosphere.from_pressure(p_ap).h[0] - ambiance.Atmosphere.from_pressure(p_pad).h[0])
    assert h * (1 + altimeter_scale_expected(model, h)) == pytest.approx(ref, abs=0.5)


def test_barometer_only_log_reports_both_apogees(model):
    # reference: the independent simulator's barometer (its own atmosphere, 10 K warmer than the
    # file) on a barometer-only log; the identification prints the standard-atmosphere apogee beside
    # the site-weather one, in the text and the JSON
    import contextlib
    import io
    from apogee_ctl.cli.identify import _print
    from apogee_ctl.identify import identify
    cols, tr = make_log(Hidden(air_temp_delta_K=10.0), BRAKE, channels=("pressure",))
    res = identify(model, to_flightlog(cols), effects=["air_temperature"], extend=False)
    js = res.to_json()
    assert js["apogee_standard_m"] == pytest.approx(res.apogee_standard_m)
    assert js["answer"] == res.answer == res.cause == "air_temperature"
    assert abs(res.apogee_standard_m - res.apogee_measured_m) > 20.0   # 35 C at 1400 m: ~9 % apart
    out = io.StringIO()
    with contextlib.redirect_stdout(out):
        _print(res)
    assert "standard-atmosphere altimeter" in out.getvalue() and "answer         air_temperature" in out.getvalue()
    # and the day's air is found: 10 K warmer, within 1.5 K
    assert res.cause == "air_temperature"
    assert res.params["air_temp_delta"] == pytest.approx(10.0, abs=1.5)


def test_clock_shift_moves_the_whole_log(model):
    # reference: the same log with its times moved by hand (every channel and the brake command):
    # prepare's clock shift gives the same samples and the same brake input on the model's grid
    from apogee_ctl.identify.fit import prepare
    cols, _ = make_log(Hidden(clock_offset_s=0.5), BRAKE)
    moved = dict(cols, time=cols["time"] - 0.5)
    a = prepare(model, to_flightlog(cols), clock_shift_s=-0.5)
    b = prepare(model, to_flightlog(moved))
    for c in b.channels:
        np.testing.assert_allclose(a.t[c], b.t[c], atol=1e-12)
        np.testing.assert_array_equal(a.y[c], b.y[c])
    np.testing.assert_allclose(a.u_cmd, b.u_cmd, atol=1e-12)
    assert a.clock_shift_s == -0.5
