"""The flight computer's sensors, simulated from the true state (the truth side of the loop).

Barometric height with noise, quantisation, first-order lag (the sensor's own filter), the
static pressure errors of its port (the brakes' wake, a Mach-dependent position error), spikes
and dropouts; the axial accelerometer (``model.y``'s specific force) with noise, bias and its
digital low-pass; the rate gyro; the elevation of the body axis from an attitude reference that
drifts; every sample delivered with a latency. Faults (:class:`Faults`) add dropouts, spikes,
a brake-proportional baro bias and sensor death.

A static pressure error is written as a change ``dCp`` of the pressure coefficient at the port:
the barometer then reads a height ``dCp q / (rho g) = dCp V^2 / (2 g)`` too high (a lower
pressure).
"""
from __future__ import annotations

import math
from dataclasses import dataclass

import casadi as ca
import numpy as np

from apogee_ctl.numerics.compiled import compiled
from apogee_ctl.model.dynamics import FlightModel, day_air

__all__ = ["SensorOptions", "Faults", "Sample", "axial_accelerometer", "Sensors"]


@dataclass(frozen=True)
class SensorOptions:
    """Sensor models (1-sigma noise; truth-side).

    Attributes
    ----------
    baro_sigma_m, baro_quantum_m, baro_lag_s : float
        Barometric height noise [m], quantisation step [m], first-order lag [s].
    baro_wake_cp_per_deg : float
        Pressure coefficient lost at the static port per degree of brake (its wake) [1/deg].
    static_port_cp_mach2 : float
        The static port's position error ``dCp = c M^2`` [-].
    accel_sigma_mps2, accel_bias_mps2 : float
        Axial accelerometer noise and (constant) bias [m/s^2].
    accel_lag_s : float
        Time constant of the accelerometer's digital low-pass (first order) [s].
    latency_s : float
        Every sample is of the state this long before it is delivered (at most one control
        interval) [s].
    gyro_sigma_rad_s : float
        Rate gyro noise [rad/s].
    attitude_sigma_rad, attitude_drift_rad_s : float
        Elevation of the body axis from the attitude reference: noise [rad] and random-walk drift
        [rad/sqrt(s)].
    barometer : str
        What the barometer delivers: ``"height"`` (``baro_m``, the lagged geometric height with
        its errors) or ``"pressure"`` (``pressure_pa``: the static pressure of the flight's own
        air, ``air_temp_delta`` included, at that height; ``baro_m`` NaN).
    """

    baro_sigma_m: float = 1.0
    baro_quantum_m: float = 0.1
    baro_lag_s: float = 0.05
    baro_wake_cp_per_deg: float = 0.0
    static_port_cp_mach2: float = 0.0
    accel_sigma_mps2: float = 0.3
    accel_bias_mps2: float = 0.05
    accel_lag_s: float = 0.0
    latency_s: float = 0.0
    gyro_sigma_rad_s: float = 0.005
    attitude_sigma_rad: float = math.radians(0.3)
    attitude_drift_rad_s: float = math.radians(0.05)
    barometer: str = "height"


@dataclass(frozen=True)
class Faults:
    """Injected faults.

    Attributes
    ----------
    dropout_prob : float
        Probability that a sensor sample is NaN (each sensor independently) [-].
    spike_prob, spike_m : float
        Probability of a baro spike per sample [-] and its size (uniform in +-[spike_m/4, spike_m]) [m].
    stuck_at_s : float or None
        The brake mechanism jams at its position at this time [s] (the flight computer is not told).
    baro_brake_bias_m_per_deg : float
        Baro height error per degree of brake [m/deg] (a port placed in the wake).
    baro_dead_at_s, accel_dead_at_s : float or None
        The sensor gives no sample from this time on [s].
    """

    dropout_prob: float = 0.0
    spike_prob: float = 0.0
    spike_m: float = 200.0
    stuck_at_s: float | None = None
    baro_brake_bias_m_per_deg: float = 0.0
    baro_dead_at_s: float | None = None
    accel_dead_at_s: float | None = None

    def describe(self) -> tuple:
        """The injected faults in words (empty: none)."""
        out = []
        if self.dropout_prob > 0:
            out.append(f"dropouts {100 * self.dropout_prob:g} % of samples")
        if self.spike_prob > 0:
            out.append(f"baro spikes {100 * self.spike_prob:g} % of samples, up to {self.spike_m:g} m")
        if self.stuck_at_s is not None:
            out.append(f"brake stuck from {self.stuck_at_s:g} s")
        if self.baro_brake_bias_m_per_deg:
            out.append(f"baro brake bias {self.baro_brake_bias_m_per_deg:g} m/deg")
        for k, v in (("baro", self.baro_dead_at_s), ("accelerometer", self.accel_dead_at_s)):
            if v is not None:
                out.append(f"{k} dead from {v:g} s")
        return tuple(out)


@dataclass(frozen=True)
class Sample:
    """One sample of every sensor (NaN where a sensor dropped out).

    Attributes
    ----------
    t_s, dt_s : float
        Time since ignition [s] and since the previous sample [s].
    baro_m : float
        Barometric height AGL [m].
    accel_mps2 : float
        Axial specific force [m/s^2].
    elevation_rad : float
        Elevation of the body axis above the horizon [rad].
    gyro_rad_s : np.ndarray
        Body rates (p, q, r) [rad/s].
    pressure_pa : float
        Static pressure [Pa] (NaN: the barometer gives a height, ``baro_m``). When finite the
        flight computer converts it to height with its own estimate of the day's air, and
        ``baro_m`` is not read.
    """

    t_s: float
    dt_s: float
    baro_m: float
    accel_mps2: float
    elevation_rad: float
    gyro_rad_s: np.ndarray
    pressure_pa: float = math.nan


def axial_accelerometer(model: FlightModel) -> ca.Function:
    """``probe(t, x, u, p) -> [accel, airspeed, mach]``: the axial specific force [m/s^2],
    airspeed [m/s] and Mach number [-] of ``model.y``, compiled (the sensors' truth, called every
    control step; build it once per model and pass it on)."""
    t, x = ca.SX.sym("t"), ca.SX.sym("x", model.nx)
    u, p = ca.SX.sym("u", model.nu), ca.SX.sym("p", model.np_)
    y = model.y(t, x, u, p)
    out = ca.vertcat(*(y[model.out_index(k)] for k in ("accel_axial", "speed", "mach")))
    return compiled(ca.Function("sensor_truth", [t, x, u, p], [out]))


class Sensors:
    """The sensors of one flight: ``make_step(t, x, brake_angle_rad) -> Sample``.

    Parameters
    ----------
    model : FlightModel
    p_true : array_like
        The flight's (dispersed) parameters: the truth the accelerometer feels.
    rate_hz : float
        Sampling rate [Hz] (the interval of the first sample).
    options : SensorOptions
    faults : Faults
    seed : int or sequence
        Seed of the noise stream (the same for every controller on one flight).
    accelerometer : casadi.Function, optional
        :func:`axial_accelerometer` of ``model`` (built here when omitted).
    """

    def __init__(self, model: FlightModel, p_true, rate_hz: float = 20.0, options: SensorOptions = SensorOptions(),
                 faults: Faults = Faults(), seed=0, accelerometer: ca.Function | None = None):
        self.p_true = np.asarray(p_true, float)
        self.so, self.fa = options, faults
        self.rng = np.random.default_rng(seed)
        self.accel_fn = accelerometer if accelerometer is not None else axial_accelerometer(model)
        self.dt0 = 1.0 / rate_hz
        self.t_prev = None
        self.zb_true = 0.0          # the barometer's lagged reading
        self.z_prev = 0.0
        self.att_drift = 0.0
        self.acc_lagged = None      # the accelerometer's low-passed reading
        self.x_prev = None          # the last true state (for the latency)
        self.g0 = float(model.atmosphere.gravity(0.0))
        self.atmosphere = model.atmosphere
        self.air_temp_delta = float(self.p_true[model.param_names.index("air_temp_delta")])
        if options.barometer not in ("height", "pressure"):
            raise ValueError(f"SensorOptions.barometer: expected 'height' or 'pressure', got {options.barometer!r}")
        self.dynamic_pressure_pa = 0.0   #: the true dynamic pressure at the last sample [Pa] (the servo's load)

    def make_step(self, t: float, x, brake_angle_rad: float) -> Sample:
        """Sample every sensor at time ``t`` [s] from the true state ``x`` with the brakes at
        ``brake_angle_rad`` [rad] (their mean angle over the last interval)."""
        dt = self.dt0 if self.t_prev is None else t - self.t_prev
        self.t_prev = t
        so, fa, rng = self.so, self.fa, self.rng
        x = np.asarray(x, float)
        if so.latency_s > 0 and self.x_prev is not None and dt > 0:   # the state latency_s ago
            x_now, x = x, self.x_prev + (x - self.x_prev) * max(1.0 - so.latency_s / dt, 0.0)
            self.x_prev = x_now
        else:
            self.x_prev = x
        noise = rng.standard_normal(5)
        u01 = rng.uniform(size=6)
        # exact first-order lag for a height linear between samples
        if dt > 0 and so.baro_lag_s > 0:
            a, s = math.exp(-dt / so.baro_lag_s), (x[2] - self.z_prev) / dt
            self.zb_true = x[2] - s * so.baro_lag_s + (self.zb_true - self.z_prev + s * so.baro_lag_s) * a
        else:
            self.zb_true = x[2]
        self.z_prev = x[2]
        acc_true, airspeed, mach = (float(v) for v in np.array(self.accel_fn(t, x, [brake_angle_rad, 0.0], self.p_true)).ravel())
        self.dynamic_pressure_pa = 0.5 * float(self.atmosphere.density(max(float(x[2]), 0.0))) * airspeed**2
        dcp = so.baro_wake_cp_per_deg * math.degrees(brake_angle_rad) + so.static_port_cp_mach2 * mach**2
        baro = self.zb_true + dcp * airspeed**2 / (2 * self.g0) + fa.baro_brake_bias_m_per_deg * math.degrees(brake_angle_rad) \
            + so.baro_sigma_m * noise[0]
        if u01[3] < fa.spike_prob:
            baro += math.copysign(fa.spike_m * (0.25 + 0.75 * u01[4]), u01[5] - 0.5)
        if so.baro_quantum_m > 0 and math.isfinite(baro):   # a diverged truth reads NaN; the simulator reports it
            baro = round(baro / so.baro_quantum_m) * so.baro_quantum_m
        if so.accel_lag_s > 0 and self.acc_lagged is not None:
            acc_true = self.acc_lagged + (acc_true - self.acc_lagged) * (1 - math.exp(-dt / so.accel_lag_s))
        self.acc_lagged = acc_true
        accel = acc_true + so.accel_bias_mps2 + so.accel_sigma_mps2 * noise[1]
        self.att_drift += so.attitude_drift_rad_s * math.sqrt(max(dt, 0.0)) * noise[2]
        q = x[6:10]
        ex_z = 2 * (q[1] * q[3] - q[0] * q[2])                 # world z of the body x axis
        elev = math.asin(max(-1.0, min(1.0, ex_z))) + self.att_drift + so.attitude_sigma_rad * noise[3]
        gyro = x[10:13] + so.gyro_sigma_rad_s * noise[4]
        if u01[0] < fa.dropout_prob or (fa.baro_dead_at_s is not None and t >= fa.baro_dead_at_s):
            baro = float("nan")
        if u01[1] < fa.dropout_prob or (fa.accel_dead_at_s is not None and t >= fa.accel_dead_at_s):
            accel = float("nan")
        if u01[2] < fa.dropout_prob:
            elev = float("nan")
        pressure = math.nan
        if so.barometer == "pressure":
            pressure = float(day_air(self.atmosphere, baro, self.air_temp_delta).pressure) if math.isfinite(baro) else math.nan
            baro = math.nan
        return Sample(t, dt, baro, accel, elev, gyro, pressure)
