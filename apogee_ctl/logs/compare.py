"""A simulated flight against a measured one: apogee, time to apogee, residuals per channel.

The flight is simulated as planned (nominal parameters) and put on the log's time axis, time
since liftoff: the simulation's liftoff is the first instant its centre of mass has moved
:data:`LIFTOFF_TRAVEL_M` along the rail (thrust exceeded weight). The brakes fly a given
schedule (time since ignition), else the log's ``brake_angle`` channel when it deploys them
(its time since liftoff shifted by the simulated liftoff), else stay shut. Residuals are
``simulated - measured`` at the measured samples between liftoff (or the window's start) and
the earlier of the simulated apogee and the end of the channel; the simulation stops at apogee.
"""
from __future__ import annotations

import math
from dataclasses import dataclass, field

import numpy as np

from apogee_ctl.model.dynamics import FlightModel
from apogee_ctl.errors import ModelError
from .flightlog import FlightLog
from .logcheck import measured_apogee
from apogee_ctl.model.simulate import BrakeSchedule, FlightResult, simulate

__all__ = ["COMPARED", "LIFTOFF_TRAVEL_M", "BRAKE_ON_DEG", "BRAKE_TOL_DEG", "ChannelResidual", "Comparison",
           "sim_liftoff_time", "schedule_from_log", "compare"]

COMPARED = ("altitude_agl", "vz", "accel_axial")
"""Channels overlaid and given an RMS residual when the log holds them."""
LIFTOFF_TRAVEL_M = 1e-3
"""Rail travel that marks the simulated liftoff [m]."""
BRAKE_ON_DEG = 0.5
"""A logged brake angle above this counts as deployed [deg]."""
BRAKE_TOL_DEG = 0.5
"""Logged angles this far outside [0, max] are read as the nearest end; further is an error [deg]."""


@dataclass(frozen=True)
class ChannelResidual:
    """RMS of ``simulated - measured`` [unit] over ``n`` samples in ``[t0_s, t1_s]`` since liftoff."""

    name: str
    unit: str
    rms: float
    bias: float
    n: int
    t0_s: float
    t1_s: float


@dataclass(frozen=True)
class Comparison:
    """Simulation against measurement; times since liftoff [s], heights AGL [m]."""

    rocket: str
    log_source: str
    apogee_measured_m: float
    apogee_sim_m: float
    t_apogee_measured_s: float
    t_apogee_sim_s: float
    t_liftoff_sim_s: float
    residuals: dict
    result: FlightResult = field(repr=False, compare=False)
    log: FlightLog = field(repr=False, compare=False)
    brakes: str = "shut"   #: what the brakes flew: "shut", a schedule file, or "log brake_angle"
    brake_schedule: BrakeSchedule | None = field(default=None, repr=False, compare=False)
    window_s: tuple | None = None  #: (t0, t1) [s since liftoff] the residuals were taken in
    apogee_note: str = ""   #: why the log has no measured apogee (then the measured figures are NaN)

    @property
    def apogee_error_m(self) -> float:
        """Simulated minus measured apogee [m]."""
        return self.apogee_sim_m - self.apogee_measured_m

    @property
    def apogee_error_pct(self) -> float:
        """Apogee error relative to the measured apogee [%]."""
        return 100.0 * self.apogee_error_m / self.apogee_measured_m

    @property
    def t_apogee_error_s(self) -> float:
        """Simulated minus measured time to apogee [s]."""
        return self.t_apogee_sim_s - self.t_apogee_measured_s

    def sim_series(self, name: str) -> tuple[np.ndarray, np.ndarray]:
        """Simulated channel ``name`` on the log's time axis: (t since liftoff [s], values SI)."""
        return self.result.t - self.t_liftoff_sim_s, _sim_channel(self.result, name)

    def events(self) -> list[tuple[str, float]]:
        """The flight's events on the log's time axis [s since liftoff]: rail exit, burnout, each
        brake step (the schedule's steps, its first opening and jumps over 2 deg), max Mach, apogee."""
        res, t0 = self.result, self.t_liftoff_sim_s
        out = [("rail exit", res.t_rail_exit_s - t0), ("burnout", res.model.motor.burn_time_s - t0)]
        b = self.brake_schedule
        if b is not None:
            ts, a = np.asarray(b.t_s, float), np.asarray(b.angle_deg, float)
            steps = [i for i in range(1, len(ts)) if a[i] != a[i - 1] and
                     (ts[i] == ts[i - 1] or abs(a[i] - a[i - 1]) > 2.0)]
            first = int(np.argmax(a > BRAKE_ON_DEG)) if np.any(a > BRAKE_ON_DEG) else None
            if first is not None and first not in steps:
                steps.insert(0, first)
            for i in sorted(steps)[:12]:
                out.append((f"brakes {a[i]:.0f} deg", float(ts[i]) - t0))
        mach = res.series("mach")
        out.append((f"max Mach {mach.max():.2f}", float(res.t[int(np.argmax(mach))]) - t0))
        out.append(("apogee", self.t_apogee_sim_s))
        return out

    def to_dict(self) -> dict:
        """JSON-ready figures (SI units, names carry the unit)."""
        return {
            "rocket": self.rocket, "log": self.log_source,
            "apogee_measured_m": self.apogee_measured_m, "apogee_sim_m": self.apogee_sim_m,
            "apogee_error_m": self.apogee_error_m, "apogee_error_pct": self.apogee_error_pct,
            "t_apogee_measured_s": self.t_apogee_measured_s, "t_apogee_sim_s": self.t_apogee_sim_s,
            "t_apogee_error_s": self.t_apogee_error_s, "t_liftoff_sim_s": self.t_liftoff_sim_s,
            "brakes": self.brakes, "window_s": list(self.window_s) if self.window_s else None,
            "rms_residual": {k: r.rms for k, r in self.residuals.items()},
            "residuals": {k: {"unit": r.unit, "rms": r.rms, "bias": r.bias, "n": r.n,
                              "t0_s": r.t0_s, "t1_s": r.t1_s} for k, r in self.residuals.items()},
            "log_dropped_nan_rows": self.log.dropped_nan_rows, "log_notes": list(self.log.notes),
            "apogee_note": self.apogee_note,
        }

    def plot(self, folder):
        """Overlay plots in ``folder`` (see :func:`apogee_ctl.plotting.compare.plot_comparison`)."""
        from apogee_ctl.plotting.compare import plot_comparison
        return plot_comparison(self, folder)


def _sim_channel(res: FlightResult, name: str) -> np.ndarray:
    return res.series("vz") if name == "vz" else res.series(name)


def sim_liftoff_time(res: FlightResult) -> float:
    """First time the simulated rocket has moved :data:`LIFTOFF_TRAVEL_M` along the rail [s]."""
    travel = res.series("rail_travel")
    k = np.flatnonzero(travel > LIFTOFF_TRAVEL_M)
    if k.size == 0:
        return 0.0
    i = int(k[0])
    if i == 0:
        return float(res.t[0])
    return float(np.interp(LIFTOFF_TRAVEL_M, travel[i - 1:i + 1], res.t[i - 1:i + 1]))


def schedule_from_log(model: FlightModel, log: FlightLog, t_liftoff_s: float) -> BrakeSchedule | None:
    """The log's ``brake_angle`` channel as a schedule in time since ignition, or None when the
    log has no such channel or never deploys the brakes.

    Raises
    ------
    ModelError
        Brakes deployed on a rocket without ``[air_brakes]``, or an angle more than
        :data:`BRAKE_TOL_DEG` outside the brakes' range.
    """
    if not log.has("brake_angle"):
        return None
    b = log["brake_angle"]
    deg = np.degrees(np.asarray(b.values, float))
    if not np.any(deg > BRAKE_ON_DEG):
        return None
    if model.cfg.air_brakes is None:
        raise ModelError(log.source, "brake_angle", f"the log deploys brakes but the rocket in "
                                                    f"{model.cfg.source} has no [air_brakes]")
    hi = np.degrees(model.brake_angle_max_rad)
    bad = (deg < -BRAKE_TOL_DEG) | (deg > hi + BRAKE_TOL_DEG)
    if np.any(bad):
        raise ModelError(log.source, "brake_angle", f"angle {deg[bad][0]:.2f} deg at {b.t[bad][0]:.2f} s "
                                                    f"outside [0, {hi:.1f}] deg")
    return BrakeSchedule(tuple(np.asarray(b.t, float) + t_liftoff_s), tuple(np.clip(deg, 0.0, hi)),
                         f"{log.source}: brake_angle")


def compare(model: FlightModel, log: FlightLog, dt: float = 0.01, p=None, brake: BrakeSchedule | None = None,
            window: tuple | None = None) -> Comparison:
    """Simulate ``model`` as planned and compare it with ``log``.

    Parameters
    ----------
    model : FlightModel
    log : FlightLog
        Must hold ``altitude_agl`` (for the apogee).
    dt : float
        RK4 step [s].
    p : array_like, optional
        Model parameters; nominal when omitted.
    brake : BrakeSchedule, optional
        Brake schedule (time since ignition); None: the log's ``brake_angle`` when it deploys
        the brakes (:func:`schedule_from_log`), else shut.
    window : (float, float), optional
        Residuals only within ``t0 <= t <= t1`` [s since liftoff].
    """
    apogee, t_apogee, note = measured_apogee(log)    # no lift-off: a ModelError
    res = simulate(model, p=p, dt=dt, brake=brake)
    t_lo = sim_liftoff_time(res)
    how = brake.source if brake is not None else "shut"
    if brake is None and (from_log := schedule_from_log(model, log, t_lo)) is not None:
        brake, how = from_log, "log brake_angle"
        res = simulate(model, p=p, dt=dt, brake=brake)   # the brakes are shut on the rail: same liftoff
    w0, w1 = window if window is not None else (0.0, np.inf)
    t_sim = res.t - t_lo
    residuals = {}
    for name in COMPARED:
        if not log.has(name):
            continue
        ch = log[name]
        t1 = min(float(t_sim[-1]), float(ch.t[-1]))
        sel = (ch.t >= max(0.0, w0)) & (ch.t <= min(t1, w1))
        if sel.sum() < 2:
            continue
        d = np.interp(ch.t[sel], t_sim, _sim_channel(res, name)) - ch.values[sel]
        residuals[name] = ChannelResidual(name, ch.unit, float(np.sqrt(np.mean(d * d))), float(np.mean(d)),
                                          int(sel.sum()), float(ch.t[sel][0]), float(ch.t[sel][-1]))
    if window is not None and not residuals:      # a window the flight never entered: nothing compared
        spans = [f"{n} {max(0.0, float(log[n].t[0])):.2f}-{min(float(t_sim[-1]), float(log[n].t[-1])):.2f} s"
                 for n in COMPARED if log.has(n)]
        raise ModelError(log.source, "--window", f"{w0:g}:{w1:g} s after liftoff holds fewer than two samples of "
                         f"every compared channel (the log and the simulation overlap in: {', '.join(spans) or 'none'})"
                         ": expected a window inside the flight")
    return Comparison(rocket=model.cfg.name, log_source=log.source,
                      apogee_measured_m=math.nan if apogee is None else apogee, apogee_sim_m=float(res.apogee_agl_m),
                      t_apogee_measured_s=math.nan if t_apogee is None else t_apogee,
                      t_apogee_sim_s=float(res.t_apogee_s - t_lo),
                      t_liftoff_sim_s=t_lo, residuals=residuals, brakes=how, brake_schedule=brake,
                      window_s=None if window is None else (float(w0), float(w1)), result=res, log=log,
                      apogee_note=note)

