"""A third truth for the identification benchmark, with modelling choices of its own.

Written for the benchmark only and never used to set anything (no threshold, band or floor).
It shares nothing with ``apogee_ctl.model`` nor with :mod:`independent_sim` but the rocket's
description (:class:`independent_sim.Rocket`, the motor file, the designer's drag table) and the
log writer. Its own choices:

- a 3-DoF rigid body in the vertical plane **with pitch dynamics**: states x, z, vx, vz, pitch
  angle and pitch rate; the body weathercocks into the air-relative velocity (normal force
  ``C_N_alpha alpha q A`` at the centre of pressure, a static margin, pitch damping), a constant
  horizontal wind optional;
- drag: the table **linearly interpolated** (``numpy.interp``), as an axial force along the body;
- atmosphere: ``ambiance``'s ISA 1976 shifted to the pad's temperature and scaled to its pressure
  (not a constant-lapse troposphere written out), **constant gravity** at the pad;
- motor: the .eng thrust linear between points, the mass burnt proportional to the impulse, the
  mass's centre fixed (no moving centre of gravity);
- a **fixed-step RK4** integrator (2 ms), its own rail phase (motion along the rail until its
  length is travelled, then free);
- brake plates ``n q A C_D0 f_bl sin^3(theta)`` (f_bl = 0.90), an actuator lag optional.

Supported hidden effects: drag_scale, drag_mach_k, thrust_scale, burn_stretch, mass_scale,
brake_lag_s, brake_exponent, brake_cd0_scale, and every sensor effect of
:func:`independent_sim.make_log` (applied by the log writer); anything else raises.
"""
from __future__ import annotations

import math

import numpy as np

from independent_sim import G0, Hidden, Rocket, _schedule, read_eng

#: aerodynamic constants of this truth's pitch model (a 3-fin, 158 mm rocket)
CN_ALPHA = 9.0          #: normal-force slope [1/rad]
X_CP_M = 2.05           #: centre of pressure from the tip [m]
X_CG_M = 1.57           #: centre of gravity from the tip [m]
PITCH_DAMPING = 4.0     #: pitch-damping coefficient C_mq [-] (moment -C_mq q A d^2 q_rate / (2 v))
I_YY = 8.4              #: pitch inertia [kg m^2]
DT = 0.002              #: RK4 step [s]

_SUPPORTED = {"drag_scale", "drag_mach_k", "thrust_scale", "burn_stretch", "mass_scale", "brake_lag_s",
              "brake_exponent", "brake_cd0_scale", "accel_bias", "altimeter_offset_m", "altimeter_scale",
              "altitude_lag_s", "accel_lag_s", "altitude_ma_s", "altitude_lag2_s", "clock_offset_s", "accel_scale",
              "shared_lag_s", "clock_rate", "pad_s"}


class _Air:
    """ISA 1976 (ambiance) shifted to the pad's temperature and scaled to its pressure."""

    def __init__(self, rocket: Rocket):
        from ambiance import Atmosphere as ISA
        self.h0, self.T0, self.p0 = rocket.pad_elevation_m, rocket.pad_temperature_K, rocket.pad_pressure_Pa
        hs = np.linspace(0.0, 8000.0, 801)
        isa = ISA(np.clip(self.h0 + hs, -5000, 80000))
        isa0 = ISA(self.h0)
        self.h = hs
        self.T = self.T0 + (isa.temperature - isa0.temperature[0])
        # hydrostatic with the shifted temperature: ln p integrated, constant g
        g = G0
        dlnp = -g / (287.05 * self.T)
        self.lnp = math.log(self.p0) + np.concatenate([[0.0], np.cumsum(0.5 * (dlnp[1:] + dlnp[:-1]) * np.diff(hs))])

    def state(self, z):
        T = float(np.interp(z, self.h, self.T))
        p = math.exp(float(np.interp(z, self.h, self.lnp)))
        return p / (287.05 * T), math.sqrt(1.4 * 287.05 * T), p


def fly_third(hidden: Hidden = Hidden(), brake=None, rocket: Rocket = Rocket(), wind_mps: float = 0.0,
              dt_out: float = 0.001):
    """Fly from the pad to apogee; the truth as :func:`independent_sim.fly` returns it.

    Parameters
    ----------
    hidden : Hidden
        Departures (the supported ones, see the module).
    brake : sequence of (t [s since lift-off], angle [deg])
    rocket : Rocket
    wind_mps : float
        Constant horizontal wind, blowing towards -x (a head wind for the rail's tilt) [m/s].
    dt_out : float
        Spacing of the returned truth [s].

    Returns
    -------
    dict
        t [s since lift-off], z [m], vz, accel_axial (specific force along the body [m/s^2]),
        pressure [Pa], brake_cmd [rad]; apogee_m, t_apogee_s, t_liftoff_s.
    """
    h = hidden
    bad = [k for k in h.__dataclass_fields__ if getattr(h, k) != getattr(Hidden(), k) and k not in _SUPPORTED]
    if bad:
        raise ValueError(f"the third truth cannot fly {', '.join(bad)}")
    tf, Ff, mp = read_eng(rocket.motor_file)
    tf = tf * h.burn_stretch
    Ff = Ff * h.thrust_scale / h.burn_stretch
    imp = np.concatenate([[0.0], np.cumsum(0.5 * (Ff[1:] + Ff[:-1]) * np.diff(tf))])
    tab = np.loadtxt(rocket.drag_file, delimiter=",", skiprows=4)
    air = _Air(rocket)
    aref = math.pi * rocket.diameter_m**2 / 4
    m_dry = rocket.dry_mass_kg * h.mass_scale
    elev = math.radians(rocket.rail_elevation_deg)
    th_max = math.radians(rocket.brake_max_deg)
    cmd = _schedule(brake)

    def mass(t):
        return m_dry + mp * (1 - float(np.interp(t, tf, imp)) / imp[-1])

    # ignition to lift-off: thrust above the weight along the rail
    t_lo = 0.0
    while float(np.interp(t_lo, tf, Ff)) <= mass(t_lo) * G0 * math.sin(elev):
        t_lo += 1e-4

    def deriv(t, y, on_rail):
        x, z, vx, vz, th, q, b = y
        T = float(np.interp(t_lo + t, tf, Ff, right=0.0))
        m = mass(t_lo + t)
        ux, uz = vx + wind_mps, vz          # air-relative velocity (wind towards -x)
        v = math.hypot(ux, uz)
        rho, a_snd, _ = air.state(z)
        M = v / a_snd
        qd = 0.5 * rho * v * v
        cd = float(np.interp(M, tab[:, 0], tab[:, 1])) * h.drag_scale * (1 + h.drag_mach_k * M**2)
        ang = min(max(b if h.brake_lag_s > 0 else cmd(t), 0.0), th_max)
        d_brake = (rocket.brake_count * qd * rocket.brake_area_m2 * rocket.brake_cd0 * h.brake_cd0_scale
                   * rocket.brake_bl_factor * math.sin(ang) ** h.brake_exponent)
        alpha = 0.0 if v < 1e-3 else th - math.atan2(uz, ux)
        alpha = (alpha + math.pi) % (2 * math.pi) - math.pi
        axial = T - qd * aref * cd - d_brake
        normal = qd * aref * CN_ALPHA * math.sin(alpha)    # towards the body normal on the side of the nose
        ex, ez = math.cos(th), math.sin(th)            # body axis
        nx, nz = -math.sin(th), math.cos(th)           # body normal
        ax = (axial * ex + normal * nx) / m
        az = (axial * ez + normal * nz) / m - G0
        if on_rail:
            along = max(ax * math.cos(elev) + (az + G0) * math.sin(elev) - G0 * math.sin(elev), 0.0)
            ax, az, dth, dq = along * math.cos(elev), along * math.sin(elev), 0.0, 0.0
        else:
            moment = -normal * (X_CP_M - X_CG_M) - PITCH_DAMPING * qd * aref * rocket.diameter_m**2 * q / (2 * max(v, 1.0))
            dth, dq = q, moment / I_YY
        db = (cmd(t) - b) / h.brake_lag_s if h.brake_lag_s > 0 else 0.0
        return np.array([vx, vz, ax, az, dth, dq, db]), axial / m

    y = np.array([0.0, 0.0, 0.0, 0.0, elev, 0.0, 0.0])
    t, on_rail = 0.0, True
    ts, ys, fs = [0.0], [y.copy()], [deriv(0.0, y, True)[1]]
    while True:
        k1, f1 = deriv(t, y, on_rail)
        k2, _ = deriv(t + DT / 2, y + DT / 2 * k1, on_rail)
        k3, _ = deriv(t + DT / 2, y + DT / 2 * k2, on_rail)
        k4, _ = deriv(t + DT, y + DT * k3, on_rail)
        y_new = y + DT / 6 * (k1 + 2 * k2 + 2 * k3 + k4)
        t += DT
        if on_rail and math.hypot(y_new[0], y_new[1]) >= rocket.rail_length_m:
            on_rail = False
        if t > 200.0 or not np.all(np.isfinite(y_new)):
            raise RuntimeError(f"the third truth diverged at t = {t:.2f} s: {y_new}")
        if t > 2.0 and y_new[3] <= 0.0:
            # apogee inside the step: linear in vz
            frac = y[3] / (y[3] - y_new[3])
            y_ap = y + frac * (y_new - y)
            ts.append(t - DT + frac * DT)
            ys.append(y_ap)
            fs.append(deriv(ts[-1], y_ap, False)[1])
            break
        y = y_new
        ts.append(t)
        ys.append(y.copy())
        fs.append(deriv(t, y, on_rail)[1])
    ts, ys, fs = np.array(ts), np.array(ys), np.array(fs)
    tg = np.arange(0.0, ts[-1], dt_out)
    z = np.interp(tg, ts, ys[:, 1])
    return {"t": tg, "z": z, "vz": np.interp(tg, ts, ys[:, 3]), "accel_axial": np.interp(tg, ts, fs),
            "pressure": np.array([air.state(zz)[2] for zz in z]), "brake_cmd": np.array([cmd(x) for x in tg]),
            "apogee_m": float(ys[-1, 1]), "t_apogee_s": float(ts[-1]), "t_liftoff_s": t_lo,
            "rail_elevation_deg": rocket.rail_elevation_deg}
