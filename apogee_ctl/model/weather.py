"""Weather profiles: an atmosphere from a table of altitude -> temperature, pressure and wind.

Two sources give a :class:`WeatherProfile` (altitude above sea level [m] -> temperature [K],
pressure [Pa], east and north wind [m/s]):

- a CSV table (:func:`read_profile_csv`), columns ``altitude_asl_m, temperature_K, pressure_Pa,
  u_mps, v_mps``;
- an ERA5 pressure-level NetCDF file (:func:`read_era5`; geopotential ``z``, temperature ``t``,
  wind ``u``, ``v`` on pressure levels), interpolated bilinearly to the launch site and linearly
  to the launch time. It needs the optional dependency ``xarray`` (with ``netCDF4``), imported only
  when such a file is read.

:class:`ProfileAtmosphere` turns a profile into an atmosphere with the same methods as
:class:`apogee_ctl.model.atmosphere.Atmosphere` (floats, NumPy arrays or CasADi symbols). Above the
table's top and below its bottom the profile is continued with the 1976 standard atmosphere
offset to the table's end values, so a flight never reads a frozen pressure.
"""
from __future__ import annotations

import csv
import math
from dataclasses import dataclass, field
from datetime import datetime
from pathlib import Path

import casadi as ca
import numpy as np

from apogee_ctl.numerics._math import interp_clamped, is_symbolic
from .atmosphere import G0, AirLaws, AirState, Atmosphere, geometric
from apogee_ctl.errors import ModelError, unparsed
from .tables import Table

__all__ = ["PROFILE_COLUMNS", "EXTENSION_TOP_ASL_M", "WeatherProfile", "read_profile_csv", "read_era5",
           "ProfileAtmosphere", "atmosphere_from_site"]
from .tables import open_text

PROFILE_COLUMNS = ("altitude_asl_m", "temperature_K", "pressure_Pa", "u_mps", "v_mps")
"""Columns of a weather-profile CSV table (altitude above sea level)."""
EXTENSION_TOP_ASL_M = 40_000.0
"""The profile is continued with the offset standard atmosphere up to this altitude [m]."""
_EXTENSION_STEP_M = 500.0


@dataclass(frozen=True)
class WeatherProfile:
    """Air and wind against altitude above sea level, strictly increasing altitude.

    Parameters
    ----------
    altitude_asl_m : tuple of float
        Geometric altitude above sea level [m].
    temperature_K : tuple of float
        Static temperature [K].
    pressure_Pa : tuple of float
        Static pressure [Pa], decreasing with altitude.
    u_mps, v_mps : tuple of float
        Wind towards the east and towards the north [m/s].
    source : str
        Where the profile came from (file, site, time).
    """

    altitude_asl_m: tuple
    temperature_K: tuple
    pressure_Pa: tuple
    u_mps: tuple
    v_mps: tuple
    source: str = "<memory>"

    def __post_init__(self):
        cols = [np.asarray(getattr(self, c), dtype=float) for c in PROFILE_COLUMNS]
        n = len(cols[0])
        if n < 2 or any(len(c) != n for c in cols):
            raise ModelError(self.source, "profile", "expected at least two levels, all columns the same length")
        for name, c in zip(PROFILE_COLUMNS, cols):
            if not np.all(np.isfinite(c)):
                raise ModelError(self.source, name, "expected finite numbers")
            object.__setattr__(self, name, tuple(float(v) for v in c))
        if np.any(np.diff(cols[0]) <= 0):
            raise ModelError(self.source, "altitude_asl_m", "expected altitude strictly increasing")
        if np.any(cols[1] <= 0) or np.any(cols[2] <= 0):
            raise ModelError(self.source, "temperature_K/pressure_Pa", "expected positive values")
        if np.any(np.diff(cols[2]) >= 0):
            raise ModelError(self.source, "pressure_Pa", "expected pressure decreasing with altitude")

    def at(self, altitude_asl_m: float) -> dict:
        """Temperature [K], pressure [Pa] (log-linear) and wind [m/s] at one altitude (NumPy)."""
        z = np.asarray(self.altitude_asl_m)
        return {"temperature_K": float(np.interp(altitude_asl_m, z, self.temperature_K)),
                "pressure_Pa": float(np.exp(np.interp(altitude_asl_m, z, np.log(self.pressure_Pa)))),
                "u_mps": float(np.interp(altitude_asl_m, z, self.u_mps)),
                "v_mps": float(np.interp(altitude_asl_m, z, self.v_mps))}


def read_profile_csv(path) -> WeatherProfile:
    """Read a profile table: a header naming :data:`PROFILE_COLUMNS` (any order), then numbers.

    Raises
    ------
    ModelError
        Missing file or column, a non-number (naming the line), or an invalid profile.
    """
    path = Path(path)
    if not path.is_file():
        raise ModelError(str(path), "file", "weather table not found")
    with open_text(path, "weather CSV") as fh:
        rows = [r for r in csv.reader(fh) if r and not r[0].lstrip().startswith("#")]
    if not rows:
        raise ModelError(str(path), "header", f"expected a header with {', '.join(PROFILE_COLUMNS)}")
    head = [h.strip() for h in rows[0]]
    for c in PROFILE_COLUMNS:
        if c not in head:
            found = [k for k in PROFILE_COLUMNS if k in head]     # only our own names are quoted
            seen = (f"the header has {', '.join(found)}" if found else
                    f"the first line ({unparsed(','.join(rows[0]), ',')}) is not a weather table's header")
            raise ModelError(str(path), c, f"column missing ({seen}; expected {', '.join(PROFILE_COLUMNS)})")
    idx = [head.index(c) for c in PROFILE_COLUMNS]
    data = []
    for n, r in enumerate(rows[1:], start=2):
        try:
            data.append([float(r[i]) for i in idx])
        except (ValueError, IndexError):
            raise ModelError(str(path), f"line {n}", f"expected {len(head)} numbers") from None
    cols = list(zip(*data)) if data else [()] * 5
    return WeatherProfile(*cols, source=str(path))


def _require_xarray():
    try:
        import xarray  # noqa: F401
    except ImportError:
        raise ModelError("weather", "xarray", "reading ERA5 NetCDF files needs the optional "
                         "dependency xarray with netCDF4: pip install xarray netCDF4") from None
    return xarray


def read_era5(path, latitude_deg: float, longitude_deg: float, time) -> WeatherProfile:
    """The ERA5 pressure-level profile at one site and time.

    Bilinear in latitude and longitude, linear in time between the file's analyses. Geopotential
    ``z`` [m^2/s^2] becomes geopotential height ``z / g0`` and then geometric altitude; levels
    [hPa] become pressure [Pa].

    Parameters
    ----------
    path : str or Path
        ERA5 NetCDF file with variables z, t, u, v on (time, level, latitude, longitude).
    latitude_deg, longitude_deg : float
        Launch site [deg], north and east positive; must lie inside the file's grid.
    time : str or datetime
        Launch time (UTC, the file's time base), e.g. ``"2020-02-23T16:00"``; inside the file's range.
    """
    xr = _require_xarray()
    path = Path(path)
    src = str(path)
    if not path.is_file():
        raise ModelError(src, "file", "ERA5 file not found")
    try:
        ds = xr.open_dataset(path)
    except Exception as exc:  # the backends raise many types
        raise ModelError(src, "file", f"cannot read as NetCDF ({exc})") from None
    with ds:
        for v in ("z", "t", "u", "v"):
            if v not in ds:
                raise ModelError(src, v, "variable missing (expected ERA5 z, t, u, v on pressure levels)")
        for c in ("level", "latitude", "longitude", "time"):
            if c not in ds.coords:
                raise ModelError(src, c, "coordinate missing")
        for name, val, coord in (("latitude", latitude_deg, "latitude"), ("longitude", longitude_deg, "longitude")):
            lo, hi = float(ds[coord].min()), float(ds[coord].max())
            if not lo <= val <= hi:
                raise ModelError(src, name, f"site {val} deg outside the file's range [{lo}, {hi}]")
        t64 = np.datetime64(time if not isinstance(time, datetime) else time.replace(tzinfo=None), "ns")
        tlo, thi = ds.time.values.min(), ds.time.values.max()
        if not tlo <= t64 <= thi:
            raise ModelError(src, "time", f"launch time {t64} outside the file's range [{tlo}, {thi}]")
        pt = ds[["z", "t", "u", "v"]].interp(latitude=latitude_deg, longitude=longitude_deg, time=t64)
        level_hpa = np.asarray(pt.level.values, dtype=float)
        z = geometric(np.asarray(pt.z.values, dtype=float) / G0)
        order = np.argsort(z)
        return WeatherProfile(
            altitude_asl_m=tuple(z[order]), temperature_K=tuple(np.asarray(pt.t.values)[order]),
            pressure_Pa=tuple(100.0 * level_hpa[order]), u_mps=tuple(np.asarray(pt.u.values)[order]),
            v_mps=tuple(np.asarray(pt.v.values)[order]),
            source=f"{src} at {latitude_deg} N {longitude_deg} E, {np.datetime_as_string(t64, unit='m')}")


def _extended(profile: WeatherProfile, elevation_m: float):
    """Profile columns continued above and below with the offset standard atmosphere."""
    z = list(profile.altitude_asl_m)
    T, p = list(profile.temperature_K), list(profile.pressure_Pa)
    u, v = list(profile.u_mps), list(profile.v_mps)
    top = Atmosphere(min(z[-1], 20_000.0), T[-1], p[-1])
    for zz in np.arange(z[-1] + _EXTENSION_STEP_M, EXTENSION_TOP_ASL_M + 1, _EXTENSION_STEP_M):
        h = zz - top.elevation_m
        z.append(float(zz)), T.append(float(top.temperature(h))), p.append(float(top.pressure(h)))
        u.append(u[-1]), v.append(v[-1])
    bottom_target = min(elevation_m - 1000.0, z[0])
    if bottom_target < z[0]:
        bot = Atmosphere(max(z[0], -500.0), T[0], p[0])
        below = np.arange(z[0] - _EXTENSION_STEP_M, bottom_target - _EXTENSION_STEP_M, -_EXTENSION_STEP_M)
        for zz in below:
            h = zz - bot.elevation_m
            z.insert(0, float(zz)), T.insert(0, float(bot.temperature(h))), p.insert(0, float(bot.pressure(h)))
            u.insert(0, u[0]), v.insert(0, v[0])
    return np.array(z), np.array(T), np.array(p), np.array(u), np.array(v)


@dataclass(frozen=True)
class ProfileAtmosphere(AirLaws):
    """An atmosphere read from a weather profile, seen from a launch site.

    Same methods as :class:`apogee_ctl.model.atmosphere.Atmosphere`, of the height above the site
    ``h_agl`` [m] (float, array or CasADi symbol): temperature linear in altitude, pressure
    linear in log-pressure, density from the ideal gas, Sutherland viscosity, gravity of
    :meth:`~apogee_ctl.model.atmosphere.AirLaws.gravity`.

    Parameters
    ----------
    profile : WeatherProfile
        The table (altitude above sea level).
    elevation_m : float
        Launch-site elevation above sea level [m].
    latitude_deg : float or None
        Site latitude [deg] for the WGS-84 normal gravity; None for the inverse-square law.
    """

    profile: WeatherProfile
    elevation_m: float
    latitude_deg: float | None = None
    _cols: tuple = field(init=False, repr=False, compare=False)

    def __post_init__(self):
        if not (math.isfinite(self.elevation_m) and -500.0 <= self.elevation_m <= 20_000.0):
            raise ModelError(self.profile.source, "elevation_m", f"expected -500 to 20000 m, got {self.elevation_m}")
        z, T, p, u, v = _extended(self.profile, self.elevation_m)
        object.__setattr__(self, "_cols", (z - self.elevation_m, T, np.log(p), u, v))

    @property
    def temperature_K(self) -> float:
        """Temperature at the pad [K]."""
        return float(self.temperature(0.0))

    @property
    def pressure_Pa(self) -> float:
        """Pressure at the pad [Pa]."""
        return float(self.pressure(0.0))

    def temperature(self, h_agl):
        """Static temperature [K] at ``h_agl`` [m] above the site."""
        return interp_clamped(h_agl, self._cols[0], self._cols[1])

    def pressure(self, h_agl):
        """Static pressure [Pa] at ``h_agl`` [m] above the site (log-linear between levels)."""
        lp = interp_clamped(h_agl, self._cols[0], self._cols[2])
        return ca.exp(lp) if is_symbolic(lp) else np.exp(lp)

    def _z_asl(self, h_agl):
        return h_agl + self.elevation_m

    def wind(self, h_agl):
        """East and north wind [m/s] at ``h_agl`` [m]."""
        return (interp_clamped(h_agl, self._cols[0], self._cols[3]),
                interp_clamped(h_agl, self._cols[0], self._cols[4]))

    def air(self, h_agl, ceiling_agl_m: float | None = None) -> AirState:
        """All properties at once (``ceiling_agl_m`` accepted for the interface; the table is
        already one piecewise-linear lookup)."""
        T = self.temperature(h_agl)
        p = self.pressure(h_agl)
        return self.state(T, p, self.gravity(h_agl))

    def height_from_pressure(self, pressure_Pa):
        """Height above the site [m] at which the pressure is ``pressure_Pa`` [Pa] (NumPy; the
        exact inverse of :meth:`pressure` inside the extended table)."""
        p = np.asarray(pressure_Pa, dtype=float)
        if np.any(~(p > 0.0)):
            raise ModelError("height_from_pressure", "pressure_Pa", "expected pressures > 0 Pa")
        h = np.interp(-np.log(p), -self._cols[2], self._cols[0])
        return float(h) if h.ndim == 0 else h

    def wind_table(self):
        """The profile's wind as the model's ``[wind] profile`` table (altitude AGL [m] -> u, v),
        only the table's own levels (clamped beyond them)."""
        z = np.asarray(self.profile.altitude_asl_m) - self.elevation_m
        rows = tuple((float(a), float(b), float(c)) for a, b, c in zip(z, self.profile.u_mps, self.profile.v_mps))
        return Table(columns=("altitude_m", "u_mps", "v_mps"), rows=rows, source=self.profile.source)


def atmosphere_from_site(site, base_dir) -> ProfileAtmosphere:
    """The :class:`ProfileAtmosphere` a ``[site]`` section points at with ``weather``.

    ``.nc`` files are read as ERA5 with ``latitude_deg``, ``longitude_deg`` and ``launch_time``;
    anything else as a CSV profile table.
    """
    path = Path(site.weather)
    path = path if path.is_absolute() else Path(base_dir) / path
    if path.suffix.lower() in (".nc", ".nc4", ".netcdf"):
        for k in ("latitude_deg", "longitude_deg", "launch_time"):
            if getattr(site, k) is None:
                raise ModelError(str(path), f"site.{k}", "required with an ERA5 weather file")
        prof = read_era5(path, site.latitude_deg, site.longitude_deg, site.launch_time)
    else:
        prof = read_profile_csv(path)
    return ProfileAtmosphere(prof, site.elevation_m, site.latitude_deg)
