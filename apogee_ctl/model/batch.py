"""Many open-loop flights in one compiled call: N parameter vectors flown pad to apogee together.

:func:`fly_batch` flies the flights :func:`~apogee_ctl.model.simulate.simulate` flies one by one
(the same compiled RK4 steps of the same :class:`~apogee_ctl.model.simulate.Stepper`, the same
time grid, the apogee located by the same Newton on a partial step), with the brakes shut during
the boost and held at a given angle per flight after burnout. The steps of all flights are
evaluated by a CasADi ``fold`` (a chunk of steps, returning only its last state) ``map``-ped over
the flights with ``"thread"`` parallelism: one call per chunk for the whole batch, on every core.
A flight's state freezes once it has passed apogee, keeping the state before the crossing.

The boost, on the grid every flight shares (:mod:`apogee_ctl.model.stepgrid`), is one function
of its steps in a row; the coast a fold of equal steps. The apogees equal ``simulate(model, p,
brake=lambda t, x: angle after burnout, dt=dt, dt_coast=h, control_rate_hz=1 / h)`` bit for bit
(tests/test_batch.py), whatever the number of threads.

:func:`brake_envelope` is the design search's question: the apogees with the brakes shut and
fully open after burnout, for each of N dispersed flights.
"""
from __future__ import annotations

import os
from dataclasses import dataclass

import casadi as ca
import numpy as np

from apogee_ctl.numerics.compiled import PerModel
from .dynamics import CEILING_AGL_M, FlightModel
from .simulate import AUTO, RAIL, Stepper, boost_span, open_loop_steps, coast_substeps_many, rail_axis, rail_exit, stepper
from .accept import flight_model
from .plausibility import RATE_DIVERGED_RAD_S, SPEED_DIVERGED_MPS

__all__ = ["BATCH_CHUNK", "STATUS", "BatchFlights", "fly_batch", "brake_envelope"]

BATCH_CHUNK = 64   #: coast steps per compiled call of the whole batch [-]

#: per-flight status codes of :class:`BatchFlights`
STATUS = {0: "ok", 2: "the state became non-finite", 3: "the flight leaves the model's atmosphere",
          4: "no apogee within t_max", 5: "the rocket never leaves the rail",
          6: "the flight diverged numerically (a speed or body rate no rocket reaches)"}


@dataclass(frozen=True)
class BatchFlights:
    """A batch of open-loop flights, in the order of their parameter vectors.

    Attributes
    ----------
    apogee_agl_m : ndarray
        Apogee of each flight [m above the pad]; NaN where ``status`` is not 0 (also below).
    t_apogee_s : ndarray
        Time of apogee [s since ignition].
    apogee_east_m, apogee_north_m : ndarray
        Position of the apogee [m east, m north of the pad].
    v_rail_exit_mps : ndarray
        Speed at the rail's end [m/s].
    v_max_mps : ndarray
        Largest speed of the flight's samples [m/s] (the simulator's samples: its step grid and
        the apogee).
    status : ndarray
        0 for a flight that reached apogee, else a key of :data:`STATUS`.
    steps : int
        RK4 steps of the longest flight [-] (boost and coast).
    threads : int
        Threads the compiled calls ran on [-].
    apogee_velocity : ndarray
        ``(n, 3)`` velocity at apogee, east, north, up [m/s] (where a descent starts).
    """

    apogee_agl_m: np.ndarray
    t_apogee_s: np.ndarray
    apogee_east_m: np.ndarray
    apogee_north_m: np.ndarray
    v_rail_exit_mps: np.ndarray
    v_max_mps: np.ndarray
    status: np.ndarray
    steps: int
    threads: int
    apogee_velocity: np.ndarray | None = None


_FOLDS = PerModel("batch.folds")


#: layout of a flight's accumulator: name -> size (``nx`` for a state)
def _layout(m) -> dict:
    return {"x_before": m.nx, "x": m.nx, "k": 1, "done": 1, "v_max": 1, "x_rail": m.nx, "k_rail": 1, "railed": 1,
            "e_rail": 3, "u": m.nu, "p": m.np_}


def _slices(m) -> dict:
    out, i = {}, 0
    for name, n in _layout(m).items():
        out[name] = slice(i, i + n)
        i += n
    return out


def _freeze_step(st: Stepper, coast: bool) -> ca.Function:
    """``(acc, t [s], h [s]) -> acc`` (:func:`_layout`): one step of the compiled RK4 from ``x`` at step ``k``
    unless ``done``; ``done`` = 1 (and ``x_before`` the state at step ``k``) once the step has
    crossed apogee (``v_z <= 0`` above 0.5 m, as the simulator tests it), 2 when the state became
    non-finite, 3 above the model's ceiling, 6 at a speed or body rate no rocket reaches
    (:mod:`~apogee_ctl.model.plausibility`). Along the way: the largest speed of the grid's
    states, and the last state before the rail's end (``x_rail`` at step ``k_rail``, travel along
    ``e_rail``). The input ``u`` and the parameters ``p`` ride along (a fold maps only its
    accumulator)."""
    m = st.model
    sl = _slices(m)
    iz, ivz = m.index("z"), m.index("vz")
    acc = ca.MX.sym("acc", sum(_layout(m).values()))
    x, k, done, u, p = acc[sl["x"]], acc[sl["k"]], acc[sl["done"]], acc[sl["u"]], acc[sl["p"]]
    t, h = ca.MX.sym("t"), ca.MX.sym("h")
    xn = st.step(coast)(x, t, u, p, h)
    finite = ca.sum1(xn - xn) == 0          # NaN or inf anywhere makes the sum NaN
    down = ca.logic_and(xn[ivz] <= 0, xn[iz] > 0.5)
    speed = ca.sqrt(xn[3] * xn[3] + xn[4] * xn[4] + xn[5] * xn[5])
    # a tumble's state grows without turning non-finite: diverged, never an apogee
    diverged = ca.logic_or(speed > SPEED_DIVERGED_MPS, ca.mmax(ca.fabs(xn[10:13])) > RATE_DIVERGED_RAD_S)
    verdict = ca.if_else(ca.logic_not(finite), 2, ca.if_else(diverged, 6, ca.if_else(
        down, 1, ca.if_else(xn[iz] > CEILING_AGL_M, 3, 0))))
    kept = verdict == 0                      # xn is a state of the flight's grid
    leaves = ca.logic_and(ca.logic_and(kept, acc[sl["railed"]] == 0),
                          ca.dot(xn[0:3], acc[sl["e_rail"]]) >= m.rail_length)
    moved = ca.vertcat(x, ca.if_else(finite, xn, x), ca.if_else(kept, k + 1, k), verdict,
                       ca.if_else(kept, ca.fmax(acc[sl["v_max"]], speed), acc[sl["v_max"]]),
                       ca.if_else(leaves, x, acc[sl["x_rail"]]), ca.if_else(leaves, k, acc[sl["k_rail"]]),
                       ca.if_else(leaves, 1, acc[sl["railed"]]), acc[sl["e_rail"]], u, p)
    out = ca.if_else(done > 0, acc, moved)
    return ca.Function({True: "batch_step_coast", False: "batch_step_boost", RAIL: "batch_step_rail"}[coast],
                       [acc, t, h], [out])


def _coast_step(st: Stepper) -> ca.Function:
    """``acc -> acc``: one coast step at the simulator's clock (:meth:`~apogee_ctl.model.stepgrid.StepGrid.time`:
    ``t_boost + (k - n_boost) h_coast``)."""
    m = st.model
    acc = ca.MX.sym("acc", sum(_layout(m).values()))
    k = acc[_slices(m)["k"]]
    g = st.grid
    return ca.Function("batch_coast", [acc], [_freeze_step(st, True)(acc, g.t_boost + (k - g.n_boost) * g.h_coast, g.h_coast)])


def _boost_run(st: Stepper) -> ca.Function:
    """``acc -> acc``: the whole boost, step ``k`` at the grid's ``t_k`` and ``h_k`` (constants of
    the function: every flight of the batch shares the grid)."""
    m = st.model
    acc = ca.MX.sym("acc", sum(_layout(m).values()))
    steps, a = {kind: _freeze_step(st, kind) for kind in (False, RAIL)}, acc
    for k, (t, h) in enumerate(zip(st.grid.boost[:-1], st.grid.boost_steps)):
        a = steps[st.kind(k)](a, float(t), float(h))
    return ca.Function("batch_boost", [acc], [a])


def _mapped(st: Stepper, coast: bool, steps: int, n: int, threads: int) -> ca.Function:
    """The boost (``coast`` False) or ``steps`` coast steps folded, mapped over ``n`` flights on
    ``threads`` threads."""
    key = ("map", st.dt, st.h_coast, st.coast_substeps, st.boost_s, coast, steps, n, threads)

    def build():
        fold = _coast_step(st).fold(steps) if coast else _boost_run(st)
        return fold.map(n, "thread", threads) if threads > 1 else fold.map(n)
    return _FOLDS.get(st.model, key, build)


def _threads(threads: int | None) -> int:
    if threads is not None:
        return max(1, int(threads))
    try:
        return max(1, len(os.sched_getaffinity(0)))
    except AttributeError:
        return max(1, os.cpu_count() or 1)


def fly_batch(model: FlightModel, P, brake_rad=0.0, dt: float | None = None, dt_coast=AUTO, t_max: float = 300.0,
              threads: int | None = None) -> BatchFlights:
    """Fly N parameter vectors from the pad to apogee, the brakes held at ``brake_rad`` after burnout.

    Parameters
    ----------
    model : FlightModel
        The rocket (a shipped name, a path or a model).
    P : array_like
        Parameter vectors, one row per flight (N x ``len(model.param_names)``) [SI units of
        ``model.param_names``]; one vector flies one flight.
    brake_rad : float or array_like
        Brake angle after burnout [rad], one for all flights or one per flight (shut in the boost).
    dt : float, optional
        Longest boost step [s] (as :func:`~apogee_ctl.model.simulate.simulate`).
    dt_coast : float or "auto"
        Coast step [s]; ``"auto"``: with ``dt`` the steps the rocket's error estimate chooses
        (:func:`~apogee_ctl.model.simulate.open_loop_steps`).
    t_max : float
        A flight without apogee by then gets status 4 [s].
    threads : int, optional
        Threads of the compiled calls; default the cores this process may use.

    Returns
    -------
    BatchFlights
        Apogees, times and statuses, in the order of ``P``.
    """
    model = flight_model(model)
    P = np.atleast_2d(np.asarray(P, dtype=float))
    if P.shape[1] != model.np_:
        raise ValueError(f"expected {model.np_} parameters per flight, got {P.shape[1]}")
    n = P.shape[0]
    dt, dt_coast = open_loop_steps(model, dt, dt_coast)
    brakes = np.broadcast_to(np.asarray(brake_rad, dtype=float), (n,)).copy()
    threads = _threads(threads)
    out = {k: np.full(n, np.nan) for k in _OUTPUTS}
    out["apogee_velocity"] = np.full((n, 3), np.nan)
    status = np.zeros(n, dtype=int)
    spans = [boost_span(model, p) for p in P]
    most = 0
    for span in sorted(set(spans), key=lambda s: -1.0 if s is None else s):
        rows = np.array([i for i, s in enumerate(spans) if s == span])
        most = max(most, _fly_group(model, P[rows], brakes[rows], rows, span, dt, dt_coast, t_max, threads, out,
                                    status))
    return BatchFlights(**out, status=status, steps=most, threads=threads)


_OUTPUTS = ("apogee_agl_m", "t_apogee_s", "apogee_east_m", "apogee_north_m", "v_rail_exit_mps", "v_max_mps")


def _fly_group(model, P, brakes, rows, span, dt, dt_coast, t_max, threads, out, status) -> int:
    """The flights of one boost span: the boost in one call, then coast chunks until all are done;
    the apogee and the rail exit located by the simulator's crossings."""
    n, sl = len(rows), _slices(model)
    iz, ivz = model.index("z"), model.index("vz")
    st = stepper(model, dt, True, dt_coast, boost_s=span)
    x0 = np.array(model.x0_fn.map(n)(P.T))
    e_rail = np.column_stack([rail_axis(model, x0[:, j]) for j in range(n)])
    parts = {"x_before": x0, "x": x0, "x_rail": x0, "e_rail": e_rail, "u": np.zeros((model.nu, n)), "p": P.T}
    acc = np.vstack([parts.get(k, np.zeros((size, n))) for k, size in _layout(model).items()])
    acc = np.array(_mapped(st, False, st.n_boost, n, threads)(acc))
    # burnout: the coast steppers (substeps against the fastest mode, as the simulator chooses them)
    t_b = float(st.time(st.n_boost))
    subs = np.ones(n, dtype=int)             # a flight done in the boost (failed, or its apogee) coasts no more
    live = np.nonzero(acc[sl["done"]][0] == 0)[0]
    if len(live):
        subs[live] = coast_substeps_many(model, acc[sl["x"]][:, live], t_b, np.zeros((model.nu, len(live))),
                                         P.T[:, live], st.h_coast, threads)
    acc[sl["u"].start] = brakes
    steps = st.n_boost
    for sub in sorted(set(subs)):
        cols = np.nonzero(subs == sub)[0]
        cs = st if sub == 1 else stepper(model, dt, True, dt_coast, int(sub), boost_s=span)
        a = acc[:, cols]
        fn = _mapped(cs, True, BATCH_CHUNK, len(cols), threads)
        k = st.n_boost
        while np.any(a[sl["done"]][0] == 0) and cs.time(k) <= t_max:
            a = np.array(fn(a))
            k += BATCH_CHUNK
        steps = max(steps, int(a[sl["k"]].max()) + 1)
        for j, col in enumerate(cols):
            verdict, i, f = int(a[sl["done"]][0, j]), rows[col], a[:, j]
            if verdict != 1:
                status[i] = 4 if verdict == 0 else verdict
                continue
            u, p = f[sl["u"]], f[sl["p"]]
            t_k = float(cs.time(int(f[sl["k"]][0])))
            tau, xap = cs.crossing(f[sl["x_before"]], t_k, u, p, lambda xx, dx: (-xx[ivz], -dx[ivz]))
            if f[sl["railed"]][0] == 0:
                status[i] = 5
                continue
            t_rail = float(st.time(int(f[sl["k_rail"]][0])))
            _, v_rail = rail_exit(st, f[sl["x_rail"]], t_rail, np.zeros(model.nu), p, f[sl["e_rail"]])
            values = (float(xap[iz]), t_k + tau, float(xap[0]), float(xap[1]), v_rail,
                      max(float(f[sl["v_max"]][0]), float(np.linalg.norm(xap[3:6]))))
            for name, v in zip(_OUTPUTS, values):
                out[name][i] = v
            out["apogee_velocity"][i] = xap[3:6]
    return steps


def brake_envelope(model: FlightModel, P, threads: int | None = None, **kw) -> tuple[np.ndarray, np.ndarray]:
    """The apogees of each flight with the brakes shut and with them fully open after burnout.

    The reach of the brakes per dispersed flight: a target between the two apogees can be met by
    a controller that knows the flight (the design search asks this of every design).

    Parameters
    ----------
    model : FlightModel
        The rocket (with air brakes; a rocket without them has equal apogees).
    P : array_like
        Parameter vectors, one row per flight [SI units of ``model.param_names``].
    threads : int, optional
        Threads of the compiled calls (default all cores).
    **kw
        ``dt``, ``dt_coast``, ``t_max`` of :func:`fly_batch`.

    Returns
    -------
    tuple of ndarray
        ``(apogee_shut_m, apogee_open_m)`` [m above the pad], NaN for a flight that failed.
    """
    model = flight_model(model)
    P = np.atleast_2d(np.asarray(P, dtype=float))
    full = model.brake_angle_max_rad if model.cfg.air_brakes is not None else 0.0
    both = fly_batch(model, np.vstack([P, P]), np.r_[np.zeros(len(P)), np.full(len(P), full)], threads=threads, **kw)
    return both.apogee_agl_m[:len(P)], both.apogee_agl_m[len(P):]
