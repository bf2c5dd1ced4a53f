"""The flight computer: phase detection, the estimators it owns, the lockout and its servo model.

``make_step(sample) -> Estimate``: on the pad it calibrates and checks the instruments
(:class:`~apogee_ctl.control.pad.PadCalibration`: the accelerometer's bias, the barometer's zero,
the units of every input; a configuration error keeps the brakes shut for the flight) and waits
for the launch (specific force above 2 g; the ignition dated from it on the nominal thrust
curve's rise, :func:`~apogee_ctl.control.estimator.ignition_function`); during the boost a linear Kalman filter (:class:`~apogee_ctl.control.estimator.BoostFilter`) runs
on the baro height and the vertical specific force (through a gap in the accelerometer's samples,
the last sample's drag held and the nominal thrust followed, both on the clock of the dated
ignition); at burnout (the motor's burn time passed and the accelerometer negative twice, or in a
gap the prediction negative) it hands over to the coast EKF
(:class:`~apogee_ctl.control.estimator.CoastEkf`), started from the air filter's height, climb rate
and barometer lag (learnt with the day's air; the boost filter assumes the data sheet's lag). The brakes are locked out on the pad, in the boost,
for a settling time after burnout, above a Mach limit estimated on board and in the descent (the
estimated climb rate below ``-DESCENT_VZ_MPS``: past apogee, for the rest of the flight).
``send(t, command_rad, dt) -> command_rad`` applies the lockout and moves the computer's own model of the
servo, which is where it believes the brakes are (it is not told of a jam).

The barometer gives static pressure (``Sample.pressure_pa``) or, as a documented alternative, a
height (``Sample.baro_m``: geometric, or a standard-atmosphere altimeter's reading zeroed on the
pad, by ``baro_height``). A pressure is zeroed on the pad (the mean of the pad's samples, or
``pad_pressure_pa``) and converted to height with the computer's own estimate of the day's air
(:class:`~apogee_ctl.control.air.AirFilter`, from launch until the brakes unlock: the temperature offset from
the rocket file's air, its prior the file's temperature and ``AirSettings.temperature_sigma_K``);
an altimeter's reading is first turned back into the pressure ratio it stands for. The target is
on ``target_scale``: a geometric height above the pad, or a standard-atmosphere altimeter's
reading zeroed on the pad, which the estimate hands the controller as a geometric height in the
estimated air (``Estimate.target_agl_m``).

Sensor health (:class:`~apogee_ctl.control.health.SensorHealth`) judges every sample: implausible readings
are not used, a sensor without usable samples is dead, and the mode follows (``full``,
``baro_only``, ``accel_only``, ``brakes_closed``); in ``brakes_closed`` (nothing left to trust,
or the estimate's own uncertainty too large) the brakes are locked shut. With the servo's
position feedback the filters use the measured brake angle, and a brake that does not follow is
reported stuck.
"""
from __future__ import annotations

import math
from dataclasses import replace

import numpy as np

from apogee_ctl.errors import ModelError
from apogee_ctl.model.atmosphere import site_air
from apogee_ctl.model.dynamics import FlightModel
from apogee_ctl.control.air import BARO_HEIGHTS, TARGET_SCALES, AirFilter, AirSettings, altimeter_air, altimeter_target_ratio
from apogee_ctl.control.estimator import (TAU_RANGE_S, BoostFilter, CoastEkf, EkfSettings, baro_variance, ignition,
                                          specific_thrust)
from apogee_ctl.control.health import HealthSettings, SensorHealth
from apogee_ctl.control.pad import PadCalibration, PadSettings, pad_pressure_error
from .estimate import Estimate
from .sensors import Sample, SensorOptions
from .servo import ActuatorOptions, Servo

__all__ = ["LAUNCH_G", "REST_G", "DESCENT_VZ_MPS", "BARO_GAP_S", "FlightComputer"]

LAUNCH_G = 2.0   #: launch: an axial specific force above this many g [-]
DESCENT_VZ_MPS = 2.0   #: past apogee: the estimated climb rate below minus this [m/s]; the brakes shut
REST_G = 1.2     #: a pad sample below this many g is at rest (the ignition is after it) [-]
#: A barometer silent for less than this is in a short gap: the coast EKF's accelerometer row
#: stays masked (two samples at 20 Hz; longer, the drag law is the speed's witness) [s]
BARO_GAP_S = 0.1


class FlightComputer:
    """Estimator and lockout of the flight computer (see the module docstring).

    Parameters
    ----------
    model : FlightModel
        The nominal model (the computer never sees a flight's dispersed parameters).
    sensors : SensorOptions
        The sensors it reads: the filters assume their noise levels (floored: a noiseless sensor
        is not an exact one to the reduced model).
    actuator : ActuatorOptions
        Its servo and lockout.
    health : HealthSettings
        Its sensor-health limits.
    air : AirSettings
        The air filter's prior and noise.
    baro_height : str
        What a height input ``baro_m`` is (:data:`~apogee_ctl.control.air.BARO_HEIGHTS`).
    target_scale : str, optional
        The scale the target is stated on (:data:`~apogee_ctl.control.air.TARGET_SCALES`); None:
        the rocket file's ``[control] target_scale``.
    target_m : float, optional
        The target on that scale [m] (needed for ``"standard_altimeter"``).
    pad_pressure_pa : float, optional
        The barometer's zero [Pa]; None: the mean of the pressure samples on the pad.
    rate_hz : float
        The control rate it is built for [Hz] (the pad's check of the sample interval).
    pad : PadSettings
        The pad calibration's limits.
    """

    def __init__(self, model: FlightModel, sensors: SensorOptions = SensorOptions(),
                 actuator: ActuatorOptions = ActuatorOptions(), health: HealthSettings = HealthSettings(),
                 air: AirSettings = AirSettings(), baro_height: str = "geometric", target_scale: str | None = None,
                 target_m: float | None = None, pad_pressure_pa: float | None = None,
                 rate_hz: float = 20.0, pad: PadSettings = PadSettings()):
        target_scale = model.cfg.control.target_scale if target_scale is None else target_scale
        for name, v, allowed in (("baro_height", baro_height, BARO_HEIGHTS), ("target_scale", target_scale, TARGET_SCALES)):
            if v not in allowed:
                raise ModelError("flight computer", name, f"expected one of {', '.join(allowed)}, got {v!r}")
        if target_scale != "geometric" and target_m is None:
            raise ModelError("flight computer", "target_m", f"a target on the {target_scale} scale needs its value")
        self.model, self.ao = model, actuator
        self.g0 = float(model.atmosphere.gravity(0.0))
        self.burn = model.motor.burn_time_s
        es = EkfSettings(baro_sigma_m=max(sensors.baro_sigma_m, 0.3), accel_sigma_mps2=max(sensors.accel_sigma_mps2, 0.1),
                         baro_lag_s=max(sensors.baro_lag_s, 1e-3))
        self.ekf = CoastEkf(model, es)
        self.boost = BoostFilter(es.baro_sigma_m, es.accel_sigma_mps2, es.baro_lag_s, settings=es)
        self.servo = Servo(model, actuator)        # where the computer believes the brakes are
        self.phase = "pad"
        self.t_launch = self.t_coast = None   # the dated ignition and the burnout [s]
        self.t_rest = None               # the last accelerometer sample at rest on the pad [s]
        self.a_vert_last = 0.0
        self.thrust_accel = specific_thrust(model)
        self.ignition = ignition(model)
        self.accel_sigma = es.accel_sigma_mps2
        self.accel_meas = None           # the last axial sample of the boost and its time since the ignition (a, t [s])
        self.elev_last = math.radians(model.cfg.site.rail_angle_deg)   # the last elevation [rad] (the rail's before one)
        self.accel_last = float("nan")   # the last usable axial specific force [m/s^2]
        self.neg_accel = 0
        self._baro_silent_s = 0.0        # since the barometer's last used sample [s]
        self.locked = True
        self.health = SensorHealth(health)
        self.mode = "full"
        self.brake_mean = 0.0          # the brakes' mean angle over the last interval, as used [rad]
        self._fb_last = None
        self.air = AirFilter(model, air, es.baro_sigma_m, es.baro_lag_s)
        self.site = site_air(model.atmosphere)
        self.baro_height, self.target_scale, self.target_m = baro_height, target_scale, target_m
        self.pad_pressure_pa = pad_pressure_pa
        self._pad_sum = [0.0, 0]         # the pad's pressure samples: sum [Pa], count
        self._altimeter = altimeter_air(self.site)        # an altimeter input, zeroed at the file's pad pressure
        self._target_ratio = None        # p/p_pad at the target on the altimeter's scale
        self._air_prev = None            # the air filter's last drive: axial specific force [m/s^2], sin(elevation)
        self.pad = PadCalibration(self.g0, math.radians(model.cfg.site.rail_angle_deg), 1.0 / rate_hz,
                                  model.brake_angle_max_rad, REST_G * self.g0, pad)

    def _barometer(self, s: Sample) -> tuple:
        """The barometer's geometric height above the pad in the estimated air [m] and its height
        in the file's air [m] (the air filter's measurement; NaN for a geometric height input)."""
        if np.isfinite(s.pressure_pa):
            if self.phase == "pad" and self.pad_pressure_pa is None and s.pressure_pa > 0:
                self._pad_sum = [self._pad_sum[0] + s.pressure_pa, self._pad_sum[1] + 1]
            ratio = s.pressure_pa / self.pad_pressure_zero
        elif np.isfinite(s.baro_m) and self.baro_height == "standard_altimeter":
            ratio = float(self._altimeter.pressure_ratio(s.baro_m))
        else:
            return s.baro_m, float("nan")
        if not ratio > 0:
            return float("nan"), float("nan")
        return self.air.height(ratio), float(self.site.height_of_pressure_ratio(ratio))

    @property
    def pad_pressure_zero(self) -> float:
        """The barometer's zero [Pa]: given, the pad samples' mean, or the file's pad pressure."""
        if self.pad_pressure_pa is not None:
            return float(self.pad_pressure_pa)
        if self._pad_sum[1]:
            return self._pad_sum[0] / self._pad_sum[1]
        return float(self.site.pressure(0.0))

    def target_agl_m(self) -> float:
        """The target as a geometric height above the pad [m] in the estimated air (NaN for a
        geometric target: the controller's own)."""
        if self.target_scale == "geometric":
            return float("nan")
        if self._target_ratio is None or self.phase == "pad":
            self._target_ratio = float(altimeter_target_ratio(self.pad_pressure_zero, self.target_m))
        return self.air.height(self._target_ratio)

    def _air_step(self, accel, sin_elev, dt, h_ref):
        """The air filter over one step, driven by the mean of the step's two ends."""
        if not np.isfinite(accel):
            accel = self._air_prev[0] if self._air_prev is not None else 0.0
        a0, e0 = self._air_prev if self._air_prev is not None else (accel, sin_elev)
        self._air_prev = (accel, sin_elev)
        self.air.step(0.5 * (a0 + accel), accel - a0, 0.5 * (e0 + sin_elev), dt, h_ref)

    @property
    def config_error(self) -> int:
        """The configuration errors seen (:data:`~apogee_ctl.control.pad.CONFIG_ERRORS` bits; 0: none)."""
        return self.pad.errors

    def make_step(self, s: Sample, brake_feedback_rad: float | None = None) -> Estimate:
        """Advance the phase and the filters with one sensor sample (and the servo's position
        feedback [rad], when it has one); the estimate after it."""
        self.locked = True
        h = self.health
        baro_geo, h_ref = self._barometer(s)
        raw = h.usable(baro_geo, s.accel_mps2)
        if self.pad.calibrated:           # the pad's zero and bias, from the launch on
            raw = (raw[0] - self.pad.baro_zero_m, raw[1] - self.pad.bias_mps2)
        if not np.isfinite(s.elevation_rad):
            h.counts["elevation_missing"] += 1
        # a dead sensor feeds no filter until it is back (judged on usable samples alone)
        baro, accel = (v if h.state[k] == "ok" else float("nan") for k, v in zip(("baro", "accel"), raw))
        s = replace(s, baro_m=baro, accel_mps2=accel)
        if brake_feedback_rad is not None:
            self.pad.brake_feedback(brake_feedback_rad)
            fb = h.brake_feedback(s.t_s, s.dt_s, self.servo.angle_rad, brake_feedback_rad)
            self.brake_mean = fb if self._fb_last is None else 0.5 * (self._fb_last + fb)
            self._fb_last = fb
        else:
            self.brake_mean = self.servo.mean_angle_rad
        P, ivz = None, 1
        if self.phase == "pad":
            if np.isfinite(s.elevation_rad):
                self.elev_last = s.elevation_rad
            if self.t_rest is None:
                self.t_rest = s.t_s
            if np.isfinite(accel) and accel > LAUNCH_G * self.g0:
                self.phase = "boost"
                if self.pad_pressure_pa is None and self._pad_sum[1]:     # a pressure input: its units
                    self.pad.errors |= pad_pressure_error(self.pad_pressure_zero, float(self.site.pressure(0.0)),
                                                          self.pad.s)
                self.pad.launch()
                if self.pad.calibrated:     # the filter's pad height was the barometer's rest reading
                    self.boost.x[2] -= self.pad.baro_zero_m
                    accel -= self.pad.bias_mps2
                    baro = baro - self.pad.baro_zero_m
                # the ignition dated on the nominal thrust's rise, the climb on the rail since
                sin_e = math.sin(self.elev_last)
                tau, z, vz, var_z, var_vz = (float(v) for v in self.ignition(
                    accel, REST_G * self.g0, s.t_s - self.t_rest, sin_e, self.accel_sigma))
                self.t_launch = s.t_s - tau
                self.a_vert_last = accel * sin_e - self.g0
                self.accel_meas = (accel, tau)
                self.boost.launch(z, vz, var_z, var_vz)
                if self.pad.calibrated:     # the bias known as well as the pad's mean measured it
                    self.air.calibrated(self.pad.bias_variance())
                self.air.launch(self.boost.x[0], self.boost.x[1], self.boost.P[0, 0], self.boost.P[1, 1], tau)
                self._air_prev = (accel, math.sin(self.elev_last))
            else:
                self.pad.add(baro, accel, s.elevation_rad, s.dt_s)
                if np.isfinite(accel) and accel < REST_G * self.g0:
                    self.t_rest = s.t_s
            self.boost.update(baro)
            used = {"baro": np.isfinite(baro), "accel": np.isfinite(accel)}
        elif self.phase == "boost":
            used = self._boost_step(s)
            self._air_step(self._boost_acc, math.sin(self.elev_last), s.dt_s,
                           h_ref if np.isfinite(baro) else float("nan"))
            if self.phase == "coast":
                self._start_coast(s)
            P = self.boost.P
        else:
            # the speeds follow the accelerometer over the step (its two ends), the model without it
            a_step = accel if not np.isfinite(self.accel_last) else 0.5 * (self.accel_last + accel)
            self.ekf.predict(self.brake_mean, s.dt_s, a_step, baro_alive=h.state["baro"] == "ok")
            u = self.ekf.update(np.array([baro, accel, s.elevation_rad]), self.brake_mean,
                                baro_recent=self._baro_silent_s < BARO_GAP_S - 1e-9)
            used = {"baro": u[0], "accel": u[1]}
            z, vh, vz = self.ekf.reduced_state
            if self.phase == "coast" and self.air.running:
                if np.isfinite(s.elevation_rad):
                    self.elev_last = s.elevation_rad
                self._air_step(accel, math.sin(self.elev_last), s.dt_s, h_ref if np.isfinite(baro) else float("nan"))
            if vz < -DESCENT_VZ_MPS:
                self.phase = "descent"          # past apogee: the brakes shut for the rest of the flight
            mach = math.hypot(vh, vz) / float(self.model.atmosphere.speed_of_sound(max(z, 0.0)))
            self.locked = self.phase == "descent" or mach > self.ao.mach_limit or s.t_s < self.t_coast + self.ao.settle_s
            P, ivz = self.ekf.P, 2
        self.accel_last = accel
        for k, v in zip(("baro", "accel"), raw):
            if h.state[k] != "ok":
                used[k] = bool(np.isfinite(v))
            elif np.isfinite(v) and not used[k]:
                h.counts[f"{k}_rejected"] += 1          # the filter's gate turned it down
        climb = self.estimate(s).vertical_speed_mps
        h.update(s.t_s, s.dt_s, used)
        self._baro_silent_s = 0.0 if used["baro"] else self._baro_silent_s + s.dt_s
        h.baro_frozen(s.t_s, s.dt_s, raw[0], climb)
        self.mode = h.choose_mode(s.t_s, s.dt_s, P, 0, ivz)
        self.locked = self.locked or self.mode == "brakes_closed" or self.pad.errors != 0
        if not self.locked:
            # the brakes move from now on: the samples' specific force no longer tells the step's
            # mean (a plate opening between two samples), and the air is known as well as the
            # boost and the shut coast tell it: held from here
            self.air.running = False
        return self.estimate(s)

    def _boost_step(self, s: Sample) -> dict:
        # through a gap the attitude, which changes slowly, is its last sample (the rail's before
        # the first): a missing elevation alone does not stop the accelerometer driving the filter
        t_boost = s.t_s - self.t_launch          # since the dated ignition: the thrust curve's clock
        if np.isfinite(s.elevation_rad):
            self.elev_last = s.elevation_rad
        if np.isfinite(s.accel_mps2):
            self.accel_meas = (s.accel_mps2, t_boost)
            acc = s.accel_mps2
        else:   # the last sample's drag held, the motor's thrust followed on the curve's clock
            # (both times since the dated ignition): a burnout in the gap is seen
            a0, t0 = self.accel_meas
            acc = a0 + float(self.thrust_accel(t_boost)) - float(self.thrust_accel(t0))
        self._boost_acc = acc
        a_vert = acc * math.sin(self.elev_last) - self.g0
        self.boost.predict(a_vert, s.dt_s, self.a_vert_last)     # linear from the last sample's
        self.a_vert_last = a_vert
        baro_used = self.boost.update(s.baro_m)
        if np.isfinite(s.accel_mps2):        # a gap does not break a run of negative samples
            self.neg_accel = self.neg_accel + 1 if s.accel_mps2 < 0 else 0
        # the thrust tails off before the motor's burn time: wait for both; in a gap past the burn
        # time the prediction's sign (the curve's thrust gone, the last drag held) tells it
        out = self.neg_accel >= 2 or (not np.isfinite(s.accel_mps2) and acc < 0)
        if (out and t_boost >= self.burn) or t_boost > 1.5 * self.burn:
            self.phase, self.t_coast = "coast", s.t_s
        return {"baro": baro_used, "accel": bool(np.isfinite(s.accel_mps2))}

    def _start_coast(self, s: Sample):
        """The coast EKF at burnout, from the air filter's height and climb rate (its bias and the
        barometer's lag learnt with the day's air; the boost filter assumes the data sheet's lag)
        and its lag (within the EKF's range), the boost filter's lagged height's spread."""
        z, vz = (float(v) for v in self.air.x[0:2])
        tau = min(max(float(self.air.x[4]), TAU_RANGE_S[0]), TAU_RANGE_S[1])
        path = s.elevation_rad if np.isfinite(s.elevation_rad) else math.radians(self.model.cfg.site.rail_angle_deg)
        P, Pa = self.boost.P, self.air.P
        vh = vz / math.tan(max(path, 0.2))
        self.ekf.start(z, vh, vz, z - tau * vz, Pa[0, 0] + 4.0, 100.0, Pa[1, 1] + 9.0,
                       P[2, 2] + 4.0 + baro_variance(self.ekf.s, vz, math.hypot(vh, vz)))
        self.ekf.x[7] = tau
        if self.pad.calibrated:      # the bias left after the pad's: its drift since
            self.ekf.P[6, 6] = self.pad.s.bias_sigma_mps2**2

    def estimate(self, s: Sample) -> Estimate:
        """The current estimate, stamped with the sample's time."""
        if self.phase in ("coast", "descent"):
            x = self.ekf.x
            return Estimate(s.t_s, s.dt_s, self.phase, float(x[0]), float(x[2]), float(x[1]), float(x[4]), float(x[5]),
                            self._brake_now(), self.locked, self.target_agl_m())
        return Estimate(s.t_s, s.dt_s, self.phase, float(self.boost.x[0]), float(self.boost.x[1]),
                        brake_angle_rad=self._brake_now(), brakes_locked=self.locked, target_agl_m=self.target_agl_m())

    def _brake_now(self) -> float:
        """Where the brakes are [rad]: the position feedback when there is one, else the model."""
        return self._fb_last if self._fb_last is not None else self.servo.angle_rad

    def send(self, t: float, command_rad: float, dt: float) -> float:
        """The command sent to the servo [rad]: 0 while the brakes are locked out; the computer's
        servo model follows it."""
        command_rad = 0.0 if self.locked else command_rad
        self.servo.make_step(t, command_rad, dt)
        return command_rad
