"""Structural errors of the flown rocket (truth side) and the study presets that draw them.

References: the Bernstein basis's partition of unity (a constant shape coefficient is a constant
drag scale), the motor file's total impulse (a stretched burn keeps it), the power law itself,
the integral of the Dryden spectrum over the represented band (the gust field's variance), and
the nominal flight (every structural parameter at its nominal value changes nothing).
"""
import math

import casadi as ca
import numpy as np
import pytest

from apogee_ctl.model import turbulence as tu
from apogee_ctl.model.dispersion import draw_samples
from apogee_ctl.model.dynamics import PARAMS
from apogee_ctl.errors import ModelError
from apogee_ctl.flight.presets import load_preset, parse_preset
from apogee_ctl.model.simulate import simulate

STRUCTURAL = ("drag_shape_0", "drag_shape_1", "drag_shape_2", "drag_shape_3", "brake_exponent_delta", "brake_mach_k",
              "brake_fin_loss", "wind_shear_exp", "turbulence", "turbulence_seed", "burn_time_scale", "motor_temp_delta")


def test_constant_drag_shape_is_a_drag_scale(roro1):
    """The cubic Bernstein polynomials sum to 1: equal coefficients c are the multiplier 1 + c
    (apogee to 1e-6 m), and the nominal shape (all 0) is the nominal flight."""
    a = simulate(roro1, p=roro1.params(**{f"drag_shape_{k}": 0.05 for k in range(4)})).apogee_agl_m
    b = simulate(roro1, p=roro1.params(drag_scale=1.05)).apogee_agl_m
    assert abs(a - b) < 1e-6
    top = simulate(roro1, p=roro1.params(drag_shape_3=0.2)).apogee_agl_m   # acts near Mach 1 only
    assert b < top < simulate(roro1).apogee_agl_m


def test_stretched_burn_keeps_the_impulse(roro1):
    """Reference: the motor file's total impulse. A burn 10 % longer (and a hot motor's shorter
    one) delivers the same impulse to 0.2 % (trapezoid on the simulator's steps), over a burn
    that ends at the stretched time."""
    I0 = roro1.motor.total_impulse_Ns
    tb = roro1.motor.burn_time_s
    for kw, stretch in ((dict(burn_time_scale=1.1), 1.1), (dict(motor_temp_delta=20.0), math.exp(-0.04))):
        r = simulate(roro1, p=roro1.params(**kw), dt_coast=None)
        T, t = r.series("thrust"), r.t
        assert abs(np.trapezoid(T, t) / I0 - 1) < 2e-3
        assert abs(t[np.nonzero(T > 0)[0][-1]] - tb * stretch) < 0.05
    with pytest.raises(ModelError, match="burn_time_scale"):
        simulate(roro1, p=roro1.params(burn_time_scale=1.4))


def test_wind_shear_is_the_power_law(roro1):
    """Reference: w(h) = w10 (h/10 m)^alpha, held above 600 m (and the wind at 10 m unchanged)."""
    p = roro1.params(wind_u=5.0, wind_shear_exp=0.2)
    def w(h):
        return float(np.array(roro1.wind(h, p)).ravel()[0])
    assert abs(w(10.0) - 5.0) < 1e-12
    assert abs(w(100.0) - 5.0 * 10**0.2) < 1e-9
    assert abs(w(2000.0) - 5.0 * 60**0.2) < 1e-9


def test_gust_field_has_the_dryden_variance():
    """Reference: the Dryden spectra integrated over the represented band (closed forms). Over
    200 seeds at 3000 m (isotropic, light: 7.1 ft/s) the gusts' variance is the band's share of
    sigma^2 within 20 % (the sampling error of 200 draws of a 16-mode sum is about 10 %)."""
    h, seed = ca.SX.sym("h"), ca.SX.sym("seed")
    g = ca.Function("g", [h, seed], [tu.gust(h, 8.0, 1.0, seed)]).map(200)
    G = np.array(g(np.full((1, 200), 3000.0), np.arange(200.0)[None, :]))
    sh, sw, L, Lw = (float(v) for v in tu.intensities(3000.0, 8.0))
    assert abs(sh - float(np.interp(3000 / tu.FT, tu.LIGHT_ALT_FT, tu.LIGHT_SIGMA_FTPS)) * tu.FT) < 1e-12
    lo, hi = 2 * math.pi / tu.WAVELENGTH_RANGE_M[1], 2 * math.pi / tu.WAVELENGTH_RANGE_M[0]
    long_share = 2 / math.pi * (math.atan(Lw * hi) - math.atan(Lw * lo))
    def lat(x):   # integral of the lateral form / sigma^2
        return (2 * math.atan(x) - x / (1 + x * x)) / math.pi
    lat_share = lat(L * hi) - lat(L * lo)
    var = G.var(axis=1)
    np.testing.assert_allclose(var[:2], lat_share * sh**2, rtol=0.2)
    assert abs(var[2] / (long_share * sw**2) - 1) < 0.2


def test_turbulence_needs_the_truth_model(roro1):
    """A model built without the gust field refuses turbulence instead of ignoring it."""
    with pytest.raises(ModelError, match="gusts=True"):
        simulate(roro1, p=roro1.params(turbulence=1.0))


def test_realistic_preset_is_documented_and_neutral_in_the_nominal(roro1_ab):
    """Every error of the realistic preset says what it is and where its size comes from; each
    structural parameter's nominal is its neutral value (a nominal flight is unchanged), and the
    preset's draws add to the rocket file's spreads."""
    pr = load_preset("realistic")
    assert {"drag_shape", "brake_law", "fin_interference", "wind_shear", "turbulence", "thrust_curve",
            "motor_temperature"} <= set(pr.error_names)
    for e in pr.errors:
        assert len(e.about) > 20 and len(e.source) > 40
    nominal = {s.name: s.default for s in PARAMS}
    assert all(roro1_ab.p_default[roro1_ab.param_names.index(n)] == nominal[n] for n in STRUCTURAL)
    d = pr.spreads(roro1_ab.cfg)
    assert set(roro1_ab.cfg.dispersion.names) <= set(d.names) and "brake_exponent_delta" in d.names
    _, P = draw_samples(roro1_ab.cfg, d, 400, 0)
    n = 3 + P[:, roro1_ab.param_names.index("brake_exponent_delta")]   # the plate law's exponent
    assert abs(n.mean() - 3.0) < 0.1 and abs(n.std() - 0.4) < 0.05
    assert pr.needs_gusts and not pr.only("drag_shape").needs_gusts


@pytest.mark.parametrize("body, match", [
    ({"errors": {"x": {"about": "a", "dispersion": {"C_A": "1 +- 0.1"}}}}, "errors.x.source"),
    ({"errors": {"x": {"about": "a", "source": "b", "dispersion": {"nope": "1 +- 0.1"}}}}, "unknown quantity"),
    ({"errors": {"x": {"about": "a", "source": "b"}}}, "no spreads"),
    ({"errors": {"x": {"about": "a", "source": "b", "dispersion": {"C_A": "1 +- 0.1"}, "extra": 1}}}, "errors.x.extra"),
])
def test_preset_errors_are_one_line(body, match):
    with pytest.raises(ModelError, match=match):
        parse_preset(body, "p.toml")


def test_preset_twice_dispersed_is_an_error(roro1_ab):
    """A preset that disperses what the rocket file already disperses names the quantity."""
    pr = parse_preset({"errors": {"x": {"about": "a", "source": "b", "dispersion": {"C_A": "1 +- 0.1"}}}}, "p.toml")
    with pytest.raises(ModelError, match="C_A"):
        pr.spreads(roro1_ab.cfg)
    with pytest.raises(ModelError, match="known names: nominal, realistic"):
        load_preset("no_such_preset")


@pytest.mark.slow
def test_realistic_study_and_sensitivity_benchmark():
    """Benchmark (slow, prints): the closed-loop study under the realistic preset (500 flights, 20 Hz,
    MPC, PID and the baselines) and the sensitivity table (each error alone, 40 flights a row)."""
    import json
    from pathlib import Path
    from apogee_ctl.flight import StudyOptions, run_study
    from apogee_ctl.flight.sensitivity import sensitivity
    path = str(Path(__file__).resolve().parents[1] / "models" / "roro1_airbrakes.toml")
    st = run_study(path, 500, 0, StudyOptions(preset=load_preset("realistic")))
    print(json.dumps(st.to_dict(), indent=2, default=float))
    tab = sensitivity(path, "realistic", 40, 0)
    print("\n".join(tab.lines()))
    assert len(tab.rows) == len(load_preset("realistic").errors) + 2
