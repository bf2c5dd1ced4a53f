"""The effect library: named, parameterised departures from the nominal flight model.

An :class:`Effect` is a small piece of data. Its parameters ``theta`` act on the one CasADi model
through at most three doors, none of which rewrites the equations of motion:

- ``model_params(theta) -> {model parameter: expression}``: values of the model's own parameters
  (:data:`apogee_ctl.model.dynamics.PARAMS`), e.g. ``drag_scale``;
- ``brake_filter(theta, u_cmd, t) -> u_flown``: a transformation of the logged brake command
  before it enters the model (``brake_lag``);
- ``sensor(theta) -> {channel: (gain, offset)}``: sensor side, the logged value of a channel is
  ``gain * model output + offset`` (``accel_bias``, ``altimeter_scale``).

At ``neutral`` every door returns the nominal model exactly (tested). New effects plug in with
:func:`register`; the fitting code (:mod:`apogee_ctl.identify.fit`) only reads these fields.
"""
from __future__ import annotations

import math
from dataclasses import dataclass, field
from typing import Callable

import casadi as ca
import numpy as np

from apogee_ctl.model.dispersion import compose
from apogee_ctl.model.dynamics import BURN_STRETCH_MAX

__all__ = ["GYRO", "Effect", "REGISTRY", "register", "get", "first_order_lag", "first_order_step", "sensor_maps", "model_param_vector",
           "split_theta", "same_impulse_scale"]

GYRO = ("gyro_x", "gyro_y", "gyro_z")


@dataclass(frozen=True)
class Effect:
    """One named extension of the flight model.

    Parameters
    ----------
    name : str
        What the effect is called in reports and on the command line.
    params : tuple of str
        Names of its parameters (the names used in ``params``/``ci95`` of a result).
    units : tuple of str
        Unit of each parameter.
    neutral : tuple of float
        Values that reproduce the nominal model exactly.
    start : tuple of float
        Initial guess of the fit (differs from ``neutral`` where the gradient vanishes there).
    scale : tuple of float
        Typical size of a departure from neutral (parameter scaling of the fit).
    bounds : tuple of (float, float)
        Physical range of each parameter (the fit stays inside it).
    doc : str
        One line: what departs from the model.
    model_params : callable, optional
        ``theta (list of ca.SX) -> dict[str, ca.SX]``: model parameter values (``(theta, model)``
        when ``extra["of_model"]``: values that depend on the rocket, e.g. its motor's curve).
    brake_filter : callable, optional
        ``(theta, u_cmd [rad] (numbers or ca.SX, N), t [s] (N,)) -> u_flown (ca.SX, N)``: the
        command may be a symbol (it moves with the fitted clock offset).
    sensor : callable, optional
        ``theta -> {channel: (gain, offset)}`` (``ca.SX`` or numbers): what the instrument logs
        is ``gain * model output + offset`` in the channel's SI unit.
    needs_any : tuple of tuple of str
        Channel groups: the effect is a candidate only if, for each group, the log has at
        least one channel of it (e.g. ``(("accel_axial",),)``).
    needs_brakes : bool
        Only a candidate when the log shows the brakes deployed.
    extra : dict
        Further doors, read by :mod:`~apogee_ctl.identify.fit`: ``"filter"`` (channel, kind) an
        on-board filter of a logged channel; ``"long_burn"`` the thrust may outlast the file's burn;
        ``"of_model"`` ``model_params`` takes the model too;
        ``"fit"`` keywords of its single fit (:func:`~apogee_ctl.identify.fit.fit_effects`).
    sample : callable
        ``rng -> tuple of float``: a random realistic value (hidden-effect tests, demos).
    """

    name: str
    params: tuple
    units: tuple
    neutral: tuple
    start: tuple
    scale: tuple
    bounds: tuple
    doc: str
    sample: Callable
    model_params: Callable | None = None
    brake_filter: Callable | None = None
    sensor: Callable | None = None
    needs_any: tuple = ()
    needs_brakes: bool = False
    extra: dict = field(default_factory=dict, compare=False)

    @property
    def k(self) -> int:
        """Number of parameters."""
        return len(self.params)

    def applicable(self, channels, brakes_used: bool) -> bool:
        """Whether the effect can be seen in a log with these channel names.

        Parameters
        ----------
        channels : collection of str
            The log's fitted channel names.
        brakes_used : bool
            The brakes opened in the log.

        Returns
        -------
        bool
            True when the log can show the effect.
        """
        if self.needs_brakes and not brakes_used:
            return False
        return all(any(c in channels for c in group) for group in self.needs_any)


REGISTRY: dict[str, Effect] = {}


def register(effect: Effect) -> Effect:
    """Add ``effect`` to :data:`REGISTRY` (replacing one of the same name) and return it.

    Parameters
    ----------
    effect : Effect
        The effect to add.

    Returns
    -------
    Effect
        ``effect`` itself.
    """
    if len(effect.params) != len(effect.neutral) or len(effect.params) != len(effect.start) \
            or len(effect.params) != len(effect.scale) or len(effect.params) != len(effect.bounds):
        raise ValueError(f"effect {effect.name}: params, neutral, start, scale and bounds differ in length")
    REGISTRY[effect.name] = effect
    return effect


def get(name: str) -> Effect:
    """The registered effect ``name`` (KeyError naming the known ones otherwise).

    Parameters
    ----------
    name : str
        A name of :data:`REGISTRY`.

    Returns
    -------
    Effect
        The effect.
    """
    if name not in REGISTRY:
        raise KeyError(f"unknown effect {name!r} (known: {', '.join(REGISTRY)})")
    return REGISTRY[name]


def _signed(rng, lo, hi):
    return float(rng.choice([-1.0, 1.0]) * rng.uniform(lo, hi))


def _scalar(name, model_param, doc, unit, neutral, scale, bounds, lo, hi, signed=True, start=None, **kw):
    def sample(rng):
        d = _signed(rng, lo, hi) if signed else float(rng.uniform(lo, hi))
        return (neutral + d,)
    return Effect(name=name, params=(model_param,), units=(unit,),
                  neutral=(neutral,), start=(neutral if start is None else start,), scale=(scale,),
                  bounds=(bounds,), doc=doc, sample=sample,
                  model_params=(lambda th, mp=model_param: {mp: th[0]}), **kw)


def first_order_step(prev, a, x):
    """One step of a first-order lag held over the step: ``a prev + (1 - a) x`` with
    ``a = exp(-dt / tau)`` (the brake's lag and a logged channel's on-board filter alike; floats,
    arrays or CasADi symbols).

    Parameters
    ----------
    prev : float, array_like or casadi.SX
        The filter's output at the step's start [the signal's unit].
    a : float or casadi.SX
        ``exp(-dt / tau)`` of the step [-].
    x : float, array_like or casadi.SX
        The input over the step [the signal's unit].

    Returns
    -------
    float, array_like or casadi.SX
        The output at the step's end [the signal's unit].
    """
    return a * prev + (1 - a) * x


def first_order_lag(theta, u_cmd, t):
    """Brake angle flown after a first-order lag of time constant ``theta[0]`` [s]:
    ``u[k] = a u[k-1] + (1 - a) u_cmd[k]``, ``a = exp(-(t[k] - t[k-1]) / tau)``; tau = 0 is the
    command itself.

    Parameters
    ----------
    theta : sequence
        ``(tau,)``, the time constant [s] (float or CasADi symbol).
    u_cmd : array_like or casadi.SX
        Commanded brake angle on the grid [rad] (numbers, or a symbol: the command on a fitted clock).
    t : array_like
        Grid times [s].

    Returns
    -------
    casadi.SX
        Brake angle flown on the grid [rad].
    """
    tau = ca.fmax(theta[0], 1e-9)
    u_cmd = ca.SX(u_cmd) if isinstance(u_cmd, ca.SX) else ca.SX(ca.DM(np.asarray(u_cmd, dtype=float)))
    if u_cmd.numel() < 2:
        return u_cmd
    # the recursion as one accumulated step, expanded by CasADi (the same expression as a loop
    # written here, built in a fraction of the time)
    u_prev, minus_dt, cmd, tau_s = ca.SX.sym("u_prev"), ca.SX.sym("minus_dt"), ca.SX.sym("cmd"), ca.SX.sym("tau")
    step = ca.Function("brake_lag_step", [u_prev, minus_dt, cmd, tau_s],
                       [first_order_step(u_prev, ca.exp(minus_dt / tau_s), cmd)])
    t = np.asarray(t, dtype=float)
    n = u_cmd.numel()
    out = step.mapaccum("brake_lag", n - 1)(u_cmd[0], ca.DM(-np.diff(t[:n])).T, u_cmd[1:].T, tau)
    return ca.vertcat(u_cmd[0], ca.SX(out).T)


_FIRST_ORDER: dict = {}   #: (derivative columns, steps) -> the first-order filter's accumulated recursion


def _first_order_run(m: int, n: int) -> ca.Function:
    """The first-order filter's recursion over ``n`` samples, with ``m`` derivative columns and the
    derivative with respect to the time constant: one step of the state ``(y_f, dy_f/dtau, dy_f)``,
    ``y_f+ = a y_f + (1 - a) y``, ``z+ = a z + da/dtau (y_f - y)``, ``dy_f+ = a dy_f + (1 - a) dy``,
    accumulated by CasADi (``mapaccum``: the loop evaluated in compiled code, built once a size)."""
    key = (m, n)
    if key not in _FIRST_ORDER:
        s, a, da = ca.SX.sym("s", 2 + m), ca.SX.sym("a"), ca.SX.sym("da")
        yk, dyk = ca.SX.sym("y"), ca.SX.sym("dy", m)
        nxt = ca.vertcat(first_order_step(s[0], a, yk), a * s[1] + da * (s[0] - yk), first_order_step(s[2:], a, dyk))
        step = ca.Function("first_order_step", [s, a, da, yk, dyk], [nxt])
        _FIRST_ORDER[key] = step.mapaccum("first_order", n)
    return _FIRST_ORDER[key]


def channel_filter(kind: str, tau: float, t, y, dy):
    """An on-board filter on one logged channel, with derivatives.

    Parameters
    ----------
    kind : str
        ``"first_order"``: ``y_f[k] = a y_f[k-1] + (1 - a) y[k]``, ``a = exp(-dt/tau)`` (a low-pass
        of time constant ``tau``); ``"moving_average"``: the mean of ``y`` over the last ``tau``
        seconds (before the first sample, ``y`` is taken as its first value: the rocket on the pad).
    tau : float
        Time constant or window [s]; 0 is the channel itself.
    t : (n,) sample times [s]; y : (n,) the model's channel; dy : (n, m) its derivatives.

    Returns
    -------
    (y_f (n,), dy_f (n, m), dy_f / dtau (n,))
    """
    t, y, dy = np.asarray(t, float), np.asarray(y, float), np.asarray(dy, float)
    if tau <= 1e-9:
        return y, dy, np.zeros_like(y)
    if kind == "first_order":
        a = np.exp(-np.diff(t) / tau)
        da = a * np.diff(t) / tau**2
        if len(y) < 2:
            return y.copy(), dy.copy(), np.zeros_like(y)
        m = dy.shape[1]
        out = np.asarray(_first_order_run(m, len(y) - 1)(ca.DM(np.concatenate([[y[0], 0.0], dy[0]])), ca.DM(a).T,
                                                          ca.DM(da).T, ca.DM(y[1:]).T, ca.DM(dy[1:].T)))
        yf, z = np.concatenate([y[:1], out[0]]), np.concatenate([[0.0], out[1]])
        dyf = np.concatenate([dy[:1], out[2:].T]) if m else dy.copy()
        return yf, dyf, z
    if kind == "moving_average":
        def window(v):
            c = np.concatenate([np.zeros((1,) + v.shape[1:]), np.cumsum(0.5 * (v[1:] + v[:-1]) * np.diff(t).reshape((-1,) + (1,) * (v.ndim - 1)), axis=0)])
            t0 = t - tau
            inside = t0 >= t[0]
            ci = np.stack([np.interp(np.maximum(t0, t[0]), t, c[:, j]) for j in range(c.shape[1])], 1) if v.ndim > 1 \
                else np.interp(np.maximum(t0, t[0]), t, c)
            before = (np.minimum(t0, t[0]) - t[0]).reshape((-1,) + (1,) * (v.ndim - 1)) * v[:1]  # pad: y[0] held
            return (c - ci - before * ~inside.reshape((-1,) + (1,) * (v.ndim - 1))) / tau
        yf = window(y)
        dyf = window(dy) if dy.shape[1] else dy.copy()
        y_back = np.where(t - tau >= t[0], np.interp(t - tau, t, y), y[0])
        return yf, dyf, (y_back - yf) / tau
    raise ValueError(f"unknown channel filter {kind!r}")


def _lag(name, channel, kind, doc, lo, hi):
    return Effect(name=name, params=(f"{name}_s",), units=("s",), neutral=(0.0,), start=(0.05,), scale=(0.05,),
                  bounds=((0.0, 2.0),), doc=doc, sample=lambda rng: (float(rng.uniform(lo, hi)),),
                  needs_any=((channel,),), extra={"filter": (channel, kind)})


def _misalign_params(th):
    # thrust-line tilt as two body components: the angle/azimuth pair is singular at zero tilt
    return {"thrust_misalign": ca.sqrt(th[0] ** 2 + th[1] ** 2), "thrust_misalign_azimuth": ca.atan2(th[1], th[0])}


def same_impulse_scale(motor, k):
    """The thrust scale that keeps the impulse of ``motor`` under the model's tilt ``k``: the tilt
    ``T (1 + k (t/t_burn - 1/2))`` changes it by ``1 + k (t_c/t_burn - 1/2)``, t_c the impulse centroid.

    Parameters
    ----------
    motor : Motor
    k : float or casadi.SX
        Tilt [-].

    Returns
    -------
    float or casadi.SX
        Thrust scale [-].
    """
    return 1.0 / (1.0 + k * (motor.impulse_centroid_s / motor.burn_time_s - 0.5))


def _same_impulse_tilt(th, model):
    # the same impulse, another shape
    return {"thrust_tilt": th[0], "thrust_scale": same_impulse_scale(model.motor, th[0])}


def _wind_sample(rng):
    speed, heading = rng.uniform(3.0, 8.0), rng.uniform(0, 2 * math.pi)
    return (float(speed * math.sin(heading)), float(speed * math.cos(heading)))


def _misalign_sample(rng):
    eps, az = math.radians(rng.uniform(0.15, 0.5)), rng.uniform(0, 2 * math.pi)
    return (float(eps * math.cos(az)), float(eps * math.sin(az)))


def _builtin():
    deg = math.radians(1.0)
    register(_scalar("drag_scale", "drag_scale", "overall drag differs by a factor", "-", 1.0, 0.05,
                     (0.3, 3.0), 0.06, 0.2))
    register(_scalar("drag_mach", "drag_mach_k", "drag rises with Mach beyond the model: C_A (1 + k M^2)",
                     "-", 0.0, 0.2, (-0.9, 5.0), 0.3, 0.8, signed=False))
    register(_scalar("brake_cd_angle", "brake_angle_k",
                     "brake drag departs from the sin^3 law: C_D0 (1 + k (theta/theta_max - 1/2))",
                     "-", 0.0, 0.2, (-1.9, 1.9), 0.4, 0.9, needs_brakes=True))
    register(Effect(name="brake_lag", params=("brake_lag_s",), units=("s",), neutral=(0.0,), start=(0.1,),
                    scale=(0.1,), bounds=((0.0, 3.0),),
                    doc="the brakes follow the logged command with a first-order lag",
                    sample=lambda rng: (float(rng.uniform(0.15, 0.5)),),
                    brake_filter=first_order_lag, needs_brakes=True))
    register(_scalar("thrust_scale", "thrust_scale", "thrust differs by a factor (same propellant)", "-",
                     1.0, 0.03, (0.5, 1.5), 0.04, 0.1))
    register(Effect(name="thrust_tilt", params=("thrust_tilt",), units=("-",), neutral=(0.0,), start=(0.0,),
                    scale=(0.1,), bounds=((-1.5, 1.5),),
                    doc="the thrust curve is front-loaded (k < 0) or back-loaded (k > 0) at the same impulse: "
                        "T (1 + k (t/t_burn - 1/2)) / (1 + k (t_c/t_burn - 1/2)), t_c the impulse centroid "
                        "(a motor that burns off its test curve)",
                    sample=lambda rng: (_signed(rng, 0.15, 0.4),), model_params=_same_impulse_tilt,
                    extra={"of_model": True}))
    register(_scalar("thrust_warp", "thrust_warp",
                     "the motor delivers its impulse earlier (a > 0) or later in the same burn time: the burn's "
                     "clock warped, burn fraction u -> u + a u (1 - u) (a regressive or progressive grain: the "
                     "curve's features move in time, unlike thrust_tilt, which reweights them)", "-",
                     0.0, 0.1, (-0.9, 0.9), 0.15, 0.4))
    register(_scalar("burn_time", "burn_time_scale",
                     "the motor burns longer (s > 1) or shorter at the same impulse: the thrust curve stretched "
                     "in time, T(t/s)/s (a cold or hot grain, another batch)", "-",
                     1.0, 0.03, (0.8, BURN_STRETCH_MAX), 0.06, 0.15,
                     # the whole curve moves: more iterations than a scale needs
                     extra={"long_burn": True, "fit": {"max_iter": 30, "max_eval": 60}}))
    register(_scalar("mass", "dry_mass_scale", "the dry mass (and inertia) differs from the file", "-",
                     1.0, 0.03, (0.5, 2.0), 0.05, 0.12))
    register(_scalar("brake_cd0_scale", "brake_cd0_scale", "the brake plates' C_D0 differs by a factor", "-",
                     1.0, 0.05, (0.2, 3.0), 0.1, 0.3, needs_brakes=True))
    register(_scalar("brake_exponent", "brake_exponent_delta",
                     "the plate drag follows sin^(3 + d) theta, not sin^3 (another plate law)", "-",
                     0.0, 0.2, (-2.5, 3.0), 0.5, 1.5, needs_brakes=True))
    register(_scalar("brake_mach", "brake_mach_k", "the plate drag rises with Mach: C_D0 (1 + k M^2)", "-",
                     0.0, 0.3, (-0.9, 5.0), 0.5, 2.0, needs_brakes=True))
    register(_lag("altitude_lag", "altitude_agl", "first_order",
                  "the logged altitude went through a first-order on-board filter (time constant)", 0.1, 0.6))
    register(_lag("accel_lag", "accel_axial", "first_order",
                  "the logged acceleration went through a first-order on-board filter (time constant)", 0.05, 0.3))
    register(_lag("altitude_average", "altitude_agl", "moving_average",
                  "the logged altitude is a moving average over a window (on-board smoothing)", 0.1, 0.8))
    register(_lag("accel_average", "accel_axial", "moving_average",
                  "the logged acceleration is a moving average over a window (on-board smoothing)", 0.05, 0.4))
    register(Effect(name="accel_bias", params=("accel_bias",), units=("m/s^2",), neutral=(0.0,), start=(0.0,),
                    scale=(0.2,), bounds=((-20.0, 20.0),),
                    doc="the accelerometer reads an offset (sensor side)",
                    sample=lambda rng: (_signed(rng, 0.6, 1.5),),
                    sensor=lambda th: {"accel_axial": (1.0, th[0])}, needs_any=(("accel_axial",),)))
    register(Effect(name="altimeter_scale", params=("altimeter_scale",), units=("-",), neutral=(0.0,),
                    start=(0.0,), scale=(0.01,), bounds=((-0.2, 0.2),),
                    doc="the altimeter reads (1 + k) x the height above the pad (sensor side): its pressure "
                        "to altitude conversion assumes another atmosphere, e.g. the standard one on a cold day",
                    sample=lambda rng: (_signed(rng, 0.015, 0.04),),
                    sensor=lambda th: {"altitude_agl": (1.0 + th[0], 0.0)}, needs_any=(("altitude_agl",),)))
    register(Effect(name="vz_scale", params=("vz_scale",), units=("-",), neutral=(0.0,), start=(0.0,),
                    scale=(0.01,), bounds=((-0.2, 0.2),),
                    doc="the vertical-speed channel reads (1 + k) x the true one (sensor side): e.g. an "
                        "integrated accelerometer with a scale error, or a filter's",
                    sample=lambda rng: (_signed(rng, 0.015, 0.04),),
                    sensor=lambda th: {"vz": (1.0 + th[0], 0.0)}, needs_any=(("vz",),)))
    register(Effect(name="altimeter_offset", params=("altimeter_offset_m",), units=("m",), neutral=(0.0,),
                    start=(0.0,), scale=(1.0,), bounds=((-50.0, 50.0),),
                    doc="the altimeter's zero is off the pad level (sensor side): a ground reference taken "
                        "at another pressure, or a filtered log that starts after lift-off",
                    sample=lambda rng: (_signed(rng, 1.5, 4.0),),
                    sensor=lambda th: {"altitude_agl": (1.0, th[0])}, needs_any=(("altitude_agl",),)))
    register(_scalar("air_temperature", "air_temp_delta",
                     "the day's air is warmer (dT > 0) or colder than the rocket file's site weather: the "
                     "barometer's pressure falls more slowly with height, and the air is thinner", "K",
                     0.0, 2.0, (-40.0, 40.0), 5.0, 15.0, needs_any=(("pressure",),)))
    register(Effect(name="wind", params=("wind_u", "wind_v"), units=("m/s", "m/s"), neutral=(0.0, 0.0),
                    start=(0.0, 0.0), scale=(2.0, 2.0), bounds=((-30.0, 30.0), (-30.0, 30.0)),
                    doc="a steady wind (east u, north v) the model does not have",
                    sample=_wind_sample, model_params=lambda th: {"wind_u": th[0], "wind_v": th[1]}))
    register(_scalar("rail_angle", "rail_angle_delta", "the rail elevation differs from the file", "rad",
                     0.0, deg, (-0.3, 0.3), 1.0 * deg, 3.0 * deg))
    register(Effect(name="thrust_misalignment", params=("thrust_misalign_y", "thrust_misalign_z"),
                    units=("rad", "rad"), neutral=(0.0, 0.0), start=(1e-3, 1e-3), scale=(2e-3, 2e-3),
                    bounds=((-0.1, 0.1), (-0.1, 0.1)),
                    doc="the thrust line is tilted from the body axis (body y, z components)",
                    sample=_misalign_sample, model_params=_misalign_params, needs_any=(GYRO,)))


_builtin()


def sensor_maps(effects, theta) -> dict:
    """``{channel: (gain, offset)}`` of the sensor-side effects at stacked ``theta`` (gains
    multiply, offsets add; channels no effect touches are absent).

    Parameters
    ----------
    effects : sequence of Effect
        The effects, in the order of their stacked parameters.
    theta : array_like
        Stacked effect parameters [each in its effect's unit].

    Returns
    -------
    dict
        ``{channel: (gain [-], offset [channel unit])}``.
    """
    out = {}
    for e, th in zip(effects, split_theta(effects, theta)):
        if e.sensor is None:
            continue
        for c, (g, o) in e.sensor(th).items():
            g0, o0 = out.get(c, (1.0, 0.0))
            out[c] = (g0 * g, o0 * g + o)
    return out


def model_param_vector(model, effects, theta):
    """Model parameter vector (``ca.SX`` if ``theta`` is symbolic) for effects with stacked
    parameters ``theta``; parameters no effect touches stay nominal.

    An effect's value acts on the model's own nominal value (which a file's ``[effects]`` may
    have set): multiplied for the parameters whose neutral is 1 (scales), added for those whose
    neutral is 0 (offsets), so the effect's neutral is the file's model exactly.

    Parameters
    ----------
    model : FlightModel
        The rocket.
    effects : sequence of Effect
        The effects, in the order of their stacked parameters.
    theta : array_like
        Stacked effect parameters [each in its effect's unit].

    Returns
    -------
    casadi.SX or casadi.DM
        The model parameter vector [SI units of ``model.param_names``].
    """
    p = [ca.SX(v) for v in model.p_default]
    i = 0
    for e in effects:
        th = [theta[i + j] for j in range(e.k)]
        i += e.k
        if e.model_params is not None:
            values = e.model_params(th, model) if e.extra.get("of_model") else e.model_params(th)
            for name, expr in values.items():
                j = model.param_names.index(name)
                p[j] = compose(name, p[j], expr)
    return ca.vertcat(*p)


def split_theta(effects, theta):
    """``theta`` stacked -> list of per-effect lists.

    Parameters
    ----------
    effects : sequence of Effect
        The effects, in the order of their stacked parameters.
    theta : array_like
        Stacked effect parameters [each in its effect's unit].

    Returns
    -------
    list of list
        Each effect's parameters.
    """
    out, i = [], 0
    for e in effects:
        out.append([theta[i + j] for j in range(e.k)])
        i += e.k
    return out
