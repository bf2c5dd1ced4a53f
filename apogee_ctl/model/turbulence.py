"""The flown air's shear and turbulence: a power-law wind profile and Dryden gusts (truth side).

Both are structural errors of the flight model's wind, off in the nominal (a flight computer
plans with the file's wind); the dispersion draws their sizes per flight (``wind_shear_exp``,
``turbulence``, ``turbulence_seed`` in :data:`apogee_ctl.model.dynamics.PARAMS`).

Shear: ``w(h) = w_10 (h / 10 m)^alpha`` (the power law of the surface layer, Hellmann; 10 m is
the WMO anemometer height), held below 2 m and above :data:`SHEAR_TOP_M`, where the surface
layer ends and the wind aloft is taken constant. alpha = 1/7 over open land in neutral air;
0.1 (unstable, midday) to 0.3 and more (stable, evening) (e.g. Stull, *An Introduction to
Boundary Layer Meteorology*, 1988, sec. 9.7).

Turbulence: the Dryden spectra of MIL-F-8785C (sec. 3.7.2) and MIL-HDBK-1797 with their
altitude laws. Below 1000 ft: ``L_w = h``, ``L_u = h / (0.177 + 0.000823 h)^1.2`` [ft],
``sigma_w = 0.1 W20`` with W20 the flight's own mean wind at 20 ft, ``sigma_u = sigma_w /
(0.177 + 0.000823 h)^0.4``; above 2000 ft isotropic with ``L = 1750 ft`` and the intensity
exceeded with probability 1e-2 ("light", :data:`LIGHT_SIGMA_FTPS`, the MIL-F-8785C Figure 7
curve as tabulated in MATLAB's Dryden block); linear in height between. ``turbulence`` scales
the intensities (1 = light, about 1.5 = moderate at altitude).

A rocket climbs through the turbulence far faster than it changes (frozen field, Taylor), so the
gust is a field of height: the spectral representation (Shinozuka and Deodatis, *Appl. Mech.
Rev.* 44, 1991) ``g(h) = sum_k sqrt(2 Phi(Omega_k) dOmega_k) cos(Omega_k h + phi_k)`` over
:data:`N_MODES` log-spaced wavenumbers, with the local intensities and scales of the height
(a slowly varying, locally stationary field). The climb samples the vertical gust along its
path (the longitudinal Dryden form with ``L_w``) and the horizontal gusts across it (the
lateral form with ``L_u``). The phases come from ``turbulence_seed`` through a fixed hash, so
one parameter gives a reproducible gust field. Written with CasADi operations: floats and
symbols alike.
"""
from __future__ import annotations

import math

import casadi as ca
import numpy as np

from apogee_ctl.numerics._math import interp_clamped

__all__ = ["shear_factor", "intensities", "dryden_longitudinal", "dryden_lateral", "wavenumbers", "gust"]

FT = 0.3048                 #: [m]
REF_HEIGHT_M = 10.0         #: height the wind of the file and of the dispersion is given at [m]
SHEAR_FLOOR_M = 2.0         #: the power law is held below this height [m]
SHEAR_TOP_M = 600.0         #: top of the surface layer: the wind is held above it [m]
W20_HEIGHT_M = 20 * FT      #: height of the MIL-F-8785C reference wind W20 [m]
LOW_TOP_M = 1000 * FT       #: top of the low-altitude model [m]
HIGH_BASE_M = 2000 * FT     #: base of the medium/high-altitude model [m]
HIGH_SCALE_M = 1750 * FT    #: isotropic scale length above HIGH_BASE_M [m]
#: Heights [ft] and turbulence intensity exceeded with probability 1e-2 [ft/s] (MIL-F-8785C Fig. 7).
LIGHT_ALT_FT = (500.0, 1750.0, 3750.0, 7500.0, 15000.0, 25000.0, 35000.0, 45000.0)
LIGHT_SIGMA_FTPS = (6.6, 6.9, 7.4, 6.7, 4.6, 2.7, 0.4, 0.0)
N_MODES = 16                #: wavenumbers of the spectral representation
WAVELENGTH_RANGE_M = (8.0, 4000.0)   #: shortest and longest gust wavelength represented [m]


def shear_factor(h, alpha):
    """Power-law factor of the wind at height ``h`` [m] to the wind at 10 m [-]."""
    hc = ca.fmin(ca.fmax(h, SHEAR_FLOOR_M), SHEAR_TOP_M)
    return (hc / REF_HEIGHT_M) ** alpha


def intensities(h, w20):
    """``(sigma_h, sigma_w, L_h, L_w)``: horizontal and vertical gust intensity [m/s] and scale
    length [m] at height ``h`` [m] AGL for a mean wind ``w20`` [m/s] at 20 ft (MIL-F-8785C)."""
    hf = ca.fmax(h, 10 * FT) / FT
    den = 0.177 + 0.000823 * ca.fmin(hf, 1000.0)
    lw_lo = ca.fmin(hf, 1000.0) * FT
    lu_lo = ca.fmin(hf, 1000.0) / den**1.2 * FT
    sw_lo = 0.1 * w20
    su_lo = sw_lo / den**0.4
    s_hi = interp_clamped(hf, LIGHT_ALT_FT, LIGHT_SIGMA_FTPS) * FT
    # linear in height from the low-altitude values at 1000 ft to the isotropic ones at 2000 ft
    f = ca.fmin(ca.fmax((h - LOW_TOP_M) / (HIGH_BASE_M - LOW_TOP_M), 0.0), 1.0)
    return (su_lo + f * (s_hi - su_lo), sw_lo + f * (s_hi - sw_lo),
            lu_lo + f * (HIGH_SCALE_M - lu_lo), lw_lo + f * (HIGH_SCALE_M - lw_lo))


def dryden_longitudinal(omega, sigma, L):
    """One-sided Dryden spectrum along the path, ``sigma^2 2L/pi / (1 + (L Omega)^2)`` [m^3/s^2]."""
    return sigma**2 * 2 * L / math.pi / (1 + (L * omega) ** 2)


def dryden_lateral(omega, sigma, L):
    """One-sided Dryden spectrum across the path,
    ``sigma^2 L/pi (1 + 3 (L Omega)^2) / (1 + (L Omega)^2)^2`` [m^3/s^2]."""
    x = (L * omega) ** 2
    return sigma**2 * L / math.pi * (1 + 3 * x) / (1 + x) ** 2


def wavenumbers() -> tuple[np.ndarray, np.ndarray]:
    """The modes' wavenumbers [rad/m] and the band each stands for [rad/m] (log-spaced)."""
    lo, hi = (2 * math.pi / w for w in WAVELENGTH_RANGE_M[::-1])
    edges = np.geomspace(lo, hi, N_MODES + 1)
    return np.sqrt(edges[:-1] * edges[1:]), np.diff(edges)


def _phase(seed, k: int, c: int):
    """A phase in [0, 2 pi) from the seed, mode and component: a Weyl sequence with an
    irrational step per (mode, component), so nearby seeds give unrelated phases."""
    step = math.sqrt(2.0 + 3 * k + 50 * c) * 1000.0 % 1.0 + 0.5
    v = (seed + 1.0) * step * 7919.0 + 0.618034 * (k + 17 * c)
    return 2 * math.pi * (v - ca.floor(v))


def gust(h, w20, intensity, seed):
    """Gust velocity (east, north, up) [m/s] at height ``h`` [m] AGL: the Dryden field of the
    module docstring, ``intensity`` times the light-turbulence intensities, phases of ``seed``."""
    sh, sw, lh, lw = intensities(h, w20)
    om, dom = wavenumbers()
    out = []
    for c in range(3):
        total = 0
        for k in range(N_MODES):
            phi = dryden_longitudinal(om[k], sw, lw) if c == 2 else dryden_lateral(om[k], sh, lh)
            total = total + ca.sqrt(2 * phi * dom[k]) * ca.cos(om[k] * h + _phase(seed, k, c))
        out.append(total)
    return intensity * ca.vertcat(*out)
