"""Weather profiles: the table atmosphere against the 1976 standard it is sampled from, CasADi
against floats, the ERA5 reader against the file's raw grid values, and the model wiring.

References: :class:`apogee_ctl.model.atmosphere.Atmosphere` (itself checked against the 1976 tables);
the raw ERA5 values at a grid point and analysis time (read directly with xarray).
"""
import sys
from pathlib import Path

import casadi as ca
import numpy as np
import pytest

from apogee_ctl.model.atmosphere import G0, Atmosphere, geometric
from apogee_ctl.model.config import load_rocket
from apogee_ctl.errors import ModelError
from apogee_ctl.model.weather import ProfileAtmosphere, WeatherProfile, read_era5, read_profile_csv

MODELS = Path(__file__).resolve().parents[1] / "models"
NDRT_NC = MODELS / "weather" / "ndrt_2020_weather_data_ERA5.nc"


def _standard_profile(elevation=1400.0, step=250.0, top=6000.0):
    atm = Atmosphere.standard(0.0)
    z = np.arange(0.0, top + 1, step)
    return WeatherProfile(tuple(z), tuple(atm.temperature(z)), tuple(atm.pressure(z)),
                          tuple(0.001 * z), tuple(-0.002 * z), source="std")


def test_profile_matches_standard_atmosphere():
    """A profile sampled every 250 m from the 1976 standard reproduces it seen from a 1400 m
    site: temperature to 1e-6 (the lapse is linear in geopotential, the table in geometric height), pressure to 5e-5 (log-linear between levels: the
    curvature of ln p, g/(R T^2) dT/dz = 2.7e-9 /m^2, times (250 m)^2 / 8 is 2.1e-5),
    density and speed of sound accordingly; above the table's top (6 km) the standard
    continuation holds to 1e-3."""
    prof = _standard_profile()
    tab, ref = ProfileAtmosphere(prof, 1400.0), Atmosphere.standard(1400.0)
    h = np.linspace(0.0, 4500.0, 37)
    np.testing.assert_allclose(tab.temperature(h), ref.temperature(h), rtol=1e-6)
    np.testing.assert_allclose(tab.pressure(h), ref.pressure(h), rtol=5e-5)
    np.testing.assert_allclose(tab.density(h), ref.density(h), rtol=5e-5)
    np.testing.assert_allclose(tab.speed_of_sound(h), ref.speed_of_sound(h), rtol=1e-6)
    np.testing.assert_allclose(tab.viscosity(h), ref.viscosity(h), rtol=1e-6)
    np.testing.assert_allclose(tab.gravity(h), ref.gravity(h), rtol=1e-12)
    hi = np.array([6000.0, 9000.0, 15000.0])
    np.testing.assert_allclose(tab.pressure(hi), ref.pressure(hi), rtol=1e-3)
    np.testing.assert_allclose(tab.wind(1000.0), (2.4, -4.8), rtol=1e-9)


def test_symbolic_equals_float_and_inverse():
    """CasADi SX evaluation equals the float one; height_from_pressure inverts pressure."""
    tab = ProfileAtmosphere(_standard_profile(), 1400.0)
    h = ca.SX.sym("h")
    air = tab.air(h, ceiling_agl_m=20000.0)
    f = ca.Function("air", [h], [air.temperature, air.pressure, air.density, air.speed_of_sound,
                                 air.viscosity, air.gravity])
    for x in (0.0, 733.3, 3100.0):
        a = tab.air(x)
        got = [float(v) for v in f(x)]
        np.testing.assert_allclose(got, [a.temperature, a.pressure, a.density, a.speed_of_sound,
                                         a.viscosity, a.gravity], rtol=1e-12)
    hh = np.array([0.0, 10.0, 1234.5, 3999.0])
    np.testing.assert_allclose(tab.height_from_pressure(tab.pressure(hh)), hh, atol=1e-6)


def test_profile_csv(tmp_path):
    """CSV profile read by header names; a missing column and a bad profile are ModelErrors."""
    p = tmp_path / "w.csv"
    p.write_text("altitude_asl_m,temperature_K,pressure_Pa,u_mps,v_mps\n0,288,101325,1,2\n"
                 "1000,281.5,89876,3,4\n")
    prof = read_profile_csv(p)
    assert prof.at(500.0)["u_mps"] == pytest.approx(2.0)
    p.write_text("altitude_asl_m,temperature_K,pressure_Pa,u_mps\n0,288,101325,1\n1000,281,89876,3\n")
    with pytest.raises(ModelError, match="v_mps.*missing"):
        read_profile_csv(p)
    p.write_text("altitude_asl_m,temperature_K,pressure_Pa,u_mps,v_mps\n0,288,101325,1,2\n0,281,89876,3,4\n")
    with pytest.raises(ModelError, match="strictly increasing"):
        read_profile_csv(p)


def test_era5_at_grid_point_equals_raw_values():
    """At a grid point (41.75 N, -86.5 E) and an analysis time (16:00) the interpolation returns
    the file's own values: z / g0 -> geometric altitude, levels [hPa] -> Pa."""
    xr = pytest.importorskip("xarray")
    prof = read_era5(NDRT_NC, 41.75, -86.5, "2020-02-23T16:00")
    with xr.open_dataset(NDRT_NC) as ds:
        raw = ds.sel(latitude=41.75, longitude=-86.5, time="2020-02-23T16:00")
        z = geometric(raw.z.values / G0)
        order = np.argsort(z)
        np.testing.assert_allclose(prof.altitude_asl_m, z[order], rtol=1e-12)
        np.testing.assert_allclose(prof.temperature_K, raw.t.values[order], rtol=1e-12)
        np.testing.assert_allclose(prof.u_mps, raw.u.values[order], rtol=1e-12)
        np.testing.assert_allclose(prof.pressure_Pa, 100.0 * raw.level.values[order].astype(float))
    # plausibility at the pad (206 m): February afternoon in Michigan
    pad = prof.at(206.0)
    assert 960e2 < pad["pressure_Pa"] < 1050e2 and 250 < pad["temperature_K"] < 290


def test_era5_outside_the_file():
    """A site or time outside the file's grid: ModelError naming it (no extrapolation)."""
    pytest.importorskip("xarray")
    with pytest.raises(ModelError, match="latitude"):
        read_era5(NDRT_NC, 45.0, -86.5, "2020-02-23T16:00")
    with pytest.raises(ModelError, match="time"):
        read_era5(NDRT_NC, 41.75, -86.5, "2020-02-24T16:00")


def test_missing_xarray_is_a_clear_error(monkeypatch):
    """Without xarray the ERA5 reader says which optional dependency to install."""
    monkeypatch.setitem(sys.modules, "xarray", None)
    with pytest.raises(ModelError, match="pip install xarray netCDF4"):
        read_era5(NDRT_NC, 41.75, -86.5, "2020-02-23T16:00")


def test_model_uses_the_weather():
    """site.weather: build_atmosphere returns the profile atmosphere; its wind becomes the model's
    wind profile (same values as the ERA5 interpolation at the site); pad pressure from ERA5."""
    pytest.importorskip("xarray")
    from apogee_ctl.model.dynamics import FlightModel, build_atmosphere
    cfg = load_rocket(MODELS / "ndrt_2020.toml")
    atm = build_atmosphere(cfg)
    assert isinstance(atm, ProfileAtmosphere)
    model = FlightModel.from_config(cfg)
    prof = read_era5(NDRT_NC, 41.775447, -86.572467, "2020-02-23T16:00")
    tab = model.cfg.wind.profile
    np.testing.assert_allclose(tab.column("u_mps"), prof.u_mps)
    np.testing.assert_allclose(np.array(tab.column("altitude_m")) + 206.0, prof.altitude_asl_m)
    assert atm.pressure_Pa == pytest.approx(prof.at(206.0)["pressure_Pa"], rel=1e-9)


def test_weather_config_conflicts(tmp_path):
    """A weather file together with pad temperature or a constant wind is rejected."""
    text = (MODELS / "ndrt_2020.toml").read_text()
    bad = text.replace('[site]\n', '[site]\ntemperature_C = 10.0\n')
    p = tmp_path / "x.toml"
    p.write_text(bad.replace('"weather/', f'"{MODELS}/weather/').replace('"motors/', f'"{MODELS}/motors/'))
    with pytest.raises(ModelError, match="site.weather"):
        load_rocket(p)
    p.write_text(text.replace('"motors/', f'"{MODELS}/motors/').replace('launch_time = "2020-02-23T16:00"', 'launch_time = "yesterday"'))
    with pytest.raises(ModelError, match="site.launch_time"):
        load_rocket(p)


def test_model_with_csv_weather(tmp_path):
    """site.weather may be a CSV table: the model's atmosphere and wind come from it."""
    from apogee_ctl.model.dynamics import FlightModel
    w = tmp_path / "w.csv"
    w.write_text("altitude_asl_m,temperature_K,pressure_Pa,u_mps,v_mps\n1000,300,90000,2,0\n"
                 "2000,293.5,79900,6,1\n6000,267.5,47000,20,3\n")
    text = (MODELS / "calisto.toml").read_text().replace('"motors/', f'"{MODELS}/motors/') \
        .replace('"data/', f'"{MODELS}/data/').replace("heading_deg = 0.0", f'heading_deg = 0.0\nweather = "{w}"')
    p = tmp_path / "c.toml"
    p.write_text(text)
    model = FlightModel.from_config(load_rocket(p))
    assert isinstance(model.atmosphere, ProfileAtmosphere)
    assert model.atmosphere.temperature_K == pytest.approx(300 - 6.5 * 0.4)
    assert model.cfg.wind.profile.rows[0] == pytest.approx((-400.0, 2.0, 0.0))
