"""A small flight simulator written for the tests, independent of apogee_ctl's physics.

It is the truth the identification tests compare against: it shares nothing with
``apogee_ctl.model.dynamics`` but the rocket's description (masses, motor file, rail, brake plates)
and a tabulated drag coefficient (``tests/data/roro1_ab_cd_mach.csv``, the kind of table a
designer hands over). Its own equations:

- a point mass in the vertical plane (3 degrees of freedom: x, z, and the mass), body axis
  along the rail, then along the air-relative velocity (no angle of attack, no rotation);
- its own atmosphere: a troposphere of constant lapse rate 6.5 K/km from the pad's temperature
  and pressure (hydrostatic, ideal gas), its speed of sound with gamma = 1.4 (checked against
  ``ambiance`` at ISA pad conditions in the tests);
- its own gravity: g0 (R / (R + h))^2, R = 6 371 km, h above sea level;
- its own drag: a cubic spline through the C_D table (scipy ``CubicSpline``), brake plates
  ``n q A C_D0 f_bl sin^3(theta)`` with a constant boundary-layer factor f_bl = 0.90;
- its own motor: the .eng thrust curve read here, linear between points, mass burnt in
  proportion to the impulse delivered; a burn stretched at the same impulse is ``T(t/s)/s``, a
  front- or back-loaded one a warp of the burn's clock (same impulse, same burn time);
- a barometer: the static pressure of its own atmosphere at the rocket's height (the day's air
  may be warmer than the rocket file says: ``air_temp_delta_K``, which also changes the density);
- scipy ``solve_ivp`` (DOP853, rtol 1e-9) with terminal events for rail exit and apogee.

Hidden effects (:class:`Hidden`) are implemented here in their own terms (e.g. a brake
actuator as an ODE state, a burn stretched at the same impulse as ``T(t/s)/s``), so a log
holds what a real rocket would show, not what the fitting code assumes.
"""
from __future__ import annotations

import math
from dataclasses import dataclass
from pathlib import Path

import numpy as np
from scipy.integrate import solve_ivp
from scipy.interpolate import CubicSpline

ROOT = Path(__file__).resolve().parents[1]
G0, R_EARTH, R_AIR, GAMMA, LAPSE = 9.80665, 6.371e6, 287.053, 1.4, 0.0065


def read_eng(path):
    """Thrust curve of a RASP .eng file: ``(t [s], F [N], propellant mass [kg])``."""
    t, f, mp = [0.0], [0.0], None
    for line in Path(path).read_text().splitlines():
        s = line.strip()
        if not s or s.startswith(";"):
            continue
        parts = s.split()
        if mp is None:
            mp = float(parts[4])
            continue
        t.append(float(parts[0]))
        f.append(float(parts[1]))
    return np.array(t), np.array(f), mp


@dataclass(frozen=True)
class Rocket:
    """The air-brake rocket (models/roro1_airbrakes.toml) in this simulator's terms."""

    dry_mass_kg: float = 17.8            # with the empty casing
    diameter_m: float = 0.158
    rail_length_m: float = 5.5
    rail_elevation_deg: float = 84.0
    pad_elevation_m: float = 1400.0
    pad_temperature_K: float = 308.15
    pad_pressure_Pa: float = 86000.0
    brake_count: int = 3
    brake_area_m2: float = 0.11 * 0.06
    brake_cd0: float = 0.936
    brake_bl_factor: float = 0.90
    brake_max_deg: float = 60.0
    motor_file: Path = ROOT / "models" / "motors" / "AeroTech_M2100G.eng"
    drag_file: Path = Path(__file__).resolve().parent / "data" / "roro1_ab_cd_mach.csv"


@dataclass(frozen=True)
class Hidden:
    """Departures of the flown rocket and of its sensors from the description (neutral defaults)."""

    drag_scale: float = 1.0
    drag_mach_k: float = 0.0              # C_D (1 + k M^2)
    drag_bump: tuple = (0.0, 0.8, 0.08)   # C_D (1 + a exp(-((M - M0) / w)^2)): a transonic bump
    thrust_scale: float = 1.0
    thrust_tilt: float = 0.0              # T (1 + k (t / t_burn - 1/2))
    burn_stretch: float = 1.0             # T(t / s) / s: the same impulse over s times the burn
    thrust_shape: float = 0.0             # the burn's clock warped, w(u) = u + a u (1 - u): the same impulse and
                                          # burn time, front-loaded for a > 0 (|a| < 1)
    air_temp_delta_K: float = 0.0         # the day's air warmer than the rocket file's site temperature
    mass_scale: float = 1.0
    brake_lag_s: float = 0.0              # actuator: first-order lag on the command
    brake_exponent: float = 3.0           # plate drag ~ sin^n(theta)
    brake_cd0_scale: float = 1.0
    brake_mach_k: float = 0.0             # plate C_D0 (1 + k M^2)
    brake_saturation: float = 0.0         # plate drag (1 - a theta/theta_max): flow blockage
    plate_stall_deg: float = 0.0          # plates that saturate: sin^n of min_p(theta, stall), p = 6 (0: off)
    thrust_hump: tuple = (0.0, 0.4, 0.12)  # T (1 + a exp(-((t/t_burn - f0) / w)^2)): a grain's progressive hump
    accel_bias: float = 0.0               # m/s^2
    altimeter_offset_m: float = 0.0
    altimeter_scale: float = 0.0          # reads (1 + k) h
    altitude_lag_s: float = 0.0           # on-board filter on the logged altitude (first order)
    accel_lag_s: float = 0.0              # on-board filter on the logged acceleration
    altitude_ma_s: float = 0.0            # moving-average window on the logged altitude
    altitude_lag2_s: float = 0.0          # a second-order filter on the logged altitude (two first-order stages)
    clock_offset_s: float = 0.0           # log time = true time since lift-off + offset
    accel_scale: float = 0.0              # the accelerometer reads (1 + k) times the specific force
    shared_lag_s: float = 0.0             # one on-board first-order filter on every logged channel
    clock_rate: float = 0.0               # the log's clock runs fast: log time = (1 + r) true time (+ offset)
    pad_s: float = 0.0                    # seconds of the log on the pad before lift-off (at rest on the rail)


class Atmosphere:
    """Troposphere from the pad's temperature and pressure, constant lapse rate."""

    def __init__(self, rocket: Rocket, temp_delta_K: float = 0.0):
        self.T0, self.p0, self.h0 = rocket.pad_temperature_K + temp_delta_K, rocket.pad_pressure_Pa, rocket.pad_elevation_m

    def state(self, h):
        """(density [kg/m^3], speed of sound [m/s], pressure [Pa]) at ``h`` [m] above the pad."""
        T = self.T0 - LAPSE * h
        g_ref = G0 * (R_EARTH / (R_EARTH + self.h0)) ** 2
        p = self.p0 * (T / self.T0) ** (g_ref / (R_AIR * LAPSE))
        return p / (R_AIR * T), math.sqrt(GAMMA * R_AIR * T), p

    def gravity(self, h):
        """[m/s^2] at ``h`` above the pad."""
        return G0 * (R_EARTH / (R_EARTH + self.h0 + h)) ** 2


def _schedule(brake):
    """Brake command [rad] against time since lift-off [s] from ``((t, deg), ...)``."""
    if not brake:
        return lambda t: 0.0
    ts = np.array([b[0] for b in brake], float)
    an = np.radians([b[1] for b in brake])
    return lambda t: float(np.interp(t, ts, an))


def fly(hidden: Hidden = Hidden(), brake=None, rocket: Rocket = Rocket(), dt_out: float = 0.001,
        controller=None, rate_hz: float = 20.0, pad_s: float = 0.0):
    """Fly from the pad to apogee.

    Parameters
    ----------
    hidden : Hidden
    brake : sequence of (t [s since lift-off], angle [deg]), linear between points
    rocket : Rocket
    dt_out : float
        Spacing of the returned truth [s].
    controller : callable, optional
        A flight computer in the loop: ``controller(t [s since ignition], z [m], path [rad],
        accel_axial [m/s^2]) -> brake command [rad]``, called every ``1/rate_hz`` s from lift-off
        with this simulator's true state; the command is held until the next call (``brake`` is
        then ignored). Returns only ``apogee_m``, ``t_apogee_s``, ``t_liftoff_s`` and the
        ``commands`` [rad] sent.
    rate_hz : float
        Rate of the controller's calls [Hz].
    pad_s : float
        The controller is first called for this long at rest on the rail, one period apart up to
        one before the lift-off (height 0, the rail's elevation, the axial specific force
        ``g(0) sin(elevation)`` the rail's reaction leaves) [s].

    Returns
    -------
    dict of arrays on a ``dt_out`` grid from lift-off: t [s since lift-off], z [m], vz, speed,
    mach, accel_axial (specific force along the body axis [m/s^2]), brake_cmd, brake [rad];
    and the scalars apogee_m, t_apogee_s, t_liftoff_s (since ignition).
    """
    h = hidden
    tf, Ff, mp = read_eng(rocket.motor_file)
    t_burn0 = tf[-1]
    t_burn = t_burn0 * h.burn_stretch
    imp = np.concatenate([[0.0], np.cumsum(0.5 * (Ff[1:] + Ff[:-1]) * np.diff(tf))])

    def warp(t):
        """(motor-file time, d file time / dt) at time ``t`` since ignition."""
        u = min(max(t / t_burn, 0.0), 1.0)
        a = h.thrust_shape
        return t_burn0 * (u + a * u * (1 - u)), (1 + a * (1 - 2 * u)) / h.burn_stretch

    def thrust(t):
        if t < 0 or t >= t_burn:
            return 0.0
        tm, rate = warp(t)
        f = float(np.interp(tm, tf, Ff)) * rate
        a, f0, w = h.thrust_hump
        return f * h.thrust_scale * (1 + h.thrust_tilt * (t / t_burn - 0.5)) * (1 + a * math.exp(-((t / t_burn - f0) / w) ** 2))

    def prop_left(t):
        frac = float(np.interp(warp(min(t, t_burn))[0], tf, imp)) / imp[-1]
        return mp * (1 - frac)

    tab = np.loadtxt(rocket.drag_file, delimiter=",", skiprows=4)
    spline = CubicSpline(tab[:, 0], tab[:, 1], bc_type="natural")

    def cd_body(M):
        M = min(max(M, tab[0, 0]), tab[-1, 0])
        a, m0, w = h.drag_bump
        return float(spline(M)) * h.drag_scale * (1 + h.drag_mach_k * M**2) * (1 + a * math.exp(-((M - m0) / w) ** 2))

    atm = Atmosphere(rocket, h.air_temp_delta_K)
    aref = math.pi * rocket.diameter_m**2 / 4
    elev = math.radians(rocket.rail_elevation_deg)
    rail_dir = np.array([math.cos(elev), math.sin(elev)])
    th_max = math.radians(rocket.brake_max_deg)
    hold = [0.0]
    cmd = (lambda t: hold[0]) if controller is not None else _schedule(brake)
    m_dry = rocket.dry_mass_kg * h.mass_scale

    # lift-off: thrust first exceeds the weight along the rail
    tt = np.arange(0.0, 1.0, 1e-5)
    w = np.array([(m_dry + prop_left(t)) * atm.gravity(0.0) * math.sin(elev) for t in tt])
    t_lo = float(tt[np.argmax(np.array([thrust(t) for t in tt]) > w)])

    def forces(t, y):
        x, z, vx, vz, b = y
        v = math.hypot(vx, vz)
        rho, a_snd, _ = atm.state(z)
        M = v / a_snd
        q = 0.5 * rho * v * v
        th = min(max(b if h.brake_lag_s > 0 else cmd(t), 0.0), th_max)
        cd0b = rocket.brake_cd0 * h.brake_cd0_scale * (1 + h.brake_mach_k * M**2) * (1 - h.brake_saturation * th / th_max)
        if h.plate_stall_deg > 0:   # the plates' drag stops growing past the stall angle (a smooth minimum)
            th = th / (1 + (th / math.radians(h.plate_stall_deg)) ** 6) ** (1 / 6)
        d_brake = rocket.brake_count * q * rocket.brake_area_m2 * cd0b * rocket.brake_bl_factor * math.sin(th) ** h.brake_exponent
        drag = q * aref * cd_body(M) + d_brake
        m = m_dry + prop_left(t_lo + t)
        return thrust(t_lo + t), drag, m, v, M

    def rhs(t, y, on_rail):
        x, z, vx, vz, b = y
        T, D, m, v, M = forces(t, y)
        g = atm.gravity(z)
        u = rail_dir if on_rail or v < 1e-6 else np.array([vx, vz]) / v
        a_axis = (T - D) / m
        acc = a_axis * u - np.array([0.0, g])
        if on_rail:
            acc = max(float(acc @ rail_dir), 0.0) * rail_dir
        c = cmd(t)
        db = (c - b) / h.brake_lag_s if h.brake_lag_s > 0 else 0.0
        return [vx, vz, acc[0], acc[1], db]

    def rail_exit(t, y, _):
        return math.hypot(y[0], y[1]) - rocket.rail_length_m
    rail_exit.terminal = True

    def apogee(t, y, _):
        return y[3] if t > 1.0 else 1.0
    apogee.terminal, apogee.direction = True, -1

    opt = dict(method="DOP853", rtol=1e-9, atol=1e-9, dense_output=True, max_step=0.01)
    if controller is not None:
        for k in range(int(round(pad_s * rate_hz)), 0, -1):      # at rest on the rail
            controller(t_lo - k / rate_hz, 0.0, elev, atm.gravity(0.0) * math.sin(elev))
        return _fly_in_loop(controller, rate_hz, rhs, forces, rail_exit, apogee, opt, t_lo, elev, hold)
    s1 = solve_ivp(rhs, (0.0, 5.0), [0, 0, 0, 0, 0.0], events=rail_exit, args=(True,), **opt)
    s2 = solve_ivp(rhs, (s1.t[-1], 200.0), s1.y[:, -1], events=apogee, args=(False,), **opt)
    t_ap = float(s2.t[-1])
    t = np.arange(0.0, t_ap, dt_out)
    Y = np.where(t[None, :] <= s1.t[-1], s1.sol(np.minimum(t, s1.t[-1])), s2.sol(np.maximum(t, s1.t[-1])))
    acc, mach, spd = [], [], []
    for k, tk in enumerate(t):
        T, D, m, v, M = forces(tk, Y[:, k])
        acc.append((T - D) / m)
        mach.append(M)
        spd.append(v)
    b = Y[4] if h.brake_lag_s > 0 else np.array([cmd(tk) for tk in t])
    return {"t": t, "z": Y[1], "vz": Y[3], "speed": np.array(spd), "mach": np.array(mach),
            "pressure": np.array([atm.state(z)[2] for z in Y[1]]),
            "accel_axial": np.array(acc), "brake_cmd": np.array([cmd(tk) for tk in t]), "brake": b,
            "apogee_m": float(s2.y[1, -1]), "t_apogee_s": t_ap, "t_liftoff_s": t_lo}


def _fly_in_loop(controller, rate_hz, rhs, forces, rail_exit, apogee, opt, t_lo, elev, hold):
    """The flight with a controller sampled at ``rate_hz`` and its command held between samples."""
    y, t, on_rail, commands = np.zeros(5), 0.0, True, []
    while True:
        T, D, m, v, M = forces(t, y)
        path = elev if on_rail or v < 1.0 else math.atan2(y[3], y[2])
        hold[0] = float(controller(t_lo + t, float(y[1]), path, (T - D) / m))
        commands.append(hold[0])
        s = solve_ivp(rhs, (t, t + 1.0 / rate_hz), y, events=rail_exit if on_rail else apogee, args=(on_rail,), **opt)
        y, t = s.y[:, -1], float(s.t[-1])
        if s.status == 1:
            if not on_rail:
                return {"apogee_m": float(y[1]), "t_apogee_s": t, "t_liftoff_s": t_lo, "commands": np.array(commands)}
            on_rail = False
            # the rest of this control interval off the rail, then the next sample
            s = solve_ivp(rhs, (t, len(commands) / rate_hz), y, events=apogee, args=(False,), **opt)
            y, t = s.y[:, -1], float(s.t[-1])


def _first_order(t, y, tau):
    if tau <= 0:
        return y
    out = np.empty_like(y)
    out[0] = y[0]
    a = np.exp(-np.diff(t) / tau)
    for k in range(1, len(y)):
        out[k] = a[k - 1] * out[k - 1] + (1 - a[k - 1]) * y[k]
    return out


def _moving_average(t, y, w):
    if w <= 0:
        return y
    c = np.concatenate([[0.0], np.cumsum(0.5 * (y[1:] + y[:-1]) * np.diff(t))])
    t0 = np.maximum(t - w, t[0])
    span = np.maximum(t - t0, 1e-12)
    return np.where(t - t[0] < 1e-12, y, (c - np.interp(t0, t, c)) / span)


NOISE = {"altitude_agl": 0.6, "accel_axial": 0.3, "pressure": 6.0}  # 6 Pa: 0.6 m at the pad


def make_log(hidden: Hidden = Hidden(), brake=None, rate_hz: float = 50.0, seed: int = 0,
             noise: dict | None = None, channels=("altitude_agl", "accel_axial"), truth=None):
    """A log as the flight computer would write it: ``(columns {name: array}, truth)``.

    Columns: ``time`` [s since lift-off as logged], the channels with white noise ``noise``
    (:data:`NOISE`), ``brake_angle`` (the command [rad]). ``truth`` from :func:`fly` may be passed
    to reuse one flight under several noise seeds.
    """
    tr = fly(hidden, brake) if truth is None else truth
    h = hidden
    noise = NOISE if noise is None else noise
    rng = np.random.default_rng(seed)
    t_fine, z, a_true = tr["t"], tr["z"], tr["accel_axial"]
    p_true = tr.get("pressure")
    t_first = -h.pad_s if h.pad_s > 0 else float(t_fine[0])    # the log's first sample
    # at rest on the rail before lift-off (g along the rail, the pad's height): the filters run
    # from the pad whatever part of it the log keeps (a truth whose first point is past the rise,
    # RocketPy's, would otherwise start them at rest mid-rise)
    dt = float(t_fine[1] - t_fine[0])
    t_pad = np.arange(-max(h.pad_s, h.altitude_ma_s, dt), 0.0, dt)    # at least the averaging window
    g_rail = G0 * (R_EARTH / (R_EARTH + Rocket().pad_elevation_m)) ** 2 * math.sin(math.radians(
        tr.get("rail_elevation_deg", Rocket().rail_elevation_deg)))
    t_fine = np.concatenate([t_pad, t_fine])
    z = np.concatenate([np.zeros(len(t_pad)), z])
    a_true = np.concatenate([np.full(len(t_pad), g_rail), a_true])
    if p_true is not None:
        p_true = np.concatenate([np.full(len(t_pad), p_true[0]), p_true])
    alt = z * (1 + h.altimeter_scale) + h.altimeter_offset_m
    alt = _moving_average(t_fine, _first_order(t_fine, alt, h.altitude_lag_s), h.altitude_ma_s)
    alt = _first_order(t_fine, _first_order(t_fine, alt, h.altitude_lag2_s), h.altitude_lag2_s)
    acc = _first_order(t_fine, a_true * (1 + h.accel_scale), h.accel_lag_s) + h.accel_bias
    alt, acc = _first_order(t_fine, alt, h.shared_lag_s), _first_order(t_fine, acc, h.shared_lag_s)
    t_log = np.arange(t_first, t_fine[-1], 1.0 / rate_hz)
    cols = {"time": t_log * (1 + h.clock_rate) + h.clock_offset_s}
    series = {"altitude_agl": alt, "accel_axial": acc}
    if p_true is not None:      # a truth without a barometer (RocketPy's) logs no pressure channel
        series["pressure"] = _first_order(t_fine, p_true, h.shared_lag_s)
    for c in channels:
        if c not in series:
            raise ValueError(f"this truth has no {c!r} channel (it has {', '.join(sorted(series))})")
        cols[c] = np.interp(t_log, t_fine, series[c]) + rng.normal(0.0, noise.get(c, 0.0), len(t_log))
    cols["brake_angle"] = np.interp(t_log, tr["t"], tr["brake_cmd"], left=0.0)
    return cols, tr


def to_flightlog(cols, source="<independent simulator>"):
    """The columns as an :class:`apogee_ctl.logs.flightlog.FlightLog` (the log type only)."""
    from apogee_ctl.logs.flightlog import Channel, FlightLog
    units = {"altitude_agl": "m", "accel_axial": "m/s^2", "brake_angle": "rad", "vz": "m/s", "pressure": "Pa"}
    t = np.asarray(cols["time"], float)
    ch = {c: Channel(t.copy(), np.asarray(v, float), units[c]) for c, v in cols.items() if c != "time"}
    return FlightLog(source, ch, 0.0, 0, ())


#: The brake command of the test flights: half deployment after burnout, then full.
BRAKE = ((0.0, 0.0), (6.0, 0.0), (6.5, 30.0), (12.0, 30.0), (12.5, 55.0))


def _sweep(levels, t0=5.0, hold=1.7, ramp=0.3):
    out, t = [(0.0, 0.0), (t0, 0.0)], t0
    for a in levels:
        out += [(t + ramp, a), (t + ramp + hold, a)]
        t += ramp + hold
    return tuple(out)


#: A characterisation flight: the plates stepped through their range twice after burnout.
BRAKE_SWEEP = _sweep((15.0, 45.0, 30.0, 60.0, 15.0, 45.0, 30.0, 60.0, 30.0))
