"""Software in the loop: the simulator flies the compiled C flight computer through ctypes.

:func:`fly_c` is :func:`apogee_ctl.flight.fly` with the flight computer and its controller
replaced by the C library of :mod:`apogee_ctl.fc_export.export`: the sensors (same noise stream,
same faults) and the true servo stay the simulator's, so a C flight and a Python flight of one
seed see the same samples until their commands differ.

Libraries are built once per source and cached in ``$APOGEE_CTL_CACHE`` (``fcloop_<precision>_<hash>``).
"""
from __future__ import annotations

import ctypes
import math
import time
from dataclasses import dataclass
from pathlib import Path

import numpy as np

from apogee_ctl.control.air import NA
from apogee_ctl.control.estimator import NX
from apogee_ctl.control.health import MODES, SENSORS
from apogee_ctl.constants import TARGET_APOGEE_AGL_M
from apogee_ctl.flight.estimate import PHASES, Estimate
from apogee_ctl.flight.loop import ClosedLoopFlight, FlightLog
from apogee_ctl.flight.sensors import Faults, SensorOptions, Sensors
from apogee_ctl.flight.servo import ActuatorOptions, Servo
from apogee_ctl.control.mpc import MpcSettings
from apogee_ctl.model.simulate import simulate
from .loop import study_library_path

__all__ = ["library_path", "FlightComputerLibrary", "load_library", "estimate_of", "SilFlight", "fly_c"]

_LOADED: dict = {}


def library_path(model, target=TARGET_APOGEE_AGL_M, rate_hz=20.0, precision="float64", sensors=None, actuator=None,
                 mpc_settings: MpcSettings = MpcSettings()) -> Path:
    """The built shared library holding the flight computer (the study library of
    :mod:`apogee_ctl.fc_export.loop`, which exports ``apc_init``, ``apc_step`` and ``apc_status``
    too): generated and built with ``make`` in a temporary folder on the first call, then cached."""
    return study_library_path(model, target, rate_hz, precision, sensors, actuator, mpc_settings)


class FlightComputerLibrary:
    """The three calls of one built library (``apc_init``, ``apc_step``, ``apc_status``)."""

    def __init__(self, path, precision="float64"):
        real = ctypes.c_double if precision == "float64" else ctypes.c_float
        self.precision, self.real = precision, real
        fields = [(n, ctypes.c_int) for n in ("phase", "locked", "has_plan", "fallbacks", "rejected", "steps",
                                              "last_solve_ok", "mode")]
        fields += [(n, ctypes.c_int * 2) for n in ("dead", "missing", "implausible", "rejected_by")]
        fields += [(n, ctypes.c_int) for n in ("mode_changes", "untrusted_steps", "closed_steps", "brake_stuck")]
        fields += [("t_launch_s", real), ("t_coast_s", real), ("x", real * NX), ("boost_x", real * 3),
                   ("theta_cmd_rad", real), ("theta_belief_rad", real), ("applied_belief_rad", real),
                   ("plan_apogee_m", real), ("plan_T_s", real), ("stuck_at_rad", real), ("brake_rad", real),
                   ("air_x", real * NA), ("air_dT_sigma_K", real), ("pad_pressure_pa", real), ("target_agl_m", real)]
        self.Status = type("apc_status_t", (ctypes.Structure,), {"_fields_": fields})
        self.Sample = type("apc_sample", (ctypes.Structure,),
                           {"_fields_": [("t_s", real), ("baro_m", real), ("accel_mps2", real), ("elev_rad", real),
                                         ("brake_fb_rad", real), ("pressure_pa", real)]})
        lib = ctypes.CDLL(str(path))
        lib.apc_init.restype = None
        lib.apc_step.restype = real
        lib.apc_step.argtypes = [ctypes.POINTER(self.Sample), real]
        lib.apc_status.restype = ctypes.POINTER(self.Status)
        lib.apc_predict_apogee.restype = real
        lib.apc_predict_apogee.argtypes = [real]
        lib.apc_state_bytes.restype = ctypes.c_int
        self.lib = lib
        self._sample = self.Sample()
        self.status = lib.apc_status().contents

    def init(self):
        """``apc_init()``: a fresh flight computer on the pad."""
        self.lib.apc_init()

    def step(self, t, baro, accel, elev, dt, brake_fb=float("nan"), pressure=float("nan")) -> float:
        """``apc_step``: one sample (time [s], baro height [m], axial specific force [m/s^2],
        body elevation [rad], brake position feedback [rad], static pressure [Pa]; NaN = missing)
        and its interval ``dt`` [s]; the brake command [rad]."""
        s = self._sample
        s.t_s, s.baro_m, s.accel_mps2, s.elev_rad, s.brake_fb_rad, s.pressure_pa = t, baro, accel, elev, brake_fb, pressure
        return float(self.lib.apc_step(ctypes.byref(s), dt))


def load_library(model, precision="float64", **kw) -> FlightComputerLibrary:
    """The (cached) loaded library of ``model``'s flight computer."""
    path = library_path(model, precision=precision, **kw)
    if str(path) not in _LOADED:
        _LOADED[str(path)] = FlightComputerLibrary(path, precision)
    return _LOADED[str(path)]


def account_of(status) -> dict:
    """The C flight computer's counters under the names of :meth:`apogee_ctl.control.health.SensorHealth.report`
    (``counts``, ``sensors``, ``brake_stuck_deg``)."""
    counts = {}
    for i, k in enumerate(SENSORS):
        counts[f"{k}_missing"] = status.missing[i]
        counts[f"{k}_implausible"] = status.implausible[i]
        counts[f"{k}_rejected"] = status.rejected_by[i]
    counts.update(mode_changes=status.mode_changes, untrusted_estimate_steps=status.untrusted_steps,
                  brakes_closed_steps=status.closed_steps, brake_stuck=status.brake_stuck)
    return {"counts": counts, "sensors": {k: "dead" if status.dead[i] else "ok" for i, k in enumerate(SENSORS)},
            "brake_stuck_deg": math.degrees(status.stuck_at_rad) if status.brake_stuck else None}


def estimate_of(status, t, dt):
    """The C flight computer's status as the :class:`~apogee_ctl.flight.Estimate` the Python
    flight computer would hand its controller."""
    phase = PHASES[status.phase]
    if phase in ("coast", "descent"):
        x = status.x
        return Estimate(t, dt, phase, float(x[0]), float(x[2]), float(x[1]), float(x[4]), float(x[5]),
                        float(status.brake_rad), bool(status.locked))
    b = status.boost_x
    return Estimate(t, dt, phase, float(b[0]), float(b[1]), brake_angle_rad=float(status.brake_rad),
                    brakes_locked=bool(status.locked))


@dataclass(frozen=True)
class SilFlight:
    """A closed-loop flight of the C flight computer and its per-call commands."""

    flight: object          # ClosedLoopFlight
    t_s: np.ndarray         # times of the flight computer's calls [s]
    brake_angle_cmd_rad: np.ndarray  # command of each call [rad]


def fly_c(model, p_true, target, rate_hz=20.0, sensors=None, actuator=None, faults=None, seed=0,
          precision="float64", mpc_settings: MpcSettings = MpcSettings()) -> SilFlight:
    """One closed-loop flight with the compiled C flight computer in the loop: the Python sensors
    and servo of :mod:`apogee_ctl.flight` around it, one ctypes call per control step."""
    so, ao, fa = sensors or SensorOptions(), actuator or ActuatorOptions(), faults or Faults()
    lib = load_library(model, precision, target=target, rate_hz=rate_hz, sensors=so, actuator=ao,
                       mpc_settings=mpc_settings)
    probe = Sensors(model, p_true, rate_hz, so, fa, seed)
    servo = Servo(model, ao, stuck_at_s=fa.stuck_at_s)
    log, step_ms, calls = FlightLog(), [], []
    lib.init()

    def step(t, x):
        s = probe.make_step(t, x, servo.mean_angle_rad)
        t0 = time.thread_time()
        command = lib.step(s.t_s, s.baro_m, s.accel_mps2, s.elevation_rad, s.dt_s, servo.feedback(), s.pressure_pa)
        ms = 1e3 * (time.thread_time() - t0)
        st = lib.status
        if not st.locked:
            step_ms.append(ms)
        angle = servo.make_step(t, command, s.dt_s)
        log.record(x, s, estimate_of(st, s.t_s, s.dt_s), command, angle, MODES[st.mode])
        calls.append((t, command))
        return angle

    t0 = time.perf_counter()
    res = simulate(model, p=p_true, brake=step, control_rate_hz=rate_hz)
    wall = time.perf_counter() - t0
    fl = ClosedLoopFlight("mpc", res.apogee_agl_m, res.apogee_agl_m - target, np.array(step_ms), np.zeros(0),
                          int(lib.status.fallbacks), wall, log.arrays(), account_of(lib.status))
    c = np.array(calls).reshape(-1, 2)
    return SilFlight(fl, c[:, 0], c[:, 1])
