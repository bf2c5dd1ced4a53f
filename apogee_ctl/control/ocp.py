"""The offline transcription of the brake-schedule problem: direct multiple shooting, IPOPT.

The problem is :class:`apogee_ctl.control.brakeproblem.BrakeProblem` (stated there once: lockout,
bounds, weights with one scaling, hard or soft terminal). Here it is transcribed on a grid of
``N`` intervals from the end of the lockout to a free final time ``T`` at apogee, node ``k`` at
``T (k/N)^grid_power``; the brake angle ``theta`` is a state and its rate ``omega`` the control,
constant over each interval, and each interval is :func:`~apogee_ctl.control.brakeproblem.brake_interval`
(RK4, ``substeps`` per interval, angle linear across it). :mod:`apogee_ctl.control.mpc` transcribes the
same problem as a real-time iteration.

Transcription: direct multiple shooting with CasADi ``Opti`` and IPOPT (built once; a re-solve
only sets parameters and the initial guess). The dynamics are
:class:`apogee_ctl.model.reduced.PlanarCoast` (derived from ``model.f_coast``) and the Mach number is
the model's own ``y`` output ``mach`` on the same embedding, so nothing here re-derives physics.
Since ``theta`` is integrated from a piecewise-constant rate it is exactly linear between grid
points: ``BrakeSchedule(times, degrees(theta))`` reproduces it.

Targets outside the reachable band of the reduced model are answered, not failed: brakes shut
(``shortfall_m``) or full brakes at the servo rate (``excess_m``). An IPOPT failure raises
:class:`~apogee_ctl.errors.SolverError` with IPOPT's ``return_status``.
"""
from __future__ import annotations

import dataclasses
import math
import time
from dataclasses import dataclass, field

import casadi as ca
import numpy as np

from .brakeproblem import BrakeProblem, brake_interval
from apogee_ctl.model.dynamics import CEILING_AGL_M, FlightModel
from apogee_ctl.errors import ModelError, SolverError
from apogee_ctl.numerics.integrators import find_crossing, rk4_step
from apogee_ctl.model.reduced import PlanarCoast, planar_coast
from apogee_ctl.model.simulate import BrakeSchedule

__all__ = ["OK_STATUS", "WARM_IPOPT", "BrakePlan", "BrakeOCP"]

OK_STATUS = ("Solve_Succeeded", "Solved_To_Acceptable_Level")
#: IPOPT options of a warm-started re-solve: start from the given primal-dual point, small barrier
WARM_IPOPT = {"warm_start_init_point": "yes", "mu_init": 1e-5, "warm_start_bound_push": 1e-6,
              "warm_start_mult_bound_push": 1e-6}
_CHUNK = 256  #: reduced-model RK4 steps per call in rollouts
_SCALE = np.array([1000.0, 100.0, 100.0, 1.0])   #: NLP variable scaling: z [m], v_h, v_z [m/s], theta [rad]


@dataclass(frozen=True)
class BrakePlan:
    """One answer of :class:`BrakeOCP`.

    Attributes
    ----------
    times : ndarray
        Knot times [s] after ignition (the first is the start state's time).
    brake_angle_rad : ndarray
        Brake angle [rad] at ``times``, linear between knots, held after the last.
    apogee_predicted_m : float
        Apogee AGL [m] of the reduced model under this schedule.
    t_apogee_s : float
        Time of that apogee [s].
    target_m : float
        Requested apogee AGL [m].
    feasible : bool
        False when the target is outside the reduced model's reachable band.
    shortfall_m, excess_m : float
        How far the unbraked apogee is below the target / the fully braked apogee is above it [m]
        (0 when feasible).
    solver_status : str
        IPOPT's ``return_status``, or ``"not_solved:above_unbraked"`` / ``"not_solved:below_full_brakes"``.
    solve_s : float
        Wall time of the solve [s] (including the bound checks and initial guess).
    iterations : int
        IPOPT iterations (0 when not solved).
    t_unlock_s : float
        Time the Mach lockout ends [s]; the NLP grid starts here.
    states : ndarray
        Reduced states ``(z, v_h, v_z)`` at ``times`` (N x 3).
    """

    times: np.ndarray
    brake_angle_rad: np.ndarray
    apogee_predicted_m: float
    t_apogee_s: float
    target_m: float
    feasible: bool
    shortfall_m: float
    excess_m: float
    solver_status: str
    solve_s: float
    iterations: int
    t_unlock_s: float
    states: np.ndarray
    warm: dict | None = field(default=None, repr=False, compare=False)

    def schedule(self, t_start_s: float | None = None) -> BrakeSchedule:
        """The plan as a :class:`BrakeSchedule` in degrees (the file's unit).

        Parameters
        ----------
        t_start_s : float, optional
            Brakes shut from this time after ignition [s] (e.g. burnout) to the first knot.

        Returns
        -------
        BrakeSchedule
        """
        t, th = list(self.times), list(np.degrees(self.brake_angle_rad))
        if t_start_s is not None and t_start_s < t[0] - 1e-9:
            t, th = [t_start_s] + t, [0.0] + th
        th = [max(a, 0.0) for a in th]   # -1e-12 round-off from IPOPT's bounds
        return BrakeSchedule(tuple(t), tuple(th), "<optimised>")


class BrakeOCP:
    """The brake-schedule NLP of ``model`` (a :class:`~apogee_ctl.control.brakeproblem.BrakeProblem`
    transcribed by multiple shooting), built once and re-solved.

    Parameters
    ----------
    model : FlightModel
    n_intervals : int
        Shooting intervals from the end of the Mach lockout to apogee [-].
    substeps : int
        RK4 steps per interval [-].
    mach_limit : float or None
        Brakes shut while the Mach number is above this [-]; None: no lockout after burnout.
    theta_max_rad : float, optional
        Largest brake angle [rad]; default the model's ``brake_angle_max_rad``.
    rate_rad_s : float, optional
        Servo rate limit [rad/s]; default ``cfg.air_brakes.rate_deg_s``.
    w_mid, w_rate, w_chatter : float
        Weights of the mid-travel [1/s], rate [1/s] and chatter [-] terms
        (:class:`~apogee_ctl.control.brakeproblem.BrakeProblem`).
    p : array_like, optional
        Default model parameters (``model.params(...)``) [SI units of ``model.param_names``].
    ipopt : dict, optional
        Extra IPOPT options (``max_iter``, ``tol`` ...).
    expand : bool
        Expand the NLP to SX before solving: ~1-4 s more set-up on the first solve, then
        cheaper iterations (measured in :mod:`apogee_ctl.bench.bench_optimize`).
    grid_power : float
        Node ``k`` of the grid sits at ``T (k / N)^grid_power`` after the lockout ends [-].
    w_apogee : float or None
        None: the apogee is a hard constraint ``z_N = target``; a weight [1/m^2]: a penalty.
    problem : BrakeProblem, optional
        The whole problem at once; when given, ``mach_limit``, ``theta_max_rad``, ``rate_rad_s``
        and the weights above are ignored.
    """

    def __init__(self, model: FlightModel, n_intervals: int = 20, substeps: int = 2,
                 mach_limit: float | None = 0.8, theta_max_rad: float | None = None,
                 rate_rad_s: float | None = None, w_mid: float = 1.0, w_rate: float = 0.1,
                 w_chatter: float = 1.0, p=None, ipopt: dict | None = None, expand: bool = False,
                 grid_power: float = 1.5, w_apogee: float | None = None, problem: BrakeProblem | None = None):
        if model.cfg.air_brakes is None:
            raise ModelError(model.cfg.source, "air_brakes", "the brake optimiser needs a rocket with [air_brakes]")
        if n_intervals < 2 or substeps < 1:
            raise ModelError("BrakeOCP", "n_intervals/substeps", "expected n_intervals >= 2 and substeps >= 1")
        if not grid_power >= 1:
            raise ModelError("BrakeOCP", "grid_power", "expected a grid exponent >= 1")
        if problem is None:
            problem = BrakeProblem.for_model(model, theta_max_rad=theta_max_rad, rate_rad_s=rate_rad_s,
                                             mach_limit=mach_limit, w_mid=float(w_mid), w_rate=float(w_rate),
                                             w_chatter=float(w_chatter),
                                             w_apogee=None if w_apogee is None else float(w_apogee))
        elif problem.theta_max_rad > model.brake_angle_max_rad + 1e-12:
            raise ModelError("BrakeOCP", "problem.theta_max_rad", f"expected (0, {model.brake_angle_max_rad:.4f}] rad")
        self.model, self.problem = model, problem
        self.n = int(n_intervals)
        # node k at T (k/N)^grid_power: short intervals early, where the dynamic pressure is high
        # and the servo ramp happens
        self.grid = (np.arange(self.n + 1) / self.n) ** float(grid_power)
        self.frac = np.diff(self.grid)
        self.substeps = int(substeps)
        self.theta_max, self.rate = problem.theta_max_rad, problem.rate_rad_s
        self.mach_limit, self.w_apogee = problem.mach_limit, problem.w_apogee
        self.weights = (problem.w_mid, problem.w_rate, problem.w_chatter)
        self.expand = bool(expand)
        self.p = model.p_default if p is None else np.asarray(p, dtype=float)
        self.pc = planar_coast(model)
        self._build_functions()
        self._ipopt = dict(ipopt or {})
        self._nlp = {"cold": self._build_nlp(self._ipopt)}

    # ------------------------------------------------------------------ functions
    def _build_functions(self):
        m, pc = self.model, self.pc
        xa = ca.SX.sym("xa", 4)            # z, v_h, v_z, theta
        om, h, p = ca.SX.sym("omega"), ca.SX.sym("h"), ca.SX.sym("p", m.np_)
        interval = brake_interval(m, self.substeps)
        th_end = xa[3] + om * h            # the angle is exactly linear over the interval
        self.F = ca.Function("brake_interval_rate", [xa, om, h, p], [ca.vertcat(interval(xa[0:3], xa[3], th_end, h, p), th_end)],
                             ["x", "omega", "h", "p"], ["x_next"])
        # the simulator's RK4 on the reduced model, with a symbolic step (held brake angle)
        xr, u = ca.SX.sym("xr", 3), ca.SX.sym("u", m.nu)
        xn = rk4_step(lambda _t, xx, uu: pc.f(xx, uu, p), xr, h, u=u)
        self.step = ca.Function("planar_rk4", [xr, u, p, h], [ca.cse(xn)])
        self._Fgrid = self.F.mapaccum("brake_grid", self.n)
        self._bounds = {}
        self.partial = ca.Function("planar_rk4_partial", [xr, u, p, h], [xn, ca.jacobian(xn, h)])
        self._cache = {}
        tb = m.motor.burn_time_s + 1.0
        mach = m.y(tb, pc.embed(xr, p), u, p)[m.out_index("mach")]
        # brakes shut: the lockout is decided on the unbraked flight
        self.mach = ca.Function("planar_mach", [xr, p], [ca.substitute(mach, u, ca.DM.zeros(m.nu))])

    def _build_nlp(self, ipopt_extra):
        n, m = self.n, self.model
        opti = ca.Opti()
        Xs = opti.variable(4, n + 1)
        X = ca.diag(ca.DM(_SCALE)) @ Xs
        U = opti.variable(1, n)
        T = opti.variable()
        x0, th0 = opti.parameter(3), opti.parameter()
        target, p = opti.parameter(), opti.parameter(m.np_)
        h = T * ca.DM(self.frac).T                # interval lengths [s]
        opti.subject_to(Xs[:, 0] == ca.vertcat(x0, th0) / _SCALE)
        for k in range(n):
            xn = self.F(X[:, k], U[k], h[k], p)
            opti.subject_to(Xs[:, k + 1] == xn / _SCALE)
        opti.subject_to(opti.bounded(0, X[3, :], self.theta_max))
        opti.subject_to(opti.bounded(-self.rate, U, self.rate))
        opti.subject_to(X[2, :] >= 0)
        opti.subject_to(opti.bounded(-100.0, X[0, :], CEILING_AGL_M))
        opti.subject_to(Xs[2, n] == 0)
        if self.w_apogee is None:
            opti.subject_to((X[0, n] - target) / _SCALE[0] == 0)
        opti.subject_to(opti.bounded(0.2, T, 200.0))
        opti.minimize(self.problem.cost(X[3, :n], U, h, X[0, n], target))
        opts = {"expand": self.expand, "print_time": False,
                "ipopt": {"print_level": 0, "sb": "yes", "max_iter": 300, **ipopt_extra}}
        opti.solver("ipopt", opts)
        return opti, dict(Xs=Xs, U=U, T=T, x0=x0, th0=th0, target=target, p=p)

    # ------------------------------------------------------------------ helpers
    def _mach(self, xr, p) -> float:
        return float(self.mach(xr, p))

    def unlock(self, xr0, t0_s: float, p=None, dt: float = 0.01):
        """Coast with the brakes shut until the Mach number falls to ``mach_limit``.

        The crossing is located inside its RK4 step by regula falsi on the step size
        (:func:`~apogee_ctl.numerics.integrators.find_crossing`). A start below the limit returns the start.

        Parameters
        ----------
        xr0 : array_like
            Reduced state ``(z, v_h, v_z)`` [m, m/s, m/s].
        t0_s : float
            Its time after ignition [s].
        p : array_like, optional
            Model parameters [SI units of ``model.param_names``]; default those given at construction.
        dt : float
            RK4 step [s].

        Returns
        -------
        tuple
            ``(xr_unlock, t_unlock_s [s])``.

        Raises
        ------
        ModelError
            The Mach number stays above the limit up to apogee.
        """
        p = self.p if p is None else p
        x = np.asarray(xr0, dtype=float)
        if self.mach_limit is None or self._mach(x, p) <= self.mach_limit:
            return x, float(t0_s)
        t, u0 = float(t0_s), np.zeros(self.model.nu)
        for _ in range(20000):
            xn = np.array(self.step(x, u0, p, dt)).ravel()
            if self._mach(xn, p) <= self.mach_limit:
                break
            if xn[2] <= 0:
                raise ModelError("BrakeOCP", "mach_limit", f"Mach stays above {self.mach_limit} up to apogee")
            x, t = xn, t + dt
        # the end of the lockout inside its step: secant (regula falsi) on the partial step
        def mach_at(c):
            return self._mach(np.array(self.step(x, u0, p, c)).ravel(), p) - self.mach_limit
        c = find_crossing(mach_at, 0.0, dt, rising=False, g_lo=self._mach(x, p) - self.mach_limit,
                          g_hi=self._mach(xn, p) - self.mach_limit, xtol=1e-14)
        return np.array(self.step(x, u0, p, c)).ravel(), t + c

    def rollout(self, xr0, t0_s: float, schedule: BrakeSchedule, p=None, dt: float = 0.01):
        """Apogee of the reduced model under ``schedule``, integrated like the 6-DoF simulator
        (RK4 of step ``dt``, angle sampled at each step's start and held, apogee by Newton on a
        partial step).

        Parameters
        ----------
        xr0 : array_like
            Reduced state ``(z, v_h, v_z)`` [m, m/s, m/s].
        t0_s : float
            Its time after ignition [s].
        schedule : BrakeSchedule
            Brake angles (degrees in the table).
        p : array_like, optional
            Model parameters [SI units of ``model.param_names``]; default those given at construction.
        dt : float
            RK4 step [s].

        Returns
        -------
        tuple
            ``(apogee_agl_m [m], t_apogee_s [s])``.

        Raises
        ------
        SolverError
            No apogee within 1000 chunks.
        """
        p = self.p if p is None else p
        x, t = np.asarray(xr0, dtype=float), float(t0_s)
        chunk = self._chunk(dt)
        for _ in range(1000):
            trow = t + dt * np.arange(_CHUNK)
            U = np.zeros((self.model.nu, _CHUNK))
            U[0] = schedule.angles(trow)
            X = np.array(chunk(x, U, p)).T
            down = np.nonzero(X[:, 2] <= 0)[0]
            if len(down):
                j = down[0]
                x = x if j == 0 else X[j - 1]
                t, u, xn = float(trow[j]), U[:, j], X[j]
                break
            x, t = X[-1], float(trow[-1] + dt)
        else:
            raise SolverError("reduced rollout: no apogee")
        def vz_at(tau):
            return tuple(float(v[2]) for v in self.partial(x, u, p, tau))
        tau = find_crossing(vz_at, 0.0, dt, guess=dt * x[2] / (x[2] - xn[2]), rising=False, max_iter=30)
        return float(np.array(self.step(x, u, p, tau)).ravel()[0]), t + tau

    def _chunk(self, dt):
        key = ("chunk", dt)
        if key not in self._cache:
            xs, us, ps = ca.SX.sym("x", 3), ca.SX.sym("u", self.model.nu), ca.SX.sym("p", self.model.np_)
            one = ca.Function("planar_rk4_dt", [xs, us, ps], [self.step(xs, us, ps, dt)])
            self._cache[key] = one.mapaccum("planar_rk4_chunk", _CHUNK)
        return self._cache[key]

    def _ramp_rollout(self, xr, th0, theta_end, p):
        """The NLP's own grid with the brakes driven to ``theta_end`` as fast as the servo and the
        grid allow, and ``T`` such that the last node is the apogee (``v_z = 0``).

        Returns ``(T, X[N+1 x 4], omega[N])``. Used for the reachable band and initial guesses.
        """
        key = (np.asarray(xr).tobytes(), float(th0), float(theta_end), np.asarray(p).tobytes())
        if key in self._bounds:
            return self._bounds[key]
        ramp = abs(theta_end - th0) / self.rate
        knots = ((0.0, ramp), (th0, theta_end)) if ramp > 0 else ((0.0,), (theta_end,))
        sched = BrakeSchedule(knots[0], tuple(np.degrees(knots[1])))
        T0 = self.rollout(xr, 0.0, sched, p, dt=0.02)[1]   # first guess of the time to apogee

        def vz_end(T):   # v_z at the last node; dv_z/dT ~ the final vertical acceleration
            xs, _ = self._grid(xr, th0, theta_end, T, p)
            return xs[-1, 2], float(self.pc.f(xs[-1, :3], [xs[-1, 3], 0], p)[2])

        T = float(find_crossing(vz_end, 0.0, 1e3, guess=T0, rising=False, ftol=1e-9, max_iter=20))
        xs, us = self._grid(xr, th0, theta_end, T, p)
        if len(self._bounds) > 64:
            self._bounds.clear()
        self._bounds[key] = (T, xs, us)
        return T, xs, us

    def _grid(self, xr, th0, theta_end, T, p):
        """Roll the shooting intervals of length ``T * frac`` with the brakes driven to ``theta_end``."""
        hs = T * self.frac
        th, us = float(th0), []
        for h in hs:   # the angle does not depend on the flight: plan the rate first
            om = float(np.clip((theta_end - th) / h, -self.rate, self.rate))
            th += om * h
            us.append(om)
        us = np.array(us)
        X = np.array(self._Fgrid(np.r_[xr, th0], us[None, :], hs[None, :], p)).T
        return np.vstack([np.r_[xr, th0], X]), us

    # ------------------------------------------------------------------ solve
    def solve(self, x0, target_m: float, t0_s: float | None = None, theta0_rad: float = 0.0,
              warm_start: BrakePlan | None = None, p=None) -> BrakePlan:
        """Optimise the brake schedule from ``x0`` to apogee ``target_m``.

        Parameters
        ----------
        x0 : array_like
            13-state of the full model (projected with :meth:`PlanarCoast.project`) or the
            reduced state ``(z, v_h, v_z)`` [m, m/s].
        target_m : float
            Apogee AGL [m].
        t0_s : float, optional
            Time of ``x0`` after ignition [s]; default the motor's burnout.
        theta0_rad : float
            Brake angle at ``x0`` [rad] (must be 0 while the Mach lockout holds).
        warm_start : BrakePlan, optional
            A previous plan of this OCP: its primal and dual solution seed IPOPT.
        p : array_like, optional
            Model parameters [SI units of ``model.param_names``]; default those given at construction.

        Returns
        -------
        BrakePlan

        Raises
        ------
        SolverError
            IPOPT did not converge (its ``return_status`` in the message).
        """
        tic = time.perf_counter()
        p = self.p if p is None else np.asarray(p, dtype=float)
        x0 = np.asarray(x0, dtype=float).ravel()
        xr = PlanarCoast.project(x0) if x0.size == self.model.nx else x0
        if xr.size != 3:
            raise ModelError("BrakeOCP.solve", "x0", f"expected 3 or {self.model.nx} states, got {x0.size}")
        if not math.isfinite(target_m):
            raise ModelError("BrakeOCP.solve", "target_m", "expected a finite apogee [m]")
        if not (0 <= theta0_rad <= self.theta_max + 1e-12):
            raise ModelError("BrakeOCP.solve", "theta0_rad", f"expected [0, {self.theta_max:.4f}] rad")
        t0 = self.model.motor.burn_time_s if t0_s is None else float(t0_s)
        locked = self.mach_limit is not None and self._mach(xr, p) > self.mach_limit
        if locked and theta0_rad > 0:
            raise ModelError("BrakeOCP.solve", "theta0_rad", "brakes open above the Mach limit")
        xu, tu = self.unlock(xr, t0, p)

        def answer(theta_end, status):
            T, xs, _ = self._ramp_rollout(xu, theta0_rad, theta_end, p)
            ap = float(xs[-1, 0])
            return ap, BrakePlan(tu + T * self.grid, np.clip(xs[:, 3], 0, self.theta_max), ap, tu + T,
                                 float(target_m), False, max(target_m - ap, 0.0), max(ap - target_m, 0.0),
                                 status, time.perf_counter() - tic, 0, tu, xs[:, :3])

        ap_shut, plan_shut = answer(0.0, "not_solved:above_unbraked")
        if target_m >= ap_shut:
            return dataclasses.replace(plan_shut, excess_m=0.0)
        ap_full, plan_full = answer(self.theta_max, "not_solved:below_full_brakes")
        if target_m <= ap_full:
            return dataclasses.replace(plan_full, shortfall_m=0.0, solve_s=time.perf_counter() - tic)

        warm = warm_start is not None and warm_start.warm is not None and warm_start.warm.get("ocp") == id(self)
        if warm and "warm" not in self._nlp:   # a second instance with IPOPT's warm-start options
            self._nlp["warm"] = self._build_nlp({**WARM_IPOPT, **self._ipopt})
        opti, v = self._nlp["warm" if warm else "cold"]
        opti.set_value(v["x0"], xu)
        opti.set_value(v["th0"], theta0_rad)
        opti.set_value(v["target"], target_m)
        opti.set_value(v["p"], p)
        if warm:
            opti.set_initial(opti.x, warm_start.warm["x"])
            opti.set_initial(opti.lam_g, warm_start.warm["lam_g"])
        else:
            # never from shut brakes (no authority there): interpolate the guess between bounds
            frac = (ap_shut - target_m) / (ap_shut - ap_full)
            theta_g = float(np.clip(max(frac, 0.3), 0.3, 0.9)) * self.theta_max
            T, xs, us = self._ramp_rollout(xu, theta0_rad, theta_g, p)
            opti.set_initial(v["Xs"], (xs / _SCALE).T)
            opti.set_initial(v["U"], us[None, :])
            opti.set_initial(v["T"], T)
            opti.set_initial(opti.lam_g, 0)
        try:
            sol = opti.solve()
            stats = sol.stats()
            get = sol.value
        except RuntimeError:
            stats = opti.stats()
            raise SolverError(f"IPOPT: {stats.get('return_status', 'unknown')} after "
                              f"{stats.get('iter_count', '?')} iterations (target {target_m:.2f} m)") from None
        status = stats["return_status"]
        if status not in OK_STATUS:
            raise SolverError(f"IPOPT: {status} (target {target_m:.2f} m)")
        Xs, T = np.atleast_2d(get(v["Xs"])), float(get(v["T"]))
        X = (Xs.T * _SCALE)
        times = tu + T * self.grid
        warm = {"ocp": id(self), "x": np.array(get(opti.x)).ravel(), "lam_g": np.array(get(opti.lam_g)).ravel()}
        return BrakePlan(times, np.clip(X[:, 3], 0.0, self.theta_max), float(X[-1, 0]), float(times[-1]),
                         float(target_m), True, 0.0, 0.0, status, time.perf_counter() - tic,
                         int(stats.get("iter_count", 0)), tu, X[:, :3], warm)
