"""The Monte Carlo to the ground against the same Monte Carlo to apogee, in one process.

The same dispersed flights (the typical spreads, one seed) are flown to apogee and then to the
ground under the rocket's recovery devices, twice each, alternated (A B A B) so that a change of
the machine's load shows in both; the figure is the ratio of the best of each. ``python -m
apogee_ctl.bench.bench_descent [--runs N] [--workers W] [ROCKET]`` runs it alone.
"""
from __future__ import annotations

import argparse
import time
from pathlib import Path

from apogee_ctl.model.config import load_rocket
from apogee_ctl.model.dispersion import TYPICAL_DISPERSION, parse_dispersion
from apogee_ctl.studies.montecarlo import run_montecarlo

__all__ = ["descent_figures", "main"]

MODELS = Path(__file__).resolve().parents[2] / "models"


def descent_figures(cfg, runs: int = 1000, workers: int = 1, log=print) -> dict | None:
    """Wall time of ``runs`` dispersed flights of ``cfg`` to apogee and to the ground (None for a
    rocket without recovery devices).

    Parameters
    ----------
    cfg : RocketConfig
        A rocket with ``[[recovery]]`` devices.
    runs : int
        Flights per study [-].
    workers : int
        Processes (1: this process, the CPU cost alone).
    log : callable
        Progress lines.

    Returns
    -------
    dict or None
        ``to_apogee_s``, ``to_ground_s`` (the best of two each) [s], ``ratio`` [-], ``landed`` [-],
        ``descent_ms_per_flight`` [ms], ``load_average`` [-].
    """
    import os
    if not cfg.recovery:
        return None
    disp = parse_dispersion(TYPICAL_DISPERSION, "bench")
    run_montecarlo(cfg, disp, runs=min(runs, 4), seed=1, workers=1, progress=False)   # compile / load once
    times = {False: [], True: []}
    landed = 0
    for rep in range(2):
        for descent in (False, True):
            log(f"Monte Carlo {runs} flights {'to the ground' if descent else 'to apogee'} ({rep + 1}/2) ...")
            t0 = time.perf_counter()
            mc = run_montecarlo(cfg, disp, runs=runs, seed=2026, workers=workers, progress=False, descent=descent)
            times[descent].append(time.perf_counter() - t0)
            if descent:
                landed = int(mc.landed.sum())
    a, g = min(times[False]), min(times[True])
    return {"rocket": cfg.name, "runs": runs, "workers": workers, "to_apogee_s": a, "to_ground_s": g,
            "ratio": g / a, "landed": landed, "descent_ms_per_flight": 1e3 * (g - a) / runs,
            "load_average": os.getloadavg()[0]}


def main(argv=None) -> int:
    """Run the benchmark alone and print its figures."""
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("rocket", nargs="?", default=str(MODELS / "calisto.toml"))
    ap.add_argument("--runs", type=int, default=1000)
    ap.add_argument("--workers", type=int, default=1)
    args = ap.parse_args(argv)
    r = descent_figures(load_rocket(args.rocket), args.runs, args.workers)
    if r is None:
        print(f"{args.rocket}: no [[recovery]] devices")
        return 1
    print(f"{r['rocket']}, {r['runs']} flights on {r['workers']} process(es): to apogee {r['to_apogee_s']:.2f} s, "
          f"to the ground {r['to_ground_s']:.2f} s: x{r['ratio']:.2f} ({r['descent_ms_per_flight']:.2f} ms of "
          f"descent a flight; {r['landed']} landed; load {r['load_average']:.1f})")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
