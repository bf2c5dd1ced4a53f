"""The real-time transcription of the brake problem: shrinking-horizon NMPC of the brake angle.

The problem is :class:`apogee_ctl.control.brakeproblem.BrakeProblem` (the same statement
:mod:`apogee_ctl.control.ocp` transcribes offline), here with a soft terminal (a hard terminal altitude
made SQP fail near the end, CASADI-NOTES) on the planar coast reduction
:class:`~apogee_ctl.model.reduced.PlanarCoast`. Each step re-plans over the remaining coast to apogee:
single shooting over ``N`` node angles on a uniform grid (linear in between, each interval
:func:`~apogee_ctl.control.brakeproblem.brake_interval`), free time to apogee ``T`` with ``v_z(T) = 0``
kept hard; the servo's angle and rate limits are bounds and linear constraints (in each QP the
rate limit at the plan's time to apogee before the step: one row a node, :func:`~apogee_ctl.control.qp.qp_constraint_sparsity`). Each step is one
Gauss-Newton SQP iteration (real-time iteration) on the problem's least-squares residuals
(:meth:`~apogee_ctl.control.brakeproblem.BrakeProblem.residuals`), warm-started from the last plan
shifted to now; the roll-out, the residuals and their Jacobians are one CasADi
function (``ca.jacobian``) compiled to C, the QP is solved by ``qrqp``, at most
``MpcSettings.qp_step_iter`` iterations a step (a QP that needs more holds the plan for the step,
counted as a fallback and in ``Nmpc.qp_resumed``, and goes on with the next step from its iterate
and multipliers) and ``MpcSettings.qp_max_iter`` in all (a QP stopped there falls back like a
failed one, counted in ``Nmpc.qp_capped``), its active set started cold or, with ``MpcSettings.qp_warm_start``, from
the last QP's multipliers shifted with the plan (those whose bound the shifted plan still
touches: :func:`apogee_ctl.control.qp.warm_active_set_function`). The first plan is made
while the brakes are still locked out (the flight computer holds the lockout): Gauss-Newton
iterations from a mid-angle guess, one a control step (:meth:`Nmpc.seed_step`: no step costs
more than one iteration), each plan from the third on checked in the step after it and kept when
it meets its apogee's ``v_z = 0`` and the target, then iterated on while the brakes stay locked;
IPOPT on the same roll-out when they do not converge. A failed
solve or a solve over the time budget falls back to the last feasible plan and is counted. The
command is the plan's first node through a play sized in apogee (:func:`command_play`): the
estimate's noise, which moves the first node from step to step, does not move the servo.

Deviation from CASADI-NOTES' prototype (``sqpmethod`` + ``qrqp``): measured here, ``sqpmethod``'s
exact Hessian of the interpreted NLP took ~10 ms a step (5 ms Hessian, 2 ms Jacobians, 2.6 ms QP);
the compiled Gauss-Newton step takes ~1.3-2 ms.
"""
from __future__ import annotations

import math
import time
from dataclasses import dataclass, replace

import casadi as ca
import numpy as np

from .brakeproblem import BrakeProblem, brake_interval
from apogee_ctl.model.aero import brake_plate_cd
from apogee_ctl.numerics.compiled import PerModel, compiled
from apogee_ctl.model.dynamics import FlightModel
from apogee_ctl.numerics.integrators import find_crossing
from apogee_ctl.model.reduced import CORRECTED_PARAMS, corrected_params
from .qp import (QP_MAX_ITER, QP_SEED_STEP_ITER, QP_STEP_ITER, WARM_ACTIVE_TOL, at_active_bounds, qp_constraint_sparsity, rate_differences, rate_row_bounds,
                 saturated, shift_multipliers, warm_active_set_function)

__all__ = ["CORRECTED_PARAMS", "MpcSettings", "MpcStep", "Nmpc", "at_active_bounds", "command_play", "plan_can_absorb", "plate_law_function",
           "predict_apogee", "qp_constraint_sparsity", "saturated", "shift_multipliers",
           "warm_active_set_function", "QP_MAX_ITER", "QP_SEED_STEP_ITER", "QP_STEP_ITER",
           "WARM_ACTIVE_TOL"]

T_BOUNDS_S = (0.1, 60.0)  #: the plan's time to apogee is kept in this range [s]


#: The first plan's steps at most, one a control step: its Gauss-Newton iterations and the checks
#: of their plans that failed (a QP spread over steps counts once). On 80 dispersed flights (seed
#: 0, nominal and realistic) a plan that was kept took at most 5 iterations and 2 failed checks [-]
SEED_ITERATIONS = 8
#: From this iteration on each iteration's plan is checked in the step after it (a roll-out alone)
#: and kept when it meets the check: the first two move the time to apogee by seconds from its
#: guess, from the third the plan's climb rate at its apogee is within 0.01 m/s of 0 and its
#: apogee within 0.2 m of the target (6 dispersed flights, the iteration's own estimate) [-]
SEED_MIN_ITERATIONS = 3
#: The first plan is kept when its climb rate at its apogee is within this [m/s] (each iteration
#: starts from a new estimate: a plan of a moving state is never converged to 1e-3)
SEED_VZ_TOL_MPS = 0.05
#: ... and its apogee within this of the target, unless the plan sits at the bound its miss asks
#: for (:func:`~apogee_ctl.control.qp.saturated`): a plan on its way to a bound (a target out of
#: reach; the drag's slope vanishes at a shut plate, so its last nodes move slowly) is not kept,
#: its unlocked steps would start with a QP of many iterations. Converged plans inside the band
#: meet the target to 0.2 m [m]
SEED_APOGEE_TOL_M = 2.0
PLATE_DU_FLOOR = 1e-6  #: floor of the plate law's slope in :func:`command_play` [1/rad]
PLAY_BOUND_TOL_RAD = 1e-6  #: a plan's node this near the travel's end sits at it (:func:`plan_can_absorb`; the QP puts an active bound's node on it) [rad]
PLAY_NEWTON_ITERATIONS = 8  #: Newton steps to the play's edge on the plate law, from the last command (60 deg to a node at 0: 1e-8 m) [-]


@dataclass(frozen=True)
class MpcSettings:
    """Options of :class:`Nmpc`.

    Attributes
    ----------
    n_intervals : int
        Shooting intervals over the remaining coast [-].
    substeps : int
        RK4 steps per interval [-].
    time_budget_s : float
        A solve taking longer than this (the thread's CPU time: what a board running nothing
        else would spend, not a shared machine's wall clock) counts as an overrun and falls back [s].
    sqp_iterations : int
        SQP iterations per step (1 = real-time iteration) [-].
    w_rate : float
        :attr:`BrakeProblem.w_rate <apogee_ctl.control.brakeproblem.BrakeProblem>`: servo rate over the
        servo's limit, squared, per second of coast [1/s].
    w_mid : float
        :attr:`BrakeProblem.w_mid`: angle's distance from mid-travel over the travel, squared, per
        second of coast [1/s]: keeps authority both ways for the corrections still to come.
    w_chatter : float
        :attr:`BrakeProblem.w_chatter`: change of rate between intervals [-].
    w_apogee : float
        :attr:`BrakeProblem.w_apogee`: the apogee error's penalty [1/m^2].
    stop_vz_mps : float
        Below this estimated climb rate the last command is held (apogee imminent) [m/s].
    theta_guess_min_rad : float
        Floor on the warm-start angle: the brake drag goes as sin^3, so theta = 0 is a
        stationary point the solver cannot leave [rad].
    command_play_m : float
        Half-width of the play between the plan and the command, in apogee (:func:`command_play`),
        ``command_play_t_ref_s`` or more before apogee, less in proportion nearer (down to
        ``command_play_floor`` of it): the first node of each plan carries the estimate's noise
        from step to step; 0 sends it to the servo as it is [m]. With the offset counted as held
        to apogee (``command_play_nodes = 0``) the play is what a command never moved again would
        cost at most, so it narrows to ``command_play_floor`` of it as apogee nears.
    command_play_t_ref_s : float
        Time to apogee from which the play is its whole width [s].
    command_play_floor : float
        The play's smallest fraction of its width, near apogee [-].
    command_play_nodes : int
        The play counts the command's offset from the plan as held over this many of the plan's
        first nodes (the apogee's sensitivity to them moved together); 0: every node, the offset
        held to apogee. Over one node only, whose interval shortens as apogee nears, a command
        was held ever further from the plan for the same play (brakes shut for the last 7 s of a
        plan at 30 deg) [-].
    qp_warm_start : bool
        Start each QP's active set from the last QP's multipliers shifted to the new nodes
        (:func:`apogee_ctl.control.qp.shift_multipliers`, :func:`apogee_ctl.control.qp.warm_active_set_function`); False: every QP starts cold
        (no bound active). Off: measured over 24 dispersed flights it saved 4 % of the QP
        iterations (most QPs take one) and none of the largest, and over 300 it made 9 more QPs
        fail (no search direction, or the cap) than cold starts did [-].
    qp_max_iter : int
        Most ``qrqp`` iterations of one QP over the steps it is spread over (each one
        factorisation of its KKT system), in whole ``qp_step_iter`` a step: a QP that has not
        converged by then falls back like a failed one and the next starts cold [-].
    qp_step_iter : int
        Most ``qrqp`` iterations in one control step: a QP that needs more holds the last plan
        for the step (a fallback, counted in ``Nmpc.qp_resumed`` too) and the next step goes on
        with the same QP from its iterate and active set, so no step costs more than one
        roll-out and this many iterations; the plan it makes starts at the step that posed it.
        A step without a QP (the filter, the roll-out with its Jacobian) counts as many operations
        as 9.3 QP iterations: at 8 no step counts more than 1.86x that
        (:data:`~apogee_ctl.control.qp.QP_STEP_ITER`) [-].
    qp_seed_step_iter : int
        Most ``qrqp`` iterations in one step of the first plan (:meth:`Nmpc.seed_step`, made
        while the brakes are locked out and shut anyway), spread over steps the same way up to
        ``qp_max_iter`` in all: a lower cap holds the locked steps nearer a step without a QP
        (the median step of a target out of reach) but spreads the first plan's QPs over more
        steps (:data:`~apogee_ctl.control.qp.QP_SEED_STEP_ITER`) [-].
    """

    n_intervals: int = 16
    substeps: int = 2
    time_budget_s: float = 0.02
    sqp_iterations: int = 1
    w_rate: float = 0.01
    w_mid: float = 1.0
    w_chatter: float = 0.0
    w_apogee: float = 1.0
    stop_vz_mps: float = 4.0
    theta_guess_min_rad: float = math.radians(3.0)
    command_play_m: float = 0.0
    command_play_t_ref_s: float = 20.0
    command_play_floor: float = 0.04
    command_play_nodes: int = 0
    qp_warm_start: bool = False
    qp_max_iter: int = QP_MAX_ITER
    qp_step_iter: int = QP_STEP_ITER
    qp_seed_step_iter: int = QP_SEED_STEP_ITER

    def __post_init__(self):
        for name in ("qp_max_iter", "qp_step_iter", "qp_seed_step_iter"):
            v = getattr(self, name)
            if isinstance(v, bool) or not isinstance(v, (int, np.integer)) or v < 1:
                raise ValueError(f"MpcSettings.{name}: expected a whole number of QP iterations >= 1, got {v!r}")

    def qp_step_cap(self, seeding: bool = False) -> int:
        """The QP iterations a step may take: ``qp_step_iter`` (``qp_seed_step_iter`` in a step
        of the first plan, ``seeding``), at most ``qp_max_iter`` [-].

        Parameters
        ----------
        seeding : bool
            A step of the first plan.

        Returns
        -------
        int
        """
        return min(int(self.qp_seed_step_iter if seeding else self.qp_step_iter), int(self.qp_max_iter))

    def qp_step_calls(self, seeding: bool = False) -> int:
        """The steps one QP may be spread over: ``qp_max_iter`` in whole :meth:`qp_step_cap` [-].

        Parameters
        ----------
        seeding : bool
            A QP of the first plan.

        Returns
        -------
        int
        """
        return -(-int(self.qp_max_iter) // self.qp_step_cap(seeding))

    def play_nodes(self) -> int:
        """The plan's first nodes the command's play counts its offset as held over
        (``command_play_nodes``, 0 or more than the plan has: every node) [-].

        Returns
        -------
        int
        """
        k = int(self.command_play_nodes)
        return self.n_intervals if k <= 0 or k > self.n_intervals else k

    def problem(self, model: FlightModel, rate_rad_s: float | None = None) -> BrakeProblem:
        """The :class:`~apogee_ctl.control.brakeproblem.BrakeProblem` these settings state for ``model``
        (the file's brake travel; its rate unless ``rate_rad_s`` [rad/s] is given; no lockout:
        the flight computer holds it).

        Parameters
        ----------
        model : FlightModel
        rate_rad_s : float, optional
            Servo rate limit [rad/s].

        Returns
        -------
        BrakeProblem
        """
        return BrakeProblem.for_model(model, rate_rad_s=rate_rad_s, mach_limit=None, w_mid=self.w_mid,
                                      w_rate=self.w_rate, w_chatter=self.w_chatter, w_apogee=self.w_apogee)


@dataclass(frozen=True)
class MpcStep:
    """One controller step: the command and what it cost.

    Attributes
    ----------
    brake_angle_cmd_rad : float
        Commanded brake angle [rad].
    solve_ms : float
        CPU time of the solve (this thread's) [ms].
    fell_back : bool
        The command came from the last feasible plan.
    status : str
        ``"ok"``, ``"saturated"`` (the target out of reach at the bound the plan sits on: no
        QP), ``"hold"`` or why the step fell back.
    predicted_apogee_m : float
        Apogee of the plan [m].
    """

    brake_angle_cmd_rad: float
    solve_ms: float
    fell_back: bool
    status: str
    predicted_apogee_m: float


class Nmpc:
    """The controller: ``step(t, xr, theta, pcorr, dt_ctrl) -> MpcStep``; keeps its last plan.

    Single shooting over the node angles ``theta_1..theta_N`` (``theta_0`` is the servo's
    angle now; linear in between, so the rate limit ``|theta_k+1 - theta_k| <= rate T/N`` is a
    linear constraint) and the time to apogee ``T``. Each step is one Gauss-Newton SQP iteration
    (real-time iteration) on :meth:`BrakeProblem.residuals
    <apogee_ctl.control.brakeproblem.BrakeProblem.residuals>`: the roll-out, the residuals and their
    Jacobians come from one compiled CasADi function, the QP is solved by ``qrqp``.

    Parameters
    ----------
    model : FlightModel
    target_agl_m : float
        Target apogee above the pad [m].
    settings : MpcSettings
    rate_max_rad_s : float, optional
        Servo rate limit; the rocket file's ``air_brakes.rate_deg_s`` when omitted [rad/s].
    problem : BrakeProblem, optional
        The problem to plan; default ``settings.problem(model, rate_max_rad_s)``. A hard terminal
        becomes an equality row of each QP.
    """

    def __init__(self, model: FlightModel, target_agl_m: float, settings: MpcSettings = MpcSettings(),
                 rate_max_rad_s: float | None = None, problem: BrakeProblem | None = None):
        self.model, self.target, self.s = model, float(target_agl_m), settings
        self.problem = settings.problem(model, rate_max_rad_s) if problem is None else problem
        self.rate_max = self.problem.rate_rad_s
        self.theta_max = self.problem.theta_max_rad
        self.fallbacks = 0
        self.solve_ms: list[float] = []
        self.seed_ms: list[float] = []
        self.plan = None          # (t0, node times [s], node angles [rad], T [s], apogee [m])
        self.command_last = None  # the last command sent [rad] (the play's position)
        self.seeded = False       # the first plan's steps are over (unlocked after it was made, or it failed: the brakes-shut plan)
        self._seed_k, self._seed_T0, self._seed_ms = 0, 0.5, 0.0
        self._seed_pv = None      # the estimate the first plan's last iteration was posed at
        self._seed_check = False  # the next step checks the last iteration's plan
        self._seed_failed = 0     # the checks that failed
        self._seed_kept = False   # the first plan is made; its iterations go on until the unlock
        self.dz_dtheta1 = 0.0     # the last roll-out's apogee sensitivity to its first nodes moved together [m/rad]
        self.theta1_lin = 0.0     # ... and its first node's angle [rad]
        N = settings.n_intervals
        fns = _ocp_functions(model, N, settings.substeps, self.problem)
        self._roll, self._residuals, self._ipopt = fns["roll"], fns["residuals"], fns["ipopt"]
        self._N = N
        hard = self.problem.hard_terminal
        nv = N + 1
        qp_sp = {"h": ca.Sparsity.dense(nv, nv), "a": qp_constraint_sparsity(N, hard)}
        qp_opts = {"print_iter": False, "print_header": False, "error_on_fail": False}
        self._qp = ca.conic("nmpc_qp", "qrqp", qp_sp, {**qp_opts, "max_iter": settings.qp_step_cap()})
        # the first plan's QP: the same QP, fewer iterations a step (the brakes are locked out)
        self._qp_seed = ca.conic("nmpc_qp_seed", "qrqp", qp_sp, {**qp_opts, "max_iter": settings.qp_step_cap(True)})
        self.qp_iters: list[int] = []  # each QP call's qrqp iterations (a step's) [-]
        self.qp_capped = 0               # QPs stopped at qp_max_iter (each a fallback) [-]
        self.qp_resumed = 0              # steps whose QP went on the next step (each a fallback) [-]
        self._resume = None              # the QP a step stopped at qp_step_iter iterations (inputs, iterate, multipliers)
        self._lam = None                 # the last QP's (node times [s], lam_x, lam_a), None: the next QP starts cold
        self._warm = warm_active_set_function(nv + qp_constraint_sparsity(N, hard).size1())
        # rate rows: |theta_k - theta_k-1| <= rate T / N (theta_0 enters through the rows' bounds)
        self._D = np.hstack([rate_differences(N), np.zeros((N, 1))])
        lo, hi = T_BOUNDS_S
        self._ipopt_lbx = np.r_[np.zeros(N), lo]
        self._ipopt_ubx = np.r_[np.full(N, self.theta_max), hi]

    # --------------------------------------------------------------------------- helpers
    def _pvec(self, xr, theta, pcorr):
        return np.concatenate([xr, [theta], pcorr])

    def _store(self, t, th, T, zN):
        tn = t + np.linspace(0, T, self._N + 1)
        self.plan = (t, tn, th.copy(), float(T), float(zN))

    def plan_theta(self, t) -> float:
        """Angle of the last feasible plan (held beyond its end).

        Parameters
        ----------
        t : float
            Time after ignition [s].

        Returns
        -------
        float
            Brake angle [rad].
        """
        return float(np.interp(t, self.plan[1], self.plan[2]))

    def plan_next_node(self, t) -> float:
        """Angle of the last feasible plan's first node after ``t`` (what a successful step
        commands; the last node beyond the plan's end).

        Parameters
        ----------
        t : float
            Time after ignition [s].

        Returns
        -------
        float
            Brake angle [rad].
        """
        _, tn, thn, _, _ = self.plan
        k = int(np.searchsorted(tn, t, side="right"))
        return float(thn[min(k, len(thn) - 1)])

    def plan_apogee(self) -> float:
        """Apogee of the last feasible plan.

        Returns
        -------
        float
            Apogee AGL [m].
        """
        return self.plan[4]

    def seed_step(self, t, xr, brake_angle_rad, pcorr) -> bool | None:
        """One iteration of the first plan (made while the brakes are locked out), a control step
        each, so that no step costs more than one iteration: Gauss-Newton from a mid-angle
        guess, each iteration from the last one's plan shifted to now. From the
        ``SEED_MIN_ITERATIONS``-th on, each iteration's plan is checked in the step after it (a
        roll-out alone, from the estimate the iteration was posed at): it is kept if it meets
        ``v_z(T) = 0`` (within ``SEED_VZ_TOL_MPS``) and the target (within ``SEED_APOGEE_TOL_M``,
        or it sits at the bound its miss asks for), else the iterations go on, each failed check
        counted with them. After ``SEED_ITERATIONS`` iterations and failed checks, or an
        iteration that fails, IPOPT is tried on the same roll-out, else the brakes shut and every
        later step is one real-time iteration from there (the first plan is never made again on the control path). The steps' time is
        summed into one entry of ``seed_ms``. Once made, each further call (the brakes still
        locked) is one real-time iteration from the plan, its QP capped as the first plan's, until
        the first unlocked step (:meth:`step`) ends them.

        Parameters
        ----------
        t : float
            Time after ignition [s].
        xr : array_like
            Estimated reduced state ``(z, v_h, v_z)`` [m, m/s, m/s].
        brake_angle_rad : float
            Servo angle now [rad].
        pcorr : array_like
            Estimated :data:`~apogee_ctl.model.reduced.CORRECTED_PARAMS` [-].

        Returns
        -------
        bool or None
            None while the plan is being made, then whether it was (True on each call after it).
        """
        N = self._N
        xr = np.asarray(xr, dtype=float)
        if self._seed_kept:
            # the first plan made: one real-time iteration a locked step until the unlock (a
            # plan made early goes stale otherwise), its QP capped as the first plan's
            res, _ = self._rti(t, xr, brake_angle_rad, pcorr, iterations=1)
            if res is not None:
                self._store(*res)
            return True
        t0 = time.thread_time()
        done = None
        if self._seed_check:
            # the last iteration's plan checked in a step of its own (one roll-out: a step never
            # holds an iteration and a check), from the estimate that iteration was posed at
            self._seed_check = False
            z, vz, _ = self._roll(self._seed_pv, self.plan[2][1:], self.plan[3])
            z, vz = float(z), float(vz)
            at_bound = saturated(self.plan[2][1:], z, self.target, self.theta_max, self.s.theta_guess_min_rad)
            if abs(vz) < SEED_VZ_TOL_MPS and (abs(z - self.target) < SEED_APOGEE_TOL_M or at_bound):
                done = True
            else:
                self._seed_failed += 1
                if self._seed_k + self._seed_failed >= SEED_ITERATIONS:
                    done = False
        else:
            if self._seed_k == 0 and self._resume is None:
                self._lam = None
                g0 = float(self.model.atmosphere.gravity(0.0))
                self._seed_T0 = min(max(float(xr[2]) / g0 * 0.8, 0.5), 50.0)
                self._store(t, np.r_[brake_angle_rad, np.full(N, 0.5 * self.theta_max)], self._seed_T0, float("nan"))
            resumed = self._resume
            res, _ = self._rti(t, xr, brake_angle_rad, pcorr, iterations=1)
            if res is None and self._resume is not None:     # its QP goes on the next step
                self._seed_ms += 1e3 * (time.thread_time() - t0)
                return None
            self._seed_k += 1
            if res is not None:
                self._store(*res)
                # a QP spread over steps was posed at the estimate of its first step
                self._seed_pv = self._pvec(xr, brake_angle_rad, pcorr) if resumed is None else resumed["pv"]
                self._seed_check = self._seed_k >= min(SEED_MIN_ITERATIONS, SEED_ITERATIONS)
            else:
                done = False
        if done is not None:
            if not done:
                done = self._seed_ipopt(t, xr, brake_angle_rad, pcorr, self._seed_T0)
            if not done:        # no first plan: the brakes shut, one iteration a step from there
                self._store(t, np.r_[brake_angle_rad, np.zeros(N)], self._seed_T0, float("nan"))
                self.seeded = True
            self._seed_kept = done
        self._seed_ms += 1e3 * (time.thread_time() - t0)
        if done is not None:
            self.seed_ms.append(self._seed_ms)
        return done

    def _seed_ipopt(self, t, xr, theta, pcorr, T0) -> bool:
        N = self._N
        v0 = np.r_[np.full(N, 0.5 * self.theta_max), T0]
        n_eq = 1 + self.problem.hard_terminal
        lbg = np.r_[np.zeros(n_eq), np.full(2 * N, -np.inf)]
        ubg = np.r_[np.zeros(n_eq), np.zeros(2 * N)]
        sol = self._ipopt(x0=v0, p=np.r_[self._pvec(xr, theta, pcorr), self.target],
                          lbx=self._ipopt_lbx, ubx=self._ipopt_ubx, lbg=lbg, ubg=ubg)
        v = np.array(sol["x"]).ravel()
        if not (self._ipopt.stats()["success"] and np.all(np.isfinite(v))):
            return False
        zN = float(self._roll(self._pvec(xr, theta, pcorr), v[:N], v[N])[0])
        self._store(t, np.r_[theta, v[:N]], v[N], zN)
        return True

    def _rti(self, t, xr, theta, pcorr, iterations=None):
        """Gauss-Newton SQP iteration(s) from the shifted last plan; ((plan's start [s], angles, T, z_N),
        status) or (None, status). A QP stopped at the step's iteration cap (``qp_step_iter``)
        is continued by the next call instead, from where it stopped (:meth:`_gauss_newton`), the
        plan it makes starting at the step that posed it."""
        N, s = self._N, self.s
        if self._resume is not None:
            r = self._resume
            res, status = self._gauss_newton(r["pv"], r["th"], r["T"], r)
            if res is not None and not np.isfinite(res[2]):
                return None, "non-finite roll-out"
            return (None if res is None else (r["t"], *res)), status
        _, tn, thn, T_old, _ = self.plan
        T = max(tn[-1] - t, 0.1)
        tk = t + np.linspace(0, T, N + 1)
        th = np.interp(tk, tn, thn)
        th[1:] = np.clip(np.maximum(th[1:], s.theta_guess_min_rad), 0, self.theta_max)
        pv = self._pvec(xr, theta, pcorr)
        status, zN = "ok", float("nan")
        for _ in range(iterations or s.sqp_iterations):
            res, status = self._gauss_newton(pv, th, T, None, t)
            if res is None:
                return None, status
            th, T, zN = res
        if not np.isfinite(zN):
            return None, "non-finite roll-out"
        return (t, th, T, zN), status

    def _gauss_newton(self, pv, th, T, resume=None, t=None):
        """One Gauss-Newton iteration from the plan ``th`` (``theta_0..N`` [rad]), ``T`` [s] at
        ``pv``; ``resume``: the QP a step stopped at ``qp_step_iter`` iterations, continued from
        its iterate and active set (the same inputs, so the same QP). A QP not done within
        the step's cap is kept in ``_resume`` (at most ``qp_max_iter`` iterations over the steps).
        ((angles, T, z_N), status) or (None, status)."""
        N, s = self._N, self.s
        t_lo, t_hi = T_BOUNDS_S
        hard = self.problem.hard_terminal
        theta = float(pv[3])
        zN, vzN, J = (np.array(a).ravel() for a in self._roll(pv, th[1:], T))
        zN, vzN = float(zN[0]), float(vzN[0])
        jz, jv = J[:N + 1], J[N + 1:]
        # the apogee's sensitivity to the first nodes moved together (the command's offset held
        # over them) [m/rad], at the roll-out's first node [rad]
        self.dz_dtheta1, self.theta1_lin = float(np.sum(jz[:s.play_nodes()])), float(th[1])
        if resume is None and saturated(th[1:], zN, self.target, self.theta_max, s.theta_guess_min_rad):
            # the target is out of reach on the side the plan's nodes already sit: the QP's
            # answer is that bound; only the time to apogee is moved (v_z(T) = 0, Newton)
            bound = self.theta_max if zN > self.target else 0.0
            dT = -vzN / jv[N]
            zN = zN + float(jz[:N] @ (bound - th[1:])) + float(jz[N]) * dT
            self._lam = None
            return (np.r_[theta, np.full(N, bound)], float(np.clip(T + dT, t_lo, t_hi)), zN), "saturated"
        r, dr, dr_dz = (np.array(a) for a in self._residuals(theta, th[1:], T, zN, self.target))
        r, Jr = r.ravel(), dr + dr_dz @ jz[None, :]      # chain rule through the apogee
        # Gauss-Newton model of the problem's least-squares cost (a small ridge keeps H > 0)
        H = 2 * Jr.T @ Jr + 1e-6 * np.eye(N + 1)
        g = 2 * Jr.T @ r
        rate_lo, rate_hi = rate_row_bounds(theta, th[1:], T, self.rate_max, N)
        rows = [jv[None, :], self._D]
        lba = [[-vzN], rate_lo]
        uba = [[-vzN], rate_hi]
        if hard:
            rows.append(jz[None, :])
            lba.append([self.target - zN])
            uba.append([self.target - zN])
        lbx, ubx = np.r_[-th[1:], t_lo - T], np.r_[self.theta_max - th[1:], t_hi - T]
        lba, uba = np.concatenate(lba), np.concatenate(uba)
        warm = {}
        if resume is not None:
            warm = {"x0": resume["d"], "lam_x0": resume["lam_x"], "lam_a0": resume["lam_a"]}
        elif s.qp_warm_start and self._lam is not None:
            lam = np.concatenate(shift_multipliers(self._lam[0], t + np.linspace(0, T, N + 1), *self._lam[1:]))
            lam = np.array(self._warm(lam, np.r_[lbx, lba], np.r_[ubx, uba])).ravel()
            warm = {"lam_x0": lam[:N + 1], "lam_a0": lam[N + 1:]}
        seeding = not self.seeded
        qp = self._qp_seed if seeding else self._qp
        sol = qp(h=H, g=g, a=np.vstack(rows), lba=lba, uba=uba, lbx=lbx, ubx=ubx, **warm)
        stats = qp.stats()
        self.qp_iters.append(int(stats["iter_count"]))
        self._lam = None
        d = np.array(sol["x"]).ravel()
        lam_x = np.array(sol["lam_x"]).ravel()
        if not stats["success"]:
            calls = 1 if resume is None else resume["calls"] + 1
            if calls < s.qp_step_calls(seeding):
                # the QP needs more iterations than a step allows: the plan is held (a fallback)
                # and the next step goes on with this QP from its iterate and active set
                self._resume = {"t": t if resume is None else resume["t"], "pv": pv, "th": th, "T": T, "d": d,
                                "lam_x": lam_x, "lam_a": np.array(sol["lam_a"]).ravel(), "calls": calls}
                self.qp_resumed += 1
                return None, "QP continued next step"
            self._resume = None
            if stats["iter_count"] >= s.qp_step_cap(seeding):
                self.qp_capped += 1
                return None, f"QP at its iteration cap ({s.qp_max_iter})"
            return None, stats["return_status"]
        self._resume = None
        if not np.all(np.isfinite(d)):
            return None, "non-finite step"
        th = np.r_[theta, at_active_bounds(th[1:] + d[:N], lam_x[:N], self.theta_max)]
        T = float(np.clip(T + d[N], t_lo, t_hi))
        # the multipliers belong to the new plan's nodes (the next QP's warm start)
        t_plan = t if resume is None else resume["t"]
        self._lam = (t_plan + np.linspace(0, T, N + 1), lam_x, np.array(sol["lam_a"]).ravel())
        zN = zN + float(jz @ d)          # the plan's apogee, linearised (no extra roll-out)
        return (th, T, zN), "ok"

    def step(self, t, xr, brake_angle_rad, pcorr, dt_ctrl) -> MpcStep:
        """Re-plan from an estimate and return the command for the next control period: the
        plan's first node through the play of :func:`command_play` (``command_play_m``).

        Parameters
        ----------
        t : float
            Time after ignition [s].
        xr : array_like
            Estimated reduced state ``(z, v_h, v_z)`` [m, m/s, m/s].
        brake_angle_rad : float
            Servo angle now [rad].
        pcorr : array_like
            Estimated :data:`~apogee_ctl.model.reduced.CORRECTED_PARAMS` [-].
        dt_ctrl : float
            Control period [s].

        Returns
        -------
        MpcStep
        """
        st = self._plan_step(t, xr, brake_angle_rad, pcorr, dt_ctrl)
        s = self.s
        play_m = s.command_play_m * min(max(self.plan[3] / s.command_play_t_ref_s, s.command_play_floor), 1.0)
        if self.command_last is not None and not plan_can_absorb(self.command_last, self.plan[2][1:], self.theta_max):
            play_m = 0.0          # a hold the plan cannot make up for: its node goes through
        cmd = command_play(self.command_last, st.brake_angle_cmd_rad, self.dz_dtheta1, self.theta1_lin, play_m)
        self.command_last = cmd
        return replace(st, brake_angle_cmd_rad=cmd)

    def _plan_step(self, t, xr, brake_angle_rad, pcorr, dt_ctrl) -> MpcStep:
        """The plan's step, its arguments as :meth:`step`'s (before the play of :func:`command_play`)."""
        xr = np.asarray(xr, dtype=float)
        if self._seed_kept and not self.seeded:
            # unlocked: the first plan's locked iterations end (a QP they left spread over steps
            # with them), this step is a real-time iteration from their plan
            self.seeded, self._resume = True, None
        if not self.seeded:             # the first plan's iterations, one a step, the brakes shut meanwhile
            done = self.seed_step(t, xr, brake_angle_rad, pcorr)
            if done is None:
                return MpcStep(0.0, 0.0, False, "seeding", float("nan"))
            self.seeded = True
            if not done:
                self.fallbacks += 1
                return MpcStep(self.plan_next_node(t + dt_ctrl), self.seed_ms[-1], True, "seed failed", float("nan"))
            return MpcStep(self.plan_next_node(t + dt_ctrl), 0.0, False, "seeded", self.plan_apogee())
        if xr[2] < self.s.stop_vz_mps:
            return MpcStep(self.plan_next_node(t + dt_ctrl), 0.0, False, "hold", self.plan_apogee())
        t0 = time.thread_time()
        res, st = self._rti(t, xr, brake_angle_rad, pcorr)
        ms = 1e3 * (time.thread_time() - t0)
        self.solve_ms.append(ms)
        if res is not None and ms <= 1e3 * self.s.time_budget_s:
            t_plan, th, T, zN = res
            self._store(t_plan, th, T, zN)
            # the plan is linear over its first interval (T/N, ~1 s at first): command its first
            # node and let the servo get there at its own rate; the next plan starts from there
            # (a QP spread over steps: its plan's first node after the next period)
            cmd = float(th[1]) if t_plan == t else self.plan_next_node(t + dt_ctrl)
            return MpcStep(cmd, ms, False, st, zN)
        self.fallbacks += 1
        why = st if res is None else f"over budget ({ms:.2f} ms)"
        return MpcStep(self.plan_next_node(t + dt_ctrl), ms, True, why, self.plan_apogee())


def plate_law_function() -> ca.Function:
    """The plates' drag law per unit C_D0 without the boundary layer and its slope.

    :func:`apogee_ctl.model.aero.brake_plate_cd` (the seed's sin^3): the apogee is close to linear
    in it, where it is anything but linear in the angle.

    Returns
    -------
    casadi.Function
        ``plate_law(theta [rad]) -> (u [-], du [1/rad])``.
    """
    th = ca.SX.sym("theta")
    u = brake_plate_cd(1.0, th, 0.0, 1.0)
    return ca.Function("plate_law", [th], [u, ca.jacobian(u, th)], ["theta"], ["u", "du"])


_PLATE_LAW = []


def plan_can_absorb(last_rad, nodes_rad, theta_max_rad) -> bool:
    """Whether the plan can make up for a command held at ``last_rad`` instead of its first node:
    not when every node sits at the travel's end the hold would need it to go beyond (a command
    held above a plan shut over its whole horizon, or below one open at the travel): the play's
    cost is then a miss no later node recovers, so the plan's node is sent through. Measured on
    a barometer in the brakes' wake (1 m/deg, a dispersed flight whose target is out of reach
    from below): a plan gone shut at 9 s left the command held at 10.6 deg to apogee, -25.1 m
    against -18.2 m without a play; sent through, -22.8 m.

    Parameters
    ----------
    last_rad : float
        The last command [rad].
    nodes_rad : array_like
        The plan's nodes after its start, the first node first [rad].
    theta_max_rad : float
        The brakes' travel [rad].

    Returns
    -------
    bool
    """
    nodes = np.asarray(nodes_rad, dtype=float)
    if last_rad > nodes[0]:
        return bool(np.max(nodes) > PLAY_BOUND_TOL_RAD)
    if last_rad < nodes[0]:
        return bool(np.min(nodes) < theta_max_rad - PLAY_BOUND_TOL_RAD)
    return True


def _law():
    if not _PLATE_LAW:
        _PLATE_LAW.append(plate_law_function())
    return _PLATE_LAW[0]


def command_play(last_rad, plan_rad, dz_dtheta1, theta_lin, play_m) -> float:
    """The command through a play around the plan, measured in apogee: the last command is kept
    while holding it instead of the plan's first node moves the plan's apogee by no more than
    ``play_m``, else it is moved to the band's edge (where it moves it by ``play_m``); so it
    reverses only when the plan has moved back across the whole band. The first command is sent
    as it is; a node at the brakes' travel is not (a plan touching 0 once on its noise, sent
    through, was then held shut inside the play). The estimate's noise moves each plan's first
    node back and forth from step to step; inside the play it no longer moves the servo.

    The apogee's shift is the roll-out's sensitivity ``dz_dtheta1`` to its first nodes moved
    together (``MpcSettings.command_play_nodes``: the command's offset from the plan held over
    them), at its first node's angle
    ``theta_lin``, carried to a secant in the plate law (:func:`plate_law_function`): the apogee is
    close to linear in the plates' drag, and a tangent in the angle near a shut brake (drag as
    sin^3) is nearly zero and says nothing of a command held far from it. The edge is found by
    Newton's method on the plate law from the last command (the law's slope vanishes at a plan's
    node at 0).

    Parameters
    ----------
    last_rad : float or None
        The last command [rad] (None: none yet).
    plan_rad : float
        The plan's first node [rad].
    dz_dtheta1 : float
        The roll-out's apogee sensitivity to its first nodes moved together [m/rad] ...
    theta_lin : float
        ... at this angle of its first node [rad].
    play_m : float
        The play's half-width in apogee [m] (0: the plan's node always).

    Returns
    -------
    float
        The command [rad].
    """
    if last_rad is None or play_m <= 0.0:
        return float(plan_rad)
    law = _law()
    dz_du = dz_dtheta1 / max(float(law(theta_lin)[1]), PLATE_DU_FLOOR)     # apogee per unit plate law [m]
    u_plan = float(law(plan_rad)[0])
    du = float(law(last_rad)[0]) - u_plan
    band = play_m / max(abs(dz_du), 1e-9)                                    # the band's half-width in the law [-]
    if abs(du) <= band:
        return float(last_rad)
    u_edge, th = u_plan + math.copysign(band, du), float(last_rad)
    for _ in range(PLAY_NEWTON_ITERATIONS):          # the law's inverse at the edge, from the last command
        u, d = (float(v) for v in law(th))
        th = min(max(th - (u - u_edge) / max(d, PLATE_DU_FLOOR), min(plan_rad, last_rad)), max(plan_rad, last_rad))
    return th


_FUNCTIONS = PerModel("mpc.functions")


def _ocp_functions(model: FlightModel, N: int, ns: int, problem: BrakeProblem | None = None) -> dict:
    """The NMPC's compiled functions, built once per model, grid and problem.

    ``roll(pv, theta_1..N, T) -> (z_N, v_z,N, d(z_N, v_z,N)/d(theta, T))`` (compiled);
    ``residuals(theta_0, theta_1..N, T, z_N, target) -> (r, dr/d(theta, T), dr/dz_N)``, the
    problem's least-squares residuals; ``ipopt``: the seed solver on the same roll-out.
    ``pv = (z, v_h, v_z, theta_0, corrections)``.
    """
    roll = _FUNCTIONS.get(model, ("roll", N, ns), lambda: compiled(_roll_function(model, N, ns)[0]))
    if problem is None:
        return {"roll": roll}
    return _FUNCTIONS.get(model, ("plan", N, ns, problem), lambda: {"roll": roll, **_plan_functions(model, N, ns, problem)})


def _roll_function(model: FlightModel, N: int, ns: int):
    """The roll-out as an MX graph of calls to one interval function
    (:func:`~apogee_ctl.control.brakeproblem.brake_interval`), and its symbols.

    Written this way the generated C holds the interval (and its derivatives) once instead of
    N * ns unrolled copies: it compiles in seconds instead of minutes, for the same numbers.
    """
    interval = _planning_interval(model, ns)
    pv = ca.MX.sym("pv", 4 + len(CORRECTED_PARAMS))       # z, v_h, v_z, theta_0, corrections
    th, T = ca.MX.sym("theta", N), ca.MX.sym("T")
    nodes = ca.vertcat(pv[3], th)
    x = pv[0:3]
    for k in range(N):
        x = interval(x, nodes[k], nodes[k + 1], T / N, pv[4:])
    jac = ca.jacobian(ca.vertcat(x[0], x[2]), ca.vertcat(th, T))
    roll = ca.Function("nmpc_roll", [pv, th, T], [x[0], x[2], ca.vec(jac.T).T], ["pv", "theta", "T"],
                       ["zN", "vzN", "jac"])
    return roll, (pv, th, T, nodes, x)


def _planning_interval(model: FlightModel, ns: int) -> ca.Function:
    """:func:`~apogee_ctl.control.brakeproblem.brake_interval` at the parameters the flight computer
    plans with (:func:`~apogee_ctl.model.reduced.corrected_params`: the nominal model, its
    corrections as inputs), the nominal ones folded in as constants: the same expression less the
    terms of parameters that are neutral in the nominal model (a third of the operations, every
    ``pow`` of a parameter's exponent)."""
    interval = brake_interval(model, ns)
    x, a0, a1, h = ca.SX.sym("x", 3), ca.SX.sym("theta_start"), ca.SX.sym("theta_end"), ca.SX.sym("h")
    ps = ca.SX.sym("pc", len(CORRECTED_PARAMS))
    xn = interval(x, a0, a1, h, corrected_params(model, ps))
    return ca.Function("nmpc_interval", [x, a0, a1, h, ps], [ca.cse(xn)],
                       ["x", "theta_start", "theta_end", "h", "corrections"], ["x_end"])


def _plan_functions(model: FlightModel, N: int, ns: int, problem: BrakeProblem) -> dict:
    # the residuals as a function of the node angles, T and the apogee: small, so it is kept apart
    # from the roll-out (whose Jacobian is the expensive part) and chained to it in the QP
    th0, th, T, z, target = (ca.SX.sym(n) for n in ("theta0", "theta", "T", "zN", "target"))
    th = ca.SX.sym("theta", N)
    nodes = ca.vertcat(th0, th)
    h = T / N
    r = problem.residuals(nodes[:N], ca.diff(nodes) / h, ca.repmat(h, N, 1), z, target)
    v = ca.vertcat(th, T)
    cost_res = ca.Function("nmpc_residuals", [th0, th, T, z, target], [r, ca.jacobian(r, v), ca.jacobian(r, z)],
                           ["theta0", "theta", "T", "zN", "target"], ["r", "dr", "dr_dz"])
    # IPOPT seed: the same roll-out expanded to SX, exact Hessian (one solve per flight)
    roll, (pv, th_m, T_m, _, x) = _roll_function(model, N, ns)
    pvs, tgs = ca.SX.sym("pv", pv.shape[0]), ca.SX.sym("target")
    zN, vzN = ca.Function("xN", [pv, th_m, T_m], [x[0], x[2]]).expand()(pvs, th, T)
    dth = ca.diff(ca.vertcat(pvs[3], th))
    J = problem.cost(ca.vertcat(pvs[3], th)[:N], dth / h, ca.repmat(h, N, 1), zN, tgs)
    eq = [vzN] + ([zN - tgs] if problem.hard_terminal else [])
    g = ca.vertcat(*eq, dth - problem.rate_rad_s * h, -dth - problem.rate_rad_s * h)
    nlp = {"x": v, "p": ca.vertcat(pvs, tgs), "f": J, "g": g}
    ipopt = ca.nlpsol("nmpc_seed", "ipopt", nlp, {"ipopt.print_level": 0, "print_time": False, "ipopt.sb": "yes",
                                                 "ipopt.max_iter": 300, "ipopt.tol": 1e-8})
    return {"residuals": compiled(cost_res), "ipopt": ipopt}


def predict_apogee(model: FlightModel, xr, brake_angle_rad, pcorr, iters: int = 8,
                   settings: MpcSettings = MpcSettings(), t_guess: float | None = None, with_time: bool = False):
    """Apogee predicted on the reduction at a constant brake angle: Newton on the time to apogee
    (:func:`~apogee_ctl.numerics.integrators.find_crossing`) over the NMPC's compiled roll-out.

    Parameters
    ----------
    model : FlightModel
    xr : array_like
        Reduced state ``(z, v_h, v_z)`` [m, m/s, m/s].
    brake_angle_rad : float
        Brake angle held [rad].
    pcorr : array_like
        :data:`~apogee_ctl.model.reduced.CORRECTED_PARAMS` [-].
    iters : int
        Most Newton iterations [-].
    settings : MpcSettings
        Grid of the roll-out (``n_intervals``, ``substeps``).
    t_guess : float, optional
        First guess of the time to apogee [s]; default from the climb rate and gravity.
    with_time : bool
        Also return the time to apogee.

    Returns
    -------
    float or tuple
        Apogee [m], or ``(apogee [m], time to apogee [s])`` with ``with_time``.
    """
    roll = _ocp_functions(model, settings.n_intervals, settings.substeps)["roll"]
    N = settings.n_intervals
    vz = float(xr[2])
    if vz <= 0:
        return (float(xr[0]), 0.0) if with_time else float(xr[0])
    pv = np.r_[np.asarray(xr, float), brake_angle_rad, np.asarray(pcorr, float)]
    nodes = np.full(N, brake_angle_rad)
    g0 = float(model.atmosphere.gravity(0.0))
    T0 = max(vz / g0 * 0.8, 0.05) if t_guess is None else max(t_guess, 0.05)

    def vz_end(T):
        _, v, J = (np.array(a).ravel() for a in roll(pv, nodes, T))
        return float(v[0]), float(J[2 * N + 1])

    T = float(find_crossing(vz_end, 0.05, T_BOUNDS_S[1], guess=T0, rising=False, ftol=0.0, xtol=1e-4,
                            max_iter=iters))
    z = float(np.array(roll(pv, nodes, T)[0]).ravel()[0])
    return (z, T) if with_time else z
