"""US Standard Atmosphere 1976 (0 to 86 km), shifted to the conditions measured at the launch site.

Every property takes the height above the launch site ``h_agl`` [m] as a float, a NumPy array or a
CasADi symbol, so the same expressions serve simulation, optimisation and identification.
"""
from __future__ import annotations

import math
from dataclasses import dataclass, field

import casadi as ca
import numpy as np

from apogee_ctl.numerics._math import as_real, clip, if_else, is_symbolic
from apogee_ctl.errors import ModelError

__all__ = ["G0", "R_AIR", "R_EARTH", "GAMMA", "LAYER_BASE_H", "LAYER_LAPSE", "ELEVATION_RANGE", "geopotential",
           "geometric", "AirState", "sutherland_viscosity", "sound_speed", "gas_density", "inverse_square_gravity",
           "WGS84_A", "WGS84_F", "WGS84_M", "WGS84_GAMMA_E", "WGS84_K", "WGS84_E2", "normal_gravity", "AirLaws",
           "Atmosphere", "site_air"]

G0 = 9.80665
"""Standard gravity [m/s^2]."""
R_AIR = 287.05287
"""Specific gas constant of dry air [J/(kg K)]."""
R_EARTH = 6_356_766.0
"""Effective earth radius of the 1976 standard, for geopotential height [m]."""
GAMMA = 1.4
"""Ratio of specific heats of air [-]."""
T0, P0 = 288.15, 101_325.0
"""Sea-level standard temperature [K] and pressure [Pa]."""
SUTHERLAND_BETA, SUTHERLAND_S = 1.458e-6, 110.4
"""Sutherland constants [kg/(m s K^0.5)] and [K]."""

LAYER_BASE_H = (0.0, 11_000.0, 20_000.0, 32_000.0, 47_000.0, 51_000.0, 71_000.0)
"""Geopotential heights of the layer bases [m']."""
LAYER_LAPSE = (-6.5e-3, 0.0, 1.0e-3, 2.8e-3, 0.0, -2.8e-3, -2.0e-3)
"""Temperature gradients dT/dH of the layers [K/m']."""

Z_MIN, Z_MAX = -1_000.0, 86_000.0
"""Geometric altitude range above sea level [m] that the properties are evaluated in."""
ELEVATION_RANGE = (-500.0, 20_000.0)
"""Launch-site elevations accepted [m]."""


def geopotential(z):
    """Geopotential height ``H = r0 z / (r0 + z)`` [m'] of the geometric altitude ``z`` [m].

    Parameters
    ----------
    z : float or casadi.SX/MX
        Geometric altitude above sea level [m].

    Returns
    -------
    float or casadi.SX/MX
        Geopotential height [m'].
    """
    return R_EARTH * z / (R_EARTH + z)


def geometric(H):
    """Geometric altitude ``z = r0 H / (r0 - H)`` [m] of the geopotential height ``H`` [m'].

    Parameters
    ----------
    H : float or casadi.SX/MX
        Geopotential height [m'].

    Returns
    -------
    float or casadi.SX/MX
        Geometric altitude above sea level [m].
    """
    return R_EARTH * H / (R_EARTH - H)


def _exp(x):
    return ca.exp(x) if is_symbolic(x) else np.exp(x)


def _layer_pressure(i, H, H_ref, p_ref, T_base):
    """Hydrostatic pressure [Pa] at ``H`` inside layer ``i``, from ``p_ref`` at ``H_ref``."""
    lapse = LAYER_LAPSE[i]
    if lapse == 0.0:
        return p_ref * _exp(-G0 * (H - H_ref) / (R_AIR * T_base[i]))
    T = T_base[i] + lapse * (H - LAYER_BASE_H[i])
    T_ref = T_base[i] + lapse * (H_ref - LAYER_BASE_H[i])
    return p_ref * (T / T_ref) ** (-G0 / (R_AIR * lapse))


def _layer_of(H):
    """Index of the layer that holds the float geopotential height ``H``."""
    return max(i for i, Hb in enumerate(LAYER_BASE_H) if H >= Hb or i == 0)


def _base_pressures(T_base, H_ref, p_ref):
    """Pressures at all layer bases [Pa], integrated layer by layer from ``p_ref`` at ``H_ref``."""
    n, k = len(LAYER_BASE_H), _layer_of(H_ref)
    p = [0.0] * n
    p[k] = _layer_pressure(k, LAYER_BASE_H[k], H_ref, p_ref, T_base)
    for i in range(k + 1, n):
        p[i] = _layer_pressure(i - 1, LAYER_BASE_H[i], LAYER_BASE_H[i - 1], p[i - 1], T_base)
    for i in range(k - 1, -1, -1):
        p[i] = _layer_pressure(i, LAYER_BASE_H[i], LAYER_BASE_H[i + 1], p[i + 1], T_base)
    return tuple(p)


def _standard_base_temperatures():
    T = [T0]
    for i in range(1, len(LAYER_BASE_H)):
        T.append(T[-1] + LAYER_LAPSE[i - 1] * (LAYER_BASE_H[i] - LAYER_BASE_H[i - 1]))
    return tuple(T)


_T_STD_BASE = _standard_base_temperatures()
_P_STD_BASE = _base_pressures(_T_STD_BASE, 0.0, P0)


def _std_temperature(H):
    i = _layer_of(H)
    return _T_STD_BASE[i] + LAYER_LAPSE[i] * (H - LAYER_BASE_H[i])


def _std_pressure(H):
    i = _layer_of(H)
    return _layer_pressure(i, H, LAYER_BASE_H[i], _P_STD_BASE[i], _T_STD_BASE)


def _check_real(value, name):
    try:
        value = float(value)
    except (TypeError, ValueError):
        raise ModelError("atmosphere", name, f"expected a number, got {value!r}") from None
    if not math.isfinite(value):
        raise ModelError("atmosphere", name, f"expected a finite number, got {value}")
    return value


@dataclass(frozen=True)
class AirState:
    """Air at one height: temperature [K], pressure [Pa], density [kg/m^3], speed of sound [m/s],
    dynamic viscosity [Pa s] and gravity [m/s^2]."""

    temperature: object
    pressure: object
    density: object
    speed_of_sound: object
    viscosity: object
    gravity: object


def sutherland_viscosity(T):
    """Dynamic viscosity [Pa s] of air at temperature ``T`` [K] (Sutherland's law).

    Parameters
    ----------
    T : float or casadi.SX/MX
        Static temperature [K].

    Returns
    -------
    float or casadi.SX/MX
        Dynamic viscosity [Pa s].
    """
    return SUTHERLAND_BETA * T ** 1.5 / (T + SUTHERLAND_S)


def sound_speed(T):
    """Speed of sound [m/s] in air at temperature ``T`` [K] (ideal gas).

    Parameters
    ----------
    T : float or casadi.SX/MX
        Static temperature [K].

    Returns
    -------
    float or casadi.SX/MX
        Speed of sound [m/s].
    """
    return (GAMMA * R_AIR * T) ** 0.5


def gas_density(p, T):
    """Air density [kg/m^3] at pressure ``p`` [Pa] and temperature ``T`` [K] (ideal gas).

    Parameters
    ----------
    p : float or casadi.SX/MX
        Static pressure [Pa].
    T : float or casadi.SX/MX
        Static temperature [K].

    Returns
    -------
    float or casadi.SX/MX
        Density [kg/m^3].
    """
    return p / (R_AIR * T)


def inverse_square_gravity(z_asl):
    """Gravitational acceleration [m/s^2] at ``z_asl`` [m] above sea level.

    Parameters
    ----------
    z_asl : float or casadi.SX/MX
        Altitude above sea level [m].

    Returns
    -------
    float or casadi.SX/MX
        Gravitational acceleration [m/s^2].
    """
    return G0 * (R_EARTH / (R_EARTH + z_asl)) ** 2


#: WGS-84 ellipsoid and normal-gravity constants (NIMA TR8350.2, 3rd ed., 2000, tables 3.1-3.3).
WGS84_A = 6_378_137.0                 #: semi-major axis [m]
WGS84_F = 1 / 298.257223563           #: flattening [-]
WGS84_M = 0.00344978650684            #: m = omega^2 a^2 b / GM [-]
WGS84_GAMMA_E = 9.7803253359          #: normal gravity at the equator [m/s^2]
WGS84_K = 0.00193185265241            #: Somigliana's constant k = b gamma_p / (a gamma_e) - 1 [-]
WGS84_E2 = 0.00669437999013           #: first eccentricity squared [-]


def normal_gravity(latitude_deg: float, z_asl):
    """WGS-84 normal gravity [m/s^2] at geodetic latitude ``latitude_deg`` [deg] and height
    ``z_asl`` [m] above the ellipsoid (taken as the height above sea level).

    Somigliana's closed formula gamma = gamma_e (1 + k sin^2 phi) / sqrt(1 - e^2 sin^2 phi)
    (NIMA TR8350.2 eq. 4-1) with the second-order height correction
    gamma_h = gamma [1 - 2/a (1 + f + m - 2 f sin^2 phi) h + 3 h^2 / a^2] (eq. 4-3). The same law as
    RocketPy's ``Environment`` default; 9.7913 m/s^2 at Spaceport America (32.99 N, 1400 m).

    Parameters
    ----------
    latitude_deg : float
        Geodetic latitude [deg].
    z_asl : float or casadi.SX/MX
        Height above the ellipsoid [m].

    Returns
    -------
    float or casadi.SX/MX
        Normal gravity [m/s^2].
    """
    s2 = math.sin(math.radians(latitude_deg)) ** 2
    g_surface = WGS84_GAMMA_E * (1 + WGS84_K * s2) / math.sqrt(1 - WGS84_E2 * s2)
    a = WGS84_A
    return g_surface * (1 - 2 / a * (1 + WGS84_F + WGS84_M - 2 * WGS84_F * s2) * z_asl + 3 * z_asl**2 / a**2)


class AirLaws:
    """The air's state laws, written once for every atmosphere: a subclass gives
    ``temperature(h_agl)``, ``pressure(h_agl)`` and ``_z_asl(h_agl)`` (height above sea level
    used for gravity) and may set ``latitude_deg``; density, speed of sound, viscosity, gravity
    and :meth:`air` follow."""

    latitude_deg = None  #: site latitude [deg]: WGS-84 normal gravity when set, else inverse square

    def density(self, h_agl):
        """Air density [kg/m^3] at ``h_agl`` [m] above the site (ideal gas).

        Parameters
        ----------
        h_agl : float or casadi.SX/MX
            Height above the launch site [m].

        Returns
        -------
        float or casadi.SX/MX
            Density [kg/m^3] (a float or a CasADi expression, as the argument).
        """
        return gas_density(self.pressure(h_agl), self.temperature(h_agl))

    def speed_of_sound(self, h_agl):
        """Speed of sound [m/s] at ``h_agl`` [m] above the site.

        Parameters
        ----------
        h_agl : float or casadi.SX/MX
            Height above the launch site [m].

        Returns
        -------
        float or casadi.SX/MX
            Speed of sound [m/s] (a float or a CasADi expression, as the argument).
        """
        return sound_speed(self.temperature(h_agl))

    def viscosity(self, h_agl):
        """Dynamic viscosity [Pa s] at ``h_agl`` [m] above the site (Sutherland's law).

        Parameters
        ----------
        h_agl : float or casadi.SX/MX
            Height above the launch site [m].

        Returns
        -------
        float or casadi.SX/MX
            Dynamic viscosity [Pa s] (a float or a CasADi expression, as the argument).
        """
        return sutherland_viscosity(self.temperature(h_agl))

    def kinematic_viscosity(self, h_agl):
        """Kinematic viscosity [m^2/s] at ``h_agl`` [m] above the site.

        Parameters
        ----------
        h_agl : float or casadi.SX/MX
            Height above the launch site [m].

        Returns
        -------
        float or casadi.SX/MX
            Kinematic viscosity [m^2/s] (a float or a CasADi expression, as the argument).
        """
        return self.viscosity(h_agl) / self.density(h_agl)

    def gravity(self, h_agl):
        """Gravitational acceleration [m/s^2] at ``h_agl`` [m] above the site: WGS-84 normal
        gravity at ``latitude_deg`` (:func:`normal_gravity`), or the inverse-square law from g0
        when no latitude is known.

        Parameters
        ----------
        h_agl : float or casadi.SX/MX
            Height above the launch site [m].

        Returns
        -------
        float or casadi.SX/MX
            Gravitational acceleration [m/s^2] (a float or a CasADi expression, as the argument).
        """
        if self.latitude_deg is not None:
            return normal_gravity(self.latitude_deg, self._z_asl(h_agl))
        return inverse_square_gravity(self._z_asl(h_agl))

    @staticmethod
    def state(T, p, g) -> AirState:
        """The :class:`AirState` of temperature ``T`` [K], pressure ``p`` [Pa], gravity ``g``.

        Parameters
        ----------
        T : float or casadi.SX/MX
            Static temperature [K].
        p : float or casadi.SX/MX
            Static pressure [Pa].
        g : float or casadi.SX/MX
            Gravitational acceleration [m/s^2].

        Returns
        -------
        AirState
            Temperature, pressure, density, speed of sound, viscosity and gravity.
        """
        return AirState(T, p, gas_density(p, T), sound_speed(T), sutherland_viscosity(T), g)


@dataclass(frozen=True)
class Atmosphere(AirLaws):
    """US Standard Atmosphere 1976, offset to the temperature and pressure measured at the site.

    Offset model: the temperature profile is the 1976 profile shifted by the constant
    ``dT = T_site - T_std(elevation)``, so every lapse rate is kept; the pressure follows from
    hydrostatic equilibrium ``dp/dH = -g0 p / (R T(H))`` with that shifted temperature, integrated
    layer by layer from the measured site pressure. With ``dT = 0`` and
    ``p_site = p_std(elevation)`` this is the 1976 standard itself.

    Parameters
    ----------
    elevation_m : float
        Launch-site elevation above sea level [m], in [-500, 20000].
    temperature_K : float or None
        Air temperature measured at the site [K]; None for the standard value at the elevation.
    pressure_Pa : float or None
        Static pressure measured at the site [Pa]; None for the standard value at the elevation.
    latitude_deg : float or None
        Site latitude [deg] for the WGS-84 normal gravity; None for the inverse-square law.
    """

    elevation_m: float = 0.0
    temperature_K: float | None = None
    pressure_Pa: float | None = None
    latitude_deg: float | None = None
    _T_base: tuple = field(init=False, repr=False, compare=False)
    _p_base: tuple = field(init=False, repr=False, compare=False)

    def __post_init__(self):
        z = _check_real(self.elevation_m, "elevation_m")
        if not ELEVATION_RANGE[0] <= z <= ELEVATION_RANGE[1]:
            raise ModelError("atmosphere", "elevation_m",
                             f"expected {ELEVATION_RANGE[0]:g} to {ELEVATION_RANGE[1]:g} m, got {z:g}")
        H_site = geopotential(z)
        T_site = _std_temperature(H_site) if self.temperature_K is None else \
            _check_real(self.temperature_K, "temperature_K")
        p_site = _std_pressure(H_site) if self.pressure_Pa is None else \
            _check_real(self.pressure_Pa, "pressure_Pa")
        if T_site <= 0.0:
            raise ModelError("atmosphere", "temperature_K", f"expected > 0 K, got {T_site:g}")
        if p_site <= 0.0:
            raise ModelError("atmosphere", "pressure_Pa", f"expected > 0 Pa, got {p_site:g}")
        dT = T_site - _std_temperature(H_site)
        T_lowest = min(_std_temperature(geopotential(Z_MIN)), _std_temperature(geopotential(Z_MAX)),
                       *_T_STD_BASE) + dT
        if T_lowest <= 0.0:
            raise ModelError("atmosphere", "temperature_K",
                             f"site temperature {T_site:g} K shifts the profile below 0 K aloft")
        T_base = tuple(T + dT for T in _T_STD_BASE)
        object.__setattr__(self, "elevation_m", z)
        if self.temperature_K is not None:
            object.__setattr__(self, "temperature_K", T_site)
        if self.pressure_Pa is not None:
            object.__setattr__(self, "pressure_Pa", p_site)
        object.__setattr__(self, "_T_base", T_base)
        object.__setattr__(self, "_p_base", _base_pressures(T_base, H_site, p_site))

    @classmethod
    def standard(cls, elevation_m: float = 0.0) -> Atmosphere:
        """The 1976 standard atmosphere seen from a site at ``elevation_m`` [m].

        Parameters
        ----------
        elevation_m : float
            Site elevation above sea level [m].

        Returns
        -------
        Atmosphere
            The standard atmosphere, heights measured from the site.
        """
        return cls(elevation_m)

    @classmethod
    def from_site(cls, elevation_m: float, temperature_C: float | None,
                  pressure_Pa: float | None) -> Atmosphere:
        """Site conditions as the seed report gives them: ``environment(1400, 35, 86000)``.

        Parameters
        ----------
        elevation_m : float
            Site elevation above sea level [m].
        temperature_C : float or None
            Measured air temperature [degC].
        pressure_Pa : float or None
            Measured static pressure [Pa].

        Returns
        -------
        Atmosphere
            The 1976 profile shifted to the measured temperature and pressure at the site (standard
            values where None).
        """
        T = None if temperature_C is None else _check_real(temperature_C, "temperature_C") + 273.15
        return cls(elevation_m, T, pressure_Pa)

    def _geopotential(self, h_agl):
        # Numerical guard, not input handling: a solver stepping wildly must not drive the
        # power laws below to a negative base or overflow, so the altitude is held to the table.
        z = clip(as_real(h_agl) + self.elevation_m, Z_MIN, Z_MAX)
        return geopotential(z)

    def air(self, h_agl, ceiling_agl_m: float | None = None) -> "AirState":
        """All properties at once, each layer evaluated once (cheaper in CasADi expressions).

        ``ceiling_agl_m`` drops the layers above that height from the expression (the caller
        must check its flight stays below it; :mod:`apogee_ctl.model.simulate` does).

        Parameters
        ----------
        h_agl : float or casadi.SX/MX
            Height above the launch site [m].
        ceiling_agl_m : float, optional
            Highest height above the site [m] the expression must hold; None keeps every layer.

        Returns
        -------
        AirState
            Every property at ``h_agl``.
        """
        H = self._geopotential(h_agl)
        n = len(LAYER_BASE_H)
        if ceiling_agl_m is not None:
            n = _layer_of(geopotential(self.elevation_m + ceiling_agl_m)) + 1
        T = self._by_layer(H, lambda i, Hi: self._T_base[i] + LAYER_LAPSE[i] * (Hi - LAYER_BASE_H[i]), n)
        p = self._by_layer(H, lambda i, Hi: _layer_pressure(i, Hi, LAYER_BASE_H[i], self._p_base[i], self._T_base), n)
        return self.state(T, p, self.gravity(h_agl))

    def _by_layer(self, H, of_layer, n=None):
        """``of_layer(i, H_i)`` with ``H_i`` held inside layer ``i``, selected by ``H``."""
        n = len(LAYER_BASE_H) if n is None else n
        bounds = LAYER_BASE_H[1:] + (math.inf,)
        out = of_layer(n - 1, clip(H, LAYER_BASE_H[n - 1], math.inf))
        for i in range(n - 2, -1, -1):
            lo = -math.inf if i == 0 else LAYER_BASE_H[i]
            out = if_else(H < bounds[i], of_layer(i, clip(H, lo, bounds[i])), out)
        return out

    def temperature(self, h_agl):
        """Static temperature [K] at ``h_agl`` [m] above the site.

        Parameters
        ----------
        h_agl : float or casadi.SX/MX
            Height above the launch site [m].

        Returns
        -------
        float or casadi.SX/MX
            Static temperature [K] (a float or a CasADi expression, as the argument).
        """
        return self._by_layer(self._geopotential(h_agl), lambda i, H:
                              self._T_base[i] + LAYER_LAPSE[i] * (H - LAYER_BASE_H[i]))

    def pressure(self, h_agl):
        """Static pressure [Pa] at ``h_agl`` [m] above the site.

        Parameters
        ----------
        h_agl : float or casadi.SX/MX
            Height above the launch site [m].

        Returns
        -------
        float or casadi.SX/MX
            Static pressure [Pa] (a float or a CasADi expression, as the argument).
        """
        return self._by_layer(self._geopotential(h_agl), lambda i, H: _layer_pressure(
            i, H, LAYER_BASE_H[i], self._p_base[i], self._T_base))

    def _z_asl(self, h_agl):
        # held to the table, as the other properties (see _geopotential)
        return clip(as_real(h_agl) + self.elevation_m, Z_MIN, Z_MAX)

    def _site_layer(self):
        """(layer index, geopotential height [m'], temperature [K]) of the site."""
        H = geopotential(self.elevation_m)
        i = _layer_of(H)
        return i, H, self._T_base[i] + LAYER_LAPSE[i] * (H - LAYER_BASE_H[i])

    def pressure_ratio(self, h_agl):
        """Static pressure over the site's [-] at ``h_agl`` [m] above the site: :meth:`pressure`
        over the site pressure, by the hydrostatic law of the site's layer alone (the troposphere,
        to 11 km geopotential, for a site below it), so that ``h_agl`` may be a CasADi symbol
        without the layer selection.

        Parameters
        ----------
        h_agl : float or casadi.SX/MX
            Height above the site [m], inside the site's layer.

        Returns
        -------
        float or casadi.SX/MX
            ``p(h_agl) / p_site`` [-].
        """
        i, H_site, T = self._site_layer()
        dH = geopotential(as_real(h_agl) + self.elevation_m) - H_site
        lapse = LAYER_LAPSE[i]
        if lapse == 0.0:
            return _exp(-G0 * dH / (R_AIR * T))
        return ((T + lapse * dH) / T) ** (-G0 / (R_AIR * lapse))

    def height_of_pressure_ratio(self, ratio):
        """Height above the site [m] where the pressure is ``ratio`` times the site's: the exact
        inverse of :meth:`pressure_ratio` (CasADi symbols accepted; :meth:`height_from_pressure`
        inverts every layer, NumPy only).

        Parameters
        ----------
        ratio : float or casadi.SX/MX
            Static pressure over the site pressure [-], > 0.

        Returns
        -------
        float or casadi.SX/MX
            Height above the site [m].
        """
        i, H_site, T = self._site_layer()
        lapse = LAYER_LAPSE[i]
        log = ca.log if is_symbolic(ratio) else np.log
        if lapse == 0.0:
            dH = -R_AIR * T / G0 * log(ratio)
        else:
            dH = T / lapse * (ratio ** (-R_AIR * lapse / G0) - 1.0)
        return geometric(H_site + dH) - self.elevation_m

    def height_from_pressure(self, pressure_Pa):
        """Height above the site [m] at which the static pressure is ``pressure_Pa`` [Pa].

        The exact inverse of :meth:`pressure`, layer by layer; NumPy only (turns a barometer log
        into altitude). Pressures outside the table are extrapolated with the end layers.

        Parameters
        ----------
        pressure_Pa : float or array_like
            Static pressure [Pa], > 0.

        Returns
        -------
        float or ndarray
            Height above the site [m], the shape of ``pressure_Pa``.
        """
        p = np.asarray(pressure_Pa, dtype=float)
        if np.any(~(p > 0.0)):
            raise ModelError("height_from_pressure", "pressure_Pa", "expected pressures > 0 Pa")
        p_base = np.asarray(self._p_base)
        layer = np.clip(np.searchsorted(-p_base, -p, side="right") - 1, 0, len(p_base) - 1)
        H = np.empty_like(p)
        for i, lapse in enumerate(LAYER_LAPSE):
            sel = layer == i
            ratio = p[sel] / p_base[i]
            if lapse == 0.0:
                H[sel] = LAYER_BASE_H[i] - R_AIR * self._T_base[i] / G0 * np.log(ratio)
            else:
                T = self._T_base[i] * ratio ** (-R_AIR * lapse / G0)
                H[sel] = LAYER_BASE_H[i] + (T - self._T_base[i]) / lapse
        h = geometric(H) - self.elevation_m
        return float(h) if h.ndim == 0 else h


def site_air(atmosphere) -> Atmosphere:
    """The :class:`Atmosphere` a flight computer converts pressures with: ``atmosphere`` itself
    when it is one, else the offset standard through its pad temperature and pressure (a weather
    profile's air at the pad).

    Parameters
    ----------
    atmosphere : AirLaws
        The model's atmosphere (``FlightModel.atmosphere``).

    Returns
    -------
    Atmosphere
        Heights measured from the same site.
    """
    if isinstance(atmosphere, Atmosphere):
        return atmosphere
    return Atmosphere(float(atmosphere.elevation_m), float(atmosphere.temperature(0.0)), float(atmosphere.pressure(0.0)),
                      getattr(atmosphere, "latitude_deg", None))
