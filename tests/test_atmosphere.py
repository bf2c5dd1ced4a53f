"""Tests of apogee_ctl.model.atmosphere: references are ambiance, the printed 1976 tables and physics."""
import ambiance
import casadi as ca
import numpy as np
import pytest

from apogee_ctl.model.atmosphere import LAYER_BASE_H, Atmosphere, geometric, geopotential
from apogee_ctl.errors import ModelError

STANDARD = Atmosphere.standard()
SITE = Atmosphere.from_site(1400, 35, 86000)
HEIGHTS_LOW = np.linspace(0.0, 20e3, 41)
HEIGHTS_HIGH = np.linspace(20e3, 80e3, 61)
BOUNDARIES_AGL = [geometric(H) - SITE.elevation_m for H in LAYER_BASE_H[1:]]

PROPERTIES = [("temperature", "temperature"), ("pressure", "pressure"), ("density", "density"),
              ("speed_of_sound", "speed_of_sound"), ("viscosity", "dynamic_viscosity"),
              ("kinematic_viscosity", "kinematic_viscosity")]


@pytest.mark.parametrize("heights", [HEIGHTS_LOW, HEIGHTS_HIGH], ids=["0-20km", "20-80km"])
@pytest.mark.parametrize("ours, theirs", PROPERTIES)
def test_standard_matches_ambiance(ours, theirs, heights):
    """Reference: ambiance.Atmosphere at geometric altitudes 0-80 km; relative tolerance 1e-4."""
    expected = getattr(ambiance.Atmosphere(heights), theirs)
    np.testing.assert_allclose(getattr(STANDARD, ours)(heights), expected, rtol=1e-4)


@pytest.mark.parametrize("z, T, p, rho", [
    (0.0, 288.15, 101325.0, 1.2250),
    (10e3, 223.252, 26499.9, 0.41351),
    (20e3, 216.65, 5529.3, 0.088910),
    (50e3, 270.65, 79.779, 1.0269e-3),
    (80e3, 198.639, 1.0524, 1.8458e-5),
])
def test_standard_matches_printed_table(z, T, p, rho):
    """Reference: U.S. Standard Atmosphere 1976 (NOAA-S/T 76-1562), geometric-altitude table;
    relative tolerance 1e-4 (the printed values have five significant digits)."""
    got = [STANDARD.temperature(z), STANDARD.pressure(z), STANDARD.density(z)]
    np.testing.assert_allclose(got, [T, p, rho], rtol=1e-4)


def test_sea_level_sound_speed_and_viscosity():
    """Reference: 1976 table at 0 m, a = 340.294 m/s and mu = 1.7894e-5 Pa s; rel 1e-4."""
    assert STANDARD.speed_of_sound(0.0) == pytest.approx(340.294, rel=1e-4)
    assert STANDARD.viscosity(0.0) == pytest.approx(1.7894e-5, rel=1e-4)


def test_gravity_inverse_square():
    """Reference: g0 = 9.80665 m/s^2 at sea level and g0 (r0/(r0+z))^2 at 10 km; rel 1e-12."""
    site = Atmosphere.standard(1000.0)
    assert site.gravity(-1000.0) == pytest.approx(9.80665, rel=1e-12)
    assert site.gravity(9000.0) == pytest.approx(9.80665 * (6356766 / 6366766) ** 2, rel=1e-12)


def test_site_values_are_reproduced_at_the_pad():
    """Reference: the inputs of environment(1400, 35, 86000): 308.15 K, 86000 Pa; rel 1e-12."""
    assert SITE.temperature(0.0) == pytest.approx(308.15, rel=1e-12)
    assert SITE.pressure(0.0) == pytest.approx(86000.0, rel=1e-12)


def test_site_keeps_the_tropospheric_lapse_rate():
    """Reference: 1976 troposphere gradient -6.5 K per geopotential km; abs tolerance 1e-9 K/m."""
    dH = geopotential(1400.0 + 2000.0) - geopotential(1400.0)
    lapse = (SITE.temperature(2000.0) - SITE.temperature(0.0)) / dH
    assert lapse == pytest.approx(-6.5e-3, abs=1e-9)


def test_standard_site_values_give_the_standard_atmosphere():
    """Reference: the standard atmosphere at elevation + h; site given its own standard T and p;
    relative tolerance 1e-12."""
    z_site = 1400.0
    site = Atmosphere(z_site, STANDARD.temperature(z_site), STANDARD.pressure(z_site))
    h = np.linspace(-500.0, 60e3, 50)
    for name in ("temperature", "pressure", "density"):
        np.testing.assert_allclose(getattr(site, name)(h), getattr(STANDARD, name)(h + z_site),
                                   rtol=1e-12)
        np.testing.assert_allclose(getattr(Atmosphere.standard(z_site), name)(h),
                                   getattr(STANDARD, name)(h + z_site), rtol=1e-12)


@pytest.mark.parametrize("h", [0.0, 3000.0, 12000.0, 25000.0, 40000.0, 60000.0, 75000.0])
def test_offset_profile_is_hydrostatic(h):
    """Reference: hydrostatic equilibrium dp/dz = -rho g; central difference with 0.5 m steps;
    relative tolerance 1e-6."""
    step = 0.5
    dp_dz = (SITE.pressure(h + step) - SITE.pressure(h - step)) / (2 * step)
    assert dp_dz == pytest.approx(-SITE.density(h) * SITE.gravity(h), rel=1e-6)


def test_offset_is_warmer_and_thinner_than_standard():
    """Reference: the standard 1400 m values, 279.05 K and 1.0687 kg/m^3: a 35 degC, 86000 Pa site
    is 29.1 K warmer (abs 0.1 K) and more than 5 % thinner."""
    assert SITE.temperature(0.0) - STANDARD.temperature(1400.0) == pytest.approx(29.1, abs=0.1)
    assert SITE.density(0.0) < 0.95 * STANDARD.density(1400.0)


@pytest.mark.parametrize("name", ["temperature", "pressure", "density", "speed_of_sound",
                                  "viscosity", "kinematic_viscosity", "gravity"])
def test_symbolic_equals_float(name):
    """Reference: the float evaluation of the same property; relative tolerance 1e-12."""
    h = ca.SX.sym("h")
    f = ca.Function("f", [h], [getattr(SITE, name)(h)])
    for value in [-800.0, 0.0, 5000.0, *BOUNDARIES_AGL, 70000.0]:
        assert float(f(value)) == pytest.approx(getattr(SITE, name)(value), rel=1e-12)


@pytest.mark.parametrize("h", [0.0, *[b + d for b in BOUNDARIES_AGL for d in (-1.0, 1.0)]])
def test_symbolic_jacobian_is_finite_and_correct(h):
    """Reference: d rho/dh from a central difference (0.01 m); finite everywhere, rel 1e-5."""
    x = ca.SX.sym("h")
    jac = float(ca.Function("j", [x], [ca.jacobian(SITE.density(x), x)])(h))
    fd = (SITE.density(h + 0.01) - SITE.density(h - 0.01)) / 0.02
    assert np.isfinite(jac)
    assert jac == pytest.approx(fd, rel=1e-5)


def test_height_from_pressure_inverts_pressure():
    """Reference: h itself; height_from_pressure(pressure(h)) == h within 1e-6 m, all layers."""
    h = np.concatenate([np.linspace(-900.0, 84e3, 400), BOUNDARIES_AGL])
    for atmosphere in (STANDARD, SITE):
        np.testing.assert_allclose(atmosphere.height_from_pressure(atmosphere.pressure(h)), h,
                                   rtol=0, atol=1e-6)
    assert isinstance(SITE.height_from_pressure(86000.0), float)


@pytest.mark.parametrize("kwargs, field", [
    (dict(elevation_m=25000.0), "elevation_m"),
    (dict(elevation_m=-600.0), "elevation_m"),
    (dict(elevation_m=float("nan")), "elevation_m"),
    (dict(temperature_K=0.0), "temperature_K"),
    (dict(temperature_K=-10.0), "temperature_K"),
    (dict(temperature_K=100.0), "temperature_K"),
    (dict(pressure_Pa=0.0), "pressure_Pa"),
    (dict(pressure_Pa="high"), "pressure_Pa"),
])
def test_bad_inputs_raise_model_error(kwargs, field):
    """Reference: ModelError naming the field (elevation in [-500, 20000] m, T > 0 K with the
    shifted profile positive up to 86 km, p > 0 Pa)."""
    with pytest.raises(ModelError, match=f"^atmosphere: {field}: "):
        Atmosphere(**kwargs)


def test_bad_pressure_for_inverse_raises():
    """Reference: ModelError for a non-positive barometer reading."""
    with pytest.raises(ModelError, match="pressure_Pa"):
        SITE.height_from_pressure(np.array([80000.0, -1.0]))
