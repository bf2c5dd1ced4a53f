"""Offline brake schedule to a target apogee, verified on the full 6-DoF, and the braking envelope.

:func:`optimize_schedule` solves the NLP of :class:`apogee_ctl.control.ocp.BrakeOCP` (planar zero-alpha
coast model derived from ``model.f_coast``) from the burnout state of the full simulation, then
flies the schedule in the 6-DoF simulator. The reduced model misses the small trim angle of attack
of the full flight (~1.6 m of apogee unbraked), so the gap is closed by re-targeting: the NLP is
solved again for ``target + (target - verified)`` until the verified apogee is within ``tol_m``
(each iteration is recorded). The reachable band is taken from the full simulator: the unbraked
flight and the NLP's full-brake schedule (brakes opened at the servo rate when the Mach lockout
ends). Outside the band the answer is brakes shut (``shortfall_m``) or full brakes (``excess_m``).

:func:`envelope` and :func:`marginal_apogee` map where braking pays: the apogee against a step
deployment's start time and angle, and the metres of apogee removed per degree-second of extra
brake along the flight (finite differences of short pulses in the full simulator).
"""
from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

from apogee_ctl.model.dynamics import FlightModel
from apogee_ctl.errors import ModelError, SolverError
from .ocp import BrakeOCP, BrakePlan
from apogee_ctl.model.simulate import BrakeSchedule, BrakeStep, FlightResult, simulate, stepper
from apogee_ctl.model.accept import flight_model

__all__ = ["BrakeOCP", "BrakePlan", "Retarget", "OptimizeResult", "optimize_schedule", "burnout_state",
           "Envelope", "envelope", "Marginal", "marginal_apogee"]


@dataclass(frozen=True)
class Retarget:
    """One NLP solve of the re-targeting loop: the target given to the NLP, its predicted apogee
    and the full 6-DoF apogee of its schedule [m]."""

    nlp_target_m: float
    apogee_predicted_m: float
    apogee_verified_m: float
    solver_status: str
    solve_s: float


@dataclass(frozen=True)
class OptimizeResult:
    """The optimised schedule and its verification.

    Attributes
    ----------
    target_m : float
        Requested apogee AGL [m].
    plan : BrakePlan
        The last NLP answer (reduced model).
    schedule : BrakeSchedule
        The schedule flown (brakes shut from burnout to the end of the Mach lockout) [deg].
    apogee_predicted_m : float
        The NLP's (reduced model's) apogee of ``plan`` [m].
    apogee_verified_m : float
        The full 6-DoF apogee of ``schedule`` [m].
    feasible : bool
        The target lies inside the full simulator's reachable band.
    shortfall_m, excess_m : float
        Target minus the unbraked apogee / full-brake apogee minus the target, when infeasible [m].
    solver_status : str
        IPOPT's ``return_status`` of the last solve (or ``not_solved:...`` when infeasible).
    solve_s : float
        NLP wall time summed over the re-targeting iterations [s].
    iterations : tuple of Retarget
        The re-targeting history (empty when infeasible).
    unbraked_apogee_m, full_brakes_apogee_m : float
        The reachable band from the full simulator [m].
    reduced_gap_m : float
        Full minus reduced apogee of the first NLP schedule [m] (the reduction's error).
    flight : FlightResult
        The verifying 6-DoF flight.
    """

    target_m: float
    plan: BrakePlan
    schedule: BrakeSchedule
    apogee_predicted_m: float
    apogee_verified_m: float
    feasible: bool
    shortfall_m: float
    excess_m: float
    solver_status: str
    solve_s: float
    iterations: tuple
    unbraked_apogee_m: float
    full_brakes_apogee_m: float
    reduced_gap_m: float
    flight: FlightResult

    def to_dict(self) -> dict:
        """JSON-ready summary (SI units; ``schedule`` as ``[t_s, angle_deg]`` pairs).

        Returns
        -------
        dict
            Plain JSON-ready data.
        """
        return {
            "target_m": self.target_m,
            "apogee_predicted_m": self.apogee_predicted_m,
            "apogee_verified_m": self.apogee_verified_m,
            "feasible": self.feasible,
            "shortfall_m": self.shortfall_m,
            "excess_m": self.excess_m,
            "solver_status": self.solver_status,
            "solve_s": self.solve_s,
            "unbraked_apogee_m": self.unbraked_apogee_m,
            "full_brakes_apogee_m": self.full_brakes_apogee_m,
            "reduced_gap_m": self.reduced_gap_m,
            "t_unlock_s": self.plan.t_unlock_s,
            "t_apogee_s": self.flight.t_apogee_s,
            "retarget": [vars(r) for r in self.iterations],
            "schedule": [[float(t), float(a)] for t, a in zip(self.schedule.t_s, self.schedule.angle_deg)],
        }

    def plot(self, folder):
        """Write the schedule plot into ``folder`` (see :mod:`apogee_ctl.plotting.optimize`).

        Parameters
        ----------
        folder : str or pathlib.Path
            Folder the figure is written into.

        Returns
        -------
        list of pathlib.Path
            The files written.
        """
        from apogee_ctl.plotting.optimize import plot_schedule
        return plot_schedule(self, folder)


def burnout_state(model: FlightModel, p=None, dt: float = 0.01) -> tuple[np.ndarray, float, FlightResult]:
    """The full 13-state at burnout [SI], its time [s] and the unbraked flight it came from.

    Parameters
    ----------
    model : FlightModel
        The rocket.
    p : array_like, optional
        Model parameters [SI units of ``model.param_names``]; nominal when omitted.
    dt : float
        Simulator step [s].

    Returns
    -------
    tuple
        ``(x, t_burnout_s, flight)``: the 13-state at burnout [SI units of
        :data:`~apogee_ctl.model.dynamics.STATES`], its time [s] and the unbraked
        :class:`~apogee_ctl.model.simulate.FlightResult`.
    """
    flight = simulate(model, p=p, dt=dt)
    k = stepper(model, dt).n_boost
    if k >= len(flight.t):
        raise SolverError(f"the flight of {model.cfg.name} reaches apogee at {flight.t_apogee_s:.2f} s, before burnout "
                          f"at {model.motor.burn_time_s:.2f} s: there is no coast for the brakes")
    return flight.x[k].copy(), float(flight.t[k]), flight


def optimize_schedule(model: FlightModel, target_m: float, ocp: BrakeOCP | None = None, p=None,
                      retarget_iters: int = 3, tol_m: float = 0.05, dt: float = 0.01,
                      **ocp_options) -> OptimizeResult:
    """Brake schedule from burnout to apogee ``target_m``, verified on the full 6-DoF.

    Parameters
    ----------
    model : FlightModel
    target_m : float
        Apogee AGL [m].
    ocp : BrakeOCP, optional
        A built problem to reuse (its options apply); else one is built with ``ocp_options``.
    p : array_like, optional
        Model parameters [SI units of ``model.param_names``] (nominal when omitted).
    retarget_iters : int
        Extra NLP solves allowed to close the reduced-vs-full gap.
    tol_m : float
        Stop re-targeting when the verified apogee is this close to the target [m].
    dt : float
        Simulator step [s].
    **ocp_options
        Passed to :class:`BrakeOCP` (``n_intervals``, ``mach_limit``, ``w_mid`` ...).

    Returns
    -------
    OptimizeResult

    Raises
    ------
    SolverError
        IPOPT failed (its status in the message); never a made-up schedule.
    """
    model = flight_model(model)
    if not math.isfinite(target_m) or target_m <= 0:
        raise ModelError("optimize", "target_m", f"expected an apogee > 0 m, got {target_m}")
    if retarget_iters < 0 or not tol_m > 0:
        raise ModelError("optimize", "retarget_iters/tol_m", "expected retarget_iters >= 0 and tol_m > 0")
    p = model.p_default if p is None else np.asarray(p, dtype=float)
    ocp = ocp if ocp is not None else BrakeOCP(model, p=p, **ocp_options)
    xb, tb, unbraked = burnout_state(model, p, dt)

    def fly(plan):
        sched = plan.schedule(tb)
        return sched, simulate(model, p=p, brake=sched, dt=dt)

    full_plan = ocp.solve(xb, -1e9, t0_s=tb, p=p)          # below anything: the full-brake answer
    full_sched, full_flight = fly(full_plan)
    ap_hi, ap_lo = unbraked.apogee_agl_m, full_flight.apogee_agl_m

    def infeasible(plan, sched, flight, short, exc, status):
        return OptimizeResult(float(target_m), plan, sched, plan.apogee_predicted_m, flight.apogee_agl_m,
                              False, short, exc, status, plan.solve_s, (), ap_hi, ap_lo,
                              flight.apogee_agl_m - plan.apogee_predicted_m, flight)

    shut = ocp.solve(xb, 1e9, t0_s=tb, p=p)                 # above anything: brakes shut
    if target_m >= ap_hi:
        sched, _ = fly(shut)
        return infeasible(shut, sched, unbraked, target_m - ap_hi, 0.0, "not_solved:above_unbraked")
    if target_m <= ap_lo:
        return infeasible(full_plan, full_sched, full_flight, 0.0, ap_lo - target_m, "not_solved:below_full_brakes")

    # first guess of the reduction's error: the unbraked flight's (it varies a little with braking)
    gap0 = ap_hi - shut.apogee_predicted_m
    history, nlp_target, warm, gap = [], float(target_m) - gap0, None, None
    for _ in range(retarget_iters + 1):
        plan = ocp.solve(xb, nlp_target, t0_s=tb, warm_start=warm, p=p)
        sched, flight = fly(plan)
        history.append(Retarget(nlp_target, plan.apogee_predicted_m, flight.apogee_agl_m,
                                plan.solver_status, plan.solve_s))
        if gap is None:
            gap = flight.apogee_agl_m - plan.apogee_predicted_m
        err = target_m - flight.apogee_agl_m
        if abs(err) < tol_m:
            break
        nlp_target += err
        warm = plan if plan.feasible else None
    return OptimizeResult(float(target_m), plan, sched, plan.apogee_predicted_m, flight.apogee_agl_m, True,
                          0.0, 0.0, plan.solver_status, sum(h.solve_s for h in history), tuple(history),
                          ap_hi, ap_lo, gap, flight)


# ------------------------------------------------------------------------------ envelope
@dataclass(frozen=True)
class Envelope:
    """Full 6-DoF apogee [m] of step deployments: ``apogee_m[i, j]`` for brakes opened to
    ``angle_deg[j]`` at ``t_on_s[i]`` (instantaneously, held to apogee)."""

    t_on_s: np.ndarray
    angle_deg: np.ndarray
    apogee_m: np.ndarray
    unbraked_apogee_m: float
    t_burnout_s: float


def envelope(model: FlightModel, t_on_s=None, angle_deg=None, p=None, dt: float = 0.01) -> Envelope:
    """Apogee against deployment start time and angle (a grid of full simulations with
    :class:`~apogee_ctl.model.simulate.BrakeStep`).

    Parameters
    ----------
    model : FlightModel
        The rocket.
    t_on_s : array_like, optional
        Deployment times [s]; default 16 from burnout to 90 % of the unbraked apogee time.
    angle_deg : array_like, optional
        Brake angles [deg]; default 10 .. max in 6 steps.
    p : array_like, optional
        Model parameters [SI units of ``model.param_names``]; nominal when omitted.
    dt : float
        Simulator step [s].

    Returns
    -------
    Envelope
        Full 6-DoF apogee [m] on the grid of deployment times and angles.
    """
    _, tb, unbraked = burnout_state(model, p, dt)
    t_on = np.linspace(tb, tb + 0.9 * (unbraked.t_apogee_s - tb), 16) if t_on_s is None else np.asarray(t_on_s, float)
    ang = np.linspace(10.0, math.degrees(model.brake_angle_max_rad), 6) if angle_deg is None else np.asarray(angle_deg, float)
    ap = np.array([[simulate(model, p=p, brake=BrakeStep(float(a), float(t)), dt=dt).apogee_agl_m for a in ang]
                   for t in t_on])
    return Envelope(t_on, ang, ap, unbraked.apogee_agl_m, tb)


@dataclass(frozen=True)
class Marginal:
    """Apogee removed per degree-second of extra brake angle [m/(deg s)] at ``t_s`` (pulse
    centres), about the ``base`` schedule whose full 6-DoF apogee is ``base_apogee_m``."""

    t_s: np.ndarray
    m_per_deg_s: np.ndarray
    base_apogee_m: float
    pulse_deg: float
    width_s: float


def marginal_apogee(model: FlightModel, base: BrakeSchedule | None = None, t_s=None, pulse_deg: float = 2.0,
                    width_s: float = 0.5, p=None, dt: float = 0.01) -> Marginal:
    """Metres of apogee removed per degree-second of braking along the flight.

    A pulse of ``pulse_deg`` over ``width_s`` (a whole number of simulator steps, placed between
    step starts so the sampled schedule holds exactly that many) is added to ``base`` (unbraked when
    omitted; where the base is within ``pulse_deg`` of the stop the pulse is subtracted) and the
    change of the full 6-DoF apogee is divided by the pulse's degree-seconds. About an unbraked base
    this is small early on only because the plates' drag grows like sin^3 of the angle.

    Parameters
    ----------
    model : FlightModel
        The rocket.
    base : BrakeSchedule, optional
        Schedule the pulses are added to; unbraked when None.
    t_s : array_like, optional
        Pulse centres [s]; default every ``width_s`` from burnout to the unbraked apogee.
    pulse_deg : float
        Pulse height [deg].
    width_s : float
        Pulse width [s], rounded to whole simulator steps.
    p : array_like, optional
        Model parameters [SI units of ``model.param_names``]; nominal when omitted.
    dt : float
        Simulator step [s].

    Returns
    -------
    Marginal
        Apogee removed per degree-second [m/(deg s)] at each pulse centre.
    """
    _, tb, unbraked = burnout_state(model, p, dt)
    base = BrakeSchedule((tb,), (0.0,)) if base is None else base
    ap0 = simulate(model, p=p, brake=base, dt=dt).apogee_agl_m
    n = max(1, int(round(width_s / dt)))
    t_end = unbraked.t_apogee_s
    t_s = np.arange(tb + width_s / 2, t_end - width_s, width_s) if t_s is None else np.asarray(t_s, float)
    hi = math.degrees(model.brake_angle_max_rad)
    out = []
    for tc in t_s:
        k0 = int(round((tc - width_s / 2 - tb) / dt))
        t0 = tb + (k0 - 0.5) * dt if k0 > 0 else tb - 0.5 * dt
        t1 = t0 + n * dt
        inside = base.angles(np.linspace(t0, t1, 16))
        sign = 1.0 if np.degrees(inside).max() + pulse_deg <= hi else -1.0
        sched = _with_pulse(base, t0, t1, sign * pulse_deg)
        ap = simulate(model, p=p, brake=sched, dt=dt).apogee_agl_m
        out.append(-(ap - ap0) / (sign * pulse_deg * n * dt))
    return Marginal(np.asarray(t_s), np.array(out), ap0, pulse_deg, n * dt)


def _with_pulse(base: BrakeSchedule, t0: float, t1: float, delta_deg: float) -> BrakeSchedule:
    eps = 1e-6
    knots = sorted(set(base.t_s) | {t0 - eps, t0, t1 - eps, t1})
    knots = np.array(knots)
    ang = np.degrees(base.angles(knots)) + np.where((knots >= t0) & (knots <= t1 - eps / 2), delta_deg, 0.0)
    return BrakeSchedule(tuple(knots), tuple(np.clip(ang, 0.0, None)), "<pulse>")
