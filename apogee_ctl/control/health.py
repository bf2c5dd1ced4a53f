"""Sensor health on the flight computer: which sensors it trusts, the mode it flies, what it saw.

Each control step :class:`SensorHealth` takes the raw samples (NaN = no sample), the estimator's
rejections of them and the servo's position feedback, and keeps per sensor a state (``ok``,
``dead``) from what a flight computer can see: a sensor that gives no sample, only implausible
ones (outside the physical range) or only samples the estimator rejects for
``dead_after_s`` is dead; one that gives usable samples again for ``recover_s`` in all (gaps
shorter than ``dead_after_s`` do not restart the count: a flaky sensor comes back) is back. A
barometer frozen on one reading while the estimate climbs fast is dead for the rest of the
flight. A dead sensor feeds no filter until it is back. From the states, the mode:

- ``full``: barometer and accelerometer;
- ``baro_only``: the accelerometer is dead (the estimator runs on the barometer);
- ``accel_only``: the barometer is dead (dead reckoning on the accelerometer);
- ``brakes_closed``: nothing left to trust, or the estimate's own uncertainty beyond its limits:
  the brakes are commanded shut (never opened on an untrusted estimate).

The estimator and the controller use the brake's position feedback; a brake whose feedback
stays away from where the flight computer drove it without moving for ``stuck_after_s`` is
declared stuck (a fault seen, counted). Every event and every sample not used is counted; :meth:`report` gives the
flight's account (faults seen with their times, the time flown in each mode, the counts).
"""
from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

__all__ = ["SENSORS", "MODES", "STILL_RAD", "HealthSettings", "SensorHealth"]

SENSORS = ("baro", "accel")
MODES = ("full", "baro_only", "accel_only", "brakes_closed")
#: brake feedback changing by more than this in one step is a moving brake (not stuck) [rad]
STILL_RAD = math.radians(0.2)


@dataclass(frozen=True)
class HealthSettings:
    """Limits of :class:`SensorHealth`.

    Attributes
    ----------
    dead_after_s : float
        A sensor with no usable sample for this long is dead [s].
    recover_s : float
        A dead sensor with usable samples for this long is back [s].
    frozen_after_s, frozen_min_climb_mps : float
        A barometer reading unchanged for this long while the estimated climb rate is above
        ``frozen_min_climb_mps`` is dead [s], [m/s].
    baro_range_m, accel_range_mps2 : tuple
        Physically possible readings (height AGL [m], axial specific force [m/s^2]); others are
        implausible and not used.
    sigma_z_max_m, sigma_vz_max_mps : float
        The estimate is untrusted (brakes closed) when its height or climb-rate standard deviation
        exceeds these [m], [m/s].
    stuck_deg, stuck_after_s : float
        Brake position feedback this far from the flight computer's servo model for this long
        means a stuck brake [deg], [s].
    """

    dead_after_s: float = 0.5
    recover_s: float = 1.0
    frozen_after_s: float = 1.0
    frozen_min_climb_mps: float = 30.0
    baro_range_m: tuple = (-200.0, 20000.0)
    accel_range_mps2: tuple = (-300.0, 1000.0)
    sigma_z_max_m: float = 25.0
    sigma_vz_max_mps: float = 6.0
    stuck_deg: float = 3.0
    stuck_after_s: float = 0.3


class SensorHealth:
    """Per-flight sensor health and flight mode (see the module docstring)."""

    def __init__(self, settings: HealthSettings = HealthSettings()):
        self.s = settings
        self.state = {k: "ok" for k in SENSORS}
        self._bad_s = {k: 0.0 for k in SENSORS}
        self._good_s = {k: 0.0 for k in SENSORS}
        self._frozen_s, self._last_baro, self._frozen = 0.0, None, False
        self._stuck_s, self._fb_prev = 0.0, None
        self.stuck_at_rad = None
        self.mode = "full"
        self.mode_s = {m: 0.0 for m in MODES}
        self.events: list[tuple[float, str]] = []
        self.counts = {"baro_missing": 0, "accel_missing": 0, "baro_implausible": 0, "accel_implausible": 0,
                       "baro_rejected": 0, "accel_rejected": 0, "mode_changes": 0, "untrusted_estimate_steps": 0,
                       "brakes_closed_steps": 0, "brake_stuck": 0,
                       "elevation_missing": 0}

    def usable(self, baro: float, accel: float) -> tuple[float, float]:
        """The samples the estimator may use: implausible ones become NaN (counted)."""
        out = []
        for k, v, (lo, hi) in (("baro", baro, self.s.baro_range_m), ("accel", accel, self.s.accel_range_mps2)):
            if not math.isfinite(v):
                self.counts[f"{k}_missing"] += 1
                out.append(float("nan"))
            elif not lo <= v <= hi:
                self.counts[f"{k}_implausible"] += 1
                out.append(float("nan"))
            else:
                out.append(float(v))
        return out[0], out[1]

    def update(self, t: float, dt: float, used: dict, climb_mps: float | None = None):
        """After the estimator's step: ``used[k]`` is True when sensor ``k``'s sample was used,
        False when it was missing, implausible or rejected, None when there was nothing to
        judge it by (kept as is). Updates the sensor states and the time in the mode."""
        s = self.s
        for k in SENSORS:
            u = used.get(k)
            if u is None:
                continue
            if u:
                self._good_s[k] += dt
                self._bad_s[k] = 0.0
                if self.state[k] == "dead" and self._good_s[k] >= s.recover_s - 1e-9 and not (k == "baro" and self._frozen):
                    self.state[k] = "ok"
                    self.events.append((t, f"{k} back"))
            else:
                self._bad_s[k] += dt
                if self.state[k] == "ok" or self._bad_s[k] >= s.dead_after_s - 1e-9:
                    self._good_s[k] = 0.0      # a dead sensor's usable time only restarts on a long gap
                if self.state[k] == "ok" and self._bad_s[k] >= s.dead_after_s - 1e-9:
                    self.state[k] = "dead"
                    self.events.append((t, f"{k} dead (no usable sample for {self._bad_s[k]:.2f} s)"))

    def baro_frozen(self, t: float, dt: float, baro: float, climb_mps: float | None):
        """Watch for a barometer stuck on one reading while the rocket climbs fast."""
        if not math.isfinite(baro):
            return
        if self._last_baro is not None and baro == self._last_baro and climb_mps is not None \
                and climb_mps > self.s.frozen_min_climb_mps:
            self._frozen_s += dt
            if self._frozen_s >= self.s.frozen_after_s - 1e-9 and self.state["baro"] == "ok":
                self.state["baro"] = "dead"
                self._good_s["baro"], self._frozen = 0.0, True
                self.events.append((t, f"baro dead (frozen at {baro:.1f} m while climbing {climb_mps:.0f} m/s)"))
        else:
            self._frozen_s = 0.0
        self._last_baro = baro

    def brake_feedback(self, t: float, dt: float, belief_rad: float, feedback_rad: float) -> float:
        """Judge the brake from its position feedback ``feedback_rad`` against where the flight
        computer drove it, ``belief_rad`` [rad]: far from it and not moving for ``stuck_after_s``
        is a stuck brake (a slow one still moves). Returns the angle to use: the feedback."""
        moving = self._fb_prev is not None and abs(feedback_rad - self._fb_prev) > STILL_RAD
        self._fb_prev = feedback_rad
        if self.stuck_at_rad is None:
            if abs(feedback_rad - belief_rad) > math.radians(self.s.stuck_deg) and not moving:
                self._stuck_s += dt
                if self._stuck_s >= self.s.stuck_after_s - 1e-9:
                    self.stuck_at_rad = feedback_rad
                    self.counts["brake_stuck"] += 1
                    self.events.append((t, f"brake stuck at {math.degrees(feedback_rad):.1f} deg "
                                           f"(commanded {math.degrees(belief_rad):.1f} deg)"))
            else:
                self._stuck_s = 0.0
        return feedback_rad

    def choose_mode(self, t: float, dt: float, P: np.ndarray | None, iz: int = 0, ivz: int = 2) -> str:
        """The mode for this step from the sensor states and the estimate's covariance ``P``."""
        s = self.s
        b, a = self.state["baro"] == "ok", self.state["accel"] == "ok"
        mode = "full" if (a and b) else "baro_only" if b else "accel_only" if a else "brakes_closed"
        if mode != "brakes_closed" and P is not None:
            sz, svz = math.sqrt(max(P[iz, iz], 0.0)), math.sqrt(max(P[ivz, ivz], 0.0))
            if not (sz <= s.sigma_z_max_m and svz <= s.sigma_vz_max_mps):
                self.counts["untrusted_estimate_steps"] += 1
                if self.mode != "brakes_closed":
                    self.events.append((t, f"estimate untrusted (sigma z {sz:.1f} m, sigma vz {svz:.1f} m/s)"))
                mode = "brakes_closed"
        if mode != self.mode:
            self.counts["mode_changes"] += 1
            self.events.append((t, f"mode {self.mode} -> {mode}"))
            self.mode = mode
        self.mode_s[mode] += dt
        if mode == "brakes_closed":
            self.counts["brakes_closed_steps"] += 1
        return mode

    def report(self) -> dict:
        """The flight's account: ``faults_seen`` [(t [s], what)], ``modes_s`` (time flown in each
        mode [s]), ``counts`` (samples not used, rejections, mode changes, ...), the sensors' final
        states and the stuck-brake angle [deg] if any."""
        return {"faults_seen": list(self.events), "modes_s": {k: v for k, v in self.mode_s.items() if v > 0},
                "counts": dict(self.counts), "sensors": dict(self.state),
                "brake_stuck_deg": None if self.stuck_at_rad is None else math.degrees(self.stuck_at_rad)}
