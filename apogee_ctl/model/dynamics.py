"""The flight model, written once: 6-DoF rigid-body dynamics with the section-3 aerodynamics.

One CasADi function ``f(t, x, u, p) -> xdot`` (seed section 4.2, eqs. 50-70) and one output
function ``y(t, x, u, p)`` of logged quantities built from the same expressions. Everything else
(simulator, brake NLP, MPC, linearisation, identification) calls these.

Frames: world ENU (x east, y north, z up, origin at the centre of mass on the pad); body x
along the axis towards the nose. ``t`` is the time since ignition [s].

Deviations from the seed, each for a reason:
- velocity and body rates are states instead of the momenta P, L: with a varying mass,
  dP/dt = F (eq. 59) credits the rocket with the momentum of the ejected propellant; m dv/dt = F
  (thrust includes the jet) does not.
- the angle of attack is taken at the centre of pressure (eqs. 55-58); the damping of eq. 20 is
  then used without its part about the centre of pressure (parallel-axis split:
  sum C_i (x_i - x_cm)^2 = C (x_cp - x_cm)^2 + sum C_i (x_i - x_cp)^2), which the velocity at the
  centre of pressure already produces. Rotational damping is counted once, as in eq. 20.
"""
from __future__ import annotations

import dataclasses
import math
from dataclasses import dataclass

import casadi as ca
import numpy as np

from . import aero
from apogee_ctl.numerics._math import if_else
from .atmosphere import Atmosphere
from .config import RocketConfig
from .geometry import Geometry
from .motor import Grain, Motor, read_motor_file
from .signals import BRAKE_CORR_DEPLOY, DRAG_CORR_MACH, INPUTS, THRUST_CORR_BURN, OUTPUTS, PARAMS, STATES, Signal, names, param_defaults
from .weather import atmosphere_from_site

__all__ = ["CEILING_AGL_M", "EPS_SPEED", "quat_to_dcm", "quat_mul", "normalise_attitude", "quat_rate",
           "rigid_body_rates", "launch_quaternion", "rail_direction", "site_rail_angles", "MassProperties", "casing_part", "mass_properties",
           "build_motor", "build_atmosphere", "day_scale", "day_air", "FlightModel", "wind_vector", "pitch_damping", "drag_parts",
           "static_stability", "TOTAL_TABLE_RAMP", "hat_basis", "correction_factor", "correction_knots", "correction",
           "CORRECTION_TABLES",
           "Signal", "STATES", "INPUTS", "PARAMS", "OUTPUTS", "names"]  # the signal tables, re-exported

#: The motor's time axis may be stretched up to this factor (``burn_time_scale``, the motor
#: temperature): the coast model is frozen after it, and the simulator's boost covers it.
BURN_STRETCH_MAX = 1.25
#: Burn-rate temperature sensitivity sigma_p of a composite propellant [1/K] (Sutton and Biblarz,
#: *Rocket Propulsion Elements*, 9th ed., sec. 12.1: 0.001 to 0.009 /K; 0.002 for AP/HTPB).
BURN_RATE_TEMP_SENSITIVITY = 0.002
DRAG_SHAPE_MACH = 1.0  #: the drag-shape basis spans Mach 0 to this [-]
CEILING_AGL_M = 20000.0  #: the model's atmosphere reaches this height above the pad [m]
EPS_SPEED = 1e-6  #: [m/s] floor inside square roots: derivatives stay finite at zero airspeed


def quat_to_dcm(q):
    """Rotation matrix body->world of quaternion ``q = (w, x, y, z)``.

    Parameters
    ----------
    q : casadi.SX/MX or array_like
        Unit quaternion ``(w, x, y, z)`` [-].

    Returns
    -------
    casadi.SX/MX
        3x3 rotation matrix [-].
    """
    w, x, y, z = q[0], q[1], q[2], q[3]
    return ca.vertcat(
        ca.horzcat(1 - 2 * (y * y + z * z), 2 * (x * y - w * z), 2 * (x * z + w * y)),
        ca.horzcat(2 * (x * y + w * z), 1 - 2 * (x * x + z * z), 2 * (y * z - w * x)),
        ca.horzcat(2 * (x * z - w * y), 2 * (y * z + w * x), 1 - 2 * (x * x + y * y)),
    )


def quat_mul(a, b):
    """Hamilton product ``a (x) b`` of quaternions ``(w, x, y, z)``.

    Parameters
    ----------
    a, b : casadi.SX/MX or array_like
        Quaternions ``(w, x, y, z)`` [-].

    Returns
    -------
    casadi.SX/MX
        The product ``a (x) b`` [-].
    """
    aw, av, bw, bv = a[0], a[1:4], b[0], b[1:4]
    return ca.vertcat(aw * bw - ca.dot(av, bv), aw * bv + bw * av + ca.cross(av, bv))


def normalise_attitude(x):
    """The 13-state ``x`` with its quaternion (states 6-9) scaled back to unit norm: the projection
    applied after each integration step, which keeps the norm within 1e-12 without a correction
    term in ``f``.

    Parameters
    ----------
    x : casadi.SX or casadi.MX
        Full state [SI units of :data:`STATES`].

    Returns
    -------
    casadi.SX or casadi.MX
        The same state with ``|q| = 1`` [SI units of :data:`STATES`].
    """
    q = x[6:10]
    return ca.vertcat(x[0:6], q / ca.sqrt(ca.dot(q, q)), x[10:])


def quat_rate(q, w):
    """dq/dt = q (x) (0, w) / 2 with body rates ``w`` (eqs. 52-54 in the body frame).

    Parameters
    ----------
    q : casadi.SX/MX or array_like
        Attitude quaternion ``(w, x, y, z)`` [-].
    w : casadi.SX/MX or array_like
        Body rates [rad/s].

    Returns
    -------
    casadi.SX/MX
        dq/dt [1/s].
    """
    qw, qv = q[0], q[1:4]
    return 0.5 * ca.vertcat(-ca.dot(qv, w), qw * w + ca.cross(qv, w))


def rigid_body_rates(w, tau, inertia):
    """Euler's equations in the body frame: dw/dt = I^-1 (tau - w x I w), diagonal ``inertia``.

    Parameters
    ----------
    w : casadi.SX/MX or array_like
        Body rates [rad/s].
    tau : casadi.SX/MX or array_like
        Moment about the centre of mass, body frame [N m].
    inertia : casadi.SX/MX or array_like
        Principal moments of inertia ``(Ixx, Iyy, Izz)`` [kg m^2].

    Returns
    -------
    casadi.SX/MX
        dw/dt [rad/s^2].
    """
    return (tau - ca.cross(w, inertia * w)) / inertia


def launch_quaternion(elevation, heading):
    """Attitude on the rail: body x at ``elevation`` above the horizon, towards ``heading``
    (clockwise from north) [rad]. Yaw about z by 90 deg - heading, then pitch up.

    Parameters
    ----------
    elevation : float or casadi.SX/MX
        Rail angle above the horizon [rad].
    heading : float or casadi.SX/MX
        Rail heading, clockwise from north [rad].

    Returns
    -------
    casadi.SX/MX
        Attitude quaternion ``(w, x, y, z)`` [-].
    """
    a = math.pi / 2 - heading
    qz = ca.vertcat(ca.cos(a / 2), 0, 0, ca.sin(a / 2))
    qy = ca.vertcat(ca.cos(-elevation / 2), 0, ca.sin(-elevation / 2), 0)
    return quat_mul(qz, qy)


def rail_direction(elevation, heading):
    """Unit vector along the rail (world).

    Parameters
    ----------
    elevation : float or casadi.SX/MX
        Rail angle above the horizon [rad].
    heading : float or casadi.SX/MX
        Rail heading, clockwise from north [rad].

    Returns
    -------
    casadi.SX/MX
        Unit vector east/north/up [-].
    """
    return ca.vertcat(ca.cos(elevation) * ca.sin(heading), ca.cos(elevation) * ca.cos(heading), ca.sin(elevation))


def site_rail_angles(cfg, rail_angle_delta, heading_delta):
    """The rail's elevation and heading of a flight: the site's, moved by the flight's parameters.

    Parameters
    ----------
    cfg : RocketConfig
        The rocket (its ``[site]``).
    rail_angle_delta, heading_delta : float or casadi.SX/MX
        The parameters ``rail_angle_delta`` and ``heading_delta`` [rad].

    Returns
    -------
    tuple
        ``(elevation [rad], heading [rad])`` (:func:`rail_direction` takes them).
    """
    return (math.radians(cfg.site.rail_angle_deg) + rail_angle_delta,
            math.radians(cfg.site.heading_deg) + heading_delta)


@dataclass(frozen=True)
class MassProperties:
    """Mass [kg], centre of mass from the tip [m], axial and transverse inertia about it [kg m^2]."""

    mass: object
    xcm: object
    ixx: object
    iyy: object


def casing_part(cfg: RocketConfig, motor: Motor) -> tuple:
    """The empty motor casing as a part of the rocket: the file's ``[motor]`` casing entries, else
    the motor file's casing mass, centred half its length ahead of the nozzle, a thin-walled tube
    of the motor's diameter and length.

    Parameters
    ----------
    cfg : RocketConfig
        The rocket file.
    motor : Motor
        The motor.

    Returns
    -------
    tuple
        ``(mass [kg], centre of mass from the tip [m], axial and transverse inertia about its own
        centre of mass [kg m^2])``.
    """
    mo, eng = cfg.motor, motor.eng
    mc = mo.casing_mass_kg if mo.casing_mass_kg is not None else motor.casing_mass_kg
    xc = mo.nozzle_position_m - (mo.casing_cm_from_nozzle_m if mo.casing_cm_from_nozzle_m is not None else eng.length_m / 2)
    rc = eng.diameter_m / 2
    ixx = mo.casing_ixx_kg_m2 if mo.casing_ixx_kg_m2 is not None else mc * rc * rc
    iyy = mo.casing_iyy_kg_m2 if mo.casing_iyy_kg_m2 is not None else mc * (rc * rc / 2 + eng.length_m**2 / 12)
    return mc, xc, ixx, iyy


def mass_properties(cfg: RocketConfig, motor: Motor, t, dry_scale=1.0, ballast=None) -> MassProperties:
    """Rocket + motor casing + burning hollow-cylinder grain (section 4.2, eq. 49).

    Parameters
    ----------
    cfg : RocketConfig
        The rocket file.
    motor : Motor
        The motor.
    t : float or casadi.SX/MX
        Time since ignition [s].
    dry_scale : float or casadi.SX/MX
        Factor on the dry mass and inertia [-] (the ``dry_mass_scale`` parameter).
    ballast : tuple, optional
        ``(mass [kg], distance from the nose tip [m])`` of a point mass added to the airframe (the
        ``ballast_mass`` and ``ballast_position`` parameters), scaled with it by ``dry_scale``.

    Returns
    -------
    MassProperties
        Mass [kg], centre of mass from the tip [m], axial and transverse inertia [kg m^2].
    """
    m, mo = cfg.mass, cfg.motor
    parts = [(m.mass_kg * dry_scale, m.cm_m, m.ixx_kg_m2 * dry_scale, m.iyy_kg_m2 * dry_scale)]
    noz = mo.nozzle_position_m
    if not m.includes_motor_casing:
        parts.append(casing_part(cfg, motor))
    mp = motor.propellant_mass(t)
    ia, it = motor.propellant_inertia(t)
    parts.append((mp, noz - motor.grain.center_from_nozzle_m, ia, it))
    if ballast is not None:
        parts.append((ballast[0] * dry_scale, ballast[1], 0.0, 0.0))   # part of the airframe: weighed with it
    mass = sum(p[0] for p in parts)
    xcm = sum(p[0] * p[1] for p in parts) / mass
    ixx = sum(p[2] for p in parts)
    iyy = sum(p[3] + p[0] * (p[1] - xcm) ** 2 for p in parts)
    return MassProperties(mass, xcm, ixx, iyy)


def build_motor(cfg: RocketConfig) -> Motor:
    """The motor of ``cfg`` with its grain (the file's, or the documented default).

    Parameters
    ----------
    cfg : RocketConfig
        The rocket file.

    Returns
    -------
    Motor
        The motor with its grain.
    """
    eng = read_motor_file(cfg.motor_path(), cfg.motor)
    g = cfg.motor.grain
    grain = Grain(g.outer_radius_m, g.inner_radius_m, g.length_m, g.density_kg_m3, g.center_from_nozzle_m) \
        if g else Grain.default_for(eng)
    if cfg.motor.propellant_from_grain:   # the grain's mass replaces the file's, casing unchanged
        eng = dataclasses.replace(eng, propellant_mass_kg=grain.mass_kg,
                                  total_mass_kg=eng.total_mass_kg - eng.propellant_mass_kg + grain.mass_kg)
    return Motor.from_eng(eng, grain)


def day_scale(atm, temp_delta):
    """Height scale ``s = T0 / (T0 + dT)`` of a day whose air is ``temp_delta`` [K] warmer than
    ``atm`` throughout (T0 its pad temperature [K]): that day's troposphere at height h is ``atm``'s
    at ``h s`` with temperature divided by s (pressure, and so the hydrostatic balance, the same):
    exact for a layer of constant lapse rate above the same pad pressure (heights in geopotential).

    Parameters
    ----------
    atm : Atmosphere
        The site's atmosphere as the rocket file gives it.
    temp_delta : float or casadi.SX
        The day's air minus the site's [K].

    Returns
    -------
    float or casadi.SX
        The height scale s [-].
    """
    t0 = float(atm.temperature(0.0))
    return t0 / (t0 + temp_delta)


def day_air(atm, h, temp_delta, ceiling_agl_m: float | None = None):
    """The :class:`~apogee_ctl.model.atmosphere.AirState` at ``h`` [m] above the pad on a day
    ``temp_delta`` [K] warmer than ``atm`` (:func:`day_scale`); ``atm``'s own at 0 K.

    Parameters
    ----------
    atm : Atmosphere
        The site's atmosphere as the rocket file gives it.
    h : float or casadi.SX
        Height above the pad [m].
    temp_delta : float or casadi.SX
        The day's air minus the site's [K].
    ceiling_agl_m : float, optional
        Height above the pad where the profile's data end [m], as in
        :meth:`~apogee_ctl.model.atmosphere.Atmosphere.air`.

    Returns
    -------
    AirState
        Temperature, pressure, density, speed of sound, viscosity and gravity at ``h``.
    """
    s = day_scale(atm, temp_delta)
    a = atm.air(h * s, ceiling_agl_m=ceiling_agl_m)
    return atm.state(a.temperature / s, a.pressure, atm.gravity(h))


def build_atmosphere(cfg: RocketConfig):
    """The site's atmosphere: the ``site.weather`` profile when given
    (:class:`apogee_ctl.model.weather.ProfileAtmosphere`), else the 1976 standard offset to the
    measured temperature and pressure; WGS-84 normal gravity at ``site.latitude_deg`` when given,
    else the inverse-square law.

    Parameters
    ----------
    cfg : RocketConfig
        The rocket file.

    Returns
    -------
    Atmosphere or ProfileAtmosphere
        The site's air, heights above the site.
    """
    s = cfg.site
    if s.weather is not None:
        return atmosphere_from_site(s, cfg.base_dir)
    t_k = s.temperature_C + 273.15 if s.temperature_C is not None else None
    return Atmosphere(s.elevation_m, t_k, s.pressure_Pa, s.latitude_deg)


@dataclass(frozen=True)
class FlightModel:
    """The frozen flight model of one rocket: symbols, functions and names with units.

    Build with :meth:`FlightModel.from_config`. ``f(t, x, u, p)`` gives dx/dt; ``y(t, x, u, p)``
    the outputs named in :data:`OUTPUTS`; ``x0(p)`` the state on the pad.
    """

    cfg: RocketConfig
    geo: Geometry
    motor: Motor
    atmosphere: Atmosphere
    f: ca.Function
    y: ca.Function
    x0_fn: ca.Function
    stability: ca.Function
    f_coast: ca.Function
    wind: ca.Function  #: wind(h_agl, p) -> (east, north, up) [m/s], the model's own wind rule
    p_default: np.ndarray
    brake_angle_max_rad: float
    aileron_max: float
    rail_length: float
    gusts: bool = False  #: built with the Dryden gust field (``turbulence`` parameters act)
    state_names: tuple = tuple(names(STATES))
    input_names: tuple = tuple(names(INPUTS))
    param_names: tuple = tuple(names(PARAMS))
    output_names: tuple = tuple(names(OUTPUTS))

    nx = len(STATES)
    nu = len(INPUTS)
    np_ = len(PARAMS)

    @classmethod
    def from_config(cls, cfg: RocketConfig, gusts: bool = False) -> "FlightModel":
        """Build the CasADi model of ``cfg``; with ``gusts`` its wind carries the Dryden gust
        field of :mod:`apogee_ctl.model.turbulence` (a truth model: the field costs about 1.5x the
        rest of the equations, so a model without it refuses a non-zero ``turbulence``).

        Parameters
        ----------
        cfg : RocketConfig
            The rocket file.
        gusts : bool
            Build the wind with the Dryden gust field.

        Returns
        -------
        FlightModel
            The frozen model: symbols, functions and names with units.
        """
        geo = Geometry.from_config(cfg)
        motor = build_motor(cfg)
        atm = build_atmosphere(cfg)
        if cfg.site.weather is not None and cfg.wind.profile is None:   # the weather's wind
            cfg = dataclasses.replace(cfg, wind=dataclasses.replace(cfg.wind, profile=atm.wind_table()))
        t = ca.SX.sym("t")
        x = ca.SX.sym("x", len(STATES))
        u = ca.SX.sym("u", len(INPUTS))
        p = ca.SX.sym("p", len(PARAMS))
        xdot, y, x0 = _equations(cfg, geo, motor, atm, t, x, u, p, gusts)
        f = ca.Function("f", [t, x, u, p], [ca.cse(xdot)], ["t", "x", "u", "p"], ["xdot"])
        yf = ca.Function("y", [t, x, u, p], [ca.cse(y)], ["t", "x", "u", "p"], ["y"])
        # after burnout the same equations with the time frozen: thrust, mass flow and the
        # propellant are constants, which removes the motor from the expression graph
        t_coast = motor.burn_time_s * BURN_STRETCH_MAX + 1.0
        xdot_c = _equations(cfg, geo, motor, atm, t_coast, x, u, p, gusts)[0]
        f_coast = ca.Function("f_coast", [t, x, u, p], [ca.cse(xdot_c)], ["t", "x", "u", "p"], ["xdot"])
        x0f = ca.Function("x0", [p], [x0], ["p"], ["x0"])
        h_s = ca.SX.sym("h")
        windf = ca.Function("wind", [h_s, p], [wind_vector(cfg, h_s, {s.name: p[i] for i, s in enumerate(PARAMS)}, gusts)],
                            ["h", "p"], ["wind"])
        al_s, m_s = ca.SX.sym("alpha"), ca.SX.sym("mach")
        stab = ca.Function("stability", [t, al_s, m_s, p],
                           list(static_stability(cfg, geo, motor, t, al_s, m_s, p)),
                           ["t", "alpha", "mach", "p"],
                           ["static_margin_cal", "static_margin_cal_no_body_lift", "cn_alpha", "xcp"])
        ab, al = cfg.air_brakes, cfg.ailerons
        return cls(cfg=cfg, geo=geo, motor=motor, atmosphere=atm, f=f, y=yf, x0_fn=x0f,
                   p_default=param_defaults(cfg),
                   brake_angle_max_rad=math.radians(ab.max_angle_deg) if ab else 0.0,
                   aileron_max=math.radians(al.max_deflection_deg) if al else 0.0,
                   rail_length=cfg.site.rail_length_m, stability=stab, f_coast=f_coast, wind=windf, gusts=gusts)

    def params(self, **values) -> np.ndarray:
        """The parameter vector with the named entries changed from nominal.

        Parameters
        ----------
        **values : float
            Parameter name -> value [the unit of that parameter, :data:`PARAMS`].

        Returns
        -------
        ndarray
            The parameter vector [SI units of ``param_names``].
        """
        p = self.p_default.copy()
        for k, v in values.items():
            if k not in self.param_names:
                raise KeyError(f"unknown model parameter {k!r} (known: {', '.join(self.param_names)})")
            p[self.param_names.index(k)] = v
        return p

    def x0(self, p=None) -> np.ndarray:
        """State on the pad for parameters ``p`` (rail angle and heading enter here).

        Parameters
        ----------
        p : array_like, optional
            Model parameters [SI units of ``param_names``]; nominal when None.

        Returns
        -------
        ndarray
            The 13-state on the pad [SI units of :data:`STATES`].
        """
        return np.array(self.x0_fn(self.p_default if p is None else p)).ravel()

    def index(self, name: str) -> int:
        """Index of a state name.

        Parameters
        ----------
        name : str
            A name of :data:`STATES`.

        Returns
        -------
        int
            Its index in the state vector.
        """
        return self.state_names.index(name)

    def out_index(self, name: str) -> int:
        """Index of an output name.

        Parameters
        ----------
        name : str
            A name of :data:`OUTPUTS`.

        Returns
        -------
        int
            Its index in the output vector.
        """
        return self.output_names.index(name)


def wind_vector(cfg, h, P, gusts: bool = False):
    """Wind the air moves with at height ``h`` AGL [m]: the file's constant or profile plus the
    ``wind_u``/``wind_v`` parameters (``P``: name -> value), east/north/up [m/s]; with the
    structural errors of :mod:`apogee_ctl.model.turbulence` when their parameters are non-zero: the
    constant part (the file's constant wind and the added one, given at 10 m) sheared with
    height, and (with ``gusts``) Dryden gusts scaled to the flight's own wind at 20 ft.

    Parameters
    ----------
    cfg : RocketConfig
        The rocket file.
    h : float or casadi.SX/MX
        Height above the site [m].
    P : dict
        Parameter name -> value (``wind_u``, ``wind_v`` [m/s] and the structural-error parameters of
        :mod:`apogee_ctl.model.turbulence`).
    gusts : bool
        Add the Dryden gusts.

    Returns
    -------
    casadi.SX/MX
        Wind east/north/up [m/s].
    """
    from . import turbulence as tu

    def mean(hh):
        added = ca.vertcat(P["wind_u"], P["wind_v"], 0)
        if cfg.wind.profile is not None:      # a measured profile carries its own shear
            tab = cfg.wind.profile
            prof = ca.vertcat(aero.interp_clamped(hh, tab.column("altitude_m"), tab.column("u_mps")),
                              aero.interp_clamped(hh, tab.column("altitude_m"), tab.column("v_mps")), 0)
            return prof + added * tu.shear_factor(hh, P["wind_shear_exp"])
        return (added + ca.vertcat(cfg.wind.u_mps, cfg.wind.v_mps, 0)) * tu.shear_factor(hh, P["wind_shear_exp"])

    if not gusts:
        return mean(h)
    w20 = mean(tu.W20_HEIGHT_M)
    w20 = ca.sqrt(w20[0] ** 2 + w20[1] ** 2 + EPS_SPEED**2)
    return mean(h) + tu.gust(h, w20, P["turbulence"], P["turbulence_seed"])


def hat_basis(x, knots):
    """Hat functions of ``x`` on ``knots``: 1 at its knot, linear to 0 at the neighbours, the
    first and the last held at 1 beyond the ends (a partition of unity).

    Parameters
    ----------
    x : float or casadi.SX/MX
        The correction's variable [its unit: Mach, s, rad].
    knots : sequence of float
        Strictly increasing knots [the same unit].

    Returns
    -------
    list
        One expression per knot [-].
    """
    out = []
    for i, m in enumerate(knots):
        lo = knots[i - 1] if i > 0 else None
        hi = knots[i + 1] if i + 1 < len(knots) else None
        up = 1 if lo is None else ca.fmin(ca.fmax((x - lo) / (m - lo), 0), 1)
        down = 1 if hi is None else ca.fmin(ca.fmax((hi - x) / (hi - m), 0), 1)
        out.append(ca.fmin(up, down))
    return out


def correction_factor(x, knots, weights, table=None, column=None):
    """A non-parametric correction factor: ``(1 + sum_i w_i hat_i(x))`` (:func:`hat_basis`, the
    weights identification fits) times the rocket file's table (a CasADi linear interpolant of its
    ``factor`` against ``column``, held at its ends); 1 by default.

    Parameters
    ----------
    x : float or casadi.SX/MX
        The correction's variable [the unit of ``knots`` and of the table's ``column``].
    knots : sequence of float
        Knots of the hat functions [the unit of ``x``].
    weights : sequence
        Their weights [-] (model parameters).
    table : Table, optional
        The file's ``[effects]`` table, rows ``[column, factor]``.
    column : str, optional
        Name of the table's variable column.

    Returns
    -------
    casadi.SX/MX or float
        The factor [-].
    """
    out = 1
    for w, h in zip(weights, hat_basis(x, knots)):
        out = out + w * h
    if table is not None:
        xt, ft = table.column(column), table.column("factor")
        out = out * aero.interp_clamped(x, xt, ft)
    return out


def correction_knots(cfg, motor, name: str) -> tuple:
    """Knots of the correction ``name`` (``drag``, ``thrust``, ``brake``) in its variable's unit:
    Mach [-], the motor's clock [s], the brake angle [rad].

    Parameters
    ----------
    cfg : RocketConfig
        The rocket file.
    motor : Motor
        Its motor (the burn time sets the thrust knots).
    name : str
        ``drag``, ``thrust`` or ``brake``.

    Returns
    -------
    tuple of float
        The knots [-, s or rad].
    """
    if name == "drag":
        return tuple(DRAG_CORR_MACH)
    if name == "thrust":
        return tuple(f * motor.burn_time_s for f in THRUST_CORR_BURN)
    if name == "brake":
        top = math.radians(cfg.air_brakes.max_angle_deg) if cfg.air_brakes is not None else 1.0
        return tuple(f * top for f in BRAKE_CORR_DEPLOY)
    raise KeyError(f"no correction {name!r} (drag, thrust, brake)")


#: the corrections beyond the library: name -> (the file's [effects] table, its variable column)
CORRECTION_TABLES = {"drag": ("drag_correction", "mach"), "thrust": ("thrust_correction", "time_s"),
                     "brake": ("brake_correction", "angle_deg")}


def correction(cfg, motor, name, x, P):
    """The model's correction ``name`` at ``x`` (:func:`correction_factor` on
    :func:`correction_knots`, the drag's at the parameters ``P[f"drag_knot_i"]``, weights
    ``P[f"{name}_corr_i"]``, and the file's table; the brake table's angle is in degrees).

    Parameters
    ----------
    cfg : RocketConfig
        The rocket file.
    motor : Motor
        Its motor.
    name : str
        ``drag`` (x: Mach [-]), ``thrust`` (x: the motor's clock [s]) or ``brake`` (x: angle [rad]).
    x : float or casadi.SX/MX
        The variable [Mach: -, clock: s, angle: rad].
    P : dict
        Parameter name -> value.

    Returns
    -------
    casadi.SX/MX or float
        The factor [-].
    """
    knots = correction_knots(cfg, motor, name)
    if name == "drag":   # the drag's knots are parameters: identification may lay them out otherwise
        knots = [P[f"drag_knot_{i}"] for i in range(len(knots))]
    key, col = CORRECTION_TABLES[name]
    tab = getattr(getattr(cfg, "effects", None), key, None)
    w = [P[f"{name}_corr_{i}"] for i in range(len(knots))]
    f = correction_factor(x, knots, w)
    if tab is not None:
        f = f * correction_factor(x * (180 / math.pi) if name == "brake" else x, (), (), tab, col)
    return f


def _equations(cfg, geo, motor, atm, t, x, u, p, gusts=False):
    P = {s.name: p[i] for i, s in enumerate(PARAMS)}
    pos, vel, quat, w = x[0:3], x[3:6], x[6:10], x[10:13]
    brake, ail = u[0], u[1]
    h = pos[2]
    d = geo.diameter

    # environment
    air = day_air(atm, h, P["air_temp_delta"], CEILING_AGL_M)
    rho, a_snd, mu, g = air.density, air.speed_of_sound, air.viscosity, air.gravity
    wind = wind_vector(cfg, h, P, gusts)

    # the motor's clock: the thrust curve stretched in time at the same impulse
    stretch = P["burn_time_scale"] * ca.exp(-BURN_RATE_TEMP_SENSITIVITY * P["motor_temp_delta"])
    t_m = t / stretch
    # and warped at the same impulse and burn time (a front- or back-loaded grain): the burn fraction
    # u -> u + a u (1 - u), the thrust curve and the propellant read on the warped clock t_w, whose rate
    # dt_w/dt_m = 1 + a (1 - 2u) multiplies the thrust and the mass flow
    u_b = ca.fmin(ca.fmax(t_m / motor.burn_time_s, 0), 1)
    t_w = t_m + P["thrust_warp"] * motor.burn_time_s * u_b * (1 - u_b)
    warp_rate = 1 + P["thrust_warp"] * (1 - 2 * u_b)

    # mass
    mp = mass_properties(cfg, motor, t_w, P["dry_mass_scale"], (P["ballast_mass"], P["ballast_position"]))
    mass, xcm = mp.mass, mp.xcm

    # air-relative velocity in the body frame, angle of attack at the centre of mass first
    R = quat_to_dcm(quat)
    vb = R.T @ (vel - wind)

    def flow(v):
        vp = ca.sqrt(v[1] ** 2 + v[2] ** 2 + EPS_SPEED**2)
        sp = ca.sqrt(v[0] ** 2 + vp**2)
        return ca.atan2(vp, v[0]), vp / sp, sp

    alpha0, sin0, speed0 = flow(vb)
    mach = speed0 / a_snd
    K = cfg.aero.body_lift_k
    xcp0 = aero.center_of_pressure(geo, alpha0, sin0, mach, K) * P["xcp_scale"]
    # eqs. 56-58: velocity of the centre of pressure
    v_cp = vb + ca.cross(w, ca.vertcat(xcm - xcp0, 0, 0))
    alpha, sin_a, speed = flow(v_cp)
    qdyn = 0.5 * rho * speed0**2
    nu = mu / rho
    re_body = speed0 * geo.length / nu
    re_fin = speed0 * geo.fin_mean_chord / nu

    # normal force (eqs. 4-14, 62, 65) from the parts, at the centre of pressure (eq. 15)
    parts = aero.normal_force_parts(geo, alpha, sin_a, mach, K)
    if cfg.air_brakes is not None:            # the fins (the last part) in the plates' wake
        wake = 1 - P["brake_fin_loss"] * brake / math.radians(cfg.air_brakes.max_angle_deg)
        parts = parts[:-1] + [(parts[-1][0], parts[-1][1] * wake)]
    gsum = sum(gi for _, gi in parts) * P["cn_scale"]
    xcp = sum(xi * gi for xi, gi in parts) / sum(gi for _, gi in parts) * P["xcp_scale"]
    cn = gsum * sin_a
    fn_b = -0.5 * rho * speed * geo.aref * gsum * ca.vertcat(0, v_cp[1], v_cp[2])
    tau = ca.cross(ca.vertcat(xcm - xcp, 0, 0), fn_b)                                     # eq. 67

    # axial force (eqs. 25-38, 63-64)
    burning = t_m < motor.burn_time_s
    tabs = (cfg.aero.drag_table_power_off, cfg.aero.drag_table_power_on)
    if tabs[0] is not None or tabs[1] is not None:
        off = aero.drag_table_lookup(tabs[0] or tabs[1], mach)
        on = aero.drag_table_lookup(tabs[1] or tabs[0], mach)
        cd0 = ca.if_else(burning, on, off)
        comp = 1.0
    elif cfg.aero.drag_buildup == "seed":
        cd0 = aero.drag_zero_alpha(geo, re_body, re_fin)
        comp = aero.beta(mach)
    else:
        cd0 = sum(drag_parts(cfg, geo, motor, re_body, re_fin, mach, burning).values())
        comp = 1.0
    cd = cd0 + aero.drag_alpha(geo, alpha)
    ca_body = aero.axial_from_total(cd, cn, alpha) / comp * P["drag_scale"] * (1 + P["drag_mach_k"] * mach**2) \
        * drag_shape(mach, [P[f"drag_shape_{k}"] for k in range(4)]) * correction(cfg, motor, "drag", mach, P)

    # ailerons and fin cant (eqs. 46-48), roll damping (eqs. 22-24, 69-70)
    eta_eq = math.radians(cfg.fins.cant_deg) + P["fin_cant"]
    if cfg.ailerons is not None:
        al = cfg.ailerons
        eff = aero.aileron_effectiveness(al.chord_ratio) * al.effectiveness_factor * P["aileron_eff_scale"]
        ail_eq = eff * ail * al.span_m / cfg.fins.span_m
        eta_eq = eta_eq + ail_eq
        cl_ail = aero.aileron_lift(geo, mach, ail_eq)
        ca_body = ca_body + geo.fin_count * aero.aileron_induced_drag(cl_ail, ail_eq)
    roll_moment = qdyn * geo.aref * geo.fin_count * aero.aileron_lift(geo, mach, eta_eq) * aero.fin_roll_moment_arm(geo)
    tau += ca.vertcat(roll_moment - aero.roll_damping(geo, rho, speed0, mach) * w[0], 0, 0)

    fa = qdyn * geo.aref * ca_body
    f_b = ca.vertcat(-fa, 0, 0) + fn_b

    # air brakes (section 3.5.1)
    cd_brakes = 0
    if cfg.air_brakes is not None:
        ab = cfg.air_brakes
        theta_max = math.radians(ab.max_angle_deg)
        if cfg.aero.brake_drag_table is not None:
            level = brake / theta_max
            cd_tab = _brake_table(cfg.aero.brake_drag_table, level, mach) * (1 + P["brake_mach_k"] * mach**2) \
                * correction(cfg, motor, "brake", brake, P)
            if cfg.aero.brake_drag_mode == "total":   # the table is the whole rocket's drag when out
                out = ca.fmin(ca.fmax(level / TOTAL_TABLE_RAMP, 0), 1)
                cd_brakes = out * (cd_tab - ca_body) * P["brake_cd0_scale"]
            else:
                cd_brakes = cd_tab * P["brake_cd0_scale"]
            f_b += ca.vertcat(-qdyn * geo.aref * cd_brakes, 0, 0)
        else:
            cd0b = aero.brake_cd0(ab.cd0 * P["brake_cd0_scale"], P["brake_angle_k"], brake, theta_max) \
                * (1 + P["brake_mach_k"] * mach**2) * correction(cfg, motor, "brake", brake, P)
            re_x = speed0 * ab.position_m / nu
            delta = aero.boundary_layer_thickness(ab.position_m, re_x)
            area = ab.width_m * ab.height_m
            for i in range(ab.count):
                phi = math.radians(ab.azimuth_deg) + 2 * math.pi * i / ab.count
                rhat = ca.vertcat(0, math.cos(phi), math.sin(phi))
                th_i = ca.fmax(brake + ca.dot(vb, rhat) / speed0, 0)   # local flow angle on plate i
                n_law = 3 + P["brake_exponent_delta"]        # the seed's sin^3 at d = 0
                fx = -qdyn * area * aero.brake_plate_cd(cd0b, th_i, delta, ab.height_m, n_law)
                fr = -qdyn * area * aero.brake_plate_cl(cd0b, th_i, delta, ab.height_m, n_law)
                f_i = ca.vertcat(fx, 0, 0) + fr * rhat
                f_b += f_i
                tau += ca.cross(ca.vertcat(xcm - ab.position_m, geo.radius * math.cos(phi), geo.radius * math.sin(phi)), f_i)
                cd_brakes = cd_brakes - fx / (qdyn * geo.aref + 1e-12)

    # thrust with optional misalignment, at the nozzle (eq. 60)
    thrust = motor.thrust(t_w) * warp_rate / stretch * P["thrust_scale"] * (1 + P["thrust_tilt"] * (t_m / motor.burn_time_s - 0.5)) \
        * correction(cfg, motor, "thrust", t_m, P)
    eps, az = P["thrust_misalign"], P["thrust_misalign_azimuth"]
    ft_b = thrust * ca.vertcat(ca.cos(eps), ca.sin(eps) * ca.cos(az), ca.sin(eps) * ca.sin(az))
    x_noz = cfg.motor.nozzle_position_m
    tau += ca.cross(ca.vertcat(xcm - x_noz, 0, 0), ft_b)
    f_b += ft_b

    # pitch damping (eqs. 20-21, 68), its part about x_cp removed (see the module docstring)
    c_damp = pitch_damping(cfg, geo, motor, t_w, rho, speed0, mach, xcp, xcm, P["cn_scale"], stretch / warp_rate)
    tau -= c_damp * ca.vertcat(0, w[1], w[2])

    # translational and rotational motion
    gvec = ca.vertcat(0, 0, -g)
    acc_free = R @ f_b / mass + gvec
    elev, head = site_rail_angles(cfg, P["rail_angle_delta"], P["heading_delta"])
    e_rail = rail_direction(elev, head)
    travel = ca.dot(pos, e_rail)
    on_rail = travel < cfg.site.rail_length_m
    a_along = ca.dot(acc_free, e_rail)
    a_along = ca.if_else(ca.dot(vel, e_rail) > 0, a_along, ca.fmax(a_along, 0))   # the pad holds it
    acc = ca.if_else(on_rail, a_along * e_rail, acc_free)
    inertia = ca.vertcat(mp.ixx, mp.iyy, mp.iyy)
    wdot = rigid_body_rates(w, tau, inertia)
    wdot = ca.if_else(on_rail, ca.DM.zeros(3), wdot)
    xdot = ca.vertcat(vel, acc, quat_rate(quat, w), wdot)

    # outputs, from the same expressions
    parts_nbl = aero.normal_force_parts(geo, alpha, sin_a, mach, 0.0)
    xcp_nbl = sum(xi * gi for xi, gi in parts_nbl) / sum(gi for _, gi in parts_nbl) * P["xcp_scale"]
    accel_axial = ca.dot(R[:, 0], acc - gvec)
    y = ca.vertcat(h, speed0, mach, re_body, qdyn, alpha, ca_body, cd_brakes, gsum * sin_a / alpha, xcp, xcm,
                   (xcp - xcm) / d, (xcp_nbl - xcm) / d, brake, thrust, mass, accel_axial, travel,
                   c_damp, roll_moment, fa + qdyn * geo.aref * cd_brakes)
    x0 = ca.vertcat(0, 0, 0, 0, 0, 0, launch_quaternion(elev, head), 0, 0, 0)
    return xdot, y, x0


def drag_shape(mach, coeffs):
    """The drag curve's shape error: ``1 + sum_k c_k B_k(x)``, ``B_k`` the cubic Bernstein
    polynomials of ``x = M / DRAG_SHAPE_MACH`` (held at 1 beyond): smooth in Mach, each
    coefficient acting most near its own Mach (``c_3`` at the top of the range) [-]."""
    x = ca.fmin(ca.fmax(mach / DRAG_SHAPE_MACH, 0.0), 1.0)
    basis = ((1 - x) ** 3, 3 * x * (1 - x) ** 2, 3 * x**2 * (1 - x), x**3)
    return 1 + sum(c * b for c, b in zip(coeffs, basis))


def pitch_damping(cfg, geo, motor, t, rho, speed, mach, x_ref, xcm, cn_scale=1.0, stretch=1.0):
    """Pitch-damping coefficient [N m s]: the aerodynamic part about ``x_ref`` (eq. 20, scaled by
    the ``cn_scale`` parameter) plus the jet damping about the centre of mass (eq. 21).

    Parameters
    ----------
    cfg, geo, motor : RocketConfig, Geometry, Motor
    t : float or symbol
        Time since ignition [s] (mass flow).
    rho, speed, mach : float or symbol
        Air density [kg/m^3], airspeed [m/s], Mach number [-].
    x_ref : float or symbol
        Reference of the aerodynamic sum from the tip [m]: the centre of pressure in the 6-DoF
        model (its part about x_cp is produced by the velocity there), the centre of mass in the
        closed-form pitch mode.
    xcm : float or symbol
        Centre of mass from the tip [m].
    cn_scale : float or symbol
        The normal-force multiplier [-].
    stretch : float or symbol
        The motor's time stretch (``t`` is then the motor's clock): the mass flow is divided by it [-].

    Returns
    -------
    float or symbol
        The coefficient multiplying the pitch rate [N m s].
    """
    x_noz = cfg.motor.nozzle_position_m
    x_prop = x_noz - motor.grain.center_from_nozzle_m
    c_aero = aero.pitch_damping_aero(geo, rho, speed, mach, x_ref) * cn_scale
    c_thr = aero.pitch_damping_thrust(motor.mass_flow(t) / stretch, x_noz - xcm, x_prop - xcm)
    return c_aero + c_thr


def drag_parts(cfg, geo, motor, re_body, re_fin, mach, burning) -> dict:
    """The component build-up's zero-angle C_D parts (:func:`apogee_ctl.model.aero.drag_components`)
    for ``cfg``: the base less the motor's cross-section while ``burning``.

    Parameters
    ----------
    cfg : RocketConfig
        The rocket file.
    geo : Geometry
        The rocket's geometry.
    motor : Motor
        The motor.
    re_body : float or casadi.SX/MX
        Reynolds number on the body length [-].
    re_fin : float or casadi.SX/MX
        Reynolds number on the fin mean chord [-].
    mach : float or casadi.SX/MX
        Mach number [-].
    burning : float or casadi.SX/MX
        True (1) while the motor burns [-].

    Returns
    -------
    dict
        Part name -> zero-angle C_D on the reference area [-].
    """
    a_motor = min(math.pi * motor.eng.diameter_m**2 / 4, geo.base_area)
    base_area = if_else(burning, geo.base_area - a_motor, geo.base_area)
    return aero.drag_components(geo, re_body, re_fin, mach, base_area,
                                cfg.aero.surface_roughness_m, cfg.aero.fin_profile)


def static_stability(cfg, geo, motor, t, alpha, mach, p):
    """Static margin [cal] with and without body lift, C_N_alpha [1/rad] and x_cp [m] at a
    given angle of attack (> 0, e.g. 1e-6 for the small-angle value) and Mach: the same
    expressions as the 6-DoF model, for the summary and the stability analysis.

    Parameters
    ----------
    cfg : RocketConfig
        The rocket file.
    geo : Geometry
        The rocket's geometry.
    motor : Motor
        The motor.
    t : float or casadi.SX/MX
        Time since ignition [s].
    alpha : float or casadi.SX/MX
        Angle of attack [rad], > 0.
    mach : float or casadi.SX/MX
        Mach number [-].
    p : array_like or casadi.SX/MX
        Model parameters [SI units of :data:`PARAMS`].

    Returns
    -------
    tuple
        ``(margin_cal, margin_no_body_lift_cal, cn_alpha, x_cp)``: static margins [cal], C_N_alpha
        [1/rad], centre of pressure from the tip [m].
    """
    P = {s.name: p[i] for i, s in enumerate(PARAMS)}
    xcm = mass_properties(cfg, motor, t, P["dry_mass_scale"], (P["ballast_mass"], P["ballast_position"])).xcm
    sin_a = ca.sin(alpha)
    out = []
    for k in (cfg.aero.body_lift_k, 0.0):
        parts = aero.normal_force_parts(geo, alpha, sin_a, mach, k)
        xcp = sum(xi * gi for xi, gi in parts) / sum(gi for _, gi in parts) * P["xcp_scale"]
        out.append((xcp - xcm) / geo.diameter)
    parts = aero.normal_force_parts(geo, alpha, sin_a, mach, cfg.aero.body_lift_k)
    cna = sum(gi for _, gi in parts) * P["cn_scale"] * sin_a / alpha
    xcp = sum(xi * gi for xi, gi in parts) / sum(gi for _, gi in parts) * P["xcp_scale"]
    return out[0], out[1], cna, xcp


TOTAL_TABLE_RAMP = 0.01
"""With ``brake_drag_mode = "total"`` the table replaces the body's drag as soon as the brakes
leave the closed position; the switch is a ramp over the first 1 % of deployment [-] (RocketPy
switches at any level > 0), which keeps the model differentiable for the brake NLP."""


def _brake_table(table, level, mach):
    """Bilinear lookup of a (deployment level, Mach) -> Cd table, held at its edges."""
    lv = sorted(set(table.column("deployment_level")))
    rows = {}
    for dl, m, c in table.rows:
        rows.setdefault(dl, []).append((m, c))
    levelc = ca.fmin(ca.fmax(level, lv[0]), lv[-1])
    out = 0
    for i, lvl in enumerate(lv):
        ms, cs = zip(*sorted(rows[lvl]))
        hat = np.zeros(len(lv))
        hat[i] = 1.0
        weight = aero.interp_clamped(levelc, lv, hat) if len(lv) > 1 else 1.0
        out += weight * aero.interp_clamped(mach, ms, cs)
    return out
