"""Single shooting with forward sensitivities: the model's own RK4 step and its CasADi derivative.

One step maps ``(x, S)`` to ``(x+, S+)`` with ``S = dx/dtheta`` and
``S+ = dx+/dx S + dx+/du dU + dx+/dp dP`` (``ca.jtimes`` of the RK4 step of ``model.f``: forward
AD, no finite differences), where ``dP = dp/dtheta`` and ``dU = du/dtheta`` come from the effects.
The step is compiled once (:func:`apogee_ctl.numerics.compiled.compiled`, cached) and rolled out with
``mapaccum`` on the simulator's own time grid (:class:`apogee_ctl.model.simulate.Stepper`, the
grid of :mod:`apogee_ctl.model.stepgrid`: boost steps cut at the thrust curve's knots ending
exactly at burnout, then ``dt``). The coast is stepped in the simulator's own RK4 coast step
(:func:`coast_steps_max`: its apogee within 1 cm, every mode stable) wherever the brake input and
its derivatives hold over the grid's steps, in grid steps where they change (the input of a
step is held over it, as on the grid); the grid's states and sensitivities between the ends of a
long step are their cubic Hermite interpolation (slopes from ``model.f_coast`` and its
``ca.jtimes``, exact to O(h^4)), so the observations stay on the grid at every sample: on the
shipped rocket within 0.4 mm of altitude of the roll-out stepped at every grid point. The
observations at a step's start come out of the compiled step itself (the plain boost step's, a
stretched burn's and the coast step's: they share the first RK4 stage's forces, so cost a fraction of their own
evaluation); the other grid points' (inside a long step, in the rail's window, the last) are
evaluated alone, from the same expressions.

A rollout depends only on its inputs ``(p, dP, U, dU)`` (the clock offset and the sensor-side
effects act after it), and the sweep asks for the same one many times (a fit's start is the
screening point; a sensor effect's fit rolls out the nominal flight at every iteration; the
held-out fits start where the whole-flight fit ended): the last :data:`CACHED` are kept, keyed
by their inputs' bytes, and returned as they were computed (read-only arrays).
"""
from __future__ import annotations

import hashlib
import os
import time
import weakref
from collections import OrderedDict
from dataclasses import dataclass

import casadi as ca
import numpy as np

from apogee_ctl.numerics.compiled import PerModel, compiled_by_key, model_digest, sources_digest
from apogee_ctl.model.dynamics import BURN_STRETCH_MAX, FlightModel, day_scale
from apogee_ctl.model.simulate import RAIL, Stepper, rail_axis, rk4, step_choice_of, stepper

__all__ = ["NS", "NS_SIZES", "OBS", "Rollout", "SensitivityRollout", "sensitivity_rollout", "coast_steps_max",
           "chunks", "forget_rollouts", "rollouts_computed", "rollout_work"]

NS = 4  #: the most parameters fitted together
NS_SIZES = (1, 2, 4)  #: compiled sensitivity widths (a fit uses the smallest that holds its parameters)
BATCH_SIZES = (8, 4, 2, 1)  #: roll-outs mapped in one call (each carries its parameters' derivatives at every step of a chunk)
BATCH_MAX = BATCH_SIZES[0]
CHUNK = 128  #: steps of one compiled call (a log's roll-out takes as many calls as it needs)
#: steps of one compiled call, longest first (:func:`chunks`: a run takes the longest that it fills,
#: its rest the shortest that holds it); None: every call :data:`CHUNK` steps
CHUNK_SIZES: tuple | None = (1024, 512, 256, 128, 64)
CACHED = 64  #: rollouts kept per compiled rollout (each 0.25-1 MB on a 30 s log, with 1-4 sensitivities; the repeats come within a few fits: on the bench log 16, 32 or 64 kept compute 416, 405 or 394)
#: RK4 substeps of the full model beyond the file's burnout (a stretched burn): the thrust's
#: tail-off then falls inside a step, and at one RK4 step per 0.01 s its impulse would be
#: integrated with an error that jumps as the burn time moves (a rough cost for the fit)
LATE_SUBSTEPS = 8
OBS = ("altitude_agl", "vz", "accel_axial", "pressure", "gyro_x", "gyro_y", "gyro_z", "brake_angle")


@dataclass(frozen=True)
class Rollout:
    """Model observations on the step grid: ``t`` [s since ignition] (K,), ``y`` (K, n_obs) in the
    order of :data:`OBS`, ``dy`` (K, n_obs, NS) their derivatives with respect to theta."""

    t: np.ndarray
    y: np.ndarray
    dy: np.ndarray


class SensitivityRollout:
    """Compiled sensitivity steps of one model at one step size (:func:`sensitivity_rollout` keeps one per model)."""

    def __init__(self, model: FlightModel, dt: float = 0.01, ns: int = NS, long_burn: bool = False):
        self.model, self.dt, self.ns = model, dt, ns
        self.grid = stepper(model, dt)
        # a burn stretched beyond the file's: the full model, in coast steps on the same grid, up to
        # the longest stretch the model allows (the coast model has no thrust)
        tb = model.motor.burn_time_s
        self.n_stretch = int(np.ceil(tb * (BURN_STRETCH_MAX - 1.0) / dt)) + 1
        self.n_late = self.n_stretch if long_burn else 0
        #: what the compiled steps' expressions are made of: found by it, they are not built again
        self._key = sources_digest() + model_digest(model) + repr((float(dt), int(ns))).encode()
        self._step = {c: self._build_step(c) for c in (False, "boost", True)}
        if self.n_late:
            self._step["late"] = self._build_step("late")
        self._obs = self._build_obs()
        self._rates = self._build_rates()
        self.coast_max = coast_steps_max(model, dt)
        p = ca.SX.sym("p", model.np_)
        x0 = model.x0_fn(p)
        self._x0 = ca.Function("x0_sens", [p], [x0, ca.jacobian(x0, p)])
        self._acc = {}
        self._done = OrderedDict()
        self.computed = 0         #: roll-outs computed (not found among the kept ones) [-]
        self.cpu_s = 0.0          #: this process's CPU in the batches of roll-outs [s]
        #: the batches' time on two free cores: each batch's CPU over its roll-outs times the
        #: roll-outs one thread of two computes (a batch alone on one core: all of it) [s]
        self.critical_s = 0.0
        _ALL.add(self)

    def _build_step(self, coast):
        """The compiled step of ``coast`` (False: the boost's split step, "boost": its plain step,
        True: the coast's, "late": a stretched burn's), found by :attr:`_key` when built before."""
        name = f"sens{self.ns}h_" + {False: "boost", "boost": "boost_plain", True: "coast", "late": "late_burn"}[coast]
        name += {True: "_slopes_obs", "boost": "_obs", "late": "_obs"}.get(coast, "")
        return compiled_by_key(name, self._key + name.encode(), lambda: self._step_function(coast, name))

    def _step_function(self, coast, name: str) -> ca.Function:
        m = self.model
        f = m.f if coast in (False, "late") else m.f_coast
        if coast is False:        # the simulator's boost step itself (split where it leaves the rail)
            step = Stepper(m, self.dt, False).step(RAIL)
            x, t, u, p, h = step.mx_in()
            xn = step(x, t, u, p, h)
            S, dU, dP = ca.MX.sym("S", m.nx, self.ns), ca.MX.sym("dU", m.nu, self.ns), ca.MX.sym("dP", m.np_, self.ns)
        elif coast == "boost":    # the simulator's plain boost step (the steps off the rail's window)
            x, t, u, p, h = ca.SX.sym("x", m.nx), ca.SX.sym("t"), ca.SX.sym("u", m.nu), ca.SX.sym("p", m.np_), ca.SX.sym("h")
            xn = Stepper(m, self.dt, False).step(False)(x, t, u, p, h)
            S, dU, dP = ca.SX.sym("S", m.nx, self.ns), ca.SX.sym("dU", m.nu, self.ns), ca.SX.sym("dP", m.np_, self.ns)
        else:
            h = ca.SX.sym("h")    # the grid's step (stepgrid.StepGrid.step)
            x, t, u, p, xn = rk4(f, m.nx, m.nu, m.np_, h)
            S, dU, dP = ca.SX.sym("S", m.nx, self.ns), ca.SX.sym("dU", m.nu, self.ns), ca.SX.sym("dP", m.np_, self.ns)
        Sn = ca.jtimes(xn, ca.vertcat(x, u, p), ca.vertcat(S, dU, dP))
        if coast is True:         # and the slopes at the step's start (its first RK4 stage, shared)
            # and the observations there (they share the first stage's aerodynamics)
            out = ca.cse([xn, Sn, *self._slopes(t, x, S, u, dU, p, dP), *self._observations(t, x, S, u, dU, p, dP)])
            return ca.Function(name, [x, S, t, u, dU, p, dP, h], out)
        if coast in ("boost", "late"):  # and the observations at the step's start (its first stage's forces)
            out = ca.cse([xn, Sn, *self._observations(t, x, S, u, dU, p, dP)])
            return ca.Function(name, [x, S, t, u, dU, p, dP, h], out)
        return ca.Function(name, [x, S, t, u, dU, p, dP, h], [xn, Sn])

    def _slopes(self, t, x, S, u, dU, p, dP) -> tuple:
        """The coast's state derivative and that of its sensitivities, ``S' = df/dx S + df/du dU +
        df/dp dP`` (``ca.jtimes`` of ``model.f_coast``): the slopes of the cubic Hermite
        interpolation between the ends of a long coast step."""
        xd = self.model.f_coast(t, x, u, p)
        return xd, ca.jtimes(xd, ca.vertcat(x, u, p), ca.vertcat(S, dU, dP))

    def _observations(self, t, x, S, u, dU, p, dP) -> tuple:
        """The logged quantities of :data:`OBS` at ``(t, x, u, p)`` from ``model.y`` and the day's
        barometer, and their derivatives ``dobs/dx S + dobs/du dU + dobs/dp dP`` (``ca.jtimes``)."""
        m = self.model
        y = m.y(t, x, u, p)
        h = x[m.index("z")]
        # the barometer reads the day's air (its temperature a model parameter)
        p_static = m.atmosphere.pressure(h * day_scale(m.atmosphere, p[m.param_names.index("air_temp_delta")]))
        obs = ca.vertcat(h, x[m.index("vz")], y[m.out_index("accel_axial")], p_static,
                         x[10], x[11], x[12], u[0])
        return obs, ca.jtimes(obs, ca.vertcat(x, u, p), ca.vertcat(S, dU, dP))

    def _build_obs(self):
        """:meth:`_observations` alone: at the grid points no step starts at (inside a long coast
        step, in the rail's window, in a stretched burn's substeps, the last)."""
        name = f"obs_sens{self.ns}"
        return compiled_by_key(name, self._key + name.encode(), self._obs_function)

    def _obs_function(self) -> ca.Function:
        m = self.model
        t, x, u, p = ca.SX.sym("t"), ca.SX.sym("x", m.nx), ca.SX.sym("u", m.nu), ca.SX.sym("p", m.np_)
        S, dU, dP = ca.SX.sym("S", m.nx, self.ns), ca.SX.sym("dU", m.nu, self.ns), ca.SX.sym("dP", m.np_, self.ns)
        obs, dobs = self._observations(t, x, S, u, dU, p, dP)
        return ca.Function(f"obs_sens{self.ns}", [t, x, S, u, dU, p, dP], [ca.cse(obs), ca.cse(dobs)])

    def _build_rates(self):
        """:meth:`_slopes` alone: at the end of a long coast step whose next step holds another input."""
        name = f"rates_sens{self.ns}"
        return compiled_by_key(name, self._key + name.encode(), self._rates_function)

    def _rates_function(self) -> ca.Function:
        m = self.model
        t, x, u, p = ca.SX.sym("t"), ca.SX.sym("x", m.nx), ca.SX.sym("u", m.nu), ca.SX.sym("p", m.np_)
        S, dU, dP = ca.SX.sym("S", m.nx, self.ns), ca.SX.sym("dU", m.nu, self.ns), ca.SX.sym("dP", m.np_, self.ns)
        xd, Sd = self._slopes(t, x, S, u, dU, p, dP)
        return ca.Function(f"rates_sens{self.ns}", [t, x, S, u, dU, p, dP], [ca.cse(xd), ca.cse(Sd)])

    def coast_plan(self, U, dU, start: int, K: int, single_from: int | None = None) -> tuple:
        """The coast's steps of one roll-out, the same for every theta of a fit: runs of grid steps
        whose input stays the same (``U`` equal to the bit) and does not depend on theta (``dU``
        zero) joined into steps of at most :attr:`coast_max` grid steps, counted from the end of
        the longest stretched burn (:data:`~apogee_ctl.model.dynamics.BURN_STRETCH_MAX`), before
        which every step is one grid step (as a stretched burn's are: at neutral it is the nominal
        flight). From the first grid step whose input depends on theta (a brake lag's tail, which
        ends where its rounding does, at a step that moves with theta) every step is one grid step,
        and so from ``single_from`` when given: the first grid step whose input may change for some
        theta of the fit (a brake command on the fitted clock: where it first changes at the earliest
        offset of the fit's interval), so that the plan is the same for every offset.

        Parameters
        ----------
        U : ndarray
            Inputs held over each grid step (nu, K) [rad, rad/s].
        dU : ndarray
            Their derivatives (K, nu, ns) [input unit per theta unit].
        start, K : int
            The coast's first grid step and the grid's steps [-].
        single_from : int, optional
            Every step from this grid step on is one grid step [-].

        Returns
        -------
        tuple of ndarray
            ``(first, length)``: each step's first grid step and its grid steps [-].
        """
        k = np.arange(start, K)
        if len(k) == 0:
            return k, k
        single = k < self.grid.grid.n_boost + self.n_stretch
        driven = np.any(dU[k].reshape(len(k), -1) != 0, axis=1)
        if driven.any():
            single |= k >= k[np.argmax(driven)]
        if single_from is not None:
            single |= k >= single_from
        new_run = np.ones(len(k), bool)
        new_run[1:] = np.any(U[:, k[1:]] != U[:, k[:-1]], axis=0)
        new_run |= single
        new_run[1:] |= single[:-1]
        aligned = (k - (self.grid.grid.n_boost + self.n_stretch)) % self.coast_max == 0
        first = k[new_run | aligned | single]
        return first, np.diff(np.append(first, K))

    def n_steps(self, t_end: float) -> int:
        """Steps needed to reach ``t_end`` [s since ignition] and one step beyond.

        Parameters
        ----------
        t_end : float
            End time [s since ignition].

        Returns
        -------
        int
            Steps.
        """
        g = self.grid.grid
        if t_end <= g.t_boost:
            return int(np.searchsorted(g.boost, t_end - 1e-12, side="left")) + 1
        return g.n_boost + int(np.ceil((t_end - g.t_boost) / self.dt)) + 1

    def times(self, n_steps: int) -> np.ndarray:
        """Grid times [s]: the start of every step and the end of the last, (n_steps + 1,).

        Parameters
        ----------
        n_steps : int
            Steps rolled out.

        Returns
        -------
        ndarray
            Grid times [s], ``(n_steps + 1,)``.
        """
        return np.asarray(self.grid.time(np.arange(n_steps + 1)), dtype=float)

    def run(self, p, dP, U, dU, single_from: int | None = None) -> Rollout:
        """Roll out from the pad.

        Parameters
        ----------
        p : ndarray
            Model parameters (np,) [SI units of ``model.param_names``].
        dP : ndarray
            Their derivative with respect to theta (np, ns) [parameter unit per theta unit].
        U : ndarray
            Inputs held over each step (nu, K) [rad, rad/s].
        dU : ndarray
            Their derivatives (K, nu, ns) [input unit per theta unit].
        single_from : int, optional
            The coast in grid steps from this grid step on (:meth:`coast_plan`) [-].

        Returns
        -------
        Rollout
            Grid times [s since ignition], observations (:data:`OBS`) and their derivatives with respect to theta.
        """
        return self.run_many([(p, dP, U, dU) + (() if single_from is None else (single_from,))])[0]

    def run_many(self, inputs, threads: int | None = None) -> list:
        """Several roll-outs from the pad in one compiled call per phase: the steps ``map``-ped
        over the roll-outs on ``threads`` threads (default: the cores this process may use), each
        roll-out computed by the same compiled step as alone, so bit for bit the same.

        Parameters
        ----------
        inputs : sequence of tuple
            ``(p, dP, U, dU[, single_from])`` of each roll-out, as :meth:`run` takes them.
        threads : int, optional
            Threads of the mapped calls.

        Returns
        -------
        list of Rollout
            In the order of ``inputs``.
        """
        out, todo = [None] * len(inputs), {}
        for i, args in enumerate(inputs):
            args = [np.ascontiguousarray(a, dtype=float) for a in args]
            h = hashlib.blake2b(repr([a.shape for a in args]).encode(), digest_size=20)
            for a in args:
                h.update(a.tobytes())
            key = h.digest()
            if key in self._done:
                self._done.move_to_end(key)
                out[i] = self._done[key]
            else:
                todo.setdefault(key, (args, []))[1].append(i)
        groups = {}
        for key, (args, where) in todo.items():      # one batch per roll-out length
            groups.setdefault(args[2].shape[1], []).append((key, args, where))
        threads = _threads(threads)
        for K, items in groups.items():
            # batched with those of as many coast steps (a shorter one's are padded to the longest)
            start = min(self.grid.grid.n_boost + self.n_late, K)
            plans = [self.coast_plan(a[2], a[3], start, K, *(int(v.ravel()[0]) for v in a[4:])) for _, a, _ in items]
            order = sorted(range(len(items)), key=lambda i: len(plans[i][0]))
            items, plans = [items[i] for i in order], [plans[i] for i in order]
            c = 0
            while c < len(items):
                # batches of 8, 4, 2 or 1 roll-outs: a mapped function is built once per size
                size = next(b for b in BATCH_SIZES if b <= len(items) - c)
                chunk = items[c:c + size]
                c0 = time.process_time()
                runs = self._run([a[:4] for _, a, _ in chunk], threads, plans[c:c + size])
                cpu = time.process_time() - c0
                self.computed += size
                self.cpu_s += cpu
                self.critical_s += cpu * -(-size // min(threads, 2)) / size
                c += size
                for (key, _, where), ro in zip(chunk, runs):
                    for a in (ro.t, ro.y, ro.dy):
                        a.setflags(write=False)
                    self._done[key] = ro
                    for i in where:
                        out[i] = ro
        while len(self._done) > max(CACHED, len(inputs)):
            self._done.popitem(last=False)
        return out

    def _mapped(self, what, N: int, threads: int, n: int):
        """The compiled step ``what`` accumulated over ``n`` steps (or the observations mapped over
        ``n`` grid points), mapped over ``N`` roll-outs: built once per model, whatever the log's
        length (``n`` is one of :func:`chunks`' lengths, or the whole boost, whose length is the model's)."""
        key = (what, N, threads if N > 1 else 1, n)
        if key not in self._acc:
            if what in ("obs", "rates"):
                # the parameters and their derivatives are the same at every grid point
                fn = {"obs": self._obs, "rates": self._rates}[what].map(f"{what}_map", "serial", n, [5, 6], [])
            else:
                fn = self._step[what].mapaccum("acc", n, 2)
            if N > 1:
                fn = fn.map(N, "thread", threads) if threads > 1 else fn.map(N)
            self._acc[key] = _Buffered(fn)
        return self._acc[key]

    def _run(self, batch, threads: int, plans=None) -> list:
        m, g, NS = self.model, self.grid, self.ns
        N, K = len(batch), batch[0][2].shape[1]
        nb = min(g.n_boost, K)
        P = np.column_stack([a[0] for a in batch])
        dPs = [a[1] for a in batch]
        X0, S0 = [], []
        for p, dP in zip(P.T, dPs):
            x0, jx0 = self._x0(p)
            X0.append(np.array(x0).ravel())
            S0.append(np.array(jx0) @ dP)
        x, S = np.column_stack(X0), np.hstack(S0)
        nl = min(nb + self.n_late, K)
        late = [("late", nb, nl, nb + self.n_late)] if nl > nb else []
        # the grid's states and observations (nx or n_obs, N, grid[, NS]); which observations are known
        Xg, Sg = np.empty((m.nx, N, K + 1)), np.empty((m.nx, N, K + 1, NS))
        Yg, dYg = np.empty((len(OBS), N, K + 1)), np.empty((len(OBS), N, K + 1, NS))
        have = np.zeros((N, K + 1), bool)
        Xb, Sb, x, S = self._steps(batch, self._boost_runs(nb) + late, x, S, P, dPs, threads, Yg, dYg, have)
        bad = self._off_the_window(X0, Xb, nb)
        if bad.any():             # left the rail outside the rail's window: the split step all through the boost
            sub = np.nonzero(bad)[0]
            Xr, Sr, xr, Sr_ = self._steps([batch[i] for i in sub], [(False, 0, nb, g.n_boost)] + late,
                                          np.stack(X0, 1)[:, sub], np.hstack([S0[i] for i in sub]),
                                          P[:, sub], [dPs[i] for i in sub], threads)
            Xb[:, sub], Sb[:, sub], x[:, sub] = Xr, Sr, xr
            have[sub] = False     # (observed on the plain step's states)
            S = S.reshape(m.nx, N, NS)
            S[:, sub] = Sr_.reshape(m.nx, len(sub), NS)
            S = S.reshape(m.nx, N * NS)
        Xg[:, :, 0], Sg[:, :, 0] = np.stack(X0, 1), np.stack(S0, 1)
        Xg[:, :, 1:nl + 1], Sg[:, :, 1:nl + 1] = Xb, Sb
        if K > nl:
            if plans is None:
                plans = [self.coast_plan(U, dU, nl, K) for _, _, U, dU in batch]
            self._coast(batch, plans, x, S, P, dPs, threads, Xg, Sg, Yg, dYg, have)
        t = self.times(K)
        if not FUSED_OBS:
            have[:] = False
        self._observe_rest(batch, t, Xg, Sg, P, np.hstack(dPs), threads, Yg, dYg, have)
        return [Rollout(t, np.ascontiguousarray(Yg[:, i].T), np.ascontiguousarray(dYg[:, i].transpose(1, 0, 2)))
                for i in range(N)]

    def _observe_rest(self, batch, t, Xg, Sg, P, dP_all, threads: int, Yg, dYg, have) -> None:
        """The observations at the grid points where no step's own came (``have`` false), by the
        observations alone (:meth:`_build_obs`) on the grid's states, into ``Yg``, ``dYg``."""
        m, NS, N, K = self.model, self.ns, len(batch), len(t) - 1
        miss = [np.flatnonzero(~h) for h in have]
        n = max(len(q) for q in miss)
        if n == 0:
            return
        calls = chunks(n)
        n_pad = calls[-1][0] + calls[-1][1]
        # each roll-out's points padded to whole chunks (the padding's observations are thrown away)
        sel = np.stack([q[np.minimum(np.arange(n_pad), len(q) - 1)] if len(q) else np.zeros(n_pad, int) for q in miss])
        kk = np.minimum(sel, K - 1)                     # the last grid point holds the last step's input
        Xq = np.stack([Xg[:, r, sel[r]] for r in range(N)], 1)
        Sq = np.stack([Sg[:, r, sel[r]] for r in range(N)], 1)
        Uq = np.stack([U[:, k] for (_, _, U, _), k in zip(batch, kk)], 1)
        dUq = np.stack([dU[k].transpose(1, 0, 2) for (_, _, _, dU), k in zip(batch, kk)], 1)
        tq = t[sel]
        for c, ch in calls:
            obs = self._mapped("obs", N, threads, ch)
            w = slice(c, c + ch)
            y, dy = obs(tq[:, w].reshape(1, -1), Xq[:, :, w].reshape(m.nx, N * ch),
                        Sq[:, :, w].reshape(m.nx, N * ch * NS), Uq[:, :, w].reshape(m.nu, N * ch),
                        dUq[:, :, w].reshape(m.nu, N * ch * NS), P, dP_all)
            y, dy = y.reshape(len(OBS), N, ch), dy.reshape(len(OBS), N, ch, NS)
            for r, q in enumerate(miss):
                pts = q[c:c + ch]
                Yg[:, r, pts], dYg[:, r, pts] = y[:, r, :len(pts)], dy[:, r, :len(pts)]

    def _boost_runs(self, nb: int) -> list:
        """The boost's runs of one step function, as the simulator flies them (:meth:`Stepper.runs`):
        the step split where it leaves the rail in the rail's window, the plain step elsewhere;
        ``[(kind, first, end, its end in a full log), ...]``."""
        g = self.grid.grid
        k0, k1 = g.rail_steps
        cuts = [(0, min(k0, nb), "boost", k0), (min(k0, nb), min(k1, nb), False, min(k1, g.n_boost)),
                (min(k1, nb), nb, "boost", g.n_boost)]
        return [(kind, a, b, end) for a, b, kind, end in cuts if a < b]

    def _off_the_window(self, X0, Xb, nb: int) -> np.ndarray:
        """Which roll-outs of a batch left the rail outside the rail's window (on it no longer at
        the window's start, or still on it at its end): their boost is stepped again with the split step."""
        k0, k1 = self.grid.grid.rail_steps
        rail = self.model.rail_length
        bad = np.zeros(len(X0), bool)
        for r, x0 in enumerate(X0):
            e = rail_axis(self.model, x0)
            X = np.column_stack([x0, Xb[:, r, :nb]])
            if k0 > 0:
                bad[r] |= not X[0:3, min(k0, nb)] @ e < rail
            if k1 <= nb:
                bad[r] |= not X[0:3, k1] @ e >= rail
        return bad

    def _steps(self, batch, phases, x, S, P, dPs, threads: int, Yg=None, dYg=None, have=None) -> tuple:
        """The grid steps of ``phases`` (``[(kind, first, end, its end in a full log), ...]``) from
        ``(x, S)``: the states at each step's end ``(nx, N, steps)``, their sensitivities
        ``(nx, N, steps, NS)`` and the last ``(x, S)``; the observations the plain boost step
        and a stretched burn's step make at their start written into ``Yg``, ``dYg`` (``(n_obs, N, grid[, NS])``) and marked in
        ``have`` ``(N, grid)`` when given."""
        m, g, NS, N = self.model, self.grid, self.ns, len(batch)
        Xs, Ss = [], []
        for coast, a, b, end in phases:
            sub = LATE_SUBSTEPS if coast == "late" else 1
            n = (b - a) * sub
            # a run in one call when the log holds it all, else in chunks
            calls = [(0, n)] if b == end else chunks(n)
            # the phase's inputs padded to whole chunks (the steps beyond the phase are thrown away)
            j = np.minimum(np.arange(calls[-1][0] + calls[-1][1]), n - 1)
            k = a + j // sub
            tt = (g.time(k) + (j % sub) * (self.dt / sub))[None, :]
            hh = (g.h(k) / sub)[None, :]                                           # the grid's step [s]
            Uc = np.stack([U[:, k] for _, _, U, _ in batch], 1)                     # (nu, N, steps)
            dUc = np.stack([dU[k].transpose(1, 0, 2) for _, _, _, dU in batch], 1)  # (nu, N, steps, NS)
            for c, ch in calls:
                fn = self._mapped(coast, N, threads, ch)
                P_at, dP_at = self._constant_inputs(P, dPs, ch)
                w = slice(c, c + ch)
                X, SS, *obs = fn(x, S, tt[:, w], Uc[:, :, w].reshape(m.nu, N * ch),
                                 dUc[:, :, w].reshape(m.nu, N * ch * NS), P_at, dP_at, hh[:, w])
                real = min(ch, n - c)
                if obs and Yg is not None:        # at each step's start on the grid (a substep's first)
                    on = np.flatnonzero(np.arange(c, c + real) % sub == 0)
                    pts = a + (c + on) // sub
                    Yg[:, :, pts] = obs[0].reshape(len(OBS), N, ch)[:, :, on]
                    dYg[:, :, pts] = obs[1].reshape(len(OBS), N, ch, NS)[:, :, on, :]
                    have[:, pts] = True
                X = X.reshape(m.nx, N, ch)[:, :, :real]
                SS = SS.reshape(m.nx, N, ch, NS)[:, :, :real, :]
                x, S = X[:, :, -1], SS[:, :, -1, :].reshape(m.nx, N * NS)
                # the grid's states: the end of each step (of its last substep)
                if sub == 1:
                    Xs.append(X)
                    Ss.append(SS)
                else:
                    last = (np.arange(c, c + real) % sub) == sub - 1
                    Xs.append(X[:, :, last])
                    Ss.append(SS[:, :, last, :])
        return np.concatenate(Xs, axis=2), np.concatenate(Ss, axis=2), x, S

    def _constant_inputs(self, P, dPs, n: int) -> tuple:
        """The parameters and their derivatives of a batch as a mapped accumulation of ``n`` steps takes them."""
        return np.repeat(P, n, axis=1), np.hstack([np.tile(dP, (1, n)) for dP in dPs])

    def _coast(self, batch, plans, x, S, P, dPs, threads: int, Xg, Sg, Yg, dYg, have) -> None:
        """The coast of a batch on each roll-out's :meth:`coast_plan`, from ``(x, S)`` at its first
        grid point; the grid's states ``Xg``, ``Sg`` filled in place: the steps' ends as computed,
        the grid points inside a long step by the cubic Hermite interpolation of the state and its
        sensitivities between its ends (slopes: each step's first RK4 stage, :meth:`_slopes`; error O(h^4));
        the observations at each step's start into ``Yg``, ``dYg``, marked in ``have``."""
        m, g, NS, N = self.model, self.grid, self.ns, len(batch)
        n = max(len(first) for first, _ in plans)
        calls = chunks(n)
        n_pad = calls[-1][0] + calls[-1][1]
        # each roll-out's steps padded to whole chunks by steps of zero length (thrown away)
        pad = [np.minimum(np.arange(n_pad), len(first) - 1) for first, _ in plans]
        first = np.stack([f[i] for (f, _), i in zip(plans, pad)])                   # (N, steps)
        length = np.stack([L[i] for (_, L), i in zip(plans, pad)])
        tt = g.time(first)
        hh = np.where(length == 1, g.h(first), g.time(first + length) - tt)
        for r, (f, _) in enumerate(plans):
            hh[r, len(f):] = 0.0
        Uc = np.stack([U[:, k] for (_, _, U, _), k in zip(batch, first)], 1)                       # (nu, N, steps)
        dUc = np.stack([dU[k].transpose(1, 0, 2) for (_, _, _, dU), k in zip(batch, first)], 1)    # (nu, N, steps, NS)
        Xn, Sn = np.empty((m.nx, N, n_pad)), np.empty((m.nx, N, n_pad, NS))
        F, SD = np.empty((m.nx, N, n_pad)), np.empty((m.nx, N, n_pad, NS))          # the slopes at each step's start
        Yn, dYn = np.empty((len(OBS), N, n_pad)), np.empty((len(OBS), N, n_pad, NS))  # the observations there
        for c, ch in calls:
            fn = self._mapped(True, N, threads, ch)
            P_at, dP_at = self._constant_inputs(P, dPs, ch)
            w = slice(c, c + ch)
            X, SS, a, b, yo, dyo = fn(x, S, tt[:, w].reshape(1, -1), Uc[:, :, w].reshape(m.nu, N * ch),
                                      dUc[:, :, w].reshape(m.nu, N * ch * NS), P_at, dP_at, hh[:, w].reshape(1, -1))
            Xn[:, :, w], Sn[:, :, w] = X.reshape(m.nx, N, ch), SS.reshape(m.nx, N, ch, NS)
            F[:, :, w], SD[:, :, w] = a.reshape(m.nx, N, ch), b.reshape(m.nx, N, ch, NS)
            Yn[:, :, w], dYn[:, :, w] = yo.reshape(len(OBS), N, ch), dyo.reshape(len(OBS), N, ch, NS)
            x, S = Xn[:, :, c + ch - 1], Sn[:, :, c + ch - 1, :].reshape(m.nx, N * NS)
        longs, alone = [], []
        for r, ((f, L), (_, _, U, dU)) in enumerate(zip(plans, batch)):
            Xg[:, r, f + L], Sg[:, r, f + L] = Xn[:, r, :len(f)], Sn[:, r, :len(f)]
            Yg[:, r, f], dYg[:, r, f] = Yn[:, r, :len(f)], dYn[:, r, :len(f)]
            have[r, f] = True
            q = np.nonzero(L > 1)[0]
            # the slope at a long step's end is the next step's at its start when that holds the same input
            nxt = np.minimum(q + 1, len(f) - 1)
            same = (q + 1 < len(f)) & np.all(U[:, f[q]] == U[:, f[nxt]], axis=0) & np.all(
                (dU[f[q]] == dU[f[nxt]]).reshape(len(q), m.nu * NS), axis=1)
            longs.append((q, same))
            alone.append(q[~same])
        n_alone = max(len(q) for q in alone)
        if not any(len(q) for q, _ in longs):
            return
        if n_alone:
            rc, nr = RATES_CHUNK, -(-n_alone // RATES_CHUNK) * RATES_CHUNK
            sel = [q[np.minimum(np.arange(nr), len(q) - 1)] if len(q) else np.zeros(nr, int) for q in alone]
            gp = np.stack([f[q] + L[q] for (f, L), q in zip(plans, sel)])               # (N, points): the ends' grid points
            kq = np.stack([f[q] for (f, _), q in zip(plans, sel)])                       # their step's grid step
            Xq = np.stack([Xg[:, r, gp[r]] for r in range(N)], 1)
            Sq = np.stack([Sg[:, r, gp[r]] for r in range(N)], 1)
            Uq = np.stack([U[:, k] for (_, _, U, _), k in zip(batch, kq)], 1)
            dUq = np.stack([dU[k].transpose(1, 0, 2) for (_, _, _, dU), k in zip(batch, kq)], 1)
            tq = g.time(gp)
            rates = self._mapped("rates", N, threads, rc)
            Fe, SDe = np.empty((m.nx, N, nr)), np.empty((m.nx, N, nr, NS))
            dP_all = np.hstack(dPs)
            for c in range(0, nr, rc):
                w = slice(c, c + rc)
                a, b = rates(tq[:, w].reshape(1, -1), Xq[:, :, w].reshape(m.nx, N * rc),
                             Sq[:, :, w].reshape(m.nx, N * rc * NS), Uq[:, :, w].reshape(m.nu, N * rc),
                             dUq[:, :, w].reshape(m.nu, N * rc * NS), P, dP_all)
                Fe[:, :, w], SDe[:, :, w] = a.reshape(m.nx, N, rc), b.reshape(m.nx, N, rc, NS)
        for r, ((f, L), (q, same)) in enumerate(zip(plans, longs)):
            if not len(q):
                continue
            # slopes at both ends of each long step
            f0, s0 = F[:, r, q], SD[:, r, q]
            f1, s1 = F[:, r, np.minimum(q + 1, n_pad - 1)], SD[:, r, np.minimum(q + 1, n_pad - 1)]
            if not same.all():
                f1[:, ~same], s1[:, ~same] = Fe[:, r, :np.count_nonzero(~same)], SDe[:, r, :np.count_nonzero(~same)]
            x0, S0 = Xg[:, r, f[q]], Sg[:, r, f[q]]
            x1, S1 = Xg[:, r, f[q] + L[q]], Sg[:, r, f[q] + L[q]]
            inner = L[q] - 1
            at = np.repeat(np.arange(len(q)), inner)                                   # the long step of each inner point
            k = f[q][at] + 1 + np.arange(len(at)) - np.repeat(np.cumsum(inner) - inner, inner)
            t0, t1 = g.time(f[q]), g.time(f[q] + L[q])
            h = (t1 - t0)[at]
            s = (g.time(k) - t0[at]) / h
            w00, w10, w01, w11 = (1 + 2 * s) * (1 - s) ** 2, s * (1 - s) ** 2 * h, s * s * (3 - 2 * s), s * s * (s - 1) * h
            Xg[:, r, k] = w00 * x0[:, at] + w10 * f0[:, at] + w01 * x1[:, at] + w11 * f1[:, at]
            Sg[:, r, k] = (w00[:, None] * S0[:, at] + w10[:, None] * s0[:, at]
                           + w01[:, None] * S1[:, at] + w11[:, None] * s1[:, at])


RATES_CHUNK = 16  #: long coast steps' ends of one compiled call of the slopes alone


def chunks(n: int) -> list:
    """The compiled calls of a run of ``n`` steps (or grid points): ``[(first, length), ...]``
    covering ``0 .. n`` in calls of :data:`CHUNK_SIZES` (the longest the rest fills, the last
    the shortest that holds what is left, its steps beyond ``n`` thrown away by the caller), or
    of :data:`CHUNK` steps each when that is None. The arithmetic of each step is the same
    whatever the calls: only the Python and the calls' own overhead change with them.

    Parameters
    ----------
    n : int
        Steps [-].

    Returns
    -------
    list of tuple
        Each call's first step and its steps [-]; their lengths sum to ``n`` or beyond.
    """
    sizes = (CHUNK,) if CHUNK_SIZES is None else CHUNK_SIZES
    out, c = [], 0
    while c < n:
        size = next((s for s in sizes if s <= n - c), sizes[-1])
        out.append((c, size))
        c += size
    return out
#: the observations at a step's start from the step itself (they share its first stage's forces);
#: False: every grid point's by the observations alone (the same expressions, evaluated apart)
FUSED_OBS = True


COAST_STEP_S: float | None = None  #: longest coast step [s] (None: the rocket's own RK4 coast step, :func:`coast_steps_max`)


def coast_steps_max(model: FlightModel, dt: float) -> int:
    """Grid steps of the longest coast step: :data:`COAST_STEP_S`, else the RK4 step the simulator
    flies the rocket's coast with (its chosen coast step over its substeps,
    :func:`~apogee_ctl.model.simulate.step_choice_of`: the apogee within 1 cm and every mode stable
    at burnout, the roll rate's the fastest), in whole grid steps of ``dt``.

    Parameters
    ----------
    model : FlightModel
        The rocket.
    dt : float
        The grid's coast step [s].

    Returns
    -------
    int
        Grid steps [-], at least 1.
    """
    if COAST_STEP_S is None:
        c = step_choice_of(model)
        h = c.dt_coast_s / c.coast_substeps
    else:
        h = COAST_STEP_S
    return max(1, int(np.floor(h / dt + 1e-9)))


THREADS: int | None = None  #: threads of the mapped roll-outs when a call does not say (None: the cores this process may use)


def _threads(threads: int | None) -> int:
    """Threads of a mapped call: as asked, else :data:`THREADS`, else the cores this process may use."""
    threads = THREADS if threads is None else threads
    if threads is not None:
        return max(1, int(threads))
    return max(1, len(os.sched_getaffinity(0)) if hasattr(os, "sched_getaffinity") else os.cpu_count() or 1)


class _Buffered:
    """A CasADi function called on numpy arrays through its buffer interface: the inputs and
    outputs are read and written in place (column-major), without the conversions to and from
    ``DM`` that cost a fifth of a rollout. An input with fewer columns than the function takes
    is repeated, as a ``DM`` call would (a mapped function's constant parameters)."""

    def __init__(self, fn: ca.Function):
        self.fn = fn
        self.buf, self.eval = fn.buffer()
        self.calls = 0            #: calls so far [-]
        self.shape_in = [(fn.size1_in(i), fn.size2_in(i)) for i in range(fn.n_in())]
        self.shape_out = [(fn.size1_out(i), fn.size2_out(i)) for i in range(fn.n_out())]

    def __call__(self, *args):
        cols = []
        for i, (a, (r, c)) in enumerate(zip(args, self.shape_in)):
            a = np.asarray(a, dtype=float).reshape(r, -1)
            if a.shape[1] != c:
                a = np.tile(a, (1, c // a.shape[1]))
            a = np.ascontiguousarray(a.T)        # column-major data of a
            cols.append(a)
            self.buf.set_arg(i, memoryview(a))
        outs = [np.empty((c, r)) for r, c in self.shape_out]
        for i, o in enumerate(outs):
            self.buf.set_res(i, memoryview(o))
        self.eval()
        self.calls += 1
        return [o.T for o in outs]


_ROLLOUTS = PerModel("identify.sensitivity_rollout")
_ALL: weakref.WeakSet = weakref.WeakSet()   #: every compiled rollout alive (their kept roll-outs)


def rollouts_computed(model: FlightModel) -> int:
    """Roll-outs computed so far by every compiled rollout of ``model`` (a sweep's count is the
    difference before and after it: the work of a sweep, whatever the machine's load).

    Parameters
    ----------
    model : FlightModel
        The rocket.

    Returns
    -------
    int
        Roll-outs [-].
    """
    return rollout_work(model)["rollouts"]


def rollout_work(model: FlightModel) -> dict:
    """The work of every compiled rollout of ``model`` so far (a sweep's is the difference before
    and after it): ``rollouts`` [-], ``compiled_calls`` [-] (calls of the mapped compiled steps and
    observations), ``cpu_s`` [s] (this process's CPU in the batches of roll-outs, their Python
    included) and ``critical_s`` [s] (the batches on two free cores: a batch of one roll-out on
    one core, a batch of N on two, N/2 roll-out times each).

    Parameters
    ----------
    model : FlightModel
        The rocket.

    Returns
    -------
    dict
        The four figures.
    """
    ros = [ro for ro in list(_ALL) if ro.model is model]
    return {"rollouts": sum(ro.computed for ro in ros),
            "compiled_calls": sum(fn.calls for ro in ros for fn in ro._acc.values()),
            "cpu_s": sum(ro.cpu_s for ro in ros), "critical_s": sum(ro.critical_s for ro in ros)}


def forget_rollouts(model: FlightModel) -> None:
    """Drop the roll-outs kept by every compiled rollout of ``model`` (a benchmark's sweep then
    computes its own, none left from the sweep before it).

    Parameters
    ----------
    model : FlightModel
        The rocket.
    """
    for ro in list(_ALL):
        if ro.model is model:
            ro._done.clear()


def sensitivity_rollout(model: FlightModel, dt: float = 0.01, k: int = NS, long_burn: bool = False) -> SensitivityRollout:
    """The cached :class:`SensitivityRollout` of ``model`` wide enough for ``k`` parameters
    (with ``long_burn``, the full model beyond burnout, for a burn stretched in time).

    Parameters
    ----------
    model : FlightModel
        The rocket.
    dt : float
        RK4 step [s].
    k : int
        Parameters the sensitivities must hold.
    long_burn : bool
        The thrust may last beyond the file's burn time (``burn_time_scale`` fitted).

    Returns
    -------
    SensitivityRollout
        The cached rollout.
    """
    ns = next(n for n in NS_SIZES if n >= max(k, 1))
    key = (dt, ns, "long burn") if long_burn else (dt, ns)
    return _ROLLOUTS.get(model, key, lambda: SensitivityRollout(model, dt, ns, long_burn))
