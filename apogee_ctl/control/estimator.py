"""State estimation for the flight computer: an EKF on the planar coast reduction of the one model.

Coast (:class:`CoastEkf`): state ``(z, v_h, v_z, z_baro, drag_scale, brake_cd0_scale, b_acc,
tau_baro, dcp_port, baro_brake)``: height AGL [m], horizontal and vertical speed [m/s], the lagged
barometric height [m], the two drag-correction parameters of the model [-], the accelerometer bias
[m/s^2], the barometer's lag [s] (its data-sheet value as the prior: a sensor's own filter is often
longer than its data sheet says, and at 150 m/s each 0.1 s of lag is 15 m of height), the static
port's pressure error coefficient ``dCp`` [-] (the air-data calibration's position error: the
barometer reads ``dCp V^2 / (2 g)`` high; prior 0 +- ``baro_port_cp_uncertainty``) and the
barometer's height error per radian of brake [m/rad] (a port in the brakes' wake reads high by
this times the angle; prior 0 +- ``baro_brake_uncertainty_m_per_rad``: it is seen as the step in
the barometer's reading, absent from the accelerometer's, when the brakes move).

Its prediction is one RK4 step of :class:`~apogee_ctl.model.reduced.PlanarCoast` (``model.f_coast``)
with the model's axial specific force replaced by the accelerometer's (less its bias) when there
is a sample: the speeds are the integral of what the accelerometer felt, not of the model's drag.
Its measurements are the lagged baro height, the axial specific force ``model.y`` gives on the
embedded 13-state, and the flight-path angle from the attitude reference; while the barometer
gives samples, the accelerometer's row observes the drag corrections and the bias only
(:func:`accel_row`). The drag and brake corrections (and the port's
coefficient) are random walks in time and, for the corrections, in the Mach number and brake
angle the flight moves through (:func:`process_noise`): a drag curve or a plate law of another
shape than the model's is a correction that changes along the flight, and a filter that takes
the model's shape as exact reads the speed off the accelerometer through it (metres per second
wrong within a second of burnout on a transonic drag error). Both Jacobians are
``ca.jacobian`` of those expressions, never finite differences.

Boost (:class:`BoostFilter`): a linear Kalman filter on ``(z, v_z, z_baro)`` driven by the
vertical specific force (accelerometer along the attitude reference, minus gravity); it hands
its estimate to the EKF at burnout.
"""
from __future__ import annotations

import math
from dataclasses import dataclass

import casadi as ca
import numpy as np

from apogee_ctl.numerics.compiled import PerModel, compiled
from apogee_ctl.model.dynamics import FlightModel
from apogee_ctl.numerics.integrators import rk4_step
from apogee_ctl.model.reduced import CORRECTED_PARAMS, corrected_params, planar_coast

__all__ = ["STATE_NAMES", "NX", "MEAS_NAMES", "ACCEL_ROW_MASK", "EkfSettings", "accel_row", "ekf_functions", "process_noise",
           "specific_thrust_function", "specific_thrust", "RISE_SPREAD", "ignition_function", "ignition", "CoastEkf",
           "BoostFilter"]

STATE_NAMES = ("z", "v_h", "v_z", "z_baro", "drag_scale", "brake_cd0_scale", "b_acc", "tau_baro", "dcp_port", "baro_brake")
NX = len(STATE_NAMES)
G_PORT = 9.80665  #: g in the static port's height error dCp V^2 / (2 g) [m/s^2]
#: The estimated baro lag is held in this range [s]: below 0.02 s the RK4 step of 0.05 s (20 Hz)
#: is unstable on the lag's own dynamics (dt/tau < 2.78), above 1 s no barometer is that slow.
TAU_RANGE_S = (0.02, 1.0)
MEAS_NAMES = ("baro_m", "accel_axial_mps2", "flight_path_rad")
#: A motor's thrust rise departs from the nominal curve's by this fraction, 1-sigma [-] (motor to
#: motor and the rocket's mass: the dispersions' thrust scales are 2-5 %): the ignition dated on
#: the curve carries it as a time error of this times the specific force over the curve's slope.
RISE_SPREAD = 0.03


@dataclass(frozen=True)
class EkfSettings:
    """Noise levels the estimator assumes (1-sigma).

    Attributes
    ----------
    baro_sigma_m, accel_sigma_mps2, path_sigma_rad : float
        Measurement noise [m], [m/s^2], [rad].
    baro_lag_s : float
        First-order lag of the barometer [s].
    accel_q_mps2 : float
        Unmodelled acceleration (process noise on the speeds) [m/s^2 / sqrt(Hz)].
    drag_q, brake_q : float
        Random-walk rates of the drag corrections [1/sqrt(s)].
    bias_q : float
        Random-walk rate of the accelerometer bias [m/s^2/sqrt(s)].
    gate_sigma : float
        Innovations beyond this many sigma are rejected (baro spikes) [-].
    baro_lag_uncertainty_s, baro_port_cp_uncertainty : float
        How far the barometer's lag [s] and its port's pressure coefficient [-] may be from
        the data sheet. The coast EKF estimates the lag (this its prior sigma) and assumes a baro
        noise growing as ``(dCp V^2 / 2g)^2``; the boost filter, which does not estimate the lag,
        also adds ``(dtau v_z)^2``: the filters lean on the accelerometer and the model at speed
        and on the barometer near apogee (a static-port error of unknown size, not a model of it).
    lag_q : float
        Random-walk rate of the barometer's lag [s/sqrt(s)].
    port_q : float
        Random-walk rate of the static port's error coefficient [1/sqrt(s)] (it drifts with Mach
        and the brakes' wake).
    baro_brake_uncertainty_m_per_rad : float
        Prior sigma of the barometer's height error per radian of brake [m/rad] (5.7 m/rad =
        0.1 m/deg: a wider prior learns a port in the plates' wake faster (0.5 m/deg: 1.0 m mean miss
        at 1 m/deg, against 9.8 m here) but takes up the realistic preset's other barometer errors
        (its closed-loop p95 13.4 m on 20 flights, against 4.7 m here and 2.8 m without the state)).
    baro_brake_q : float
        Its random-walk rate [m/rad/sqrt(s)].
    drag_mach_q : float
        Random walk of the drag correction in Mach [1/sqrt(Mach)]: a drag curve from a build-up is
        wrong by a multiplier that varies with Mach (a few percent subsonic, 10-20 % towards Mach
        0.8-0.9), so the correction learnt at one Mach number is an estimate at that Mach only.
        Without it the filter takes the drag law's shape as exact and reads the speed off the
        accelerometer through it.
    brake_mach_q, brake_angle_q : float
        Random walk of the brake correction in Mach [1/sqrt(Mach)] and in brake angle
        [1/sqrt(rad)]: the plates' drag law (its exponent in the angle, a rise with Mach) is not
        known to better than a multiplier that varies with both.
    """

    baro_sigma_m: float = 1.0
    accel_sigma_mps2: float = 0.3
    path_sigma_rad: float = math.radians(2.0)
    baro_lag_s: float = 0.05
    accel_q_mps2: float = 0.3
    drag_q: float = 0.003
    brake_q: float = 0.005
    bias_q: float = 0.005
    gate_sigma: float = 5.0
    baro_lag_uncertainty_s: float = 0.1
    baro_port_cp_uncertainty: float = 0.005
    lag_q: float = 0.002
    port_q: float = 0.002
    baro_brake_uncertainty_m_per_rad: float = 5.7
    baro_brake_q: float = 0.0
    drag_mach_q: float = 0.15
    brake_mach_q: float = 0.2
    brake_angle_q: float = 0.4


def ekf_functions(model: FlightModel) -> dict:
    """The coast EKF's compiled functions, built once per model and kept by this module.

    Parameters
    ----------
    model : FlightModel

    Returns
    -------
    dict
        ``predict(x, theta [rad], dt [s]) -> (x_next, F)`` and
        ``measure(x, theta [rad]) -> (y, H)`` (CasADi Functions; ``F``, ``H`` by ``ca.jacobian``).
    """
    return _EKF_FUNCTIONS.get(model, "coast_ekf", lambda: _build_ekf_functions(model))


def specific_thrust_function(model: FlightModel) -> ca.Function:
    """``specific_thrust(t) -> a``: the nominal motor's thrust over the rocket's mass [m/s^2] at
    ``t`` [s] after ignition (``model.y``'s ``thrust`` and ``mass``), symbolic. Through a gap in
    the accelerometer's samples in the boost, the specific force changes by what this changes
    (the drag of the last sample held): a burnout inside a gap is seen, not flown through."""
    t = ca.SX.sym("t")
    p = ca.DM(model.p_default)
    y = model.y(t, ca.DM(model.x0(model.p_default)), ca.DM.zeros(model.nu), p)
    return ca.Function("specific_thrust", [t], [y[model.out_index("thrust")] / y[model.out_index("mass")]], ["t"], ["a"])


def specific_thrust(model: FlightModel) -> ca.Function:
    """:func:`specific_thrust_function`, compiled and kept per model."""
    return _EKF_FUNCTIONS.get(model, "specific_thrust", lambda: compiled(specific_thrust_function(model)))


def _rise_end_s(model: FlightModel, thrust: ca.Function) -> float:
    """The end of the nominal specific thrust's rise [s]: its first fall on a 1 ms grid (a
    specific force read on the rise dates the ignition; past it a reading has two times)."""
    grid = np.arange(0.0, model.motor.burn_time_s, 1e-3)
    a = np.array(thrust.map(len(grid))(grid.reshape(1, -1))).ravel()
    falls = np.nonzero(np.diff(a) < 0)[0]
    return float(grid[falls[0]] if len(falls) else grid[-1])


def ignition_function(model: FlightModel, iterations: int = 40, substeps: int = 48) -> ca.Function:
    """``ignition(accel, accel_rest, gap, sin_elev, accel_sigma) -> (tau, z, v_z, var_z, var_vz)``:
    the launch sample's time since the ignition and the climb since, from its axial specific force.

    The sample's specific force ``accel`` [m/s^2] is read on the rise of the nominal specific
    thrust (:func:`specific_thrust_function`; drag is negligible at a few metres per second): the
    time ``tau`` [s] at which the curve reaches it, by bisection on ``[0, min(rise end, gap +
    tau_rest)]``, ``tau_rest`` the curve's time at ``accel_rest`` [m/s^2] (the last sample at rest,
    ``gap`` [s] before, read below it, so the ignition is at most that long before it). The rocket
    is held on the rail until the thrust exceeds its weight along it, then climbs along it: its
    height ``z`` [m] and climb rate ``v_z`` [m/s] at ``tau`` are the integral (RK4, ``substeps``
    steps) of ``max(a_T(t) - g sin(elev), 0)`` along the rail, times ``sin_elev`` [-]. Their
    variances [m^2, m^2/s^2] are those of a time error of ``hypot(accel_sigma, RISE_SPREAD
    accel)`` over the curve's slope (at most a time uniform over the ``gap``).

    Parameters
    ----------
    model : FlightModel
        Its nominal motor and mass, and gravity on the pad.
    iterations : int
        Bisection steps [-] (40: below 1e-12 s on a rise of a fraction of a second).
    substeps : int
        RK4 steps of the climb [-].

    Returns
    -------
    casadi.Function
        Symbolic (SX).
    """
    thrust = specific_thrust_function(model)
    rise = _rise_end_s(model, thrust)
    g = float(model.atmosphere.gravity(0.0))
    a, a_rest, gap, sin_e, sig_a = (ca.SX.sym(n) for n in ("accel", "accel_rest", "gap", "sin_elev", "accel_sigma"))

    def invert(level, hi):
        lo = ca.SX(0.0)
        for _ in range(iterations):
            mid = 0.5 * (lo + hi)
            above = thrust(mid) >= level
            lo, hi = ca.if_else(above, lo, mid), ca.if_else(above, mid, hi)
        return 0.5 * (lo + hi)

    hi = ca.fmin(rise, gap + invert(a_rest, rise))
    tau = invert(a, hi)

    def rhs(t, x, _u):
        return ca.vertcat(x[1], ca.fmax(thrust(t) - g * sin_e, 0.0))

    s, v = ca.vertsplit(rk4_step(rhs, ca.vertcat(0.0, 0.0), tau, substeps=substeps))
    tt = ca.SX.sym("t")
    slope = ca.Function("slope", [tt], [ca.jacobian(thrust(tt), tt)])(tau)
    a_vert = ca.fmax(a - g * sin_e, 0.0) * sin_e
    var_t = ca.fmin((sig_a**2 + (RISE_SPREAD * a) ** 2) / ca.fmax(slope, 1e-6) ** 2, gap**2 / 12)
    return ca.Function("ignition", [a, a_rest, gap, sin_e, sig_a],
                       [tau, s * sin_e, v * sin_e, (v * sin_e) ** 2 * var_t, a_vert**2 * var_t],
                       ["accel", "accel_rest", "gap", "sin_elev", "accel_sigma"], ["tau", "z", "v_z", "var_z", "var_vz"])


def ignition(model: FlightModel) -> ca.Function:
    """:func:`ignition_function`, compiled and kept per model."""
    return _EKF_FUNCTIONS.get(model, "ignition", lambda: compiled(ignition_function(model)))


def _build_ekf_functions(model: FlightModel) -> dict:
    pc = planar_coast(model)
    x = ca.SX.sym("x", NX)
    th = ca.SX.sym("theta")
    dt = ca.SX.sym("dt")
    a_meas, w_meas = ca.SX.sym("accel"), ca.SX.sym("w_accel")
    pfull = corrected_params(model, x[4:4 + len(CORRECTED_PARAMS)])
    u = ca.vertcat(th, 0)
    t_coast = model.motor.burn_time_s + 1.0                     # any time after burnout

    def specific_force(xx):
        """The model's axial specific force at the embedded state [m/s^2]."""
        return model.y(t_coast, pc.embed(xx[0:3], pfull), u, pfull)[model.out_index("accel_axial")]

    def rhs(_t, xx, _u):
        # the model's acceleration, its axial specific force replaced (by the weight w_accel) by the
        # accelerometer's, less its bias, along the flight direction (the body axis at zero alpha)
        vdot = pc.f(xx[0:3], u, pfull)
        speed = ca.sqrt(xx[1] ** 2 + xx[2] ** 2 + 1e-6)
        da = w_meas * (a_meas - xx[6] - specific_force(xx))
        vdot = ca.vertcat(vdot[0], vdot[1] + da * xx[1] / speed, vdot[2] + da * xx[2] / speed)
        return ca.vertcat(vdot, (xx[0] - xx[3]) / ca.fmax(xx[7], TAU_RANGE_S[0]), 0, 0, 0, 0, 0, 0)

    xn = rk4_step(rhs, x, dt)
    predict = ca.Function("ekf_predict", [x, th, dt, a_meas, w_meas], [xn, ca.jacobian(xn, x)],
                          ["x", "theta", "dt", "accel", "w_accel"], ["x_next", "F"])
    acc = specific_force(x) + x[6]
    gamma = ca.atan2(x[2], x[1])
    y = ca.vertcat(x[3] + x[8] * (x[1] ** 2 + x[2] ** 2) / (2 * G_PORT) + x[9] * th, acc, gamma)
    measure = ca.Function("ekf_measure", [x, th], [y, ca.jacobian(y, x)], ["x", "theta"], ["y", "H"])
    return {"predict": compiled(predict), "measure": compiled(measure)}


_EKF_FUNCTIONS = PerModel("estimator.ekf_functions")

#: The columns of the accelerometer's measurement row kept while the barometer gives a sample:
#: the drag corrections, the bias (and the baro states, on which it does not depend), not the
#: height and speeds.
ACCEL_ROW_MASK = np.array([0.0, 0.0, 0.0, 0.0, 1.0, 1.0, 1.0, 1.0, 1.0, 1.0])


def accel_row(h, baro_valid):
    """The accelerometer's measurement row as the update uses it (floats or CasADi alike).

    With a barometer sample or one a moment ago (``baro_valid`` 1: a short gap) the
    accelerometer observes the drag corrections and its bias only: the speeds already follow it,
    and read through a drag law of uncertain shape it would give a speed as wrong as the shape
    (one lost barometer sample as the plates opened read the law's error as 2 m/s of climb rate,
    -20 m at apogee). Through a longer gap or a dead barometer the drag law is the only witness
    of the speed, and the whole row is used.

    Parameters
    ----------
    h : array_like or casadi.MX
        The row ``d accel / d x`` (``NX``).
    baro_valid : float or casadi.MX
        1 when this step has a barometer sample or the barometer's gap is short, else 0.

    Returns
    -------
    array_like or casadi.MX
        The row used.
    """
    mask = ca.DM(ACCEL_ROW_MASK) if isinstance(h, (ca.SX, ca.MX)) else ACCEL_ROW_MASK
    return h * (1 - baro_valid * (1 - mask))


def process_noise(model: FlightModel, s: EkfSettings, x, x_next, dtheta, dt, walk=1.0):
    """The coast EKF's process noise over one step, the diagonal of ``Q`` (floats or CasADi
    symbols alike).

    The speeds' noise is white (``accel_q_mps2``), the height its integral (``Q_zz = q dt^2 / 3``);
    the drag and brake corrections walk in time and, by :class:`EkfSettings`' ``*_mach_q`` and
    ``brake_angle_q``, in the Mach number and brake angle the step moved through. With the
    barometer dead (``walk`` 0) the corrections walk in time only: the accelerometer, read through
    the drag law, is then the only witness of the speed, and corrections free to follow Mach would
    take up what it says about the speed.

    Parameters
    ----------
    model : FlightModel
        Its atmosphere gives the speed of sound.
    s : EkfSettings
    x, x_next : array_like
        The state before and after the step (:data:`STATE_NAMES`).
    dtheta : float
        Change of the brake angle over the step [rad].
    dt : float
        Step [s].
    walk : float or casadi.MX
        1 while the barometer is alive, 0 when it is dead [-].

    Returns
    -------
    list
        ``NX`` variances [state units squared].
    """
    sqrt, fabs = (ca.sqrt, ca.fabs) if isinstance(x, (ca.SX, ca.MX)) else (math.sqrt, abs)
    a = model.atmosphere.speed_of_sound

    def mach(xx):
        return sqrt(xx[1] ** 2 + xx[2] ** 2) / a(xx[0])

    dmach = fabs(mach(x_next) - mach(x))
    qv = s.accel_q_mps2**2 * dt
    return [qv * dt**2 / 3, qv, qv, 0.0, s.drag_q**2 * dt + walk * s.drag_mach_q**2 * dmach,
            s.brake_q**2 * dt + walk * (s.brake_mach_q**2 * dmach + s.brake_angle_q**2 * fabs(dtheta)),
            s.bias_q**2 * dt, s.lag_q**2 * dt, s.port_q**2 * dt, s.baro_brake_q**2 * dt]


class CoastEkf:
    """Extended Kalman filter of the coast (see the module docstring).

    Parameters
    ----------
    model : FlightModel
    settings : EkfSettings
    """

    def __init__(self, model: FlightModel, settings: EkfSettings = EkfSettings()):
        self.model, self.s = model, settings
        fns = ekf_functions(model)
        self._predict, self._measure = fns["predict"], fns["measure"]
        self.x = None
        self.P = None
        self.rejected = 0
        self.theta_last = None       # the brake angle of the last step [rad]

    def start(self, z, v_h, v_z, z_baro, var_z=4.0, var_vh=100.0, var_vz=9.0, var_zb=None):
        """Initialise at burnout from the boost filter.

        Parameters
        ----------
        z, z_baro : float
            Height AGL and lagged barometric height [m].
        v_h, v_z : float
            Horizontal and vertical speed [m/s].
        var_z, var_vh, var_vz : float
            Their variances [m^2], [m^2/s^2], [m^2/s^2].
        var_zb : float, optional
            Variance of the lagged barometric height [m^2] (``var_z`` when omitted): at burnout
            it carries the barometer's unknown lag and port error at that speed
            (:func:`baro_variance`), or the first samples of a slower barometer than its data
            sheet are read as a climb rate.
        """
        s = self.s
        self.theta_last = None
        self.x = np.array([z, v_h, v_z, z_baro, 1.0, 1.0, 0.0, s.baro_lag_s, 0.0, 0.0])
        self.P = np.diag([var_z, var_vh, var_vz, var_z if var_zb is None else var_zb, 0.15**2, 0.15**2, 0.3**2, s.baro_lag_uncertainty_s**2,
                          s.baro_port_cp_uncertainty**2, s.baro_brake_uncertainty_m_per_rad**2])

    def predict(self, brake_angle_rad, dt, accel_mps2=float("nan"), baro_alive=True):
        """Propagate the estimate and its covariance over one step.

        Parameters
        ----------
        brake_angle_rad : float
            Brake angle held over the step [rad].
        dt : float
            Step [s].
        accel_mps2 : float
            The accelerometer's axial specific force over the step [m/s^2]: the speeds follow it
            (less the estimated bias) instead of the model's drag, so that a drag correction learnt
            now does not rewrite the deceleration already flown; NaN (no usable sample): the model.
        baro_alive : bool
            False once the barometer is judged dead: the corrections stop walking in Mach and
            brake angle (:func:`process_noise`).
        """
        has = bool(np.isfinite(accel_mps2))
        xn, F = self._predict(self.x, brake_angle_rad, dt, accel_mps2 if has else 0.0, 1.0 if has else 0.0)
        F = np.array(F)
        xn = np.array(xn).ravel()
        dtheta = 0.0 if self.theta_last is None else brake_angle_rad - self.theta_last
        self.theta_last = brake_angle_rad
        Q = np.diag([float(v) for v in process_noise(self.model, self.s, self.x, xn, dtheta, dt,
                                                               1.0 if baro_alive else 0.0)])
        self.x = xn
        self.P = F @ self.P @ F.T + Q

    def update(self, y, brake_angle_rad, speed_for_path=None, baro_recent=False) -> tuple:
        """Measurement update, one channel at a time; NaN entries (dropouts) are skipped and
        innovations beyond the gate rejected (counted in ``rejected``).

        Parameters
        ----------
        y : array_like
            ``(baro [m], accel [m/s^2], flight path [rad])``.
        brake_angle_rad : float
            Brake angle [rad].
        speed_for_path : float, optional
            Unused; kept for callers of the earlier signature.
        baro_recent : bool
            The barometer gave a usable sample a moment ago (a short gap): the accelerometer's
            row stays masked through it (:func:`accel_row`).

        Returns
        -------
        tuple of bool
            Per measurement, whether it was used (False: missing or rejected).
        """
        s = self.s
        yh, H = self._measure(self.x, brake_angle_rad)
        yh, H = np.array(yh).ravel(), np.array(H)
        v = math.hypot(self.x[1], self.x[2])
        # the attitude follows the air, not the ground: widen for an unknown wind of ~8 m/s
        r = np.array([baro_variance(s, 0.0, v), s.accel_sigma_mps2**2, s.path_sigma_rad**2 + (8.0 / max(v, 10.0))**2])
        used = [False, False, False]
        for i in range(3):
            if not np.isfinite(y[i]):
                continue
            h = accel_row(H[i], float(np.isfinite(y[0]) or baro_recent)) if i == 1 else H[i]
            innov = y[i] - yh[i]
            S = h @ self.P @ h + r[i]
            if innov**2 > s.gate_sigma**2 * S:
                self.rejected += 1
                continue
            used[i] = True
            K = self.P @ h / S
            self.x = self.x + K * innov
            self.x[7] = min(max(self.x[7], TAU_RANGE_S[0]), TAU_RANGE_S[1])
            I_KH = np.eye(NX) - np.outer(K, h)
            self.P = I_KH @ self.P @ I_KH.T + r[i] * np.outer(K, K)
            yh, H = (np.array(a) for a in self._measure(self.x, brake_angle_rad))
            yh, H = yh.ravel(), H
        return tuple(used)

    @property
    def reduced_state(self) -> np.ndarray:
        """``(z, v_h, v_z)`` [m, m/s]."""
        return self.x[0:3].copy()

    @property
    def corrections(self) -> np.ndarray:
        """Estimated ``drag_scale, brake_cd0_scale`` [-]."""
        return self.x[4:6].copy()


def baro_variance(s: EkfSettings, v_z: float, speed: float) -> float:
    """The baro noise variance the filters assume at climb rate ``v_z`` and airspeed ``speed``
    [m^2] (see :class:`EkfSettings`)."""
    return s.baro_sigma_m**2 + (s.baro_lag_uncertainty_s * v_z) ** 2 + \
        (s.baro_port_cp_uncertainty * speed**2 / (2 * 9.80665)) ** 2


class BoostFilter:
    """Linear Kalman filter on ``(z, v_z, z_baro)`` [m, m/s, m] driven by the vertical specific
    force, for the boost (the coast reduction does not hold there); its baro noise grows with
    speed as the coast EKF's (:func:`baro_variance`, ``settings``)."""

    def __init__(self, baro_sigma_m=1.0, accel_sigma_mps2=0.3, baro_lag_s=0.05, gate_sigma=5.0,
                 settings: EkfSettings | None = None):
        self.x = np.zeros(3)
        self.P = np.diag([1.0, 0.01, 1.0])
        self.s = settings if settings is not None else EkfSettings(baro_sigma_m=baro_sigma_m, baro_lag_s=baro_lag_s)
        self.qa = accel_sigma_mps2**2 + 2.0**2          # accel noise + attitude and sampling error
        self.tau = baro_lag_s
        self.gate = gate_sigma
        self.rejected = 0

    def launch(self, z, v_z, var_z, var_vz):
        """Start the boost at the launch sample with the climb since the ignition (the rail's
        travel on the nominal thrust rise, :func:`ignition_function`) and its uncertainty.

        Parameters
        ----------
        z, v_z : float
            Height [m] and climb rate [m/s] gained since the ignition.
        var_z, var_vz : float
            Their variances from the ignition's dating [m^2, m^2/s^2].
        """
        self.x = np.array([self.x[0] + z, v_z, self.x[2]])
        self.P = self.P + np.diag([var_z, var_vz, 0.0])

    def predict(self, a_vert, dt, a_vert_start=None):
        """Propagate over one step, the vertical acceleration linear across it.

        Parameters
        ----------
        a_vert : float
            Vertical acceleration at the step's end [m/s^2] (specific force along the attitude,
            less gravity).
        dt : float
            Step [s].
        a_vert_start : float, optional
            At its start [m/s^2] (None: ``a_vert`` held). A sample held over the step before it
            is a lag of half a step: ``(a_end - a_start) dt / 2`` of climb rate over the boost,
            some 3 m/s at 20 Hz from the launch's 9 g to the coast's -3 g.
        """
        a0 = a_vert if a_vert_start is None else a_vert_start
        # exact lag for a height linear over the step (slope v + a dt / 2)
        a, tau = math.exp(-dt / self.tau), self.tau
        F = np.array([[1, dt, 0], [0, 1, 0], [1 - a, dt - tau * (1 - a), a]])
        B = np.array([dt**2 / 2, dt, dt**2 / 2 - dt * tau * (1 - a) / 2])
        self.x = F @ self.x + B * (0.5 * (a0 + a_vert)) + np.array([dt**2 * (a0 - a_vert) / 12, 0.0, 0.0])
        G = np.array([dt**2 / 2, dt, 0])
        self.P = F @ self.P @ F.T + self.qa * np.outer(G, G)

    def update(self, baro) -> bool:
        """Update with a barometric height (NaN: skipped; beyond the gate: rejected).

        Parameters
        ----------
        baro : float
            Barometric height AGL [m].

        Returns
        -------
        bool
            Whether the sample was used.
        """
        if not np.isfinite(baro):
            return False
        h = np.array([0.0, 0.0, 1.0])
        innov = baro - self.x[2]
        S = h @ self.P @ h + baro_variance(self.s, self.x[1], abs(self.x[1]))
        if innov**2 > self.gate**2 * S and self.x[1] > 1.0:
            self.rejected += 1
            return False
        K = self.P @ h / S
        self.x = self.x + K * innov
        self.P = (np.eye(3) - np.outer(K, h)) @ self.P
        return True
