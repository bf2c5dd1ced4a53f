"""Benchmark figures of the closed-loop study with the MPC in C (the whole loop in C) on both cores.

- the same dispersed flights in this process and on two local processes, one after the other in
  this run: flights per second of each, their ratio, the load average beside each, and whether
  the two gave the same apogees bit for bit (every controller, the band's full-brake edge);
- where a serial flight's time goes: the C loop's share (the MPC flight's one call) against the
  rest of the task (the open-loop baselines on the truth, the noise draws, the setup);
- 1000 dispersed flights on two processes: the wall time against the 60 s goal, the load average
  beside it, and the CPU time of every process (this one and its workers): half of it is the wall
  time two idle cores would need (on a shared machine the wall time is the other users' too).

The study flies the MPC with its open-loop baselines (no brakes, the seed's timer, the offline
schedule, and the band's full-brake edge on every flight; these in the study library's C truth,
:meth:`apogee_ctl.fc_export.loop.OpenFlight.schedule`); the PID baseline is a closed loop in
Python and is left out (its own figure is the Python loop's). ``python -m apogee_ctl.bench.bench_study``
prints the figures alone.
"""
from __future__ import annotations

import argparse
import os
import resource
import time

import numpy as np

from apogee_ctl.constants import TARGET_APOGEE_AGL_M
from apogee_ctl.flight import StudyOptions, run_study
from apogee_ctl.flight.presets import load_preset
from apogee_ctl.model.shipped import models_dir

__all__ = ["STUDY_CONTROLLERS", "GOAL_FLIGHTS", "GOAL_S", "study_figures", "format_study"]

#: The MPC and the open-loop baselines the study flies (the PID is a Python closed loop).
STUDY_CONTROLLERS = ("mpc", "no_brakes", "timer", "offline")
GOAL_FLIGHTS = 1000   #: flights of the goal's run on two processes
GOAL_S = 60.0         #: the goal's wall time [s]


def _study(runs: int, workers: int, preset: str, seed: int, keep_logs: bool = False):
    opts = StudyOptions(target=TARGET_APOGEE_AGL_M, controllers=STUDY_CONTROLLERS, preset=load_preset(preset), fc="c",
                        keep_logs=keep_logs)
    load = os.getloadavg()[0]
    t0, c0, k0 = time.perf_counter(), time.process_time(), _children_cpu_s()
    res = run_study(str(models_dir() / "roro1_airbrakes.toml"), runs, seed, opts, workers=workers)
    cpu = time.process_time() - c0 + _children_cpu_s() - k0     # the worker processes' too, once they ended
    return res, {"runs": runs, "workers": workers, "total_s": time.perf_counter() - t0, "study_s": res.wall_s,
                 "cpu_s": cpu, "cpu_ms_per_flight": 1e3 * cpu / runs, "flights_per_s": runs / res.wall_s,
                 "two_core_bound_s": cpu / 2, "load_average_start": load, "load_average_end": os.getloadavg()[0]}


def _children_cpu_s() -> float:
    """CPU time [s] of this process's ended children (the study's worker processes)."""
    r = resource.getrusage(resource.RUSAGE_CHILDREN)
    return r.ru_utime + r.ru_stime


def _same(a, b) -> tuple[bool, float]:
    """Whether two studies gave the same apogees bit for bit, and the largest difference [m]."""
    pairs = [(a.apogee[k], b.apogee[k]) for k in a.apogee] + [(a.full_brakes_m, b.full_brakes_m)]
    same = all(np.array_equal(x, y, equal_nan=True) for x, y in pairs)
    diffs = [np.nanmax(np.abs(x - y), initial=0.0) for x, y in pairs]
    return same, float(max(diffs))


def study_figures(quick: bool = False, preset: str = "nominal", pair_runs: int | None = None,
                  goal_runs: int | None = None, log=print) -> dict:
    """Measure the figures of the module docstring (``quick``: 8 flights a side, no 1000-flight run)."""
    pair_runs = pair_runs or (8 if quick else 100)
    goal_runs = (0 if quick else GOAL_FLIGHTS) if goal_runs is None else goal_runs
    out: dict = {"preset": preset, "controllers": list(STUDY_CONTROLLERS), "cpu_count": os.cpu_count()}
    _study(2, 1, preset, 99)           # build or load the library and the compiled steps once
    log(f"closed-loop study, MPC in C: {pair_runs} flights in this process, then on 2 processes ...")
    one, out["serial"] = _study(pair_runs, 1, preset, 7, keep_logs=True)     # each MPC flight's C-loop time
    two, out["two_processes"] = _study(pair_runs, 2, preset, 7)
    out["two_processes_over_serial"] = out["two_processes"]["flights_per_s"] / out["serial"]["flights_per_s"]
    out["identical_bit_for_bit"], out["max_apogee_difference_m"] = _same(one, two)
    c_loop = float(sum(f.wall_s for f in one.flights if f is not None)) if one.flights else None
    out["serial_c_loop_s"] = c_loop
    out["serial_c_loop_share"] = None if c_loop is None else c_loop / one.wall_s
    out["goal_runs"] = goal_runs
    if goal_runs:
        log(f"closed-loop study, MPC in C: {goal_runs} flights on 2 processes ...")
        goal, out["goal"] = _study(goal_runs, 2, preset, 0)
        out["goal"]["failed"] = {k: v[:120] for k, v in goal.errors.items() if v}
    return out


def format_study(r: dict | None) -> list[str]:
    """Printed lines of :func:`study_figures`."""
    if not r:
        return []
    s, t = r["serial"], r["two_processes"]
    lines = [f"closed-loop study, MPC in C ({r['preset']}; {', '.join(r['controllers'])}): {s['runs']} flights "
             f"in this process {s['flights_per_s']:.2f} flights/s (load {s['load_average_start']:.1f}), on 2 processes "
             f"{t['flights_per_s']:.2f} flights/s (load {t['load_average_start']:.1f}): x{r['two_processes_over_serial']:.2f}; "
             f"apogees {'identical bit for bit' if r['identical_bit_for_bit'] else 'differ by up to %.3g m' % r['max_apogee_difference_m']}; "
             f"CPU {s['cpu_ms_per_flight']:.0f} vs {t['cpu_ms_per_flight']:.0f} ms a flight"]
    if r.get("serial_c_loop_share") is not None:
        lines.append(f"  serial: the C loop {r['serial_c_loop_s']:.1f} s of {s['study_s']:.1f} s "
                     f"({100 * r['serial_c_loop_share']:.0f} %; the rest the baselines on the truth, noise draws, setup)")
    g = r.get("goal")
    if g:
        lines.append(f"  {g['runs']} flights on 2 processes: {g['study_s']:.1f} s ({g['total_s']:.1f} s with the setup; "
                     f"goal {GOAL_S:.0f} s), load average {g['load_average_start']:.1f} -> {g['load_average_end']:.1f}; "
                     f"CPU {g['cpu_s']:.0f} s ({g['cpu_ms_per_flight']:.0f} ms a flight): {g['two_core_bound_s']:.0f} s on two idle cores")
    return lines


def _main(argv=None) -> None:
    ap = argparse.ArgumentParser(description="closed-loop study with the MPC in C: serial vs 2 processes")
    ap.add_argument("--pair-runs", type=int, default=None, help="flights of the serial / 2-process pair")
    ap.add_argument("--goal-runs", type=int, default=None, help="flights of the 2-process run (0: none)")
    ap.add_argument("--preset", default="nominal")
    ap.add_argument("--quick", action="store_true")
    a = ap.parse_args(argv)
    r = study_figures(a.quick, a.preset, a.pair_runs, a.goal_runs)
    print("\n".join(format_study(r)))


if __name__ == "__main__":
    _main()
