"""The day's air, estimated on board: the accelerometer's integrated climb against the pressure fall.

A barometer measures pressure; the height it stands for depends on the air's temperature
aloft. By the hydrostatic law ``dp = -rho g dz`` with ``rho = p / (R T)`` and ``T(z) = T_site +
dT + lapse z``, the height above the pad of a pressure ratio ``p / p_pad`` scales with the pad's
temperature: the day's air at height ``h`` is the file's at ``h s``, ``s = T_site / (T_site + dT)``
(the model's own :func:`~apogee_ctl.model.dynamics.day_scale`, the one the truth's
``air_temp_delta`` flies), so the barometer's height in the file's air
(:meth:`~apogee_ctl.model.atmosphere.Atmosphere.height_of_pressure_ratio`) is ``s`` times the
geometric height: a day 10 K warmer than a 308 K rocket file reads 3.2 % low, 100 m at the
target.

:class:`AirFilter` estimates ``dT``, the day's temperature offset from the rocket file's air,
from launch until the brakes unlock (the flight computer then holds it: a plate that moves
between two samples leaves their mean a wrong measure of the step's specific force): an extended Kalman filter on ``(z, v_z, dT, b_acc, tau_baro)``
(height above the pad [m], climb rate [m/s], the offset [K], the accelerometer's bias [m/s^2],
the barometer's lag [s]; the lagged reading is modelled, not a state) driven by the vertical specific force
(the axial accelerometer along the attitude, less gravity ``model.atmosphere.gravity(z)``), with
the barometer's pressure ratio, as the height it reads in the file's air, as its measurement. The
height scale and an accelerometer bias are told apart by the sign of the acceleration: in the
boost a scale error reads as a bias of ``k * 70 m/s^2``, in the coast as one of ``-k * 11 m/s^2``
(from the pad, where height and speed are known to be zero, both phases are in one covariance);
a barometer's lag reads as ``-dtau v_z``. The prior of ``dT`` is the rocket file's temperature
with the spread :attr:`AirSettings.temperature_sigma_K`; the bias's is 0 (what the pad calibration
leaves) with the spread of the pad's mean and a drift (:meth:`AirFilter.calibrated`), or
:attr:`AirSettings.bias_sigma_mps2` without a calibration.

Both steps are CasADi Functions (``ca.jacobian`` for the measurement's row), compiled for the
Python flight computer and generated as C for the exported one: one definition.
"""
from __future__ import annotations

import math
from dataclasses import dataclass

import casadi as ca
import numpy as np

from apogee_ctl.model.atmosphere import Atmosphere, site_air
from apogee_ctl.model.config import TARGET_SCALES
from apogee_ctl.model.dynamics import FlightModel, day_scale
from apogee_ctl.numerics.compiled import PerModel, compiled
from apogee_ctl.numerics.integrators import rk4_step

__all__ = ["AIR_STATE_NAMES", "NA", "TARGET_SCALES", "BARO_HEIGHTS", "AirSettings", "altimeter_air", "altimeter_reading",
           "altimeter_target_ratio", "air_functions", "air_function_set", "AirFilter"]

AIR_STATE_NAMES = ("z", "v_z", "dT", "b_acc", "tau_baro")
NA = len(AIR_STATE_NAMES)
#: What a sample's height input ``baro_m`` is, when it carries no pressure: a geometric height
#: above the pad (a simulator's truth, a calibrated source), or a standard-atmosphere altimeter's
#: reading zeroed on the pad (the output of an altimeter chip).
BARO_HEIGHTS = ("geometric", "standard_altimeter")


@dataclass(frozen=True)
class AirSettings:
    """What the air filter assumes (1-sigma).

    Attributes
    ----------
    temperature_sigma_K : float
        Spread of the day's air temperature about the rocket file's [K] (the prior of ``dT``):
        10 K covers a forecast's error and an inversion aloft.
    bias_mps2, bias_sigma_mps2 : float
        The accelerometer's bias [m/s^2] and its spread [m/s^2] without a pad calibration (0 and
        0.3 m/s^2).
    bias_drift_sigma_mps2 : float
        After a pad calibration the bias's spread is the pad mean's (its rest noise over the
        samples it weighs, :meth:`~apogee_ctl.control.pad.PadCalibration.bias_variance`) and
        this, the drift from the pad to the flight the mean cannot see [m/s^2].
    accel_q_mps2 : float
        Unmodelled vertical acceleration over a step (sampling of the thrust, attitude) [m/s^2].
    accel_q_rel : float
        Its part proportional to the specific force [-] (the thrust's change between samples).
    accel_change_q : float
        Its part proportional to the specific force's change across the step [-]: the samples'
        mean is the step's only if the force is linear between them (a thrust rising within the
        step is not).
    baro_lag_sigma_s : float
        Spread of the barometer's lag about the data sheet's [s].
    gate_sigma : float
        Innovations beyond this many sigma are rejected (baro spikes) [-].
    """

    temperature_sigma_K: float = 10.0
    bias_mps2: float = 0.0
    bias_sigma_mps2: float = 0.3
    bias_drift_sigma_mps2: float = 0.02
    accel_q_mps2: float = 0.3
    accel_q_rel: float = 0.005
    accel_change_q: float = 0.5
    baro_lag_sigma_s: float = 0.1
    gate_sigma: float = 5.0


def altimeter_air(site: Atmosphere, pad_pressure_pa: float | None = None) -> Atmosphere:
    """The air a standard-atmosphere altimeter zeroed on the pad assumes: the 1976 standard seen
    from the pad's pressure altitude (where the standard pressure is the pad's).

    Parameters
    ----------
    site : Atmosphere
        The site (its elevation, and its pressure when ``pad_pressure_pa`` is None).
    pad_pressure_pa : float, optional
        The pressure the altimeter was zeroed at [Pa].

    Returns
    -------
    Atmosphere
        Its :meth:`~Atmosphere.pressure_ratio` and :meth:`~Atmosphere.height_of_pressure_ratio`
        convert between the altimeter's reading and ``p / p_pad``.
    """
    p = float(site.pressure(0.0)) if pad_pressure_pa is None else float(pad_pressure_pa)
    return Atmosphere.standard(float(Atmosphere.standard(0.0).height_from_pressure(p)))


def altimeter_reading(atmosphere, h_agl, air_temp_delta_K=0.0):
    """What a standard-atmosphere altimeter zeroed on the pad reads [m] at the geometric height
    ``h_agl`` [m] on a day ``air_temp_delta_K`` [K] warmer than ``atmosphere`` (the model's
    ``air_temp_delta``: :func:`~apogee_ctl.model.dynamics.day_scale`, the pad's pressure kept).

    Parameters
    ----------
    atmosphere : AirLaws
        The site's air as the rocket file gives it (``FlightModel.atmosphere``).
    h_agl : float or array_like
        Geometric height above the pad [m].
    air_temp_delta_K : float or array_like
        The day's air warmer than the file's [K].

    Returns
    -------
    float or ndarray
        The altimeter's reading [m].
    """
    site = site_air(atmosphere)
    h = np.asarray(h_agl, float) * day_scale(site, np.asarray(air_temp_delta_K, float))
    with np.errstate(invalid="ignore"):          # a failed flight's apogee (NaN) reads NaN
        out = altimeter_air(site).height_of_pressure_ratio(site.pressure_ratio(h))
    return float(out) if np.ndim(out) == 0 else np.asarray(out)


def altimeter_target_ratio(pad_pressure_pa, target_m):
    """``p / p_pad`` [-] where a standard-atmosphere altimeter zeroed at ``pad_pressure_pa`` [Pa]
    reads ``target_m`` [m] (CasADi symbols accepted: the exported flight computer zeroes on the
    pad's pressure it measures).

    Parameters
    ----------
    pad_pressure_pa : float or casadi.SX
        The pressure the altimeter was zeroed at [Pa].
    target_m : float
        Its reading [m].

    Returns
    -------
    float or casadi.SX
        The pressure ratio [-].
    """
    std = Atmosphere.standard(0.0)
    h0 = std.height_of_pressure_ratio(pad_pressure_pa / float(std.pressure(0.0)))
    return std.pressure_ratio(h0 + target_m) / std.pressure_ratio(h0)


def air_functions(model: FlightModel, s: AirSettings, baro_sigma_m: float, baro_lag_s: float) -> dict:
    """The filter's steps and conversions as CasADi Functions (symbolic; see the module docstring).

    Parameters
    ----------
    model : FlightModel
        Its atmosphere (the file's air) and gravity.
    s : AirSettings
    baro_sigma_m : float
        The barometer's noise as a height [m].
    baro_lag_s : float
        Its lag's data-sheet value [s] (the prior of ``tau_baro``).

    Returns
    -------
    dict
        ``predict(x, P, accel [m/s^2], accel_change [m/s^2], sin_elev [-], dt [s]) -> (x, P)``
        (the specific force's mean over the step and its change across it);
        ``update(x, P, h_ref [m], valid, accel, sin_elev, t_s [s]) -> (x, P, used)`` (``h_ref``: the
        pressure ratio's height in the file's air; the step's specific force and the time since
        the ignition for the lag's response); ``height(ratio, dT) -> h [m]``: the geometric height above the pad of
        a pressure ratio on a day ``dT`` [K] warmer than the file.
    """
    air = site_air(model.atmosphere)
    x, P = ca.SX.sym("x", NA), ca.SX.sym("P", NA, NA)
    acc, dacc, sel, dt = ca.SX.sym("accel"), ca.SX.sym("accel_change"), ca.SX.sym("sin_elev"), ca.SX.sym("dt")

    def rhs(_t, xx, _u):
        return ca.vertcat(xx[1], (acc - x[3]) * sel - model.atmosphere.gravity(xx[0]))

    xn = ca.vertcat(rk4_step(rhs, x[0:2], dt), x[2:])
    F = ca.jacobian(xn, x)
    # the specific force between the samples is not known to be linear: the thrust rising within
    # the step leaves a part of the change unaccounted for
    qv = s.accel_q_mps2**2 + (s.accel_q_rel * acc) ** 2 + (s.accel_change_q * dacc) ** 2
    G = ca.vertcat(dt**2 / 2, dt, 0, 0, 0)
    predict = ca.Function("apc_air_predict", [x, P, acc, dacc, sel, dt], [xn, F @ P @ F.T + qv * (G @ G.T)],
                          ["x", "P", "accel", "accel_change", "sin_elev", "dt"], ["x_next", "P_next"])

    y, valid, t = ca.SX.sym("h_ref"), ca.SX.sym("valid"), ca.SX.sym("t_s")
    # a first-order lag of a climb accelerating at a_z from rest ``t`` ago reads z - tau v_z +
    # tau^2 a_z (1 - exp(-t / tau)): a lag does not show before the climb has lasted a few lags
    # (without the factor a reading a metre high in the first tenths of a second, where v_z is
    # small and tau^2 a_z not, is fitted by a longer lag and each one lengthens it: 0.05 -> 0.56 s
    # in 0.7 s of one noise seed, the day's air -68 K); tau may come out negative (a sample
    # stamped late)
    a_z = (acc - x[3]) * sel - model.atmosphere.gravity(x[0])
    settled = 1 - ca.exp(-t / ca.fmax(x[4], 1e-3))
    yh = (x[0] - x[4] * x[1] + x[4] ** 2 * a_z * settled) * day_scale(air, x[2])
    h = ca.jacobian(yh, x).T
    S = ca.dot(h, P @ h) + baro_sigma_m**2
    innov = y - yh
    take = ca.logic_and(valid, ca.logic_or(innov**2 <= s.gate_sigma**2 * S, x[1] <= 1.0))
    K = P @ h / S
    I_KH = ca.SX.eye(NA) - K @ h.T
    xk = x + K * innov
    update = ca.Function("apc_air_update", [x, P, y, valid, acc, sel, t],
                         [ca.if_else(take, xk, x), ca.if_else(take, I_KH @ P @ I_KH.T + baro_sigma_m**2 * (K @ K.T), P), take],
                         ["x", "P", "h_ref", "valid", "accel", "sin_elev", "t_s"], ["x_post", "P_post", "used"])
    r, d = ca.SX.sym("ratio"), ca.SX.sym("dT")
    height = ca.Function("apc_air_height", [r, d], [air.height_of_pressure_ratio(r) / day_scale(air, d)],
                         ["ratio", "dT"], ["h"])
    return {"predict": predict, "update": update, "height": height}


_AIR = PerModel("air.air_functions")


def air_function_set(model: FlightModel, s: AirSettings, baro_sigma_m: float, baro_lag_s: float) -> dict:
    """:func:`air_functions`, compiled and kept per model and settings."""
    key = f"air_{hash((s, baro_sigma_m, baro_lag_s))}"
    return _AIR.get(model, key, lambda: {k: compiled(f) for k, f in air_functions(model, s, baro_sigma_m, baro_lag_s).items()})


class AirFilter:
    """The air filter of one flight (see the module docstring).

    Parameters
    ----------
    model : FlightModel
    settings : AirSettings
    baro_sigma_m : float
        The barometer's noise as a height [m].
    baro_lag_s : float
        Its lag's data-sheet value [s].
    """

    def __init__(self, model: FlightModel, settings: AirSettings = AirSettings(), baro_sigma_m: float = 1.0,
                 baro_lag_s: float = 0.05):
        self.s, self.baro_lag_s = settings, baro_lag_s
        self.fns = air_function_set(model, settings, baro_sigma_m, baro_lag_s)
        self.x = np.array([0.0, 0.0, 0.0, settings.bias_mps2, baro_lag_s])
        self.P = np.diag([1.0, 0.01, settings.temperature_sigma_K**2, settings.bias_sigma_mps2**2,
                          settings.baro_lag_sigma_s**2])
        self.running = False
        self.t_s = 0.0          # since the dated ignition [s]
        self._acc = self._sel = None

    def calibrated(self, bias_var):
        """The pad's calibration made: the bias's prior is the pad mean's variance ``bias_var``
        [m^2/s^4] and the drift's (:attr:`AirSettings.bias_drift_sigma_mps2`)."""
        self.P[3, :] = self.P[:, 3] = 0.0
        self.P[3, 3] = bias_var + self.s.bias_drift_sigma_mps2**2

    def launch(self, z, v_z, var_z, var_vz, t_s=0.0):
        """Start at the detected launch with the boost filter's height and climb rate [m, m/s],
        their variances [m^2, m^2/s^2] and the launch sample's time since the ignition [s]."""
        self.x[0:2] = (z, v_z)
        self.t_s = float(t_s)
        self.P[0, 0], self.P[1, 1] = 1.0 + var_z, 0.01 + var_vz
        self.running = True

    def step(self, accel_mps2, accel_change, sin_elev, dt, h_ref) -> bool:
        """One step: the prediction over ``dt`` [s] driven by the axial specific force
        ``accel_mps2`` [m/s^2] (the mean of the step's two ends; ``accel_change`` [m/s^2] from one
        to the other) along an axis of elevation sine ``sin_elev`` (the ends' mean), then the
        update with the barometer's height in the file's air ``h_ref`` [m] (NaN: none); whether
        the barometer was used."""
        x, P = self.fns["predict"](self.x, self.P, accel_mps2, accel_change, sin_elev, dt)
        self.t_s += dt
        has = bool(np.isfinite(h_ref))
        x, P, used = self.fns["update"](x, P, h_ref if has else 0.0, 1.0 if has else 0.0, accel_mps2, sin_elev, self.t_s)
        self.x, self.P = np.array(x).ravel(), np.array(P)
        return bool(float(used))

    @property
    def dT_K(self) -> float:
        """The estimated offset of the day's air temperature from the file's [K]."""
        return float(self.x[2])

    @property
    def dT_sigma_K(self) -> float:
        """Its standard deviation [K]."""
        return math.sqrt(max(float(self.P[2, 2]), 0.0))

    def height(self, ratio, dT_K: float | None = None) -> float:
        """The geometric height above the pad [m] of the pressure ratio ``ratio`` in the estimated
        air (or on a day ``dT_K`` [K] warmer than the file)."""
        return float(self.fns["height"](ratio, self.dT_K if dT_K is None else dT_K))
