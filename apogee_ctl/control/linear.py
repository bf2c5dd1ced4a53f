"""Linearised pitch plane and roll axis of the one flight model, with exact CasADi Jacobians.

The 13-state model (position, velocity, quaternion, body rates) is written in perturbation
coordinates about an operating point ``x*`` (a sample of a simulated flight, or a state built
from a speed, altitude and time):

    delta = (dv_b [3], dtheta [3], dw [3])

- ``dv_b``: change of the air-relative velocity in body axes, ``R(q)^T (v - w*) - v_b*`` [m/s];
- ``dtheta``: small body-frame rotation from the operating attitude, ``q = q* (x) (1, dtheta/2)``
  (normalised) [rad]; three numbers, so the quaternion's redundant norm direction never enters
  and adds no spurious pole (CASADI-NOTES);
- ``dw``: change of the body rates [rad/s].

The map ``g: delta -> x`` and its inverse ``h: x -> delta`` are CasADi expressions; the reduced
dynamics is ``delta_dot = dh/dx(g(delta)) f(t, g(delta), u, p)`` and ``A = d delta_dot / d delta``
at ``delta = 0`` (``ca.jacobian``, no finite differences). The position is frozen (altitude
enters the air data only, slowly). The operating point need not be an equilibrium (a rocket
decelerates and turns): the matrices describe small deviations from the nominal motion.

From the 9-state model:
- pitch plane (short-period): states angle of attack ``alpha = dv_bz / u_b*`` [rad] and pitch
  rate ``q`` [rad/s]; input ``gust_angle`` [rad], a cross-wind along body -z of ``u_b* gust_angle``
  (it changes the air-relative velocity at fixed inertial velocity: the "cross-velocity
  perturbation"); outputs the air-relative ``alpha`` (state + gust) and ``q``. The model's
  ailerons deflect collectively (a pure roll moment), so there is no aileron pitch input.
- roll axis: states roll angle ``phi`` [rad] and roll rate ``p`` [rad/s]; inputs ``aileron`` [rad]
  (``u[1]``) and the disturbance ``fin_cant`` [rad] (model parameter).
"""
from __future__ import annotations

import math
from dataclasses import dataclass

import casadi as ca
import control as ct
import numpy as np
from scipy.optimize import least_squares

from apogee_ctl.numerics.compiled import PerModel
from apogee_ctl.model.dynamics import FlightModel, launch_quaternion, mass_properties, pitch_damping, quat_mul, quat_to_dcm
from apogee_ctl.errors import ModelError, SolverError
from apogee_ctl.model.simulate import stepper

__all__ = ["MIN_AIRSPEED_MPS", "REDUCED_STATES", "PITCH_STATES", "ROLL_STATES", "wind_at", "OperatingPoint",
           "Linearisation", "linearise", "ClosedFormPitch", "closed_form_pitch", "kick_response",
           "fit_damped_sinusoid", "fit_pitch_mode", "StabilityPoint", "stability_at", "stability_along",
           "default_instants"]

MIN_AIRSPEED_MPS = 1.0  #: below this the aerodynamic model is singular: linearisation refused [m/s]
REDUCED_STATES = ("du_b", "dv_b", "dw_b", "dtheta_x", "dtheta_y", "dtheta_z", "dp", "dq", "dr")
PITCH_STATES = ("alpha", "q")
ROLL_STATES = ("phi", "p")
_I_W, _I_THX, _I_P, _I_Q = 2, 3, 6, 7


def wind_at(model: FlightModel, height_agl_m: float, p) -> np.ndarray:
    """The wind the model flies in at a height [m] for parameters ``p``: east, north, up [m/s]
    (the model's own ``wind`` function)."""
    return np.array(model.wind(height_agl_m, p)).ravel()


@dataclass(frozen=True)
class OperatingPoint:
    """Where to linearise: time since ignition [s], full state (13), input (2), parameters (:data:`~apogee_ctl.model.dynamics.PARAMS`)."""

    t_s: float
    x: np.ndarray
    u: np.ndarray
    p: np.ndarray

    @classmethod
    def from_flight(cls, result, t_s: float) -> "OperatingPoint":
        """The state of a :class:`~apogee_ctl.model.simulate.FlightResult` at ``t_s`` [s] (linear
        between samples, quaternion renormalised)."""
        t = result.t
        if not (t[0] <= t_s <= t[-1]):
            raise ModelError("operating point", "t_s", f"{t_s} s outside the flight [{t[0]:.3f}, {t[-1]:.3f}] s")
        x = np.array([np.interp(t_s, t, result.x[:, i]) for i in range(result.x.shape[1])])
        x[6:10] /= np.linalg.norm(x[6:10])
        j = min(int(np.searchsorted(t, t_s)), len(result.u) - 1)
        return cls(float(t_s), x, np.array(result.u[j], dtype=float), np.asarray(result.p, dtype=float))

    @classmethod
    def from_conditions(cls, model: FlightModel, speed_mps: float, altitude_agl_m: float, t_s: float,
                        elevation_deg: float | None = None, p=None) -> "OperatingPoint":
        """Straight flight at ``speed_mps`` (air-relative, along the body axis) and
        ``altitude_agl_m`` [m], ``t_s`` [s] after ignition (mass, thrust), climbing at
        ``elevation_deg`` (default: the rail's) along the launch heading, zero rates."""
        p = model.p_default if p is None else np.asarray(p, dtype=float)
        names = model.param_names
        elev = math.radians(model.cfg.site.rail_angle_deg if elevation_deg is None else elevation_deg) \
            + (p[names.index("rail_angle_delta")] if elevation_deg is None else 0.0)
        head = math.radians(model.cfg.site.heading_deg) + p[names.index("heading_delta")]
        q = np.array(ca.DM(launch_quaternion(elev, head))).ravel()
        R = np.array(ca.DM(quat_to_dcm(ca.DM(q))))
        # the centre of mass sits up the rail line (so the rail travel is altitude / sin(elev))
        e = R[:, 0]
        pos = e * altitude_agl_m / max(e[2], 1e-6)
        vel = R[:, 0] * speed_mps + wind_at(model, altitude_agl_m, p)
        x = np.concatenate([pos, vel, q, np.zeros(3)])
        return cls(float(t_s), x, np.zeros(model.nu), p)


def _jacobian_function(model: FlightModel) -> ca.Function:
    """``J(t, x*, u, p, wind*) -> (A9, B9 [9x2], P9 [9x16], G9 [9x3], v_b*)`` (built once per model)."""
    return _JACOBIANS.get(model, "linear_jacobians", lambda: _build_jacobian_function(model))


_JACOBIANS = PerModel("linear.jacobians")


def _build_jacobian_function(model: FlightModel) -> ca.Function:
    t, xs, u, p = ca.SX.sym("t"), ca.SX.sym("xs", 13), ca.SX.sym("u", 2), ca.SX.sym("p", model.np_)
    wind = ca.SX.sym("wind", 3)
    d, gust = ca.SX.sym("d", 9), ca.SX.sym("gust_b", 3)    # gust_b: added air-relative body velocity
    qs = xs[6:10]
    Rs = quat_to_dcm(qs)
    vbs = Rs.T @ (xs[3:6] - wind)
    # g: delta -> x
    dq = ca.vertcat(1, d[3:6] / 2)
    q = quat_mul(qs, dq / ca.norm_2(dq))
    R = quat_to_dcm(q)
    x = ca.vertcat(xs[0:3], R @ (vbs + d[0:3]) + wind, q, xs[10:13] + d[6:9])
    # the gust moves the air, not the rocket: f sees vel - wind only (position rates, which
    # h ignores, are the one place vel enters alone)
    x_air = ca.vertcat(x[0:3], x[3:6] - R @ gust, x[6:13])
    xdot = model.f(t, x_air, u, p)
    # h: x -> delta, and its Jacobian along g(delta)
    X = ca.SX.sym("X", 13)
    qe = quat_mul(ca.vertcat(qs[0], -qs[1:4]), X[6:10])
    h = ca.vertcat(quat_to_dcm(X[6:10]).T @ (X[3:6] - wind) - vbs, 2 * qe[1:4], X[10:13] - xs[10:13])
    Jh = ca.substitute(ca.jacobian(h, X), X, x)
    ddot = Jh @ xdot
    jac = [ca.jacobian(ddot, v) for v in (d, u, p, gust)]
    outs = [ca.substitute(J, ca.vertcat(d, gust), ca.DM.zeros(12)) for J in jac]
    fn = ca.Function("linear_jacobians", [t, xs, u, p, wind], outs + [vbs],
                     ["t", "x", "u", "p", "wind"], ["A", "B", "P", "G", "vb"])
    return fn


@dataclass(frozen=True)
class Linearisation:
    """The linear models at one operating point.

    Attributes
    ----------
    op : OperatingPoint
    full : control.StateSpace
        9 states :data:`REDUCED_STATES`, inputs brake_angle, aileron [rad].
    pitch : control.StateSpace
        States ``alpha`` [rad], ``q`` [rad/s]; input ``gust_angle`` [rad]; outputs ``alpha``, ``q``.
    roll : control.StateSpace
        States ``phi`` [rad], ``p`` [rad/s]; inputs ``aileron``, ``fin_cant`` [rad]; outputs ``phi``, ``p``.
    speed_mps, dynamic_pressure_Pa, mach : float
        Air data at the point.
    """

    op: OperatingPoint
    full: object
    pitch: object
    roll: object
    speed_mps: float
    dynamic_pressure_Pa: float
    mach: float

    def pitch_mode(self) -> tuple[float, float]:
        """Natural frequency [rad/s] and damping ratio [-] of the pitch (short-period) mode,
        from ``control.damp`` of :attr:`pitch` (the pair with the largest imaginary part; an
        overdamped pair gives sqrt(det A), -trace A / (2 sqrt(det A)))."""
        wn, zeta, poles = ct.damp(self.pitch, doprint=False)
        k = int(np.argmax(np.abs(np.imag(poles))))
        if abs(np.imag(poles[k])) > 0:
            return float(wn[k]), float(zeta[k])
        A = self.pitch.A
        w = math.sqrt(max(np.linalg.det(A), 0.0))
        return w, float(-np.trace(A) / (2 * w)) if w > 0 else float("nan")


def linearise(model: FlightModel, op: OperatingPoint) -> Linearisation:
    """Linearise ``model.f`` at ``op``: the 9-state, pitch and roll state-space models.

    Raises
    ------
    ModelError
        At zero airspeed (the pad: the aerodynamics are singular) or while on the rail
        (the rail lock holds the rotation).
    SolverError
        If a Jacobian is not finite.
    """
    y = np.array(model.y(op.t_s, op.x, op.u, op.p)).ravel()
    out = {n: y[i] for i, n in enumerate(model.output_names)}
    where = f"t = {op.t_s:.3f} s"
    src = model.cfg.source
    if not out["speed"] >= MIN_AIRSPEED_MPS:
        raise ModelError(src, where, f"airspeed {out['speed']:.3g} m/s: the aerodynamic model is singular "
                         f"below {MIN_AIRSPEED_MPS} m/s (e.g. on the pad); linearise past the rail")
    if out["rail_travel"] < model.rail_length:
        raise ModelError(src, where, f"rail travel {out['rail_travel']:.3f} m < rail length {model.rail_length} m: "
                         "the rail lock holds the rotation; linearise past the rail")
    wind = wind_at(model, op.x[2], op.p)
    A, B, P, G, vb = (np.array(v) for v in _jacobian_function(model)(op.t_s, op.x, op.u, op.p, wind))
    if not all(np.all(np.isfinite(m)) for m in (A, B, P, G)):
        raise SolverError(f"non-finite Jacobian of the flight model at {where} (rocket {model.cfg.name})")
    ub = float(vb[0, 0])
    full = ct.ss(A, B, np.eye(9), np.zeros((9, 2)), states=list(REDUCED_STATES),
                 inputs=["brake_angle", "aileron"], outputs=list(REDUCED_STATES))
    iw, iq = _I_W, _I_Q
    Ap = np.array([[A[iw, iw], A[iw, iq] / ub], [A[iq, iw] * ub, A[iq, iq]]])
    # G: response to wind in body axes; a gust angle a_g is a wind of -ub a_g along body z
    Bp = -np.array([[G[iw, 2]], [G[iq, 2] * ub]])
    pitch = ct.ss(Ap, Bp, np.eye(2), np.array([[1.0], [0.0]]), states=list(PITCH_STATES),
                  inputs=["gust_angle"], outputs=list(PITCH_STATES))
    ir = [_I_THX, _I_P]
    Ar = A[np.ix_(ir, ir)]
    Br = np.column_stack([B[ir, 1], P[ir, model.param_names.index("fin_cant")]])
    roll = ct.ss(Ar, Br, np.eye(2), np.zeros((2, 2)), states=list(ROLL_STATES),
                 inputs=["aileron", "fin_cant"], outputs=list(ROLL_STATES))
    return Linearisation(op, full, pitch, roll, float(out["speed"]), float(out["dynamic_pressure"]),
                         float(out["mach"]))


@dataclass(frozen=True)
class ClosedFormPitch:
    """The seed's closed-form pitch mode (Mandell): corrective moment coefficient
    ``C1 = q A_ref C_Na (x_cp - x_cm)`` [N m/rad], total damping ``C2`` = eq. 20 about x_cm +
    eq. 21 [N m s], ``wn = sqrt(C1/I_yy)`` [rad/s], ``zeta = C2 / (2 sqrt(C1 I_yy))`` [-].

    ``zeta_plunge`` adds the textbook short-period plunge term that Mandell's form leaves out
    (the normal force also turns the flight path, which damps alpha):
    ``2 zeta wn = C2/I_yy + q A_ref C_Na / (m V)`` [-]."""

    c1_Nm_per_rad: float
    c2_Nms: float
    iyy_kg_m2: float
    wn_rad_s: float
    zeta: float
    zeta_plunge: float = float("nan")


def closed_form_pitch(model: FlightModel, op: OperatingPoint) -> ClosedFormPitch:
    """Eqs. 20-21 with the corrective moment at ``op`` (small-angle C_Na and x_cp from
    ``model.stability``; air data and x_cm from ``model.y``)."""
    y = np.array(model.y(op.t_s, op.x, op.u, op.p)).ravel()
    out = {n: y[i] for i, n in enumerate(model.output_names)}
    V, qdyn, mach, xcm = out["speed"], out["dynamic_pressure"], out["mach"], out["xcm"]
    if not V >= MIN_AIRSPEED_MPS:
        raise ModelError(model.cfg.source, f"t = {op.t_s:.3f} s", f"airspeed {V:.3g} m/s: no closed-form pitch mode")
    P = dict(zip(model.param_names, op.p))
    _, _, cna, xcp = (float(v) for v in model.stability(op.t_s, 1e-4, mach, op.p))
    geo, motor = model.geo, model.motor
    rho = 2 * qdyn / V**2
    iyy = float(mass_properties(model.cfg, motor, op.t_s, P["dry_mass_scale"], (P["ballast_mass"], P["ballast_position"])).iyy)
    c1 = qdyn * geo.aref * cna * (xcp - xcm)
    c2 = float(pitch_damping(model.cfg, geo, motor, op.t_s, rho, V, mach, xcm, xcm, P["cn_scale"]))
    if c1 <= 0:
        return ClosedFormPitch(c1, c2, iyy, float("nan"), float("nan"))
    wn = math.sqrt(c1 / iyy)
    plunge = qdyn * geo.aref * cna * P["cn_scale"] / (out["mass"] * V)
    return ClosedFormPitch(c1, c2, iyy, wn, c2 / (2 * math.sqrt(c1 * iyy)), (c2 / iyy + plunge) / (2 * wn))


# ------------------------------------------------------------------------------ nonlinear check
def kick_response(model: FlightModel, result, t_s: float, dq_rad_s: float = 0.02, duration_s: float = 1.0,
                  dt: float = 0.01) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """Pitch response of the nonlinear 6-DoF model to a pitch-rate kick at an instant of a flight.

    The flight's state at ``t_s`` [s] is flown on for ``duration_s`` [s] twice with the model's
    RK4 (:func:`~apogee_ctl.model.simulate.stepper`), once with the body pitch rate raised by
    ``dq_rad_s`` [rad/s]; the difference removes the nominal gravity turn. The window must lie
    in the boost or in the coast (the step size differs).

    Returns
    -------
    t, dalpha, dq : ndarray
        Time since the kick [s], difference of the angle of attack at the centre of mass
        ``atan2(v_bz, v_bx)`` of the air-relative body velocity [rad] and of the pitch rate
        [rad/s], from 0.
    """
    st = stepper(model, dt)
    tb = model.motor.burn_time_s
    coast = t_s >= tb
    if not coast and t_s + duration_s > tb:
        raise ModelError("kick_response", "t_s", f"window [{t_s}, {t_s + duration_s}] s straddles burnout at {tb:.3f} s")
    h = st.dt       # equal steps from the kick (a window inside one phase)
    n = int(round(duration_s / h))
    op = OperatingPoint.from_flight(result, t_s)
    linearise(model, op)   # the same checks: in the air, off the rail
    trow = t_s + h * np.arange(n)
    U = np.repeat(op.u[:, None], n, axis=1)
    run = st.chunk(coast, n)
    x1 = op.x.copy()
    iq = model.index("q")
    x1[iq] += dq_rad_s

    def fly(x0):
        X = np.column_stack([x0, np.array(run(x0, trow, U, op.p, h))]).T
        alpha = np.empty(len(X))
        for i, xi in enumerate(X):
            R = np.array(ca.DM(quat_to_dcm(ca.DM(xi[6:10]))))
            vb = R.T @ (xi[3:6] - wind_at(model, xi[2], op.p))
            alpha[i] = math.atan2(vb[2], vb[0])
        return alpha, X[:, iq]

    a0, q0 = fly(op.x)
    a1, q1 = fly(x1)
    return h * np.arange(n + 1), a1 - a0, q1 - q0


def fit_damped_sinusoid(t, y, wn_guess: float, zeta_guess: float) -> tuple[float, float]:
    """Least-squares fit of ``a exp(-sigma t) cos(w_d t + phi) + c0 + c1 t`` to a response;
    returns ``(sigma [1/s], w_d [rad/s])``."""

    t, y = np.asarray(t, dtype=float), np.asarray(y, dtype=float)

    def resid(v):
        a, s, wd, ph, c0, c1 = v
        return a * np.exp(-s * t) * np.cos(wd * t + ph) + c0 + c1 * t - y

    s0, wd0 = zeta_guess * wn_guess, wn_guess * math.sqrt(max(1 - zeta_guess**2, 1e-6))
    a0 = float(np.max(np.abs(y)))
    best = None
    for ph in np.linspace(-math.pi, math.pi, 4, endpoint=False):
        sol = least_squares(resid, [a0, s0, wd0, ph, 0.0, 0.0], x_scale=[a0, s0, wd0, 1.0, a0, a0])
        if sol.success and (best is None or sol.cost < best.cost):
            best = sol
    if best is None:
        raise SolverError("damped-sinusoid fit failed (least_squares did not converge)")
    return float(best.x[1]), float(abs(best.x[2]))


def fit_pitch_mode(t, dalpha, dq, wn_guess: float, zeta_guess: float) -> tuple[float, float]:
    """Natural frequency [rad/s] and damping ratio [-] fitted to a kick response.

    While the dynamic pressure changes, the amplitude of the angle scales as wn^(-1/2) and that
    of the rate as wn^(1/2) (WKB, slowly varying oscillator): the rate alone looks more damped
    than the mode, the angle less, by the same ``d ln wn / dt / 2``. The mean of the two fitted
    decay rates (and frequencies) cancels that to first order.
    """
    sa, wa = fit_damped_sinusoid(t, dalpha, wn_guess, zeta_guess)
    sq, wq = fit_damped_sinusoid(t, dq, wn_guess, zeta_guess)
    s, wd = 0.5 * (sa + sq), 0.5 * (wa + wq)
    wn = math.hypot(s, wd)
    return wn, s / wn


# ------------------------------------------------------------------------------ along a flight
@dataclass(frozen=True)
class StabilityPoint:
    """Static and dynamic pitch stability at one instant of a flight.

    Attributes
    ----------
    t_s : float
        Time since ignition [s].
    static_margin_cal, static_margin_cal_no_body_lift : float
        (x_cp - x_cm)/d at small angle and the flight's Mach [cal], with and without body lift.
    static_margin_cal_mach0 : float
        The same at Mach 0 [cal], the convention RocketPy and OpenRocket quote by default.
    wn_rad_s, zeta : float
        Pitch mode of the linear model (``control.damp`` of :attr:`Linearisation.pitch`).
    zeta_rotational : float
        The linear model's damping with the normal force's plunge term left out,
        ``-A[q, q] / (2 wn)``: the damping moment alone, as Mandell's closed form counts it.
    wn_closed_form_rad_s, zeta_closed_form, c1_Nm_per_rad, c2_Nms : float
        :func:`closed_form_pitch` (Mandell's form, the seed's eqs. 20-21).
    zeta_closed_form_plunge : float
        The closed form with the short-period plunge term (:class:`ClosedFormPitch`).
    speed_mps, mach, dynamic_pressure_Pa : float
        Air data.
    """

    t_s: float
    static_margin_cal: float
    static_margin_cal_no_body_lift: float
    wn_rad_s: float
    zeta: float
    zeta_rotational: float
    wn_closed_form_rad_s: float
    zeta_closed_form: float
    c1_Nm_per_rad: float
    c2_Nms: float
    speed_mps: float
    mach: float
    dynamic_pressure_Pa: float
    zeta_closed_form_plunge: float = float("nan")
    static_margin_cal_mach0: float = float("nan")


def stability_at(model: FlightModel, op: OperatingPoint) -> StabilityPoint:
    """:class:`StabilityPoint` at an operating point."""
    lin = linearise(model, op)
    wn, zeta = lin.pitch_mode()
    cf = closed_form_pitch(model, op)
    sm, sm_nbl = (float(v) for v in model.stability(op.t_s, 1e-4, lin.mach, op.p)[:2])
    sm0 = float(model.stability(op.t_s, 1e-4, 0.0, op.p)[0])
    return StabilityPoint(op.t_s, sm, sm_nbl, wn, zeta, float(-lin.pitch.A[1, 1] / (2 * wn)),
                          cf.wn_rad_s, cf.zeta, cf.c1_Nm_per_rad, cf.c2_Nms, lin.speed_mps, lin.mach,
                          lin.dynamic_pressure_Pa, cf.zeta_plunge, sm0)


def stability_along(model: FlightModel, result, times) -> list[StabilityPoint]:
    """:func:`stability_at` at each instant of ``times`` [s] of ``result``."""
    return [stability_at(model, OperatingPoint.from_flight(result, float(t))) for t in times]


def default_instants(result, n: int = 10) -> list[float]:
    """``n`` instants [s] from 0.1 s past the rail exit to 0.1 s before apogee."""
    return [float(t) for t in np.linspace(result.t_rail_exit_s + 0.1, result.t_apogee_s - 0.1, n)]
