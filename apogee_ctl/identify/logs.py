"""Flight logs for identification: the log types, and logs made by the simulator.

The log types come from :mod:`apogee_ctl.logs.flightlog` (the log reader). Until that module is
present, small stand-ins with the same fields are defined here, so identification and its tests
run on logs built in memory from simulations.
"""
from __future__ import annotations

import math

import casadi as ca
import numpy as np

from apogee_ctl.model.dynamics import FlightModel, day_scale
from apogee_ctl.logs.flightlog import Channel, FlightLog
from apogee_ctl.model.signals import CHANNELS
from apogee_ctl.model.simulate import BrakeSchedule, simulate, stepper
from .effects import Effect, channel_filter, get, model_param_vector, sensor_maps

__all__ = ["DEFAULT_NOISE", "liftoff_time", "flown_brake", "synthetic_log", "sample_effect", "effect_magnitude"]

#: Sensor noise (standard deviation, SI) of the synthetic logs: a barometric altimeter, a MEMS
#: accelerometer and gyro.
DEFAULT_NOISE = {"altitude_agl": 0.5, "vz": 0.3, "accel_axial": 0.3, "pressure": 5.0,
                 "gyro_x": 0.003, "gyro_y": 0.003, "gyro_z": 0.003}


def liftoff_time(t, x, model: FlightModel) -> float:
    """Model time [s since ignition] of lift-off: the start of the first step that moves.

    Parameters
    ----------
    t : ndarray
        Simulated times [s since ignition].
    x : ndarray
        States at ``t`` [SI units of :data:`~apogee_ctl.model.dynamics.STATES`].
    model : FlightModel
        The rocket.

    Returns
    -------
    float
        Lift-off [s since ignition].
    """
    moving = np.nonzero(np.abs(x[:, model.index("vz")]) > 0)[0]
    return float(t[max(moving[0] - 1, 0)]) if len(moving) else 0.0


def flown_brake(model: FlightModel, brake, effects: dict, dt: float = 0.01, t_max: float = 60.0):
    """The brake command as flown: ``brake`` (BrakeStep/BrakeSchedule/None) through the brake
    filters of ``effects`` ({name: theta}), as a schedule on the simulator's step grid.

    Parameters
    ----------
    model : FlightModel
        The rocket.
    brake : BrakeStep, BrakeSchedule or None
        The command.
    effects : dict
        ``{effect name: parameters}`` flown.
    dt : float
        Simulator step [s].
    t_max : float
        End of the schedule [s since ignition].

    Returns
    -------
    BrakeSchedule or None
        The angles flown [deg, the schedule's unit]; None without a command.
    """
    if brake is None:
        return None
    st = stepper(model, dt)
    k = np.arange(int(t_max / dt))
    tg = np.asarray(st.time(k), dtype=float)
    u = brake.angles(tg)
    for name, theta in effects.items():
        e = get(name)
        if e.brake_filter is not None:
            u = np.array(ca.evalf(e.brake_filter([ca.DM(v) for v in theta], u, tg))).ravel()
    return BrakeSchedule(tuple(tg), tuple(np.degrees(u)), "flown")


def synthetic_log(model: FlightModel, effects: dict | None = None, brake=None, rate_hz: float = 100.0,
                  channels=("altitude_agl", "accel_axial", "gyro_x", "gyro_y", "gyro_z"),
                  noise: dict | None = None, seed: int = 0, dt: float = 0.01):
    """A flight log made by the simulator with hidden effects and sensor noise.

    Parameters
    ----------
    model : FlightModel
    effects : dict, optional
        ``{effect name: tuple of parameter values}`` flown (hidden from identification).
    brake : BrakeStep or BrakeSchedule, optional
        The brake command; logged as ``brake_angle`` (the command, not the angle flown).
    rate_hz : float
        Sample rate [Hz], from lift-off to apogee.
    channels : tuple of str
        Logged channels (names of :data:`~apogee_ctl.model.signals.CHANNELS`).
    noise : dict, optional
        White sensor noise per channel [SI]; :data:`DEFAULT_NOISE` when omitted.
    seed : int
        Noise seed.
    dt : float
        Simulator step [s].

    Returns
    -------
    (FlightLog, FlightResult)
        The log and the true flight.
    """
    effects = dict(effects or {})
    noise = DEFAULT_NOISE if noise is None else noise
    rng = np.random.default_rng(seed)
    eff = [get(n) for n in effects]
    theta = [v for n in effects for v in effects[n]]
    p = np.array(ca.evalf(model_param_vector(model, eff, ca.DM(theta) if theta else ca.DM.zeros(0)))).ravel()
    res = simulate(model, p, brake=flown_brake(model, brake, effects, dt), dt=dt, dt_coast=None)  # the log grid
    t_lo = liftoff_time(res.t, res.x, model)
    t = np.arange(0.0, res.t_apogee_s - t_lo, 1.0 / rate_hz)
    sensor = {c: tuple(ca.evalf(ca.SX(g_o)) for g_o in go) for c, go in sensor_maps(eff, theta).items()}
    out = {}
    for c in channels:
        if c == "pressure":
            z = np.interp(t + t_lo, res.t, res.series("z"))
            # the barometer reads the day's air (the model's air_temp_delta)
            s = float(day_scale(model.atmosphere, p[model.param_names.index("air_temp_delta")]))
            v = np.array([float(model.atmosphere.pressure(h * s)) for h in z])
        else:
            name = {"gyro_x": "p", "gyro_y": "q", "gyro_z": "r", "vz": "vz"}.get(c, c)
            v = np.interp(t + t_lo, res.t, res.series(name))
        if c in sensor:
            v = float(sensor[c][0]) * v + float(sensor[c][1])
        for e, th in zip(eff, (effects[n] for n in effects)):
            if e.extra.get("filter", (None,))[0] == c:
                v = channel_filter(e.extra["filter"][1], float(th[0]), t, v, np.zeros((len(v), 0)))[0]
        v = v + rng.normal(0.0, noise.get(c, 0.0), len(t))
        out[c] = Channel(t.copy(), v, CHANNELS[c])
    if brake is not None:
        out["brake_angle"] = Channel(t.copy(), brake.angles(t + t_lo), "rad")
    desc = ", ".join(f"{n}={tuple(round(float(x), 6) for x in v)}" for n, v in effects.items()) or "none"
    return FlightLog(f"<simulated: {desc}>", out, 0.0, 0, ()), res


def sample_effect(effect: Effect, rng) -> tuple:
    """A random realistic value of ``effect`` (its ``sample`` rule).

    Parameters
    ----------
    effect : Effect
        The effect.
    rng : numpy.random.Generator
        Random source.

    Returns
    -------
    tuple of float
        The parameters [the effect's units].
    """
    return tuple(float(v) for v in effect.sample(rng))


def effect_magnitude(theta, effect: Effect) -> float:
    """Size of a departure from neutral in units of the effect's scale.

    Parameters
    ----------
    theta : sequence of float
        The effect's parameters [its units].
    effect : Effect
        The effect.

    Returns
    -------
    float
        Distance from neutral in scales [-].
    """
    return math.sqrt(sum(((a - b) / s) ** 2 for a, b, s in zip(theta, effect.neutral, effect.scale)))
