"""Open-loop baselines of the closed-loop study: brake tables flown without a flight computer.

The seed's 50 deg timer and the offline optimal schedule (:mod:`apogee_ctl.control.optimize`) are both
tables of the nominal flight: computed once (:func:`nominal_baselines`) and passed on to
whoever flies them. The full-brake edge of the reachable band is a table of each dispersed
flight (:func:`full_brake_schedule`). All open at the servo rate.
"""
from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

from apogee_ctl.model.dynamics import FlightModel
from apogee_ctl.errors import ModelError, SolverError
from apogee_ctl.numerics.compiled import PerModel
from apogee_ctl.numerics.integrators import find_crossing
from apogee_ctl.control.optimize import optimize_schedule
from apogee_ctl.model.simulate import BrakeSchedule, simulate
from .servo import ActuatorOptions

__all__ = ["TIMER_ANGLE_DEG", "Baselines", "timer_schedule", "offline_schedule", "full_brake_schedule",
           "deployment_time", "full_brake_ramp", "nominal_baselines"]

#: The seed's timer opens the brakes to this angle [deg].
TIMER_ANGLE_DEG = 50.0
#: Samples past the settle time whose Mach number is asked first (a subsonic rocket opens among them).
_FIRST_SAMPLES = 16
_OUTPUTS = PerModel("baselines.outputs")


@dataclass(frozen=True)
class Baselines:
    """The open-loop schedules of the nominal flight (None: not computed or unavailable).

    Attributes
    ----------
    timer : BrakeSchedule or None
        :func:`timer_schedule`.
    offline : BrakeSchedule or None
        :func:`offline_schedule`.
    """

    timer: BrakeSchedule | None = None
    offline: BrakeSchedule | None = None

    def schedule(self, name: str) -> BrakeSchedule:
        """The schedule called ``name`` ("timer" or "offline"); a :class:`ModelError` if absent."""
        sched = getattr(self, name, None) if name in ("timer", "offline") else None
        if sched is None:
            raise ModelError("baselines", name, "expected a computed timer or offline schedule (nominal_baselines)")
        return sched


def _ramp(t_on, angle_deg, rate_deg_s) -> BrakeSchedule:
    """Shut until ``t_on`` [s], then to ``angle_deg`` at the servo rate, held."""
    return BrakeSchedule((0.0, t_on, t_on + angle_deg / rate_deg_s), (0.0, 0.0, angle_deg), "ramp")


def _rate_deg_s(model: FlightModel, actuator: ActuatorOptions) -> float:
    return actuator.rate_deg_s or model.cfg.air_brakes.rate_deg_s


def timer_schedule(model: FlightModel, target: float, angle_deg: float = TIMER_ANGLE_DEG,
                   actuator: ActuatorOptions = ActuatorOptions()) -> BrakeSchedule:
    """The seed's open-loop timer: ``angle_deg`` from a fixed time on (reached at the servo rate),
    the time chosen on the full simulator so that the nominal flight hits ``target`` [m]
    (:func:`~apogee_ctl.numerics.integrators.find_crossing`, regula falsi on the deployment time, to 1e-6 m)."""
    rate = _rate_deg_s(model, actuator)
    lo, hi = model.motor.burn_time_s, 25.0
    def miss(t_on):
        return simulate(model, brake=_ramp(t_on, angle_deg, rate)).apogee_agl_m - target
    m_lo, m_hi = miss(lo), miss(hi)
    if m_lo > 0 or m_hi < 0:
        raise SolverError(f"no {angle_deg} deg timer reaches {target} m on the nominal flight")
    t_on = find_crossing(miss, lo, hi, g_lo=m_lo, g_hi=m_hi, ftol=1e-6, xtol=1e-9, max_iter=40)
    if not t_on.converged:
        raise SolverError(f"the {angle_deg} deg timer for {target} m did not converge in 40 flights")
    return _ramp(float(t_on), angle_deg, rate)


def offline_schedule(model: FlightModel, target: float, actuator: ActuatorOptions = ActuatorOptions()) -> BrakeSchedule:
    """The offline optimal schedule of the nominal flight (:func:`apogee_ctl.control.optimize.optimize_schedule`,
    the same Mach lockout); raises :class:`SolverError` when it fails."""
    res = optimize_schedule(model, target, mach_limit=actuator.mach_limit)
    if not res.feasible:
        raise SolverError(f"offline schedule infeasible for {target} m: {res.solver_status}")
    return res.schedule


def nominal_baselines(model: FlightModel, target: float, actuator: ActuatorOptions = ActuatorOptions(),
                      names=("timer", "offline")) -> tuple[Baselines, dict]:
    """The baselines ``names`` of the nominal flight, and why any could not be made
    (``{name: message}``)."""
    made, errors = {}, {}
    for name in names:
        try:
            made[name] = (timer_schedule(model, target, TIMER_ANGLE_DEG, actuator) if name == "timer"
                          else offline_schedule(model, target, actuator))
        except (SolverError, ModelError) as exc:
            errors[name] = f"baseline unavailable: {exc}"
    return Baselines(**made), errors


def deployment_time(model: FlightModel, unbraked, actuator: ActuatorOptions = ActuatorOptions()) -> float:
    """The first instant the true flight lets the brakes open: burnout + settle time, true Mach
    below the limit [s] (the apogee's time when it never does).

    Parameters
    ----------
    model : FlightModel
    unbraked : FlightResult
        The flight with the brakes shut.
    actuator : ActuatorOptions
        The lockout (settle time, Mach limit).

    Returns
    -------
    float
        Time since ignition [s].
    """
    r = unbraked
    late = np.nonzero(r.t >= model.motor.burn_time_s + actuator.settle_s)[0]
    if not late.size:
        return float(r.t[-1])
    # the Mach number where the brakes may open, the first samples there first (a subsonic rocket
    # opens among them): the outputs of every sample cost more than the flight itself
    i_mach = model.out_index("mach")
    first = late[:_FIRST_SAMPLES]
    y = _OUTPUTS.get(model, len(first), lambda: model.y.map(len(first)))
    ok = np.array(y(r.t[first][None, :], r.x[first].T, r.u[first].T, r.p))[i_mach] <= actuator.mach_limit
    if not ok.any():
        first, ok = late, r.series("mach")[late] <= actuator.mach_limit
    return float(r.t[first[np.argmax(ok)]]) if ok.any() else float(r.t[-1])


def full_brake_ramp(model: FlightModel, t_open: float, actuator: ActuatorOptions = ActuatorOptions(),
                    angle_deg: float | None = None) -> BrakeSchedule:
    """Shut until ``t_open`` [s], then to ``angle_deg`` (default the brakes' travel) at the servo rate.

    Parameters
    ----------
    model : FlightModel
    t_open : float
        Time the brakes start opening [s].
    actuator : ActuatorOptions
        The servo rate (the rocket file's when not set).
    angle_deg : float, optional
        The full angle [deg].

    Returns
    -------
    BrakeSchedule
    """
    full = math.degrees(model.brake_angle_max_rad) if angle_deg is None else angle_deg
    return _ramp(t_open, full, _rate_deg_s(model, actuator))


def full_brake_schedule(model: FlightModel, p, actuator: ActuatorOptions = ActuatorOptions()) -> tuple[BrakeSchedule, float]:
    """Full brakes as soon as the true flight allows (burnout + settle time, true Mach below the
    limit), at the servo rate: the lower edge of the reachable band. Also returns the unbraked
    apogee [m]."""
    res = simulate(model, p=p)
    return full_brake_ramp(model, deployment_time(model, res, actuator), actuator), res.apogee_agl_m
