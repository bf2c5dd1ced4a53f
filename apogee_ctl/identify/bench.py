"""Benchmark of the full candidate sweep: ``python -m apogee_ctl.identify.bench``.

A 100 Hz log (altitude, accelerometer, three gyros, brake command) from lift-off to apogee of
a 30 s ascent with two hidden effects, through :func:`~apogee_ctl.identify.identify`; printed
as seconds (wall and this process's CPU) and as a ratio to one nominal simulation in the same
process. The rocket is the shipped air-brake rocket with a third of its drag (``drag_scale``
0.35 in its ``[effects]``: a sleeker, higher-flying airframe of the same motor), so that its
ascent lasts 30 s, the length the identification is held to (under a minute).
"""
from __future__ import annotations

import os
import time
from dataclasses import replace

import numpy as np

from apogee_ctl.model.config import load_rocket
from apogee_ctl.model.dynamics import FlightModel
from apogee_ctl.model.simulate import BrakeSchedule, simulate
from apogee_ctl.model.shipped import shipped
from . import identify, rollout, synthetic_log

__all__ = ["LOW_DRAG", "bench_sweep"]

LOW_DRAG = 0.35  #: drag of the benchmark's airframe, as a share of the shipped rocket's (a 30 s ascent)
GOAL_S = 5.0     #: identification of a 30 s, 100 Hz log must take less than this [s]


def bench_sweep(model_path=None, progress: bool = True, say=print) -> dict:
    """Time the sweep; returns ``{"sweep_s", "sweep_cpu_s", "simulate_s", "ratio", "log_duration_s",
    "samples", "per_log_second_s", "cause", "candidates", "goal_s", "load_average", "one_thread_s",
    "threads_gain", "rollouts", "rollout_cpu_ms", "compiled_calls", "rollouts_cpu_s", "two_cores_s"}``.

    Parameters
    ----------
    model_path : str or pathlib.Path, optional
        Rocket file; the shipped ``roro1_airbrakes.toml`` when None (its drag then scaled by
        :data:`LOW_DRAG`; a given file is flown as it is).
    progress : bool
        Show a progress bar over the candidate fits.
    say : callable
        Where the one-line summary goes.

    Returns
    -------
    dict
        ``sweep_s`` [s] (wall), ``sweep_cpu_s`` [s] (this process), ``simulate_s`` [s],
        ``ratio`` [-] (sweep over one simulation, the median of 5, both wall), ``log_duration_s`` [s],
        ``samples``, ``per_log_second_s`` [s/s], ``cause``, ``candidates``, ``goal_s`` [s],
        ``load_average`` [-] (1 min, at the end), ``one_thread_s`` [s] (the same sweep, its batched
        roll-outs on one thread, run before in the same process), ``threads_gain`` [-] (its ratio to
        ``sweep_s``), ``rollouts`` [-] (roll-outs the sweep computed: its work, whatever the load) and
        ``rollout_cpu_ms`` [ms] (the sweep's CPU over them), ``compiled_calls`` [-] (the calls of
        the compiled steps they took), ``rollouts_cpu_s`` [s] (the sweep's CPU in them) and
        ``two_cores_s`` [s] (the sweep's CPU with each batch of roll-outs counted at its time on
        two free cores: what an idle two-core machine would take, the Python on one core).
    """
    cfg = load_rocket(model_path or shipped("roro1_airbrakes.toml"))
    if model_path is None:
        cfg = replace(cfg, effects=replace(cfg.effects, drag_scale=LOW_DRAG))
    model = FlightModel.from_config(cfg)
    sched = BrakeSchedule((0.0, 10.0, 10.5, 18.0, 18.5), (0.0, 0.0, 20.0, 20.0, 40.0))
    log, _ = synthetic_log(model, {"drag_scale": (1.06,), "brake_lag": (0.3,)}, brake=sched, seed=0)
    identify(model, log, effects=["drag_scale"])          # compile / load the cached code first
    simulate(model, brake=sched)
    sims = []
    for _ in range(5):                                    # the baseline: one simulation, median of 5
        t0 = time.perf_counter()
        simulate(model, brake=sched)
        sims.append(time.perf_counter() - t0)
    t_sim = float(np.median(sims))
    # the baseline in the same process: the same sweep with its batched roll-outs on one thread
    saved = rollout.THREADS
    try:
        rollout.THREADS = 1
        rollout.forget_rollouts(model)                    # each sweep computes its own roll-outs
        t0 = time.perf_counter()
        identify(model, log)
        t_one = time.perf_counter() - t0
    finally:
        rollout.THREADS = saved
    rollout.forget_rollouts(model)
    w0, t0, c0 = rollout.rollout_work(model), time.perf_counter(), time.process_time()
    res = identify(model, log, progress=progress)
    t_sweep, c_sweep = time.perf_counter() - t0, time.process_time() - c0
    work = {k: v - w0[k] for k, v in rollout.rollout_work(model).items()}
    n_rollouts = work["rollouts"]
    n = sum(len(ch.t) for name, ch in log.channels.items() if name != "brake_angle")
    out = {"sweep_s": t_sweep, "sweep_cpu_s": c_sweep, "simulate_s": t_sim, "ratio": t_sweep / t_sim,
           "log_duration_s": float(log["altitude_agl"].t[-1]), "samples": n, "cause": res.cause,
           "candidates": len(res.candidates), "goal_s": GOAL_S, "load_average": os.getloadavg()[0],
           "one_thread_s": t_one, "threads_gain": t_one / t_sweep, "rollouts": n_rollouts,
           "rollout_cpu_ms": c_sweep / max(n_rollouts, 1) * 1e3, "compiled_calls": work["compiled_calls"],
           "rollouts_cpu_s": work["cpu_s"], "two_cores_s": c_sweep - work["cpu_s"] + work["critical_s"]}
    # the ascent is all a log holds (identification stops at apogee)
    out["per_log_second_s"] = t_sweep / out["log_duration_s"]
    say(f"sweep of {out['candidates']} candidate fits on a {out['log_duration_s']:.1f} s 100 Hz log "
        f"({n} samples): {t_sweep:.1f} s wall ({c_sweep:.1f} s CPU, load {out['load_average']:.1f}) = "
        f"{out['ratio']:.0f} x one simulation ({t_sim * 1e3:.1f} ms); {n_rollouts} roll-outs "
        f"({out['rollout_cpu_ms']:.1f} ms CPU of the sweep each); cause {res.cause}; "
        f"{out['per_log_second_s']:.2f} s per second of log (goal: a 30 s log in < {GOAL_S:.0f} s); "
        f"on one thread {t_one:.1f} s ({out['threads_gain']:.2f} x); {work['compiled_calls']} compiled calls, "
        f"{work['cpu_s']:.1f} s CPU in the roll-outs; on two free cores about {out['two_cores_s']:.1f} s")
    return out


if __name__ == "__main__":
    bench_sweep()
