"""One closed-loop flight: the 6-DoF simulator as the truth, the flight computer in the loop.

Each control step, in :func:`fly`::

    sample = instruments.make_step(t, x, servo.mean_angle_rad)     # truth -> measurements
    estimate = fc.make_step(sample)                                 # phase, filters, lockout
    command = fc.send(t, controller.make_step(estimate), sample.dt_s)
    angle = servo.make_step(t, command, sample.dt_s)                # mean brake angle over the step

and the simulator (:func:`~apogee_ctl.model.simulate.simulate`, which owns time, the steps and the
apogee event) holds ``angle`` until the next step.
"""
from __future__ import annotations

import math
import time
from dataclasses import dataclass

import numpy as np

from apogee_ctl.model.dynamics import FlightModel
from apogee_ctl.errors import ModelError
from apogee_ctl.control.health import MODES
from apogee_ctl.control.mpc import MpcSettings
from apogee_ctl.model.simulate import simulate
from .baselines import TIMER_ANGLE_DEG, Baselines, offline_schedule, timer_schedule
from .computer import FlightComputer
from .controllers import Controller, FullBrakes, MpcController, PidController, ScheduleController
from .estimate import Estimate
from .sensors import Faults, Sample, SensorOptions, Sensors
from .servo import ActuatorOptions, Servo, ServoOptions
from apogee_ctl.model.accept import flight_model

__all__ = ["CONTROLLERS", "ClosedLoopFlight", "FlightLog", "fly", "make_controller"]

#: The controllers and baselines of the closed-loop study.
CONTROLLERS = ("mpc", "no_brakes", "timer", "offline", "pid")

LOG_KEYS = ("t", "z", "vz", "vh", "z_est", "vz_est", "vh_est", "baro", "accel", "brake_angle_cmd_rad", "brake_angle_rad", "drag_est",
            "brake_est", "locked", "mode")


@dataclass(frozen=True)
class ClosedLoopFlight:
    """One closed-loop flight.

    Attributes
    ----------
    controller : str
    apogee_agl_m, error_m : float
        True apogee and its error from the target [m].
    step_ms : np.ndarray
        Controller compute time per step [ms] (the MPC's solve times; seeds apart in ``seed_ms``).
    seed_ms : np.ndarray
        Time of the first plan, made while the brakes are locked out [ms].
    fallbacks : int
        Steps that fell back to the last feasible plan.
    wall_s : float
        Wall time of the whole flight (simulation + flight computer) [s].
    log : dict
        Per-step series (:data:`LOG_KEYS`: truth, estimate, sensors, command and brake angle,
        SI units, angles in [rad]).
    account : dict
        What the flight computer saw and did (:meth:`~apogee_ctl.control.health.SensorHealth.report`:
        ``faults_seen``, ``modes_s``, ``counts``, ``sensors``, ``brake_stuck_deg``), with the
        faults injected (``faults_injected``, in words) and the controller's re-plans that fell
        back (``counts["controller_fallbacks"]``).
    apogee_state : tuple
        ``(t_apogee [s], east, north, up [m], v_east, v_north, v_up [m/s])`` of the truth at apogee,
        where the descent starts (:func:`~apogee_ctl.model.descent.descend`).
    """

    controller: str
    apogee_agl_m: float
    error_m: float
    step_ms: np.ndarray
    seed_ms: np.ndarray
    fallbacks: int
    wall_s: float
    log: dict
    account: dict = None
    apogee_state: tuple = ()

    def plot(self, folder):
        """Write this flight's plots (see :mod:`apogee_ctl.plotting.mpc`)."""
        from apogee_ctl.plotting.mpc import plot_flight_estimates
        return plot_flight_estimates(self, folder)


class FlightLog:
    """The per-step series of one flight (:data:`LOG_KEYS`)."""

    def __init__(self):
        self.series = {k: [] for k in LOG_KEYS}

    def record(self, x, s: Sample, e: Estimate, command: float, angle: float, mode: str = "full"):
        """One step: true state ``x``, sample, estimate, command and brake angle [rad], and the
        flight computer's mode (logged as its index in :data:`apogee_ctl.control.health.MODES`)."""
        for k, v in (("t", s.t_s), ("z", x[2]), ("vz", x[5]), ("vh", math.hypot(x[3], x[4])), ("z_est", e.altitude_m),
                     ("vz_est", e.vertical_speed_mps), ("vh_est", e.horizontal_speed_mps), ("baro", s.baro_m),
                     ("accel", s.accel_mps2), ("brake_angle_cmd_rad", command), ("brake_angle_rad", angle), ("drag_est", e.drag_scale),
                     ("brake_est", e.brake_cd0_scale), ("locked", e.brakes_locked), ("mode", MODES.index(mode))):
            self.series[k].append(float(v))

    def arrays(self) -> dict:
        """The series as arrays."""
        return {k: np.array(v) for k, v in self.series.items()}


def fly(model: FlightModel, p_true, controller: Controller | None, target: float, rate_hz: float = 20.0,
        sensors: SensorOptions = SensorOptions(), actuator: ActuatorOptions = ActuatorOptions(),
        faults: Faults = Faults(), seed=0, accelerometer=None, servo: ServoOptions = ServoOptions(),
        truth: FlightModel | None = None, computer_sensors: SensorOptions | None = None) -> ClosedLoopFlight:
    """Fly one flight with ``controller`` in the loop (``None``: no brakes).

    Parameters
    ----------
    model : FlightModel
        The nominal model: the flight computer's and the controller's.
    p_true : array_like
        The flight's (dispersed) parameters: the truth side only, never the flight computer.
    controller : Controller or None
    target : float
        Target apogee AGL [m].
    rate_hz : float
        Control rate [Hz].
    sensors, actuator, faults : SensorOptions, ActuatorOptions, Faults
    seed : int or sequence
        Seed of the sensor noise (the same for every controller on one flight).
    accelerometer : casadi.Function, optional
        :func:`~apogee_ctl.flight.sensors.axial_accelerometer` of the truth model, when already built.
    servo : ServoOptions
        The servo's imperfections (truth side).
    truth : FlightModel, optional
        The model flown as the truth (e.g. built with the gust field); ``model`` when omitted.
    computer_sensors : SensorOptions, optional
        The sensors as the flight computer knows them (their data sheet); ``sensors`` when omitted.
    """
    model = flight_model(model)
    truth = model if truth is None else truth
    t0 = time.perf_counter()
    if controller is None:
        res = simulate(truth, p=p_true)
        return ClosedLoopFlight("no_brakes", res.apogee_agl_m, res.apogee_agl_m - target, np.zeros(0), np.zeros(0),
                                0, time.perf_counter() - t0, {}, apogee_state=_apogee_state(res))
    probe = Sensors(truth, p_true, rate_hz, sensors, faults, seed, accelerometer)
    fc = FlightComputer(model, sensors if computer_sensors is None else computer_sensors, actuator, target_m=target)
    brakes = Servo(truth, actuator, stuck_at_s=faults.stuck_at_s, options=servo)
    log = FlightLog()
    t0 = time.perf_counter()

    def step(t, x):                                   # the simulator calls this at rate_hz
        sample = probe.make_step(t, x, brakes.mean_angle_rad)
        estimate = fc.make_step(sample, brakes.feedback())
        command = fc.send(t, controller.make_step(estimate), sample.dt_s)
        angle = brakes.make_step(t, command, sample.dt_s, probe.dynamic_pressure_pa)
        log.record(x, sample, estimate, command, angle, fc.mode)
        return angle

    res = simulate(truth, p=p_true, brake=step, control_rate_hz=rate_hz)
    account = fc.health.report()
    account["faults_injected"] = list(faults.describe())
    account["counts"]["controller_fallbacks"] = int(controller.fallbacks)
    return ClosedLoopFlight(controller.name, res.apogee_agl_m, res.apogee_agl_m - target, np.array(controller.step_ms),
                            np.array(getattr(controller, "seed_ms", [])), int(controller.fallbacks),
                            time.perf_counter() - t0, log.arrays(), account, _apogee_state(res))


def _apogee_state(res) -> tuple:
    return (float(res.t_apogee_s), *(float(v) for v in res.x[-1, 0:6]))


def make_controller(name: str, model: FlightModel, target: float, rate_hz: float = 20.0,
                    mpc_settings: MpcSettings = MpcSettings(), actuator: ActuatorOptions = ActuatorOptions(),
                    baselines: Baselines | None = None) -> Controller | None:
    """A fresh controller by name (:data:`CONTROLLERS`, or ``full_brakes``); ``None`` = no brakes.

    ``timer`` and ``offline`` fly the schedule of ``baselines`` (computed here for the nominal
    flight when not given; a :class:`~apogee_ctl.errors.SolverError` when that fails).
    """
    model = flight_model(model)
    if name == "mpc":
        rate = math.radians(actuator.rate_deg_s) if actuator.rate_deg_s else None
        return MpcController(model, target, mpc_settings, rate)
    if name == "pid":
        return PidController(model, target)
    if name in ("timer", "offline"):
        if baselines is not None and getattr(baselines, name) is not None:
            sched = baselines.schedule(name)
        elif name == "timer":
            sched = timer_schedule(model, target, TIMER_ANGLE_DEG, actuator)
        else:
            sched = offline_schedule(model, target, actuator)
        return ScheduleController(name, lambda t: float(sched.angles(np.array([t]))[0]))
    if name == "full_brakes":
        return FullBrakes(model)
    if name == "no_brakes":
        return None
    raise ModelError("controller", "name", f"expected one of {', '.join(CONTROLLERS)}, full_brakes; got {name!r}")
