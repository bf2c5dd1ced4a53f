"""Many open-loop flights in one compiled call: N parameter vectors flown pad to apogee together.

:func:`fly_batch` flies the flights :func:`~apogee_ctl.model.simulate.simulate` flies one by one
(the same compiled RK4 steps of the same :class:`~apogee_ctl.model.simulate.Stepper`, the same
time grid, the apogee located by the same Newton on a partial step), with the brakes shut during
the boost and held at a given angle per flight after burnout. The steps of all flights are
evaluated by a CasADi ``fold`` (a chunk of steps, returning only its last state) ``map``-ped over
the flights with ``"thread"`` parallelism: one call per chunk for the whole batch, on every core.
A flight's state freezes once it has passed apogee, keeping the state before the crossing.

The apogees equal ``simulate(model, p, brake=lambda t, x: angle after burnout, control_rate_hz=1 /
dt_coast)`` bit for bit (tests/test_batch.py), whatever the number of threads.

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
from .simulate import Stepper, boost_span, coast_substeps_many, stepper
from .accept import flight_model

__all__ = ["BATCH_CHUNK", "STATUS", "BatchFlights", "fly_batch", "brake_envelope"]

BATCH_CHUNK = 64   #: coast steps per compiled call of the whole batch [-]

#: per-flight status codes of :class:`BatchFlights`
STATUS = {0: "ok", 2: "the state became non-finite", 3: "the flight leaves the model's atmosphere",
          4: "no apogee within t_max"}


@dataclass(frozen=True)
class BatchFlights:
    """Apogees of a batch of open-loop flights.

    Attributes
    ----------
    apogee_agl_m : ndarray
        Apogee of each flight [m above the pad]; NaN where ``status`` is not 0.
    t_apogee_s : ndarray
        Time of apogee [s since ignition]; NaN where ``status`` is not 0.
    status : ndarray
        0 for a flight that reached apogee, else a key of :data:`STATUS`.
    steps : int
        RK4 steps of the longest flight [-] (boost and coast).
    threads : int
        Threads the compiled calls ran on [-].
    """

    apogee_agl_m: np.ndarray
    t_apogee_s: np.ndarray
    status: np.ndarray
    steps: int
    threads: int


_FOLDS = PerModel("batch.folds")


def _freeze_step(st: Stepper, coast: bool) -> ca.Function:
    """``acc -> acc`` with ``acc = [x_before; x; k; done; u; p]``: one step of the compiled RK4
    from ``x`` at step ``k`` unless ``done``; ``done`` = 1 (and ``x_before`` the state at step
    ``k``) once the step has crossed apogee (``v_z <= 0`` above 0.5 m, as the simulator tests it),
    2 when the state became non-finite, 3 above the model's ceiling. The input ``u`` and the
    parameters ``p`` ride along unchanged (a fold maps only its accumulator)."""
    m = st.model
    nx, iz, ivz = m.nx, m.index("z"), m.index("vz")
    acc = ca.MX.sym("acc", 2 * nx + 2 + m.nu + m.np_)
    x, k, done = acc[nx:2 * nx], acc[2 * nx], acc[2 * nx + 1]
    u, p = acc[2 * nx + 2:2 * nx + 2 + m.nu], acc[2 * nx + 2 + m.nu:]
    nb, tb = st.n_boost, st.t_boost
    # the simulator's clock (Stepper.time): k * (tb / nb) in the boost, tb + (k - nb) h after it
    t = tb + (k - nb) * st.h_coast if coast else k * (tb / nb)
    xn = st.step(coast)(x, t, u, p)
    finite = ca.sum1(xn - xn) == 0          # NaN or inf anywhere makes the sum NaN
    down = ca.logic_and(xn[ivz] <= 0, xn[iz] > 0.5)
    verdict = ca.if_else(ca.logic_not(finite), 2, ca.if_else(down, 1, ca.if_else(xn[iz] > CEILING_AGL_M, 3, 0)))
    moved = ca.vertcat(x, ca.if_else(finite, xn, x), ca.if_else(verdict == 0, k + 1, k), verdict, u, p)
    out = ca.if_else(done > 0, acc, moved)
    return ca.Function("batch_step_coast" if coast else "batch_step_boost", [acc], [out])


def _mapped(st: Stepper, coast: bool, steps: int, n: int, threads: int) -> ca.Function:
    """``steps`` freeze steps folded, mapped over ``n`` flights on ``threads`` threads."""
    key = ("map", st.dt, st.h_coast, st.coast_substeps, st.boost_s, coast, steps, n, threads)

    def build():
        fold = _freeze_step(st, coast).fold(steps)
        return fold.map(n, "thread", threads) if threads > 1 else fold.map(n)
    return _FOLDS.get(st.model, key, build)


def _threads(threads: int | None) -> int:
    if threads is not None:
        return max(1, int(threads))
    try:
        return max(1, len(os.sched_getaffinity(0)))
    except AttributeError:
        return max(1, os.cpu_count() or 1)


def fly_batch(model: FlightModel, P, brake_rad=0.0, dt: float = 0.01, dt_coast: float = 0.04, t_max: float = 300.0,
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
    dt : float
        Boost step [s] (as :func:`~apogee_ctl.model.simulate.simulate`).
    dt_coast : float
        Coast step [s].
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
    brakes = np.broadcast_to(np.asarray(brake_rad, dtype=float), (n,)).copy()
    threads = _threads(threads)
    apogee, t_ap, status = np.full(n, np.nan), np.full(n, np.nan), np.zeros(n, dtype=int)
    spans = [boost_span(model, p) for p in P]
    most = 0
    for span in sorted(set(spans), key=lambda s: -1.0 if s is None else s):
        rows = np.array([i for i, s in enumerate(spans) if s == span])
        most = max(most, _fly_group(model, P[rows], brakes[rows], rows, span, dt, dt_coast, t_max, threads,
                                    apogee, t_ap, status))
    return BatchFlights(apogee, t_ap, status, most, threads)


def _fly_group(model, P, brakes, rows, span, dt, dt_coast, t_max, threads, apogee, t_ap, status) -> int:
    """The flights of one boost span: boost in one call, then coast chunks until all are done."""
    nx, n = model.nx, len(rows)
    iz, ivz = model.index("z"), model.index("vz")
    st = stepper(model, dt, True, dt_coast, boost_s=span)
    x0 = np.array(model.x0_fn.map(n)(P.T))
    U = np.zeros((model.nu, n))
    acc = np.vstack([x0, x0, np.zeros((2, n)), U, P.T])
    acc = np.array(_mapped(st, False, st.n_boost, n, threads)(acc))
    # burnout: the coast steppers (substeps against the fastest mode, as the simulator chooses them)
    t_b = float(st.time(st.n_boost))
    subs = coast_substeps_many(model, acc[nx:2 * nx], t_b, np.zeros((model.nu, n)), P.T, st.h_coast, threads)
    subs[acc[2 * nx + 1] != 0] = 1
    U[0] = brakes
    acc[2 * nx + 2] = brakes
    steps = st.n_boost
    for sub in sorted(set(subs)):
        cols = np.nonzero(subs == sub)[0]
        cs = st if sub == 1 else stepper(model, dt, True, dt_coast, int(sub), boost_s=span)
        a, u, p = acc[:, cols], U[:, cols], P[cols].T
        fn = _mapped(cs, True, BATCH_CHUNK, len(cols), threads)
        k = st.n_boost
        while np.any(a[2 * nx + 1] == 0) and cs.time(k) <= t_max:
            a = np.array(fn(a))
            k += BATCH_CHUNK
        acc[:, cols] = a
        steps = max(steps, int(a[2 * nx].max()) + 1)
        for j, col in enumerate(cols):
            verdict, i = int(a[2 * nx + 1, j]), rows[col]
            if verdict != 1:
                status[i] = 4 if verdict == 0 else verdict
                continue
            kk = int(a[2 * nx, j])
            t_k = float(cs.time(kk))
            tau, xap = cs.crossing(a[:nx, j], t_k, u[:, j], p[:, j], lambda xx, dx: (-xx[ivz], -dx[ivz]))
            apogee[i], t_ap[i] = float(xap[iz]), t_k + tau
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
