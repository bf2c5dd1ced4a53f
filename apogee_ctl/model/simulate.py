"""The 6-DoF simulator: the one flight model rolled out with a fixed-step RK4, rail to apogee.

The steps lie on the flight's grid (:mod:`apogee_ctl.model.stepgrid`, shared with the batch of
flights, the generated C truth and identification's rollouts): the boost cut at the thrust
curve's knots and ending at burnout, fine around the nominal liftoff and rail exit
(:func:`launch_windows`), then equal coast steps. The step that leaves the rail is split where it
leaves (:meth:`Stepper.step`), so no RK4 stage mixes the rail's motion with free flight. An
open-loop flight's steps are the rocket's own, chosen once from its error against a tight
reference (:func:`step_choice_of`); a closed loop steps the boost at
:data:`DT_S` and divides the control period in the coast. Each step's size is an input of the
compiled RK4 (compiled to C once and cached); the boost uses the full model, the coast the same
equations with the motor burnt out, each coast step cut into substeps when the model's fastest
decaying mode at burnout (the roll rate's) would leave RK4's stability region at that step
(:func:`coast_substeps`). Rail exit and apogee are located inside their step by Newton iteration
on a partial RK4 step (the exact crossing of the discrete solution, to 1e-9 s), not by the crude grid.
"""
from __future__ import annotations

import csv
import math
import re
from dataclasses import dataclass
from functools import cached_property
from pathlib import Path
from typing import Callable

import casadi as ca
import numpy as np

from . import dynamics
from apogee_ctl.numerics.compiled import PerModel, compiled, native
from .dynamics import CEILING_AGL_M, FlightModel, normalise_attitude
from apogee_ctl.errors import ModelError, SolverError
from apogee_ctl.numerics.integrators import find_crossing, rk4_step, rk4_substeps
from .stepchoice import StepChoice, step_choice
from .stepgrid import StepGrid, step_grid
from .tables import open_text
from .accept import flight_model

__all__ = ["COAST_CHUNK", "AUTO", "RAIL", "DT_S", "CLOSED_LOOP_DT_COAST_S", "SCHEDULE_DT_COAST_S", "open_loop_steps", "step_choice_of", "BrakeStep", "SCHEDULE_HELP", "BrakeSchedule", "rk4", "Stepper", "stepper", "coast_substeps",
           "coast_substeps_many", "launch_windows", "LIFTOFF_MARGIN", "RAIL_EDGE_M", "RAIL_NEWTON", "LIFTOFF_STEP_S", "rail_axis", "rail_exit",
           "FlightResult", "simulate"]

COAST_CHUNK = 128  #: steps per compiled coast call
AUTO = "auto"      #: ``dt_coast`` of :func:`simulate`: the steps the rocket's error estimate chooses
RAIL = "rail"      #: the ``coast`` argument of :meth:`Stepper.step` for a boost step that may leave the rail
DT_S = 0.01        #: longest boost step when no step is chosen [s] (the step the pitch mode needs)
CLOSED_LOOP_DT_COAST_S = 0.04  #: coast step of a closed loop before it divides the control period [s]
SCHEDULE_DT_COAST_S = 0.04  #: longest coast step of a flight with a brake schedule (its points fall inside steps) [s]


# ------------------------------------------------------------------------------ brake commands
@dataclass(frozen=True)
class BrakeStep:
    """Brakes to ``angle_deg`` from ``t_on_s`` [s] after ignition, shut before."""

    angle_deg: float
    t_on_s: float

    def angles(self, t: np.ndarray) -> np.ndarray:
        """The commanded angle over time.

        Parameters
        ----------
        t : array_like
            Times after ignition [s].

        Returns
        -------
        ndarray
            Brake angle [rad] at ``t``.
        """
        return np.where(np.asarray(t) >= self.t_on_s, math.radians(self.angle_deg), 0.0)

    def check(self, model: FlightModel, source="--brake-angle"):
        """Check the angle against the rocket's brakes.

        Parameters
        ----------
        model : FlightModel
        source : str
            What to name in the error (a CLI option or a file).

        Raises
        ------
        ModelError
            The angle is outside ``[0, max_angle_deg]`` or the rocket has no brakes.
        """
        _check_angles(model, np.array([math.radians(self.angle_deg)]), source, "brake_angle")


SCHEDULE_HELP = ("brake schedule CSV, rows t_s, angle_deg (t since ignition, a header line allowed): linear "
                 "between points, the first angle before the first point, the last held after the last; "
                 "a time written twice is a step (the second angle from that instant on; of more rows at "
                 "one time the first and last are kept, counted)")
"""How a brake schedule is read, for the commands' ``--help``."""


@dataclass(frozen=True)
class BrakeSchedule:
    """A table of (time since ignition [s], angle [deg]).

    Linear between points; the first angle holds before the first point and the last after the
    last point. Times are non-decreasing: a time written twice is a step, the second angle applying
    from that instant on (right-continuous). Read from a file, several rows at one time (a logger
    writing faster than its clock) keep the first and the last (the step between them), a row
    repeating the one before is one point; ``notes`` says how many rows that merged.
    """

    t_s: tuple
    angle_deg: tuple
    source: str = "<schedule>"
    notes: tuple = ()

    @classmethod
    def from_csv(cls, path) -> "BrakeSchedule":
        """Read ``t_s, angle_deg`` rows (a header line is allowed).

        Parameters
        ----------
        path : str or Path
            CSV file: time after ignition [s], brake angle [deg].

        Returns
        -------
        BrakeSchedule

        Raises
        ------
        ModelError
            Missing file, a row that is not two finite numbers, a time earlier than the one
            before, or no rows.
        """
        path = str(path)
        if not Path(path).is_file():
            raise ModelError(path, "file", "brake schedule not found")
        ts, ang, merged = [], [], 0
        with open_text(path, "brake schedule CSV") as fh:
            for n, row in enumerate(csv.reader(fh), start=1):
                cells = [c.strip() for c in row if c.strip()]
                if not cells or cells[0].startswith("#"):
                    continue
                try:
                    a, b = (float(c) for c in cells)
                except ValueError:
                    if not ts and len(cells) == 2 and n <= 3:
                        continue
                    raise ModelError(path, f"line {n}", "expected two numbers: t_s, angle_deg") from None
                if not (math.isfinite(a) and math.isfinite(b)):
                    raise ModelError(path, f"line {n}", "expected finite numbers")
                if ts and a < ts[-1]:
                    raise ModelError(path, f"line {n}", f"time {a:g} s before {ts[-1]:g} s: expected "
                                                        "non-decreasing time (a time twice is a step)")
                if ts and a == ts[-1] and (b == ang[-1] or (len(ts) >= 2 and ts[-2] == a)):
                    merged += 1          # the same point again, or a third row at one time
                    if b != ang[-1]:
                        ang[-1] = b      # the last row at that time is the angle after the step
                    continue
                ts.append(a)
                ang.append(b)
        if not ts:
            raise ModelError(path, "file", "no schedule rows")
        notes = (f"{merged} row(s) at a time already given merged: the first and the last angle at "
                 "each time kept (a step between them)",) if merged else ()
        return cls(tuple(ts), tuple(ang), path, notes)

    def to_csv(self, path):
        """Write ``t_s, angle_deg`` rows.

        Parameters
        ----------
        path : str or Path
            File to write: time after ignition [s], brake angle [deg].
        """
        with open(path, "w", newline="") as fh:
            w = csv.writer(fh)
            w.writerow(["t_s", "angle_deg"])
            for a, b in zip(self.t_s, self.angle_deg):
                w.writerow([f"{a:.6f}", f"{b:.6f}"])

    def angles(self, t: np.ndarray) -> np.ndarray:
        """The scheduled angle over time (linear between rows, held beyond the ends,
        right-continuous at a step).

        Parameters
        ----------
        t : array_like
            Times after ignition [s].

        Returns
        -------
        ndarray
            Brake angle [rad] at ``t``.
        """
        ts, ang = np.asarray(self.t_s, float), np.asarray(self.angle_deg, float)
        t = np.asarray(t, dtype=float)
        if ts.size == 1:
            return np.radians(np.full(t.shape, ang[0]))
        i = np.clip(np.searchsorted(ts, t, side="right"), 1, ts.size - 1)
        t0, t1, a0, a1 = ts[i - 1], ts[i], ang[i - 1], ang[i]
        w = np.clip(np.where(t1 > t0, (t - t0) / np.where(t1 > t0, t1 - t0, 1.0), 1.0), 0.0, 1.0)
        return np.radians(a0 + w * (a1 - a0))

    def check(self, model: FlightModel, source=None):
        """Check every angle against the rocket's brakes.

        Parameters
        ----------
        model : FlightModel
        source : str, optional
            What to name in the error; default the schedule's file.

        Raises
        ------
        ModelError
            An angle outside ``[0, max_angle_deg]`` or a rocket without brakes.
        """
        _check_angles(model, np.radians(self.angle_deg), source or self.source, "angle_deg")

    def boost_warning(self, model: FlightModel, p=None) -> str | None:
        """A warning when the schedule opens the brakes during the boost (before burnout, or
        while the closed-loop Mach lockout would still hold them shut), else None.

        A deployment log converted naively (its clock since power-on or since liftoff taken as
        time since ignition, or the command logged while the lockout held the brakes) shows up here.

        Parameters
        ----------
        model : FlightModel
            The rocket (its burn time and Mach lockout).
        p : array_like, optional
            Model parameters [SI units of ``model.param_names``]; nominal when omitted.

        Returns
        -------
        str or None
            The warning, None when the brakes stay shut through the boost.
        """
        t_b = model.motor.burn_time_s
        ts = np.asarray(self.t_s, float)
        grid = np.union1d(ts[ts < t_b], np.linspace(0.0, t_b, 201)[:-1])
        a = np.degrees(self.angles(grid))
        open_ = a > 0.5
        if not open_.any():
            return None
        t0 = float(grid[open_][0])
        return (f"{self.source}: the brakes are open ({float(a[open_][0]):.3g} deg) at {t0:.3g} s after ignition, "
                f"before burnout at {t_b:.3g} s: is the schedule's time since ignition (not since power-on "
                "or liftoff), and was the boost lockout applied?")


def _check_angles(model: FlightModel, angles, source, where):
    if model.cfg.air_brakes is None:
        if np.any(np.asarray(angles) != 0):
            raise ModelError(source, where, f"the rocket in {model.cfg.source} has no [air_brakes]")
        return
    hi = model.brake_angle_max_rad
    bad = (np.asarray(angles) < 0) | (np.asarray(angles) > hi + 1e-12)
    if np.any(bad):
        v = math.degrees(float(np.asarray(angles)[bad][0]))
        raise ModelError(source, where, f"brake angle {v:.3f} deg outside [0, {math.degrees(hi):.3f}] deg")


# ------------------------------------------------------------------------------ integrator
def rk4(f: ca.Function, nx: int, nu: int, npar: int, h, normalize_quat=True) -> tuple:
    """One RK4 step of ``f(t, x, u, p)`` of size ``h`` as symbols and expression
    (:func:`apogee_ctl.numerics.integrators.rk4_step`).

    Parameters
    ----------
    f : casadi.Function
        ``f(t, x, u, p) -> dx/dt``.
    nx, nu, npar : int
        Sizes of the state, input and parameter vectors [-].
    h : float or casadi.SX
        Step size [s].
    normalize_quat : bool
        Project the quaternion (states 6-9) back to unit norm
        (:func:`apogee_ctl.model.dynamics.normalise_attitude`); False for a model without one.

    Returns
    -------
    tuple
        ``(x, t, u, p, x_next)``: the SX symbols and the state after ``h``.
    """
    x, t, u, p = ca.SX.sym("x", nx), ca.SX.sym("t"), ca.SX.sym("u", nu), ca.SX.sym("p", npar)
    xn = rk4_step(lambda tt, xx, uu: f(tt, xx, uu, p), x, h, t=t, u=u,
                  projection=normalise_attitude if normalize_quat else None)
    return x, t, u, p, xn


@dataclass
class Stepper:
    """The step grid of one model at one step size and its compiled RK4 functions (built once per
    model and substeps, the step size an input; :func:`stepper` keeps one per model and step size).

    Attributes
    ----------
    model : FlightModel
    dt : float
        Longest boost step [s] (the burn is cut at the thrust curve's knots, each knot interval
        into equal steps, ending at burnout: :func:`apogee_ctl.model.stepgrid.step_grid`).
    compile : bool
        Compile the steps to C (:func:`apogee_ctl.numerics.compiled.compiled`).
    dt_coast : float or None
        Coast step [s]; None: ``dt``.
    coast_substeps : int
        Equal RK4 substeps in each coast step (the output grid stays at ``dt_coast``): more than
        one when a decaying mode is too fast for the coast step (:func:`coast_substeps`).
    """

    model: FlightModel
    dt: float
    compile: bool = True
    dt_coast: float | None = None  #: coast step [s]; None = ``dt``
    coast_substeps: int = 1
    boost_s: float | None = None   #: the full model's span from ignition [s]; None = the burn time
    launch: bool = True            #: fine steps around the nominal liftoff (:func:`launch_windows`)

    @property
    def _cache(self) -> dict:
        """The compiled functions, shared by every stepper of the model with the same substeps
        (the step size is an input of each function, not a constant in it)."""
        return _FUNCTIONS.get(self.model, (self.compile, self.coast_substeps), dict)

    @cached_property
    def grid(self) -> StepGrid:
        """The flight's step grid (:func:`apogee_ctl.model.stepgrid.step_grid`): boost steps of at
        most ``dt`` cut at the thrust curve's knots, then coast steps of ``h_coast``."""
        w = launch_windows(self.model) if self.launch else {"windows": (), "rail": None}
        return step_grid(self.model, self.dt, self.h_coast, self.boost_s, w["windows"], w["rail"])

    @property
    def t_boost(self) -> float:
        """Time the full model hands over to the coast model [s] (the burn time, or longer for a
        motor whose burn is stretched)."""
        return self.grid.t_boost

    @property
    def h_coast(self) -> float:
        """The coast step actually used [s]."""
        return self.dt if self.dt_coast is None else self.dt_coast

    @property
    def n_boost(self) -> int:
        """Boost steps [-] (:attr:`grid`)."""
        return self.grid.n_boost

    def time(self, k):
        """Time of a step index (:meth:`apogee_ctl.model.stepgrid.StepGrid.time`).

        Parameters
        ----------
        k : int or array_like
            Step index [-] (0 = ignition).

        Returns
        -------
        float or ndarray
            Time after ignition [s].
        """
        return self.grid.time(k)

    def h(self, k):
        """Length of step ``k`` [s] (:meth:`apogee_ctl.model.stepgrid.StepGrid.step`).

        Parameters
        ----------
        k : int or array_like
            Step index [-].

        Returns
        -------
        float or ndarray
            Step [s].
        """
        return self.grid.step(k)

    def _fn(self, key, build):
        if key not in self._cache:
            fn = build()
            self._cache[key] = compiled(fn) if self.compile else fn
        return self._cache[key]

    def _substeps(self, coast) -> int:
        return self.coast_substeps if coast is True else 1

    def kind(self, k: int):
        """What steps step ``k``: True the coast model, ``"rail"`` the boost step that may leave
        the rail (split where it leaves: :attr:`StepGrid.rail_steps`), False the plain boost step.

        Parameters
        ----------
        k : int
            Step index [-].

        Returns
        -------
        bool or str
            The ``coast`` argument of :meth:`step` and :meth:`chunk`.
        """
        g = self.grid
        if k >= g.n_boost:
            return True
        return RAIL if g.rail_steps[0] <= k < g.rail_steps[1] else False

    def runs(self, k: int, end: int) -> list:
        """Steps ``k`` to ``end`` (excluded) in runs of one :meth:`kind`: ``[(kind, k0, k1), ...]``.

        Parameters
        ----------
        k, end : int
            First step and the step after the last [-].

        Returns
        -------
        list of tuple
        """
        g = self.grid
        cuts = sorted({k, end, *[c for c in (g.rail_steps[0], g.rail_steps[1], g.n_boost) if k < c < end]})
        return [(self.kind(a), a, b) for a, b in zip(cuts[:-1], cuts[1:])]

    def _symbols(self, coast):
        m = self.model
        f = m.f_coast if coast is True else m.f
        x, t, u, p = ca.SX.sym("x", m.nx), ca.SX.sym("t"), ca.SX.sym("u", m.nu), ca.SX.sym("p", m.np_)
        return (lambda tt, xx, uu: f(tt, xx, uu, p)), x, t, u, p

    def step(self, coast) -> ca.Function:
        """``step(x, t [s], u, p, h [s]) -> x_next``: one RK4 step of size ``h`` of the boost or the
        coast model (the grid's step, :meth:`h`).

        Parameters
        ----------
        coast : bool or "rail"
            True: the coast model (motor burnt out); False: the boost's; ``"rail"``: the boost's,
            split where the step leaves the rail (:meth:`kind`).

        Returns
        -------
        casadi.Function
        """
        if coast == RAIL:
            return self._fn(("step", RAIL), lambda: self._rail_split(self._plain(False)))
        return self._fn(("step", coast), lambda: self._plain(coast))

    def _plain(self, coast) -> ca.Function:
        rhs, x, t, u, p = self._symbols(coast)
        h = ca.SX.sym("h")
        xn = rk4_step(rhs, x, h, t=t, u=u, substeps=self._substeps(coast), projection=normalise_attitude)
        return ca.Function("rk4h_coast" if coast is True else "rk4h_boost", [x, t, u, p, h], [ca.cse(xn)])

    def _plain_ramp(self, coast) -> ca.Function:
        rhs, x, t, u0, p = self._symbols(coast)
        u1, h = ca.SX.sym("u1", self.model.nu), ca.SX.sym("h")
        xn = rk4_step(rhs, x, h, t=t, u=u0, u_end=u1, substeps=self._substeps(coast), projection=normalise_attitude)
        return ca.Function("rk4hr_coast" if coast is True else "rk4hr_boost", [x, t, u0, u1, p, h], [ca.cse(xn)])

    def _rail_split(self, plain: ca.Function, ramp: bool = False) -> ca.Function:
        """The boost step, split where it leaves the rail: the step that carries the travel along
        the rail past its length is flown to :data:`RAIL_EDGE_M` short of the end (Newton on the
        partial step, :data:`RAIL_NEWTON` iterations from the secant), across the end in one
        micro step, and on to the step's end, so that no RK4 stage mixes the rail's constrained
        motion with free flight (the acceleration jumps there: RK4 would be first order).
        ``plain(x, t, u, p, h)``, or with ``ramp`` ``plain(x, t, u0, u1, p, h)`` (the input linear
        across the step, each part reading it at its ends)."""
        m = self.model
        names = ("x", "t", "u0", "u1", "p", "h") if ramp else ("x", "t", "u", "p", "h")
        args = [ca.MX.sym(n, plain.size1_in(i)) for i, n in enumerate(names)]
        x, t, p, h = args[0], args[1], args[-2], args[-1]
        i = m.param_names.index
        e = dynamics.rail_direction(*dynamics.site_rail_angles(m.cfg, p[i("rail_angle_delta")], p[i("heading_delta")]))
        target = m.rail_length - RAIL_EDGE_M

        def part(xx, a, b):
            """``plain`` from ``t + a`` to ``t + b`` (the input, if a ramp, read at both ends)."""
            if not ramp:
                return plain(xx, t + a, args[2], p, b - a)
            u0, u1 = args[2], args[3]
            return plain(xx, t + a, u0 + (u1 - u0) * (a / h), u0 + (u1 - u0) * (b / h), p, b - a)

        def travel(xx):
            return ca.dot(xx[0:3], e)

        def speed(xx):
            return ca.fmax(ca.dot(xx[3:6], e), 1e-3)
        x1 = plain(*args)
        s0, s1 = travel(x), travel(x1)
        tau = h * ca.fmin(ca.fmax((target - s0) / ca.fmax(s1 - s0, 1e-12), 0), 1)
        for _ in range(RAIL_NEWTON):
            xt = part(x, 0, tau)
            tau = ca.fmin(ca.fmax(tau - (travel(xt) - target) / speed(xt), 0), h)
        xe = part(x, 0, tau)
        eps = ca.fmin(2 * RAIL_EDGE_M / speed(xe), h - tau)
        xs = part(part(xe, tau, tau + eps), tau + eps, h)
        leaves = ca.logic_and(s0 < m.rail_length, s1 >= m.rail_length)
        return ca.Function(plain.name().replace("_boost", "_rail"), args, [ca.if_else(leaves, xs, x1, True)])

    def native(self, coast: bool):
        """The compiled step as a :class:`~apogee_ctl.numerics.compiled.NativeCall`.

        Parameters
        ----------
        coast : bool
            The coast step (else the boost step).

        Returns
        -------
        NativeCall or None
            None when not compiled.
        """
        key = ("native", coast)
        if key not in self._cache:
            self._cache[key] = native(self.step(coast)) if self.compile else None
        return self._cache[key]

    def step_ramp(self, coast: bool) -> ca.Function:
        """``step(x, t [s], u0, u1, p, h [s]) -> x_next``: one RK4 step with the input linear from ``u0``
        to ``u1`` across the step (exact for a piecewise-linear schedule between its knots).

        Parameters
        ----------
        coast : bool
            The coast model and step (else the boost's).

        Returns
        -------
        casadi.Function
        """
        if coast == RAIL:
            return self._fn(("ramp", RAIL), lambda: self._rail_split(self._plain_ramp(False), ramp=True))
        return self._fn(("ramp", coast), lambda: self._plain_ramp(coast))

    def chunk_ramp(self, coast: bool, n: int) -> ca.Function:
        """``n`` ramp steps: ``(x0, t_row [s], U0, U1, p, h_row [s]) -> X[nx x n]``.

        Parameters
        ----------
        coast : bool
            The coast model and step.
        n : int
            Steps [-].

        Returns
        -------
        casadi.Function
        """
        key = ("chunk_ramp", coast, n)
        if key not in self._cache:
            s = self.step_ramp(coast)
            self._cache[key] = s.mapaccum(f"{s.name()}_x{n}", n)
        return self._cache[key]

    def chunk(self, coast: bool, n: int) -> ca.Function:
        """``n`` steps: ``chunk(x0, t_row[1 x n] [s], u[nu x n], p, h_row[1 x n] [s]) -> X[nx x n]``.

        Parameters
        ----------
        coast : bool
            The coast model and step.
        n : int
            Steps [-].

        Returns
        -------
        casadi.Function
        """
        if n == 1:  # same signature as one step: skip the mapaccum wrapper (a 100 Hz loop)
            return self.step(coast)
        key = ("chunk", coast, n)
        if key not in self._cache:
            s = self.step(coast)
            self._cache[key] = s.mapaccum(f"{s.name()}_x{n}", n)  # the loop calls the compiled step
        return self._cache[key]

    def partial_native(self, substeps: int = 1):
        """:meth:`partial` as a :class:`~apogee_ctl.numerics.compiled.NativeCall`.

        Parameters
        ----------
        substeps : int
            Equal RK4 substeps of the partial step [-].

        Returns
        -------
        NativeCall or None
            None when not compiled.
        """
        key = ("partial_native", substeps)
        if key not in self._cache:
            self._cache[key] = native(self.partial(substeps)) if self.compile else None
        return self._cache[key]

    def partial(self, substeps: int = 1) -> ca.Function:
        """``partial(x, t [s], u, p, tau [s]) -> (x_tau, dx_tau/dtau)``: one RK4 step of the boost
        model (valid in the coast too) of size ``tau``, for events inside a step.

        Parameters
        ----------
        substeps : int
            Equal RK4 substeps of the partial step [-] (the coast's, to follow its discrete solution).

        Returns
        -------
        casadi.Function
        """
        def build():
            rhs, x, t, u, p = self._symbols(False)
            tau = ca.SX.sym("tau")
            xn = rk4_step(rhs, x, tau, t=t, u=u, substeps=substeps, projection=normalise_attitude)
            return ca.Function("rk4_partial", [x, t, u, p, tau], [xn, ca.jacobian(xn, tau)])
        return self._fn(("partial", substeps), build)

    def crossing(self, x, t, u, p, value, target=0.0, lo=0.0):
        """The sub-step ``tau`` in ``(lo, step]`` where ``value(x_tau) == target``
        (:func:`~apogee_ctl.numerics.integrators.find_crossing`, Newton on the partial RK4 step).

        Parameters
        ----------
        x : ndarray
            State at the start of the step (13,) [state units].
        t : float
            Time at the start of the step [s].
        u, p : ndarray
            Input held over the step [rad, rad/s] and model parameters [SI units of ``model.param_names``].
        value : callable
            ``value(x_tau, dx_tau/dtau) -> (g, dg/dtau)``, rising through ``target`` in the step.
        target : float
            Value to cross [unit of ``g``].
        lo : float
            Lower end of the bracket [s].

        Returns
        -------
        tuple
            ``(tau [s], x_tau (13,))``.
        """
        coast = t >= self.model.motor.burn_time_s - 1e-12
        fast = self.partial_native(self.coast_substeps if coast else 1)
        if fast is not None:
            part = fast.all
        else:
            f = self.partial(self.coast_substeps if coast else 1)

            def part(*args):
                return [np.asarray(v.full()).ravel() for v in f(*args)]

        def g(tau):
            xt, dx = part(x, t, u, p, tau)
            v, dv = value(xt, dx)
            return v - target, dv

        hi = self.grid.step_at(t)
        tau = find_crossing(g, lo, hi, max_iter=40)
        xt, _ = part(x, t, u, p, tau)
        return float(tau), np.asarray(xt, dtype=float).ravel()


_STEPPERS = PerModel("simulate.stepper")
_FUNCTIONS = PerModel("simulate.step_functions")


def stepper(model: FlightModel, dt: float = 0.01, compile: bool = True,
            dt_coast: float | None = None, coast_substeps: int = 1, boost_s: float | None = None) -> Stepper:
    """The :class:`Stepper` of ``model`` at ``dt`` (and ``dt_coast`` after burnout; the full model
    up to ``boost_s`` when given), built once per model and kept by this module
    (:class:`apogee_ctl.numerics.compiled.PerModel`).

    Parameters
    ----------
    model : FlightModel
    dt : float
        Boost step [s].
    compile : bool
        Compile the steps to C.
    dt_coast : float or None
        Coast step [s]; None: ``dt``.
    coast_substeps : int
        RK4 substeps in each coast step (:func:`coast_substeps`).
    boost_s : float or None
        End of the full model's span [s since ignition]; None: burnout.

    Returns
    -------
    Stepper
    """
    key = (dt, compile, dt_coast, coast_substeps) + (() if boost_s is None else (boost_s,))
    return _STEPPERS.get(model, key, lambda: Stepper(model, dt, compile, dt_coast, coast_substeps, boost_s))


RAIL_EDGE_M = 1e-5        #: the step leaving the rail is split this short of the rail's end and as far past it [m]
RAIL_NEWTON = 6           #: Newton iterations locating that point in the step [-]
LIFTOFF_STEP_S = 0.001    #: longest step around the liftoff [s]
RAIL_STEP_S = 0.01        #: longest step around the rail's end and just after it (a wind turns the rocket there) [s]
RAIL_MARGIN = 0.1         #: that window starts this fraction of the nominal rail exit time before it [-]
RAIL_AFTER_S = 0.05       #: and ends this long after its nominal time plus the margin [s]
LIFTOFF_MARGIN = 0.3      #: the window reaches this fraction of the nominal liftoff time either side, and 5 ms more [-]
_LAUNCH = PerModel("simulate.launch_windows")


def launch_windows(model: FlightModel) -> tuple:
    """Where the grid steps at most :data:`LIFTOFF_STEP_S`: around the nominal flight's liftoff
    (the first step off the pad, where the thrust overcomes the weight: a kink of the
    acceleration in time, which no knot of the grid marks), :data:`LIFTOFF_MARGIN` of its time
    either side and 5 ms more (a dispersed flight's liftoff lies there). The rail's end, a jump,
    is handled by splitting the step that crosses it (:meth:`Stepper.step`). From the boost flown
    at fine equal steps between the knots (the same compiled step), once per model.

    Parameters
    ----------
    model : FlightModel

    Returns
    -------
    dict
        ``windows``: ``((t_start [s], t_end [s], h [s]), ...)``, empty when the rocket does not
        leave the pad in its burn (the simulator then reports it); ``rail``: ``(t_start [s],
        t_end [s])`` of the rail's window, where the steps that may leave the rail lie, or None.
    """
    def build():
        st = Stepper(model, 0.0005, True, 0.01, launch=False)
        n = st.n_boost
        k = np.arange(n)
        p = model.p_default
        x0 = model.x0(p)
        X = np.column_stack([x0, np.array(st.chunk(False, n)(x0, st.time(k), np.zeros((model.nu, n)), p, st.h(k)))]).T
        travel = X[:, 0:3] @ rail_axis(model, x0)
        if not np.isfinite(travel).all() or not (travel > 0.0).any():
            return {"windows": (), "rail": None}
        t_lift = float(st.time(max(int(np.argmax(travel > 0.0)) - 1, 0)))
        m = LIFTOFF_MARGIN
        out = ((max(0.0, t_lift * (1 - m) - 0.005), t_lift * (1 + m) + 0.005, LIFTOFF_STEP_S),)
        if not (travel >= model.rail_length).any():
            return {"windows": out, "rail": None}
        t_rail = float(st.time(int(np.argmax(travel >= model.rail_length))))
        rail = (t_rail * (1 - RAIL_MARGIN), t_rail * (1 + RAIL_MARGIN) + RAIL_AFTER_S)
        return {"windows": out + ((*rail, RAIL_STEP_S),), "rail": rail}
    return _LAUNCH.get(model, "windows", build)


_COAST_JACOBIANS = PerModel("simulate.coast_jacobian")


def coast_substeps(model: FlightModel, x, t: float, u, p, h: float) -> int:
    """RK4 substeps a coast step ``h`` needs at state ``x`` (:func:`~apogee_ctl.numerics.integrators.rk4_substeps`
    on the eigenvalues of the coast model's Jacobian d f / d x, ``ca.jacobian`` of the model).

    The fastest mode is the roll rate's: the fins' roll damping over the roll inertia,
    ``(rho/2) v N (2 pi / beta) sum(c xi dxi) / I_xx`` (eqs. 22-24), ~115 1/s at burnout on a
    slender 158 mm rocket at Mach 1.07, where 0.04 s steps amplify round-off 3.5x per step.
    It is largest at burnout (speed and density fall through the coast), where this is asked.

    Parameters
    ----------
    model : FlightModel
    x : ndarray
        State (13,) [state units].
    t : float
        Time [s].
    u, p : ndarray
        Input [rad, rad/s] and model parameters [SI units of ``model.param_names``].
    h : float
        Coast step [s].

    Returns
    -------
    int
        Substeps [-], 1 when the step is stable as it is.
    """
    return int(coast_substeps_many(model, np.asarray(x, float)[:, None], t, np.asarray(u, float)[:, None],
                                   np.asarray(p, float)[:, None], h)[0])


def _coast_jacobian(model: FlightModel, n: int, threads: int = 1) -> ca.Function:
    def build():
        xs, ts, us, ps = ca.SX.sym("x", model.nx), ca.SX.sym("t"), ca.SX.sym("u", model.nu), ca.SX.sym("p", model.np_)
        jac = ca.Function("coast_jacobian", [ts, xs, us, ps], [ca.jacobian(model.f_coast(ts, xs, us, ps), xs)])
        return jac if n == 1 else jac.map(n, "thread", threads) if threads > 1 else jac.map(n)
    return _COAST_JACOBIANS.get(model, ("jacobian", n, threads), build)


def coast_substeps_many(model: FlightModel, X, t: float, U, P, h: float, threads: int = 1) -> np.ndarray:
    """:func:`coast_substeps` of many flights at once: the coast Jacobians of all columns in one
    mapped call.

    Parameters
    ----------
    model : FlightModel
    X : ndarray
        States, one column per flight (13 x N) [state units].
    t : float
        Time [s].
    U, P : ndarray
        Inputs (nu x N) [rad, rad/s] and parameters (np x N) [SI units of ``model.param_names``].
    h : float
        Coast step [s].
    threads : int
        Threads of the mapped call [-].

    Returns
    -------
    ndarray
        Substeps per flight [-] (int), 1 for a flight whose state is not finite.
    """
    n = X.shape[1]
    J = np.array(_coast_jacobian(model, n, threads if n > 1 else 1)(t, X, U, P)).reshape(model.nx, n, model.nx)
    out = np.ones(n, dtype=int)
    for j in range(n):
        a = J[:, j, :]
        if np.all(np.isfinite(a)):   # a state already non-finite is reported by the caller
            out[j] = rk4_substeps(np.linalg.eigvals(a), h)
    return out


def boost_span(model: FlightModel, p) -> float | None:
    """The full model's span for parameters ``p`` [s]: None (the burn time) unless the motor's
    burn is stretched beyond it (``burn_time_scale``, ``motor_temp_delta``), then the longest
    stretch the model allows.

    Raises
    ------
    ModelError
        When the stretch is not positive or beyond :data:`~apogee_ctl.model.dynamics.BURN_STRETCH_MAX`,
        or turbulence is asked of a model built without its gust field.
    """
    from .dynamics import BURN_RATE_TEMP_SENSITIVITY, BURN_STRETCH_MAX
    i = model.param_names.index
    if not model.gusts and float(p[i("turbulence")]) != 0.0:
        raise ModelError("parameters", "turbulence", "this flight model has no gust field: build it with "
                         "FlightModel.from_config(cfg, gusts=True) to fly turbulence")
    s = float(p[i("burn_time_scale")]) * math.exp(-BURN_RATE_TEMP_SENSITIVITY * float(p[i("motor_temp_delta")]))
    if not 0.0 < s <= BURN_STRETCH_MAX:
        raise ModelError("parameters", "burn_time_scale",
                         f"a burn stretched by {s:.3f} is outside (0, {BURN_STRETCH_MAX}] (burn time scale and motor temperature)")
    return None if s <= 1.0 else model.motor.burn_time_s * BURN_STRETCH_MAX


# ------------------------------------------------------------------------------ result
@dataclass(frozen=True)
class FlightResult:
    """One simulated flight: samples of time, state, input and outputs, and its key events."""

    model: FlightModel
    p: np.ndarray
    t: np.ndarray
    x: np.ndarray
    u: np.ndarray
    t_rail_exit_s: float
    v_rail_exit_mps: float
    t_apogee_s: float
    apogee_agl_m: float
    controller_calls: int = 0

    @cached_property
    def y(self) -> np.ndarray:
        """Outputs (:data:`~apogee_ctl.model.dynamics.OUTPUTS`) at every sample, computed on first use
        from the model's output function."""
        n = len(self.t)
        return np.array(self.model.y.map(n)(self.t[None, :], self.x.T, self.u.T, self.p)).T

    def series(self, name: str) -> np.ndarray:
        """A state or output by name, over the samples.

        Parameters
        ----------
        name : str
            A state (:data:`~apogee_ctl.model.dynamics.STATES`), an output
            (:data:`~apogee_ctl.model.dynamics.OUTPUTS`) or ``"t"``.

        Returns
        -------
        ndarray
            Its samples [the unit of its :class:`~apogee_ctl.model.dynamics.Signal`].

        Raises
        ------
        KeyError
            Unknown name.
        """
        if name in self.model.state_names:
            return self.x[:, self.model.index(name)]
        if name in self.model.output_names:
            return self.y[:, self.model.out_index(name)]
        if name == "t":
            return self.t
        raise KeyError(f"no series {name!r}")

    def summary(self) -> dict:
        """The figures a team reads first.

        Returns
        -------
        dict
            Name -> value; each name carries its unit (``apogee_agl_m`` [m], ``t_apogee_s`` [s],
            ``v_max_mps`` [m/s], ``static_margin_cal_liftoff`` [cal] ...).
        """
        m = self.model
        tb = m.motor.burn_time_s
        mach_exit = self.v_rail_exit_mps / float(m.atmosphere.speed_of_sound(0.0))
        sm0 = [float(v) for v in m.stability(0.0, 1e-4, mach_exit, self.p)[:2]]
        mach_b = float(np.interp(tb, self.t, self.series("mach")))
        smb = [float(v) for v in m.stability(tb, 1e-4, mach_b, self.p)[:2]]
        sm_mach0 = [float(m.stability(t, 1e-4, 0.0, self.p)[0]) for t in (0.0, tb)]
        off = self.t > self.t_rail_exit_s
        speed = np.hypot(np.hypot(self.series("vx"), self.series("vy")), self.series("vz"))
        return {
            "rocket": m.cfg.name,
            "apogee_agl_m": self.apogee_agl_m,
            "t_apogee_s": self.t_apogee_s,
            "v_max_mps": float(speed.max()),
            "mach_max": float(self.series("mach").max()),
            "accel_max_mps2": float(self.series("accel_axial").max()),
            "v_rail_exit_mps": self.v_rail_exit_mps,
            "t_rail_exit_s": self.t_rail_exit_s,
            "t_burnout_s": tb,
            "static_margin_cal_liftoff": sm0[0],
            "static_margin_cal_liftoff_no_body_lift": sm0[1],
            "static_margin_cal_burnout": smb[0],
            "static_margin_cal_liftoff_mach0": sm_mach0[0],   # RocketPy's / OpenRocket's convention
            "static_margin_cal_burnout_mach0": sm_mach0[1],
            "alpha_max_deg": float(np.degrees(self.series("alpha")[off].max())) if off.any() else 0.0,
            "apogee_east_m": float(self.x[-1, 0]),
            "apogee_north_m": float(self.x[-1, 1]),
            "liftoff_mass_kg": float(self.series("mass")[0]),
        }

    def to_csv(self, path):
        """Write every sample: time, states and outputs, units in the header.

        Parameters
        ----------
        path : str or Path
            File to write.
        """
        m = self.model
        head = ["t [s]"] + [f"{s} [{u}]" for s, u in zip(m.state_names, _units("STATES"))] + \
               [f"{s} [{u}]" for s, u in zip(m.output_names, _units("OUTPUTS"))]
        with open(path, "w", newline="") as fh:
            w = csv.writer(fh)
            w.writerow(head)
            for i in range(len(self.t)):
                w.writerow([f"{self.t[i]:.6f}"] + [f"{v:.9g}" for v in self.x[i]] + [f"{v:.9g}" for v in self.y[i]])

    def plot(self, folder):
        """Write the standard flight plots (see :mod:`apogee_ctl.plotting`).

        Parameters
        ----------
        folder : str or Path
            Where the figures go.

        Returns
        -------
        list
            The files written.
        """
        from apogee_ctl.plotting import plot_flight
        return plot_flight(self, folder)


def _units(which):
    return [s.unit for s in getattr(dynamics, which)]


# ------------------------------------------------------------------------------ simulate
BrakeCommand = BrakeStep | BrakeSchedule | Callable | None


def simulate(model: FlightModel, p=None, brake: BrakeCommand = None, dt: float | None = None,
             t_max: float = 300.0, control_rate_hz: float = 100.0, compile: bool = True,
             aileron: Callable | None = None, dt_coast: float | str | None = AUTO) -> FlightResult:
    """Fly ``model`` from the pad to apogee.

    Parameters
    ----------
    model : FlightModel
    p : array_like, optional
        Model parameters (``model.params(...)``) [SI units of ``model.param_names``]; nominal when omitted.
    brake : BrakeStep, BrakeSchedule or callable, optional
        Brake command. A callable ``brake(t, x) -> angle [rad]`` is called at
        ``control_rate_hz`` and held between calls (a flight computer).
    dt : float, optional
        Longest RK4 step of the boost [s]: the burn is cut at the thrust curve's knots, each knot
        interval into equal steps, ending at burnout (:func:`apogee_ctl.model.stepgrid.step_grid`).
        None: the rocket's own step (:func:`open_loop_steps`) with ``dt_coast="auto"``, else
        :data:`DT_S`; a closed loop keeps :data:`DT_S` (its flight computer samples on the grid).
    dt_coast : float, "auto" or None
        RK4 step after burnout [s]. ``"auto"``: the step the rocket's own error estimate chooses
        (:func:`step_choice_of`, the apogee within
        :data:`~apogee_ctl.model.stepchoice.APOGEE_TOL_M` of a tight reference), at most
        :data:`SCHEDULE_DT_COAST_S` with a brake schedule, or :data:`CLOSED_LOOP_DT_COAST_S` in a
        closed loop; None: ``dt``. A mode too fast for the step
        (the roll rate of a light, fast rocket: ~-115 1/s at burnout on the imported RORO1-class
        design past Mach 1) is kept stable by substeps chosen at burnout (:func:`coast_substeps`);
        the output grid stays at ``dt_coast``. With a callable command the
        step divides the control period (e.g. 0.025 s at 20 Hz, 0.01 s at 100 Hz). A brake
        schedule enters each step as a linear ramp between its values at the step's ends when
        ``dt_coast`` is given (held at the step's start value otherwise).
    t_max : float
        Give up (an error, not a result) when no apogee is reached by then [s].
    control_rate_hz : float
        Rate of a callable brake or aileron command [Hz].
    compile : bool
        Use the compiled (cached) RK4 functions.
    aileron : callable, optional
        ``aileron(t, x) -> deflection [rad]``, called like a callable brake.

    Returns
    -------
    FlightResult

    Raises
    ------
    SolverError
        The flight diverged or left the pad's physics. On the rocket's own steps (``dt`` None,
        ``dt_coast="auto"``) a flight that diverges is flown again on the shortest steps the step
        choice tries (a draw far from the nominal, e.g. four times the thrust, may have a mode too
        fast for the nominal's boost step); the error is raised only when it diverges there too.
    """
    chosen = dt is None and dt_coast == AUTO and not ((brake is not None and not isinstance(brake, (BrakeStep, BrakeSchedule)))
                                                      or aileron is not None)
    try:
        return _simulate(model, p, brake, dt, t_max, control_rate_hz, compile, aileron, dt_coast)
    except SolverError as exc:
        if not (chosen and _DIVERGED.search(str(exc))):
            raise
        from .stepchoice import BOOST_LADDER_S, COAST_LADDER_S
        try:
            return _simulate(model, p, brake, BOOST_LADDER_S[0], t_max, control_rate_hz, compile, aileron,
                             COAST_LADDER_S[0])
        except SolverError:
            raise exc from None


#: what a flight that diverged numerically says (:func:`_check_diverged`, the non-finite state)
_DIVERGED = re.compile(r"diverged numerically|became non-finite")


def _simulate(model, p, brake, dt, t_max, control_rate_hz, compile, aileron, dt_coast) -> FlightResult:
    """:func:`simulate` on the given steps."""
    model = flight_model(model)
    p = model.p_default if p is None else np.asarray(p, dtype=float)
    table = isinstance(brake, (BrakeStep, BrakeSchedule))
    if table:
        brake.check(model)
    closed = (brake is not None and not table) or aileron is not None
    ramp = dt_coast is not None
    if closed:
        period = 1.0 / control_rate_hz
        dt = DT_S if dt is None else dt
        h = CLOSED_LOOP_DT_COAST_S if dt_coast == AUTO else (dt if dt_coast is None else dt_coast)
        dt_coast = period / max(1, math.ceil(period / h - 1e-9))
    else:
        dt, dt_coast = open_loop_steps(model, dt, dt_coast, schedule=table)
    span = boost_span(model, p)
    st = boost = stepper(model, dt, compile, dt_coast, boost_s=span)
    n_boost = st.n_boost
    iz, ivz = model.index("z"), model.index("vz")
    g0 = float(model.atmosphere.gravity(0.0))
    per = max(1, int(round(1.0 / (control_rate_hz * st.h_coast)))) if closed else 0
    x = model.x0(p)
    t_parts, x_parts, u_parts = [np.zeros(1)], [x[None, :]], []
    k, next_call, calls = 0, 0, 0
    u_hold = np.zeros(model.nu)
    apogee = None
    while apogee is None:
        if st.time(k) > t_max:
            raise SolverError(f"no apogee within t_max = {t_max} s (rocket {model.cfg.name})")
        coast = k >= n_boost
        if k == n_boost:   # burnout: the coast step is kept stable on the fastest mode (the roll rate's)
            if k > 0:      # of a physical state only (a boost that diverged has no modes to keep)
                Ub = np.vstack(u_parts)
                _check_diverged(model, p, np.concatenate(t_parts), np.vstack(x_parts), np.vstack([Ub, Ub[-1:]]))
            u_b = u_hold if closed else np.r_[brake.angles(np.array([st.time(k)])) if brake is not None else [0.0],
                                              np.zeros(model.nu - 1)]
            subs = coast_substeps(model, x, float(st.time(k)), u_b, p, st.h_coast)
            if subs > 1:
                st = stepper(model, dt, compile, dt_coast, subs, boost_s=span)
        if closed:
            if k == next_call:
                u_hold = _command(model, brake, aileron, float(st.time(k)), x)
                calls += 1
                next_call += per
            n = next_call - k if coast else min(next_call, n_boost) - k
        else:
            # coast: aim just short of the drag-free time to apogee, so one or two calls do
            # (a power of two: each chunk length is a compiled function, so keep their number small)
            n = n_boost - k if not coast else 1 << (max(16, int(0.9 * max(x[ivz], 0.0) / g0 / st.h_coast)).bit_length() - 1)
        kind = st.kind(k)
        if not coast:     # one kind of boost step per call (the steps that may leave the rail apart)
            n = st.runs(k, k + n)[0][2] - k
        if closed and n == 1 and st.native(kind) is not None:   # one step: skip CasADi's call overhead
            trow = np.array([st.time(k)])
            U = u_hold[:, None].copy()
            X = st.native(kind)(x, trow[0], u_hold, p, st.h(k))[None, :]
        elif closed:
            trow = st.time(k + np.arange(n))
            U = np.repeat(u_hold[:, None], n, axis=1)
            X = st.chunk(kind, n)(x, trow, U, p, st.h(k + np.arange(n))).full().T      # X[i] at t = trow[i] + h
        else:
            trow = st.time(k + np.arange(n))
            hrow = st.h(k + np.arange(n))
            U = np.zeros((model.nu, n))
            if brake is not None:
                U[0] = brake.angles(trow)
            if brake is not None and ramp:
                U1 = np.zeros((model.nu, n))
                U1[0] = brake.angles(st.time(k + 1 + np.arange(n)))
                X = st.chunk_ramp(kind, n)(x, trow, U, U1, p, hrow).full().T
            else:
                X = st.chunk(kind, n)(x, trow, U, p, hrow).full().T
        # only the steps up to apogee count: a chunk may run on past it (into the fall)
        n_fin = int(np.argmin(np.isfinite(X).all(axis=1))) if not np.all(np.isfinite(X)) else len(X)
        down = np.nonzero((X[:n_fin, ivz] <= 0) & (X[:n_fin, iz] > 0.5))[0]
        if n_fin < len(X) and not len(down):
            raise SolverError(f"the state became non-finite near t = {float(trow[n_fin]):.2f} s (rocket {model.cfg.name})"
                              + _divergence_hint(model, p, trow, X, U, n_fin, x))
        if X[: down[0] if len(down) else len(X), iz].max(initial=-np.inf) > CEILING_AGL_M:
            raise SolverError(f"the flight leaves the model's atmosphere ({CEILING_AGL_M:.0f} m above the pad)")
        if len(down):
            j = down[0]
            xa = x if j == 0 else X[j - 1]
            tau, xap = st.crossing(xa, trow[j], U[:, j], p, lambda xx, dx: (-xx[ivz], -dx[ivz]))
            apogee = (trow[j] + tau, xap)
            X, trow, U = X[:j], trow[:j], U[:, :j]
        elif k > n_boost and X[-1, iz] < 0.5:
            raise SolverError(f"the rocket {model.cfg.name} does not leave the pad: "
                              + _pad_reason(model, p, np.concatenate(t_parts[1:] + [trow]), np.vstack(x_parts[1:] + [X]),
                                            np.hstack([u.T for u in u_parts] + [U])))
        t_parts.append(st.time(k + 1 + np.arange(len(trow))))
        x_parts.append(X)
        u_parts.append(U.T)
        k += n
        x = X[-1] if len(X) else x
    t_ap, x_ap = apogee
    T = np.concatenate(t_parts + [[t_ap]])
    Xa = np.vstack(x_parts + [x_ap[None, :]])
    Ua = np.vstack(u_parts)
    Ua = np.vstack([Ua, Ua[-1:], Ua[-1:]])[: len(T)]
    _check_diverged(model, p, T, Xa, Ua)
    t_ex, v_ex = _rail_exit(model, boost, T, Xa, Ua, p)
    return FlightResult(model, p, T, Xa, Ua, t_ex, v_ex, float(t_ap), float(x_ap[iz]), calls)


def open_loop_steps(model: FlightModel, dt=None, dt_coast=AUTO, schedule: bool = False) -> tuple:
    """The boost and coast steps an open-loop flight of ``model`` flies with :func:`simulate`'s
    ``dt`` and ``dt_coast``.

    Parameters
    ----------
    model : FlightModel
    dt : float or None
        Longest boost step [s]; None: chosen (with ``dt_coast="auto"``) or :data:`DT_S`.
    dt_coast : float, "auto" or None
        Coast step [s]; ``"auto"``: chosen (:func:`step_choice_of`);
        None: ``dt``.
    schedule : bool
        A flight on a brake table (:class:`BrakeStep`, :class:`BrakeSchedule`): a chosen coast
        step is at most :data:`SCHEDULE_DT_COAST_S` (the table's points fall inside the coast's
        steps: keep them short).

    Returns
    -------
    tuple
        ``(dt [s], dt_coast [s] or None)``.
    """
    if dt_coast == AUTO:
        c = step_choice_of(model)
        h = min(c.dt_coast_s, SCHEDULE_DT_COAST_S) if schedule else c.dt_coast_s
        return (c.dt_boost_s if dt is None else dt), h
    return (DT_S if dt is None else dt), dt_coast


class _NominalFlights:
    """What :mod:`apogee_ctl.model.stepchoice` flies to choose a rocket's steps: its nominal
    flight at given steps, and the substeps a coast step needs at given states."""

    def __init__(self, model: FlightModel):
        self.model = model

    def fly(self, dt: float, dt_coast: float) -> tuple:
        r = simulate(self.model, dt=dt, dt_coast=dt_coast)
        nb = stepper(self.model, dt, True, dt_coast).n_boost
        return r, nb, len(r.t) - 2 - nb

    def substeps(self, X, t: float, p, h: float) -> np.ndarray:
        n = X.shape[1]
        return coast_substeps_many(self.model, X, t, np.zeros((self.model.nu, n)), np.repeat(np.asarray(p)[:, None], n, axis=1), h)


def step_choice_of(model: FlightModel) -> StepChoice:
    """The steps chosen for ``model`` from its own error (:func:`apogee_ctl.model.stepchoice.step_choice`
    on its nominal flights), made once per model.

    Parameters
    ----------
    model : FlightModel

    Returns
    -------
    StepChoice
    """
    return step_choice(model, _NominalFlights(model))


def _check_diverged(model, p, T, X, U):
    """A flight whose state left every physical range on the way (a speed or a body rate no rocket
    reaches: :data:`~apogee_ctl.model.plausibility.SPEED_DIVERGED_MPS`, ``RATE_DIVERGED_RAD_S``)
    diverged numerically even when its state stayed finite and it came to an apogee: a failure,
    with the angle of attack and static margin before it (a tumble), never a result."""
    from .plausibility import RATE_DIVERGED_RAD_S, SPEED_DIVERGED_MPS
    with np.errstate(over="ignore"):            # an overflowing speed is infinite: diverged
        speed = np.linalg.norm(X[:, 3:6], axis=1)
    rate = np.abs(X[:, 10:13]).max(axis=1)
    bad = np.nonzero((speed > SPEED_DIVERGED_MPS) | (rate > RATE_DIVERGED_RAD_S))[0]
    if not len(bad):
        return
    i = max(int(bad[0]), 1)
    raise SolverError(f"the flight diverged numerically near t = {float(T[i]):.2f} s (speed {speed[i]:.3g} m/s, "
                      f"body rate {rate[i]:.3g} rad/s; rocket {model.cfg.name})"
                      + _divergence_hint(model, p, T[:-1], X[1:], U[:-1].T, i - 1, X[0]))


def _divergence_hint(model, p, trow, X, U, n_fin, x_prev) -> str:
    """Why a flight diverged, in the rocket's terms: the largest angle of attack before it and the
    static margin there (a tumbling rocket leaves the aerodynamic model's range, a few degrees)."""
    try:
        xs = np.vstack([x_prev[None, :], X[:n_fin]])
        ts = np.r_[trow[0], trow[:n_fin] + (trow[1] - trow[0] if len(trow) > 1 else 0.0)]
        us = np.hstack([U[:, :1], U[:, :n_fin]])
        Y = np.array(model.y.map(len(ts))(ts[None, :], xs.T, us, p)).T
        from .plausibility import ALPHA_CHECK_MACH, ALPHA_VALID_DEG, THRUST_WEIGHT_MAX
        # the angle of attack where the flow matters (at rest on the pad it is undefined)
        a = np.where(Y[:, model.out_index("mach")] >= ALPHA_CHECK_MACH, np.degrees(Y[:, model.out_index("alpha")]), 0.0)
        i = int(np.nanargmax(a))
        sm = float(model.stability(float(ts[i]), 1e-4, float(Y[i, model.out_index("mach")]), p)[0])
        weight = Y[:, model.out_index("mass")] * 9.80665
        ratios = {k: np.nan_to_num(np.abs(Y[:, model.out_index(c)]) / weight, nan=0.0)
                  for k, c in (("thrust", "thrust"), ("drag", "drag_force"))}
        # the thrust is an input, the drag follows the speed: an absurd thrust is named first
        name = next((k for k in ("thrust", "drag") if ratios[k].max() > THRUST_WEIGHT_MAX), None)
        if name == "drag" and a[i] > ALPHA_VALID_DEG:
            # a drag out of range only after the angle of attack left the model's range is the
            # tumble's consequence: the tumble is named
            first_alpha = int(np.argmax(a > ALPHA_VALID_DEG))
            if first_alpha < int(np.argmax(ratios["drag"] > THRUST_WEIGHT_MAX)):
                name = None
        if name is None and not a[i] > ALPHA_VALID_DEG:
            name = max(ratios, key=lambda k: ratios[k].max())
        if name is not None:   # the quantity out of range, not its consequence
            j = int(np.argmax(ratios[name]))
            f = float(Y[j, model.out_index("thrust" if name == "thrust" else "drag_force")])
            return (f": the {name} reached {f:.4g} N at t = {ts[j]:.2f} s, {ratios[name][j]:.3g} times the weight "
                    f"(the angle of attack at most {a[i]:.1f} deg): a {name} out of range, not a tumble")
        return (f": angle of attack reached {a[i]:.0f} deg at t = {ts[i]:.2f} s with a static margin of "
                f"{sm:.2f} cal (the rocket tumbles; the aerodynamic model is valid to about 10 deg)")
    except Exception:  # the hint must never hide the error itself
        return ""


def _pad_reason(model, p, ts, X, U) -> str:
    """Why a rocket stayed on the pad, from its own forces over the burn: the thrust against the
    weight, and against the drag (a wind or a drag that holds it down)."""
    try:
        Y = np.array(model.y.map(len(ts))(ts[None, :], X.T, U, p)).T
        thrust, drag = Y[:, model.out_index("thrust")], Y[:, model.out_index("drag_force")]
        weight = Y[:, model.out_index("mass")] * float(model.atmosphere.gravity(0.0))
        i = int(np.argmax(thrust))
        if thrust[i] < weight[i]:
            return f"peak thrust {thrust[i]:.0f} N against a weight of {weight[i]:.0f} N"
        return (f"at the peak thrust {thrust[i]:.0f} N (t = {ts[i]:.2f} s) the drag is {drag[i]:.3g} N "
                f"and the weight {weight[i]:.0f} N")
    except Exception:  # the reason must never hide the error itself
        return "thrust below weight and drag"


def _command(model, brake, aileron, t, x):
    u = np.zeros(model.nu)
    if brake is not None:
        if isinstance(brake, (BrakeStep, BrakeSchedule)):
            u[0] = float(brake.angles(np.array([t]))[0])
        else:
            u[0] = float(brake(t, x))
            if not (0.0 <= u[0] <= model.brake_angle_max_rad + 1e-12) or model.cfg.air_brakes is None:
                raise ModelError("brake controller", f"t = {t:.3f} s",
                                 f"commanded {math.degrees(u[0]):.3f} deg outside [0, {math.degrees(model.brake_angle_max_rad):.3f}] deg")
    if aileron is not None:
        u[1] = float(aileron(t, x))
        if abs(u[1]) > model.aileron_max + 1e-12 or model.cfg.ailerons is None:
            raise ModelError("aileron controller", f"t = {t:.3f} s",
                             f"commanded {math.degrees(u[1]):.3f} deg outside +-{math.degrees(model.aileron_max):.3f} deg")
    return u


def rail_axis(model: FlightModel, x0) -> np.ndarray:
    """The rail's unit vector (world) of a flight: the body axis on the pad, from the pad state's
    attitude quaternion; travel along the rail is ``position @ rail_axis``.

    Parameters
    ----------
    model : FlightModel
    x0 : ndarray or casadi.SX/MX
        The pad state (13,) [state units].

    Returns
    -------
    ndarray or casadi.SX/MX
        Unit vector (3,) [-].
    """
    if isinstance(x0, (ca.SX, ca.MX)):
        w, v, cat = x0[6], x0[7:10], lambda c: ca.vertcat(*c)
    else:
        e = np.asarray(x0, dtype=float)[6:10]
        w, v, cat = e[0], e[1:], np.array
    return cat([1 - 2 * (v[1] ** 2 + v[2] ** 2), 2 * (v[0] * v[1] + w * v[2]), 2 * (v[0] * v[2] - w * v[1])])


def rail_exit(st: Stepper, x, t: float, u, p, e_rail) -> tuple[float, float]:
    """Time [s] and speed [m/s] of the rail exit inside the step from ``x`` at ``t``: the
    crossing of the rail's length by the travel along ``e_rail`` (:meth:`Stepper.crossing`).

    Parameters
    ----------
    st : Stepper
        The boost's stepper.
    x : ndarray
        The last state before the exit (13,) [state units].
    t : float
        Its time [s].
    u, p : ndarray
        Input [rad, rad/s] and parameters [SI units of ``model.param_names``].
    e_rail : ndarray
        :func:`rail_axis` of the flight [-].

    Returns
    -------
    tuple
        ``(t_exit [s], v_exit [m/s])``.
    """
    tau, xe = st.crossing(x, t, u, p, lambda xx, dx: (xx[0:3] @ e_rail, dx[0:3] @ e_rail),
                          target=st.model.rail_length)
    return float(t + tau), float(np.linalg.norm(xe[3:6]))


def _rail_exit(model, st, T, X, U, p):
    e_rail = rail_axis(model, np.array(ca.DM(model.x0_fn(p))).ravel())
    travel = X[:, 0:3] @ e_rail
    j = int(np.argmax(travel >= model.rail_length))
    if travel[j] < model.rail_length:
        raise SolverError("the rocket never leaves the rail")
    i = j - 1
    return rail_exit(st, X[i], T[i], U[i], p, e_rail)
