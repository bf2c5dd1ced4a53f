"""Benchmark of the brake-schedule NLP: cold and warm-started solve times, printed as ratios.

Run ``python -m apogee_ctl.bench.bench_optimize [MODEL.toml]``. Baselines in the same process: one
6-DoF flight (``simulate``) and the targets of a flight-line re-plan (cold < 2 s, warm re-solve < 0.3 s). The cold
figure is a freshly built :class:`~apogee_ctl.control.ocp.BrakeOCP`'s first solve (its one-off set-up
included); warm re-solves start from the previous plan for a target 0.5-5 m away, as the
re-targeting loop and an NMPC do.
"""
from __future__ import annotations

import statistics
import sys
import time

from apogee_ctl.model.config import load_rocket
from apogee_ctl.constants import TARGET_APOGEE_AGL_M
from apogee_ctl.model.dynamics import FlightModel
from apogee_ctl.control.ocp import BrakeOCP
from apogee_ctl.control.optimize import burnout_state
from apogee_ctl.model.shipped import shipped
from apogee_ctl.model.simulate import simulate

__all__ = ["DEFAULT_MODEL", "bench"]

COLD_TARGET_S, WARM_TARGET_S = 2.0, 0.3
DEFAULT_MODEL = shipped("roro1_airbrakes.toml")


def bench(model_path=DEFAULT_MODEL, target_m: float = TARGET_APOGEE_AGL_M, repeats: int = 5, **ocp_options) -> dict:
    """Time cold and warm solves; print and return the figures [s] and ratios."""
    model = FlightModel.from_config(load_rocket(model_path))
    xb, tb, _ = burnout_state(model)
    t0 = time.perf_counter()
    for _ in range(repeats):
        simulate(model)
    t_sim = (time.perf_counter() - t0) / repeats
    cold, build, iters = [], [], []
    for _ in range(repeats):
        t0 = time.perf_counter()
        ocp = BrakeOCP(model, **ocp_options)
        t1 = time.perf_counter()
        plan = ocp.solve(xb, target_m, t0_s=tb)
        cold.append(time.perf_counter() - t1)
        build.append(t1 - t0)
        iters.append(plan.iterations)
    warm, witers = [], []
    for dz in (0.5, -1.0, 2.0, -3.0, 5.0, -0.5, 1.5, -2.0)[: max(repeats, 3)]:
        t0 = time.perf_counter()
        plan = ocp.solve(xb, target_m + dz, t0_s=tb, warm_start=plan)
        warm.append(time.perf_counter() - t0)
        witers.append(plan.iterations)
    out = {
        "simulate_s": t_sim,
        "build_s": statistics.median(build),
        "cold_solve_s": statistics.median(cold),
        "cold_solve_max_s": max(cold),
        "cold_iterations": statistics.median(iters),
        "warm_solve_s": statistics.median(warm),
        "warm_solve_max_s": max(warm),
        "warm_iterations": statistics.median(witers),
    }
    print(f"brake NLP benchmark ({model.cfg.name}, N={ocp.n}, substeps={ocp.substeps}, expand={ocp.expand})")
    print(f"  one 6-DoF flight          {t_sim * 1e3:8.1f} ms (baseline)")
    print(f"  build BrakeOCP            {out['build_s'] * 1e3:8.1f} ms")
    print(f"  cold solve (median/max)   {out['cold_solve_s'] * 1e3:8.1f} / {out['cold_solve_max_s'] * 1e3:.1f} ms, "
          f"{out['cold_iterations']:.0f} it  = {out['cold_solve_s'] / t_sim:6.1f} flights, "
          f"{out['cold_solve_s'] / COLD_TARGET_S:5.2f} x target {COLD_TARGET_S} s")
    print(f"  warm re-solve (median/max){out['warm_solve_s'] * 1e3:8.1f} / {out['warm_solve_max_s'] * 1e3:.1f} ms, "
          f"{out['warm_iterations']:.0f} it  = {out['warm_solve_s'] / t_sim:6.1f} flights, "
          f"{out['warm_solve_s'] / WARM_TARGET_S:5.2f} x target {WARM_TARGET_S} s")
    print(f"  warm / cold               {out['warm_solve_s'] / out['cold_solve_s']:8.2f}")
    return out


if __name__ == "__main__":
    bench(*(sys.argv[1:2] or [DEFAULT_MODEL]))
