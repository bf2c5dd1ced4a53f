"""Logs of the air-brake rocket flown by RocketPy (a second truth that is not ours).

RocketPy has its own 6-DoF equations, LSODA integrator, gravity law, atmosphere interpolation,
drag-curve interpolation and air-brake model. The rocket is described to it from
models/roro1_airbrakes.toml and the same designer's drag table as
:mod:`independent_sim` (``tests/data/roro1_ab_cd_mach.csv``); the brake plates as a drag
curve ``n A C_D0 f_bl sin^3(theta) / A_ref`` against the deployment level theta/theta_max, with
the hidden brake effects inside that curve. Optional: callers ``pytest.importorskip("rocketpy")``.
"""
from __future__ import annotations

import math

import numpy as np

from independent_sim import BRAKE, NOISE, ROOT, Atmosphere, Hidden, Rocket, read_eng  # noqa: F401


def environment(rocket: Rocket = Rocket(), air_temp_delta_K: float = 0.0):
    """RocketPy's ``Environment`` over the pad: a custom atmosphere tabulated every 100 m to 6 km
    above the pad from :class:`independent_sim.Atmosphere` (the rocket file's pad temperature and
    pressure, lapse 6.5 K/km, the day's air ``air_temp_delta_K`` [K] warmer), no wind; RocketPy
    interpolates it and computes its own density and speed of sound from it."""
    from rocketpy import Environment
    atm = Atmosphere(rocket, air_temp_delta_K)
    env = Environment(latitude=32.99, longitude=-106.97, elevation=rocket.pad_elevation_m)
    hs = np.linspace(rocket.pad_elevation_m, rocket.pad_elevation_m + 6000, 61)
    env.set_atmospheric_model(type="custom_atmosphere",
                              pressure=[[z, atm.state(z - rocket.pad_elevation_m)[2]] for z in hs],
                              temperature=[[z, atm.T0 - 0.0065 * (z - rocket.pad_elevation_m)] for z in hs],
                              wind_u=0.0, wind_v=0.0)
    return env


def brake_curve(hidden: Hidden = Hidden(), rocket: Rocket = Rocket()) -> list:
    """The brake plates as RocketPy's air-brake drag table: rows ``[deployment level, Mach, C_D]``
    (31 levels x 13 Mach numbers), ``C_D = n A C_D0 f_bl sin^3(theta) / A_ref`` at theta = level x
    theta_max (the rocket file's plates, the constant boundary-layer factor of
    :mod:`independent_sim`) with the hidden brake effects inside it. RocketPy interpolates it."""
    h = hidden
    aref = math.pi * rocket.diameter_m**2 / 4
    th_max = math.radians(rocket.brake_max_deg)

    def brake_cd(level, mach):
        th = th_max * min(max(level, 0.0), 1.0)
        cd0 = rocket.brake_cd0 * h.brake_cd0_scale * (1 + h.brake_mach_k * mach**2) * (1 - h.brake_saturation * th / th_max)
        if h.plate_stall_deg > 0:   # plates whose drag stops growing past the stall angle (as independent_sim)
            th = th / (1 + (th / math.radians(h.plate_stall_deg)) ** 6) ** (1 / 6)
        return rocket.brake_count * rocket.brake_area_m2 * cd0 * rocket.brake_bl_factor * math.sin(th) ** h.brake_exponent / aref

    return [[lv, mc, brake_cd(lv, mc)] for lv in np.linspace(0, 1, 31) for mc in np.linspace(0, 1.2, 13)]


def build_rocket(controller, sampling_rate: float, hidden: Hidden = Hidden(), rocket: Rocket = Rocket(), sensors=(),
                 brake_table=None):
    """The air-brake rocket as a RocketPy ``Rocket`` (its motor, drag curves, nose, fins, rail
    buttons; the brakes as ``brake_table``, rows ``[level, Mach, C_D]`` the brakes add, default
    :func:`brake_curve`) whose brakes ``controller`` (RocketPy's air-brake controller function)
    drives at ``sampling_rate`` [Hz]; ``sensors``: ``(sensor, position [m])`` pairs added with
    ``Rocket.add_sensor``. Returns ``(rocket, air_brakes)``."""
    from rocketpy import SolidMotor
    from rocketpy import Rocket as RPRocket
    h = hidden
    tf, Ff, mp = read_eng(rocket.motor_file)
    casing = _total_mass(rocket.motor_file) - mp
    r_out, r_in, length = 0.049, 0.02, 0.5
    rho_grain = mp / (math.pi * (r_out**2 - r_in**2) * length)
    thrust = np.column_stack([tf * h.burn_stretch, Ff * h.thrust_scale / h.burn_stretch])
    if h.thrust_shape:   # the burn's clock warped (same impulse and burn time), as independent_sim does it
        tb = thrust[-1, 0]
        u = np.linspace(0.0, 1.0, 2001)
        a = h.thrust_shape
        f = np.interp(tf[-1] * (u + a * u * (1 - u)), tf, Ff) * (1 + a * (1 - 2 * u)) * h.thrust_scale / h.burn_stretch
        thrust = np.column_stack([u * tb, f])
    if h.thrust_hump[0]:   # a grain's progressive hump, T (1 + a exp(-((t/t_burn - f0)/w)^2)), on a fine grid
        tb = thrust[-1, 0]
        tt = np.linspace(0.0, tb, 2001)
        a, f0, w = h.thrust_hump
        thrust = np.column_stack([tt, np.interp(tt, thrust[:, 0], thrust[:, 1]) * (1 + a * np.exp(-((tt / tb - f0) / w) ** 2))])
    if h.thrust_tilt:
        tb = thrust[-1, 0]
        thrust[:, 1] *= 1 + h.thrust_tilt * (thrust[:, 0] / tb - 0.5)
    # the curve with its (0, 0) point, as RocketPy's own .eng reader (Motor.import_eng) and our motor
    # read it: RocketPy's thrust is zero outside the points, so a curve handed over without it would
    # start its burn at the file's first point with a step (the M2400T's 2.4 kN at 0.07 s: 85 N s,
    # 1.3 % of its impulse, lost and the burn 0.07 s late)
    motor = SolidMotor(thrust_source=thrust,
                       dry_mass=casing, dry_inertia=(0.3, 0.3, 0.005), nozzle_radius=0.035, grain_number=1,
                       grain_density=rho_grain, grain_outer_radius=r_out, grain_initial_inner_radius=r_in,
                       grain_initial_height=length, grain_separation=0.0, grains_center_of_mass_position=0.3,
                       center_of_dry_mass_position=0.3, nozzle_position=0.0,
                       coordinate_system_orientation="nozzle_to_combustion_chamber")
    tab = np.loadtxt(rocket.drag_file, delimiter=",", skiprows=4)
    cd = tab.copy()
    a, m0, w = h.drag_bump
    cd[:, 1] = cd[:, 1] * h.drag_scale * (1 + h.drag_mach_k * cd[:, 0] ** 2) * (1 + a * np.exp(-((cd[:, 0] - m0) / w) ** 2))
    cd = np.vstack([[0.0, cd[0, 1]], cd, [2.0, cd[-1, 1]]])
    rk = RPRocket(radius=rocket.diameter_m / 2, mass=(rocket.dry_mass_kg - casing) * h.mass_scale,
                  inertia=(8.4, 8.4, 0.0645), power_off_drag=cd.tolist(), power_on_drag=cd.tolist(),
                  center_of_mass_without_motor=1.55, coordinate_system_orientation="nose_to_tail")
    rk.add_motor(motor, position=2.626)
    rk.add_nose(length=0.61, kind="ogive", position=0.0)
    rk.add_trapezoidal_fins(n=3, root_chord=0.26, tip_chord=0.08, span=0.15, position=2.366, sweep_angle=45.0)
    rk.set_rail_buttons(upper_button_position=1.2, lower_button_position=2.5, angular_position=45)
    for sensor, position in sensors:
        rk.add_sensor(sensor, position)
    curve = brake_curve(h, rocket) if brake_table is None else brake_table
    air_brakes = rk.add_air_brakes(drag_coefficient_curve=curve, controller_function=controller,
                                   sampling_rate=sampling_rate, clamp=True,
                                   reference_area=math.pi * rocket.diameter_m**2 / 4)
    return rk, air_brakes


def launch(rk, env, rocket: Rocket = Rocket()):
    """RocketPy's ``Flight`` of ``rk`` from the rail to apogee (LSODA, rtol 1e-8)."""
    from rocketpy import Flight
    return Flight(rocket=rk, environment=env, rail_length=rocket.rail_length_m, inclination=rocket.rail_elevation_deg,
                  heading=0.0, terminate_on_apogee=True, rtol=1e-8, time_overshoot=False)


def fly_rocketpy(hidden: Hidden = Hidden(), brake=BRAKE, rocket: Rocket = Rocket(), dt_out: float = 0.001):
    """Fly with RocketPy; the truth as :func:`independent_sim.fly` returns it (z, accel_axial,
    brake_cmd on a ``dt_out`` grid from lift-off)."""
    h = hidden
    unsupported = [k for k in ("air_temp_delta_K",) if getattr(h, k) != getattr(Hidden(), k)]
    if unsupported:   # RocketPy's truth logs no pressure: a hidden effect it cannot show is an error, not ignored
        raise ValueError(f"the RocketPy truth cannot fly {', '.join(unsupported)}")
    th_max = math.radians(rocket.brake_max_deg)
    ts = np.array([b[0] for b in brake], float)
    an = np.radians([b[1] for b in brake])
    t_lo = [None]
    lag = {"level": 0.0, "t": 0.0}

    def controller(time, sampling_rate, state, state_history, observed_variables, air_brakes):
        if t_lo[0] is None:
            if state[5] > 0.05 or state[2] > 1e-3 + rocket.pad_elevation_m:
                t_lo[0] = time
            else:
                return None
        c = float(np.interp(time - t_lo[0], ts, an)) / th_max
        if h.brake_lag_s > 0:
            a_ = math.exp(-(time - lag["t"]) / h.brake_lag_s)
            lag["level"] = a_ * lag["level"] + (1 - a_) * c
            lag["t"] = time
            c = lag["level"]
        air_brakes.deployment_level = c
        return None

    rk, _ = build_rocket(controller, 200, h, rocket)
    fl = launch(rk, environment(rocket), rocket)
    t_start = float(fl.out_of_rail_time) - 0.5
    # lift-off: the first time the rocket moves along the rail
    tt = np.linspace(0.0, max(t_start, 0.6), 601)
    z_pad = rocket.pad_elevation_m
    moving = np.nonzero(np.array([fl.z(t) for t in tt]) - fl.z(0.0) > 1e-4)[0]
    t0 = float(tt[max(moving[0] - 1, 0)]) if len(moving) else 0.0
    t = np.arange(0.0, fl.apogee_time - t0, dt_out)
    # the solver's own points, then a cubic through them (RocketPy's Function calls are per point)
    from scipy.interpolate import CubicHermiteSpline
    sol = np.asarray(fl.solution, float)
    _, keep = np.unique(sol[:, 0], return_index=True)
    sol = sol[keep]
    z = CubicHermiteSpline(sol[:, 0], sol[:, 3], sol[:, 6])(t0 + t) - z_pad
    tk = sol[:, 0]
    f = np.array([(fl.net_thrust(x) - fl.aerodynamic_drag(x)) / fl.rocket.total_mass(x) for x in tk])
    acc = np.interp(t0 + t, tk, f)
    cmd = np.interp(t, ts, an)
    return {"t": t, "z": z, "accel_axial": acc, "brake_cmd": cmd, "apogee_m": float(fl.apogee - z_pad),
            "t_apogee_s": float(fl.apogee_time - t0), "t_liftoff_s": t0}


def _total_mass(path) -> float:
    """The loaded motor's mass from the .eng header [kg]."""
    from pathlib import Path
    for line in Path(path).read_text().splitlines():
        t = line.strip()
        if t and not t.startswith(";"):
            return float(t.split()[5])
    raise ValueError(f"{path}: no header line")
