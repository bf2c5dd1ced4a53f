"""Brake controllers: each turns the flight computer's :class:`~.estimate.Estimate` into a
brake command, and knows nothing else of the flight computer.

:class:`MpcController` (:class:`~apogee_ctl.control.mpc.Nmpc`), :class:`PidController` (PID on the
apogee predicted from the estimate, the common team practice), :class:`ScheduleController`
(any angle of time through the same flight computer and servo) and :class:`FullBrakes`.
"""
from __future__ import annotations

import math
import time
from typing import Protocol, runtime_checkable

import numpy as np

from apogee_ctl.model.dynamics import FlightModel
from apogee_ctl.control.mpc import MpcSettings, Nmpc, predict_apogee
from .estimate import Estimate

__all__ = ["Controller", "MpcController", "PidController", "ScheduleController", "FullBrakes"]


@runtime_checkable
class Controller(Protocol):
    """A brake controller in the loop.

    Attributes
    ----------
    name : str
        Its name in the study's tables.
    fallbacks : int
        Steps that fell back to a safe command.
    step_ms : list
        Compute time of each step [ms].
    """

    name: str
    fallbacks: int
    step_ms: list

    def make_step(self, estimate: Estimate) -> float:
        """The brake command [rad] for this step (ignored while ``estimate.brakes_locked``)."""
        ...


class MpcController:
    """NMPC (:class:`~apogee_ctl.control.mpc.Nmpc`) on the estimate; the first plan is made while the
    brakes are still locked out in the coast (off the control path)."""

    name = "mpc"

    def __init__(self, model: FlightModel, target: float, settings: MpcSettings = MpcSettings(), rate_max=None):
        self.nmpc = Nmpc(model, target, settings, rate_max)
        self.predicted = []
        self._seeded = False

    def make_step(self, e: Estimate) -> float:
        """One real-time iteration (or the first plan while locked); the target follows the
        flight computer's conversion when it gives one (``e.target_agl_m``)."""
        if math.isfinite(e.target_agl_m):
            self.nmpc.target = float(e.target_agl_m)
        if e.brakes_locked:
            if e.phase == "coast" and self.nmpc.plan is None and not self._seeded:
                self._seeded = True
                self.nmpc.seed(e.t_s, e.coast_state, e.brake_angle_rad, e.drag_corrections)
            return 0.0
        st = self.nmpc.step(e.t_s, e.coast_state, e.brake_angle_rad, e.drag_corrections, e.dt_s)
        self.predicted.append(st.predicted_apogee_m)
        return st.brake_angle_cmd_rad

    @property
    def fallbacks(self) -> int:
        """Re-plans that fell back to the last feasible plan."""
        return self.nmpc.fallbacks

    @property
    def step_ms(self) -> list:
        """Solve time of each re-plan [ms]."""
        return list(self.nmpc.solve_ms)

    @property
    def seed_ms(self) -> list:
        """Time of the first plan [ms]."""
        return list(self.nmpc.seed_ms)


class PidController:
    """PID on the apogee predicted from the estimate with the brakes held [rad per m]:
    ``theta = Kp e + Ki int e + Kd de/dt`` (clamped, integration stopped at the limits)."""

    name = "pid"

    def __init__(self, model: FlightModel, target: float, kp=math.radians(0.15), ki=math.radians(0.3), kd=0.0):
        self.model, self.target = model, target
        self.kp, self.ki, self.kd = kp, ki, kd
        self.integral, self.e_prev, self.t_apo = 0.0, None, None
        self.fallbacks, self.step_ms = 0, []

    def make_step(self, e: Estimate) -> float:
        """The PID command on the predicted apogee error."""
        if e.brakes_locked:
            return 0.0
        t0 = time.thread_time()
        dt = e.dt_s
        tg = None if self.t_apo is None else self.t_apo - dt
        zap, self.t_apo = predict_apogee(self.model, e.coast_state, e.brake_angle_rad, e.drag_corrections,
                                         t_guess=tg, with_time=True)
        err = zap - self.target
        de = 0.0 if self.e_prev is None else (err - self.e_prev) / dt
        self.e_prev = err
        u = self.kp * err + self.ki * (self.integral + err * dt) + self.kd * de
        if 0.0 < u < self.model.brake_angle_max_rad:
            self.integral += err * dt
        self.step_ms.append(1e3 * (time.thread_time() - t0))
        return float(np.clip(u, 0.0, self.model.brake_angle_max_rad))


class ScheduleController:
    """Open loop: an angle of time (``angle(t) -> rad``) through the same servo and lockout."""

    def __init__(self, name: str, angle_of_t):
        self.name, self.angle_of_t = name, angle_of_t
        self.fallbacks, self.step_ms = 0, []

    def make_step(self, e: Estimate) -> float:
        """The schedule's angle at the estimate's time."""
        return 0.0 if e.brakes_locked else float(self.angle_of_t(e.t_s))


class FullBrakes(ScheduleController):
    """Brakes fully open as soon as the lockout allows (the lower edge of the reachable band)."""

    def __init__(self, model: FlightModel):
        brake_angle_max_rad = model.brake_angle_max_rad
        super().__init__("full_brakes", lambda t: brake_angle_max_rad)
