"""Benchmark figures of batched open-loop flights (:func:`apogee_ctl.model.batch.fly_batch`).

N dispersed flights of the main rocket (the typical spreads) flown in one batch on one thread and
on every core, against the same flights flown one by one with
:func:`~apogee_ctl.model.simulate.simulate` (a sample of them, timed in the same process and
scaled to N); each figure a ratio, beside the load average (the machine is shared). The
physical limit is the cost of one compiled RK4 step (four right-hand sides) times the steps of a
flight: what a flight costs with no overhead at all.
"""
from __future__ import annotations

import os
import statistics
import time

import numpy as np

from apogee_ctl.model.batch import fly_batch
from apogee_ctl.model.dispersion import TYPICAL_DISPERSION, draw_samples, parse_dispersion
from apogee_ctl.model.dynamics import FlightModel
from apogee_ctl.model.simulate import simulate, step_choice_of, stepper


__all__ = ["TIGHT_DT_S", "step_cost_us", "step_error", "batch_figures", "c_loop_figures", "format_batch"]

TIGHT_DT_S = (0.0002, 0.005)  #: boost and coast steps of the tight reference flight [s]


def step_cost_us(model: FlightModel, steps: int = 2000, coast: bool = True) -> float:
    """CPU time of one compiled RK4 step [us] (four right-hand sides), from a fold of ``steps``
    steps in one call.

    Parameters
    ----------
    model : FlightModel
    steps : int
        Steps folded [-].
    coast : bool
        The coast step (the plain RK4 of the burnt-out rocket); else the boost's (the full model,
        with the test for the rail's end around it).

    Returns
    -------
    float
        Median CPU microseconds per step over 5 calls.
    """
    st = stepper(model, 0.01, True, 0.04)
    fold = st.step(coast).fold(steps)
    x, p, u = model.x0(), model.p_default, np.zeros(model.nu)
    t = np.full((1, steps), 5.0 if coast else 0.5)
    fold(x, t, u, p, 0.01)
    costs = []
    for _ in range(5):
        c = time.process_time()
        fold(x, t, u, p, 0.01)
        costs.append((time.process_time() - c) / steps)
    return 1e6 * statistics.median(costs)


def step_error(model: FlightModel) -> dict:
    """The chosen steps' apogee error against a tight reference flight (boost and coast steps of
    :data:`TIGHT_DT_S`), and the steps of each phase.

    Parameters
    ----------
    model : FlightModel

    Returns
    -------
    dict
        ``apogee_error_m`` [m], ``boost_steps``, ``coast_steps``, ``coast_substeps`` [-] of the
        nominal flight, ``dt_boost_s``, ``dt_coast_s`` [s] chosen.
    """
    c = step_choice_of(model)
    ref = simulate(model, dt=TIGHT_DT_S[0], dt_coast=TIGHT_DT_S[1])
    res = simulate(model)
    return {"rocket": model.cfg.name, "apogee_error_m": res.apogee_agl_m - ref.apogee_agl_m,
            "apogee_m": res.apogee_agl_m, "boost_steps": c.boost_steps, "coast_steps": len(res.t) - 2 - c.boost_steps,
            "coast_substeps": c.coast_substeps, "dt_boost_s": c.dt_boost_s, "dt_coast_s": c.dt_coast_s,
            "tight_steps_s": list(TIGHT_DT_S)}


def batch_figures(model: FlightModel, n: int = 10_000, alone: int = 100, seed: int = 2026) -> dict:
    """``n`` dispersed open-loop flights batched (1 thread, all cores) and ``alone`` of them one by one.

    Parameters
    ----------
    model : FlightModel
        The rocket.
    n : int
        Flights of the batch [-].
    alone : int
        Flights timed one by one with ``simulate`` (scaled to ``n``) [-].
    seed : int
        Seed of the draws.

    Returns
    -------
    dict
        Wall and CPU seconds, ratios, steps, the step cost [us] and the physical limit [ms per flight].
    """
    P = draw_samples(model.cfg, parse_dispersion(TYPICAL_DISPERSION, "bench"), n, seed)[1]
    cores = len(os.sched_getaffinity(0)) if hasattr(os, "sched_getaffinity") else (os.cpu_count() or 1)
    fly_batch(model, P[:4], threads=1)
    fly_batch(model, P[:4], threads=cores)
    load0 = os.getloadavg()[0]
    out = {"flights": n, "cores": cores, "load_average_start": load0}
    for key, th in (("one_thread", 1), ("all_cores", cores)):
        w, c = time.perf_counter(), time.process_time()
        b = fly_batch(model, P, threads=th)
        out[f"batch_{key}_s"], out[f"batch_{key}_cpu_s"] = time.perf_counter() - w, time.process_time() - c
        out[f"batch_{key}_failed"] = int(np.sum(b.status != 0))
    out["steps"] = b.steps
    simulate(model, p=P[0])
    w, c = time.perf_counter(), time.process_time()
    ref = [simulate(model, p=p).apogee_agl_m for p in P[:alone]]
    out["alone_ms_per_flight"] = 1e3 * (time.perf_counter() - w) / alone
    out["alone_cpu_ms_per_flight"] = 1e3 * (time.process_time() - c) / alone
    out["alone_equal_to_batch"] = bool(np.array_equal(ref, b.apogee_agl_m[:alone]))
    out["serial_estimate_s"] = out["alone_ms_per_flight"] * n / 1e3
    out["batch_ms_per_flight"] = 1e3 * out["batch_all_cores_s"] / n
    out["batch_over_alone"] = out["serial_estimate_s"] / out["batch_all_cores_s"]
    out["all_cores_over_one_thread"] = out["batch_one_thread_s"] / out["batch_all_cores_s"]
    out["step_cost_us"] = step_cost_us(model)
    out["limit_ms_per_flight"] = out["step_cost_us"] * b.steps / 1e3     # the longest flight's steps
    out["batch_cpu_ms_per_flight"] = 1e3 * out["batch_one_thread_cpu_s"] / n
    out.update(c_loop_figures(model, P, b.apogee_agl_m, cores))
    out["batch_over_c"] = out["batch_all_cores_s"] / out["c_all_cores_s"]
    out["step_error"] = step_error(model)
    out["load_average_end"] = os.getloadavg()[0]
    return out


def c_loop_figures(model: FlightModel, P, batch_apogees, cores: int) -> dict:
    """The same flights in the generated C truth's loop over flights
    (:meth:`~apogee_ctl.fc_export.loop.OpenFlight.many`), on one thread and on every core, beside
    the batch.

    Parameters
    ----------
    model : FlightModel
    P : ndarray
        The flights' parameters, ``(n, n_params)``.
    batch_apogees : ndarray
        The batch's apogees of the same flights [m].
    cores : int
        Threads of the all-core run [-].

    Returns
    -------
    dict
        Wall and CPU seconds, the failures, and the largest apogee difference to the batch [m].
    """
    from apogee_ctl.fc_export.loop import OpenFlight
    of = OpenFlight(model)
    of.many(P[:4], threads=cores)
    out = {"c_load_average": os.getloadavg()[0]}
    for key, th in (("one_thread", 1), ("all_cores", cores)):
        w, c = time.perf_counter(), time.process_time()
        r = of.many(P, threads=th)
        out[f"c_{key}_s"], out[f"c_{key}_cpu_s"] = time.perf_counter() - w, time.process_time() - c
        out[f"c_{key}_failed"] = len(r.failures())
    ok = np.isfinite(r.apogee_agl_m) & np.isfinite(batch_apogees)
    out["c_max_abs_diff_to_batch_m"] = float(np.max(np.abs(r.apogee_agl_m[ok] - np.asarray(batch_apogees)[ok])))
    out["c_cpu_ms_per_flight"] = 1e3 * out["c_one_thread_cpu_s"] / len(P)
    return out


def format_batch(r: dict | None) -> list[str]:
    """The batch figures as printed lines."""
    if not r:
        return []
    return [f"{r['flights']} open-loop dispersed flights batched: {r['batch_all_cores_s']:.2f} s on {r['cores']} cores "
            f"({r['batch_ms_per_flight']:.3f} ms a flight; goal 10,000 <= 5 s), {r['batch_one_thread_s']:.2f} s on one "
            f"thread = {r['all_cores_over_one_thread']:.2f}x from the cores; one by one (simulate) "
            f"{r['alone_ms_per_flight']:.2f} ms a flight = {r['batch_over_alone']:.1f}x slower; apogees equal: "
            f"{r['alone_equal_to_batch']}; load average {r['load_average_start']:.1f} -> {r['load_average_end']:.1f}",
            f"  the same flights in the C truth's loop over flights: {r['c_all_cores_s']:.2f} s on {r['cores']} "
            f"threads (goal 10,000 <= 5 s), {r['c_one_thread_s']:.2f} s on one ({r['c_cpu_ms_per_flight']:.3f} ms CPU a "
            f"flight) = {r['batch_over_c']:.2f}x faster than the batch; failed {r['c_all_cores_failed']}; apogees within "
            f"{r['c_max_abs_diff_to_batch_m'] * 1e3:.1f} mm of the batch's (the C truth coasts without substeps); "
            f"load average {r['c_load_average']:.1f}",
            f"  physical limit: {r['steps']} RK4 steps x {r['step_cost_us']:.2f} us = {r['limit_ms_per_flight']:.3f} ms "
            f"a flight on one core; the batch spends {r['batch_cpu_ms_per_flight']:.3f} ms CPU a flight "
            f"({r['batch_cpu_ms_per_flight'] / r['limit_ms_per_flight']:.2f}x the limit)",
            f"  steps: {r['step_error']['boost_steps']} boost + {r['step_error']['coast_steps']} coast "
            f"(chosen {r['step_error']['dt_boost_s']} / {r['step_error']['dt_coast_s']} s); apogee "
            f"{r['step_error']['apogee_error_m'] * 1e3:+.1f} mm from a flight at {r['step_error']['tight_steps_s'][0]} / "
            f"{r['step_error']['tight_steps_s'][1]} s steps (goal: within 10 mm)"]
