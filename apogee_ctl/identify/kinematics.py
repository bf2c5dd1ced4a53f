"""The flight path the accelerometer alone implies: the kinematic reconstruction of the
instruments stage (:mod:`apogee_ctl.identify.instruments`).

The measured specific force, corrected for the accelerometer's bias and scale and put on the
log's clock corrected for its rate, drives a point mass along the rail and then on a gravity turn
(no angle of attack, no wind) under the model's own gravity, stepped by Heun's method on a fixed
grid (:data:`DT_S`) in one accumulated CasADi step; the height a lagging channel reads of it goes
through a first-order filter. No aerodynamic model enters.
"""
from __future__ import annotations

import math

import casadi as ca
import numpy as np
from scipy.signal import lfilter, lfilter_zi

from apogee_ctl.model.dynamics import FlightModel

__all__ = ["DT_S", "KIN_PARAMS", "gravity_line", "reconstruct", "path_elevation", "first_order", "lagged",
           "rw_covariance"]

DT_S = 0.02            #: step of the reconstruction [s]
#: a point of the accelerometer is at rest within this many of its noise's sigma above g along the
#: rail (:func:`reconstruct`'s lift-off: a rest sample exceeds it with probability 0.13 %)
REST_SIGMAS = 3.0
#: the kinematic parameters, in the order :func:`reconstruct` takes them: name, unit, start, scale, bounds
KIN_PARAMS = (("accel_bias", "m/s^2", 0.0, 0.1, (-5.0, 5.0)),
        ("accel_scale", "-", 0.0, 0.01, (-0.3, 0.3)),
        ("clock_rate", "-", 0.0, 0.001, (-0.05, 0.05)),
        ("relative_lag_s", "s", 0.0, 0.05, (-1.5, 1.5)),
        ("height_scale", "-", 0.0, 0.005, (-0.2, 0.2)),
        ("height_offset_m", "m", 0.0, 1.0, (-500.0, 500.0)),
        ("rail_angle_delta", "rad", 0.0, 0.005, (-0.2, 0.2)),
        ("launch_dv_mps", "m/s", 0.0, 0.5, (-30.0, 30.0)))


def gravity_line(model: FlightModel):
    """``g(h) = g0 + dg h`` from the model's own gravity at the pad and 3 km.

    Parameters
    ----------
    model : FlightModel
        The rocket (its atmosphere's gravity).

    Returns
    -------
    tuple of float
        ``(g0 [m/s^2], dg [1/s^2])``.
    """
    g0 = float(model.atmosphere.gravity(0.0))
    return g0, (float(model.atmosphere.gravity(3000.0)) - g0) / 3000.0


def reconstruct(model: FlightModel, t_a, a_m, theta, tau_end: float, sigma_a: float = 0.3, i_start=None):
    """The flight path the accelerometer alone implies.

    Parameters
    ----------
    model : FlightModel
        The rocket (its rail and gravity only).
    t_a, a_m : ndarray
        Accelerometer times [s of the log's clock] and axial specific force [m/s^2].
    theta : sequence of float
        Kinematic parameters in the order of :data:`KIN_PARAMS` (bias [m/s^2], scale [-], clock rate [-],
        relative lag [s], height gain [-], height offset [m], rail angle delta [rad] and, when
        given, the launch's speed [m/s] the first sample gap holds beyond its linear
        interpolation: :func:`rise_gap`).
    tau_end : float
        End of the reconstruction [s of true time].
    sigma_a : float
        Accelerometer noise [m/s^2] (where lift-off is detected).
    i_start : int, optional
        Step of lift-off (held fixed in a fit: the cost stays smooth); detected when None.

    Returns
    -------
    dict
        ``tau`` [s of true time], ``h`` [m], ``vz`` [m/s], ``v`` [m/s along the path],
        ``t_lift`` [s of true time: the reconstructed lift-off].
    """
    b, k, r, _, _, _, de = theta[:7]
    dv = float(theta[7]) if len(theta) > 7 else 0.0
    g0, dg = gravity_line(model)
    elev = path_elevation(math.radians(model.cfg.site.rail_angle_deg) + de)
    rail = model.cfg.site.rail_length_m
    tau_a = np.asarray(t_a, float) / (1 + r)
    tau = np.arange(tau_a[0], max(tau_end, tau_a[0] + DT_S), DT_S)
    f = (np.interp(tau, tau_a, a_m) - b) / (1 + k)
    ge = g0 * math.sin(elev)
    if i_start is None:
        over = f > ge + max(3 * sigma_a, 2.0)
        i0 = int(np.argmax(over)) if over.any() else len(f) - 1
        # back to the rise's foot: the last point within the rest's noise, from which the samples'
        # interpolation rises (what :func:`~apogee_ctl.identify.boost_edges.rise_gap` counts the
        # launch's speed beyond). A walk back while the force merely exceeds g along the rail
        # would follow the pad's noise, each rest sample above it by chance, and start the flight
        # samples early; a start on the first point above rest would drop the rise's first step.
        while i0 > 0 and f[i0 - 1] > ge + REST_SIGMAS * sigma_a:
            i0 -= 1
        if over.any():
            i0 = max(i0 - 1, 0)
    else:
        i0 = min(int(i_start), len(f) - 1)
    if dv != 0.0:           # the launch gap's missing (or surplus) speed, over the gap after lift-off
        gap = max(float(np.median(np.diff(tau_a))) if len(tau_a) > 1 else DT_S, DT_S)
        n_gap = max(int(round(gap / DT_S)), 1)
        f = f.copy()
        f[i0 + 1:i0 + 1 + n_gap] += dv / (n_gap * DT_S)
    n = len(tau)
    h, vz, vv = np.zeros(n), np.zeros(n), np.zeros(n)
    if n - 1 > i0:
        h[i0 + 1:], vz[i0 + 1:], vv[i0 + 1:] = _heun_path(f[i0:], elev, g0, dg, rail)
    return {"tau": tau, "h": h, "vz": vz, "v": vv, "t_lift": float(tau[i0]), "f": f, "i_start": i0}


VERTICAL_TILT_RAD = 1e-3  #: the reconstruction's least tilt from the vertical (:func:`path_elevation`) [rad]


def path_elevation(elevation_rad: float) -> float:
    """The rail's elevation the reconstruction flies: ``pi/2 - hypot(pi/2 - e, VERTICAL_TILT_RAD)``,
    ``e`` itself to 5e-6 rad at 6 deg from the vertical, never exactly vertical. A gravity turn
    from an exactly vertical rail stays vertical and falls straight back once the accelerometer's
    speed has gone, while from any tilt it turns over: the path past that point, and the fit's
    cost with it, would jump at the vertical (a vertical rail's finite differences 1e10 times the
    others', the fit stalled at its start). Even in the tilt, the cost is smooth there.

    Parameters
    ----------
    elevation_rad : float
        The rail's elevation, its fitted change included [rad].

    Returns
    -------
    float
        The elevation flown [rad].
    """
    return math.pi / 2 - math.hypot(math.pi / 2 - elevation_rad, VERTICAL_TILT_RAD)


REC_CHUNK = 256  #: steps of the reconstruction in one call of its accumulated step


def _heun_step() -> ca.Function:
    """One step of :data:`DT_S` of the accelerometer's flight path, Heun's method with the specific
    force at both ends of the step: along the rail (the path's angle held, no drop below rest) until
    the distance run reaches the rail's length, then in the vertical plane under gravity
    ``g0 + dg z``; ``(state, f0, f1, [g0, dg, sin elev, rail]) -> (state, [z, vz, v])`` with the
    state ``[s, v, gamma, z, on the rail]``, accumulated over :data:`REC_CHUNK` steps."""
    X, f0, f1, c = ca.SX.sym("x", 5), ca.SX.sym("f0"), ca.SX.sym("f1"), ca.SX.sym("c", 4)
    s, v, gam, z, on = X[0], X[1], X[2], X[3], X[4]
    g0, dg, sg, rail = c[0], c[1], c[2], c[3]
    # on the rail
    a1 = ca.fmax(f0 - (g0 + dg * z) * sg, 0.0)
    v2 = v + a1 * DT_S
    a2 = ca.fmax(f1 - (g0 + dg * (s + v2 * DT_S) * sg) * sg, 0.0)
    v2 = v + 0.5 * (a1 + a2) * DT_S
    s_r = s + 0.5 * (v + v2) * DT_S
    on_rail = ca.vertcat(s_r, v2, gam, s_r * sg, ca.if_else(s_r >= rail, 0.0, 1.0))
    # off it
    g = g0 + dg * z
    sgm, cgm = ca.sin(gam), ca.cos(gam)
    a1, w1, z1 = f0 - g * sgm, -g * cgm / ca.fmax(v, 1.0), v * sgm
    vp, gp = v + a1 * DT_S, gam + w1 * DT_S
    zp = z + z1 * DT_S
    g2 = g0 + dg * zp
    sgp, cgp = ca.sin(gp), ca.cos(gp)
    a2, w2, z2 = f1 - g2 * sgp, -g2 * cgp / ca.fmax(vp, 1.0), vp * sgp
    free = ca.vertcat(s, v + 0.5 * (a1 + a2) * DT_S, gam + 0.5 * (w1 + w2) * DT_S, z + 0.5 * (z1 + z2) * DT_S, 0.0)
    Xn = ca.if_else(on > 0.5, on_rail, free)
    out = ca.vertcat(Xn[3], Xn[1] * ca.sin(Xn[2]), Xn[1])
    return ca.Function("heun_path_step", [X, f0, f1, c], [Xn, out]).mapaccum("heun_path", REC_CHUNK, 1)


_HEUN: list = []


def _heun_path(f, elev: float, g0: float, dg: float, rail: float) -> tuple:
    """The path from rest at the rail's foot under the specific force ``f`` [m/s^2] on the grid of
    :data:`DT_S` (:func:`_heun_step`): height [m], vertical and path speed [m/s] at the end of
    each step, ``(len(f) - 1,)`` each."""
    if not _HEUN:
        _HEUN.append(_heun_step())
    step = _HEUN[0]
    n = len(f) - 1
    n_pad = -(-n // REC_CHUNK) * REC_CHUNK
    fp = np.asarray(f, float)[np.minimum(np.arange(n_pad + 1), n)]   # padded by the last force (thrown away)
    x = ca.DM([0.0, 0.0, elev, 0.0, 1.0])
    c = ca.DM([g0, dg, math.sin(elev), rail])
    outs = []
    for k in range(0, n_pad, REC_CHUNK):
        X, out = step(x, fp[k:k + REC_CHUNK][None, :], fp[k + 1:k + REC_CHUNK + 1][None, :], c)
        x = X[:, -1]
        outs.append(np.array(out))
    out = np.hstack(outs)[:, :n]
    return out[0], out[1], out[2]


def first_order(x, lag, dt: float = DT_S):
    """``x`` on a grid of step ``dt`` through a first-order filter of time constant ``lag``,
    exact for an input linear between samples (smooth in ``lag`` down to 0, where it is ``x``),
    started at rest on ``x[0]``.

    Parameters
    ----------
    x : ndarray
        The input on the grid [its unit].
    lag : float
        Time constant [s]; 0 or less is the input itself.
    dt : float
        The grid's step [s] (:data:`DT_S`).

    Returns
    -------
    ndarray
        The filtered input [its unit].
    """
    if lag <= 0.0:
        return np.asarray(x, float)
    a = math.exp(-dt / lag)
    b0 = 1.0 - lag * (1.0 - a) / dt
    b = [b0, (1.0 - a) - b0]
    return lfilter(b, [1.0, -a], x, zi=lfilter_zi(b, [1.0, -a]) * x[0])[0]


def lagged(tau, h, vz, lag):
    """The height as a channel lagging the accelerometer by ``lag`` reads it (a first-order
    filter; a negative lag: the accelerometer lags, the height leads by ``-lag``).

    Parameters
    ----------
    tau : ndarray
        The reconstruction's grid [s of true time].
    h, vz : ndarray
        Height [m] and vertical speed [m/s] on it.
    lag : float
        The height channel's lag behind the accelerometer [s].

    Returns
    -------
    ndarray
        The height as the channel reads it [m].
    """
    if lag >= 0.0:
        return first_order(h, lag)
    return h - lag * vz


def rw_covariance(tt, q):
    """Covariance of the twice-integrated white noise of spectral density ``q`` at times ``tt``:
    ``q (t1 t2 m - (t1 + t2) m^2 / 2 + m^3 / 3)``, m = min.

    Parameters
    ----------
    tt : ndarray
        Times since the noise's start [s].
    q : float
        Spectral density of the white acceleration noise [m^2/s^3].

    Returns
    -------
    ndarray
        The covariance of the integrated height at ``tt`` [m^2], ``(len(tt), len(tt))``.
    """
    t1, t2 = np.meshgrid(tt, tt, indexing="ij")
    m = np.minimum(t1, t2)
    return q * (t1 * t2 * m - (t1 + t2) * m**2 / 2 + m**3 / 3)
