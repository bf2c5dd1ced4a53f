"""What the flight computer knows at one control step: the only thing a controller sees."""
from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

__all__ = ["PHASES", "Estimate"]

#: Flight phases as the flight computer detects them.
PHASES = ("pad", "boost", "coast", "descent")


@dataclass(frozen=True)
class Estimate:
    """The flight computer's estimate at one control step (immutable).

    Attributes
    ----------
    t_s, dt_s : float
        Time since ignition [s] and since the previous step [s].
    phase : str
        One of :data:`PHASES`.
    altitude_m : float
        Height above the pad [m].
    vertical_speed_mps, horizontal_speed_mps : float
        Climb rate and ground speed [m/s] (horizontal: NaN before the coast).
    drag_scale, brake_cd0_scale : float
        The estimated drag corrections of the model [-] (NaN before the coast).
    brake_angle_rad : float
        Where the flight computer believes the brakes are [rad].
    brakes_locked : bool
        The brakes must stay shut (pad, boost, above the Mach limit, settling after burnout);
        a command is ignored.
    target_agl_m : float
        The target as a geometric height above the pad [m], as the flight computer converts it
        from the target's scale with its estimate of the day's air (NaN: the controller's own
        target is geometric already).
    """

    t_s: float
    dt_s: float
    phase: str
    altitude_m: float
    vertical_speed_mps: float
    horizontal_speed_mps: float = math.nan
    drag_scale: float = math.nan
    brake_cd0_scale: float = math.nan
    brake_angle_rad: float = 0.0
    brakes_locked: bool = True
    target_agl_m: float = math.nan

    @property
    def coast_state(self) -> np.ndarray:
        """``(z, v_h, v_z)`` [m, m/s]: the planar coast state the predictions start from."""
        return np.array([self.altitude_m, self.horizontal_speed_mps, self.vertical_speed_mps])

    @property
    def drag_corrections(self) -> np.ndarray:
        """``(drag_scale, brake_cd0_scale)`` [-], in the order of :data:`~apogee_ctl.control.mpc.CORRECTED_PARAMS`."""
        return np.array([self.drag_scale, self.brake_cd0_scale])
