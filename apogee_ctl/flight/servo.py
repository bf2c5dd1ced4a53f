"""The brake servo: first-order lag, rate limit, angle limits, and an optional jam; on the truth
side also its imperfections: command latency, a dead band, backlash between the horn and the
plates, and an opening rate that drops with the dynamic pressure (the plates' hinge moment).
Its position feedback (a potentiometer on the horn) is what the flight computer reads back."""
from __future__ import annotations

import math
from dataclasses import dataclass

from apogee_ctl.model.dynamics import FlightModel

__all__ = ["ActuatorOptions", "Servo", "ServoOptions"]


@dataclass(frozen=True)
class ActuatorOptions:
    """Servo and lockout.

    Attributes
    ----------
    rate_deg_s : float or None
        Rate limit [deg/s] (the rocket file's ``air_brakes.rate_deg_s`` when None).
    lag_s : float
        First-order lag of the servo [s].
    mach_limit : float
        No brakes above this (estimated) Mach number [-].
    settle_s : float
        The brakes stay shut for this long after burnout is detected, while the EKF's drag
        corrections settle (a plan from the first, wrong corrections brakes too early) [s].
    """

    rate_deg_s: float | None = None
    lag_s: float = 0.03
    mach_limit: float = 0.8
    settle_s: float = 1.0

    def rate_rad_s(self, model: FlightModel) -> float:
        """The rate limit [rad/s] (this option, else the rocket file's)."""
        return math.radians(self.rate_deg_s if self.rate_deg_s is not None else model.cfg.air_brakes.rate_deg_s)


#: Dynamic pressure the loaded rate loss is given per [Pa].
LOAD_REF_PA = 10e3


@dataclass(frozen=True)
class ServoOptions:
    """The servo's imperfections (truth side; the flight computer's model of its servo has none).

    Attributes
    ----------
    latency_s : float
        A command acts this long after it is sent (at most one control interval) [s].
    dead_band_deg : float
        The servo does not move for a command within this of its position [deg].
    backlash_deg : float
        Play between the horn and the plates: the plates follow only when pushed [deg].
    load_rate_loss : float
        Fraction of the opening rate lost per 10 kPa of dynamic pressure (closing is not slowed;
        the rate never drops below a fifth) [-].
    """

    latency_s: float = 0.0
    dead_band_deg: float = 0.0
    backlash_deg: float = 0.0
    load_rate_loss: float = 0.0


class Servo:
    """The brake servo: ``make_step(t, command_rad, dt) -> mean angle [rad]`` over the next interval.

    Parameters
    ----------
    model : FlightModel
        For the angle limit ``model.brake_angle_max_rad`` and the rocket file's rate limit.
    actuator : ActuatorOptions
    stuck_at_s : float, optional
        The mechanism jams at its position from this time on [s].
    """

    def __init__(self, model: FlightModel, actuator: ActuatorOptions = ActuatorOptions(), stuck_at_s: float | None = None,
                 options: ServoOptions = ServoOptions()):
        self.brake_angle_max_rad = model.brake_angle_max_rad
        self.rate = actuator.rate_rad_s(model)
        self.lag_s = actuator.lag_s
        self.stuck_at_s = stuck_at_s
        self.so = options
        self.horn = 0.0                #: the servo's own angle (what its feedback reads) [rad]
        self.angle_rad = 0.0            #: the plates' angle at the end of the last interval [rad]
        self.mean_angle_rad = 0.0                #: mean plate angle over the last interval [rad]
        self._cmd_prev = 0.0

    def _move(self, cmd: float, dt: float, qdyn_pa: float):
        so = self.so
        if abs(cmd - self.horn) <= math.radians(so.dead_band_deg):
            return
        rate = self.rate
        if cmd > self.horn and so.load_rate_loss > 0:
            rate *= max(0.2, 1.0 - so.load_rate_loss * qdyn_pa / LOAD_REF_PA)
        want = (cmd - self.horn) * (1 - math.exp(-dt / self.lag_s)) if self.lag_s > 0 else cmd - self.horn
        self.horn += max(-rate * dt, min(rate * dt, want))
        half = 0.5 * math.radians(so.backlash_deg)
        self.angle_rad = min(max(self.angle_rad, self.horn - half), self.horn + half)
        self.angle_rad = min(max(self.angle_rad, 0.0), self.brake_angle_max_rad)

    def make_step(self, t: float, command_rad: float, dt: float, qdyn_pa: float = 0.0) -> float:
        """Move towards ``command_rad`` [rad] for ``dt`` [s] at dynamic pressure ``qdyn_pa`` [Pa];
        returns the plates' mean angle over it [rad]."""
        if self.stuck_at_s is not None and t >= self.stuck_at_s:
            self.mean_angle_rad = self.angle_rad
            return self.mean_angle_rad
        pos = self.angle_rad
        cmd = min(max(command_rad, 0.0), self.brake_angle_max_rad)
        lat = min(max(self.so.latency_s, 0.0), dt)
        if lat > 0:                                    # the last command still acts at first
            self._move(self._cmd_prev, lat, qdyn_pa)
        if dt - lat > 0:
            self._move(cmd, dt - lat, qdyn_pa)
        self._cmd_prev = cmd
        self.mean_angle_rad = 0.5 * (pos + self.angle_rad)
        return self.mean_angle_rad

    def feedback(self) -> float:
        """The position feedback [rad]: the horn's angle (the plates' within the backlash)."""
        return self.horn
