"""Benchmark figures of the design search on the shipped RORO1 with air brakes, on both cores.

- the plates-and-ballast search (``apogee-ctl design models/roro1_airbrakes.toml --target 3048
  --preset realistic``) and the joint search the readiness report falls back on (motor, fin span,
  ballast, plate width, ``--lighter``), each on two local processes: the wall time against the
  60 s goal, the load average beside it, the CPU time of every process (this one and its
  workers: this process's plus half the workers' is the wall time two idle cores would need, on
  a shared machine the wall time is the other users' too), the answer and its verified share;
- with ``--baseline FOLDER``: the same figures of another checkout of the package (e.g. the main
  branch before a change) measured in a child process in the same run, and the ratio of the
  wall and CPU times.

The compile cache is left as it is (a design's new airframes compile once, then load from the
cache): the compile time of this process's functions is given apart. ``python -m
apogee_ctl.bench.bench_design`` prints the figures alone; the file also runs as a script on another
checkout (``PYTHONPATH=FOLDER python bench_design.py --json OUT --quiet``), which is how the baseline is
measured.
"""
from __future__ import annotations

import argparse
import json
import os
import resource
import subprocess
import sys
import tempfile
import time
from dataclasses import replace
from pathlib import Path

__all__ = ["GOAL_S", "JOINT_VARY", "design_figures", "format_design"]

GOAL_S = 60.0         #: the goal's wall time of one rocket's design search [s]
JOINT_VARY = ("motor", "fin_span", "ballast", "plate_width")   #: the report's joint search


def _cpu_s() -> tuple[float, float]:
    """CPU time [s] of this process and of its ended children (the search's worker processes)."""
    me, kids = resource.getrusage(resource.RUSAGE_SELF), resource.getrusage(resource.RUSAGE_CHILDREN)
    return me.ru_utime + me.ru_stime, kids.ru_utime + kids.ru_stime


def _one(kind: str, runs: int, workers: int) -> dict:
    from apogee_ctl.design.joint import joint_search
    from apogee_ctl.design.search import DesignOptions, describe, search
    from apogee_ctl.model.config import load_rocket
    from apogee_ctl.model.shipped import models_dir
    from apogee_ctl.numerics import compiled
    cfg = load_rocket(models_dir() / "roro1_airbrakes.toml")
    opts = DesignOptions(target=3048.0, reachable=0.99, preset="realistic", runs=runs, seed=0)
    n0 = len(compiled.COMPILE_LOG)
    load, t0, c0 = os.getloadavg()[0], time.perf_counter(), _cpu_s()
    if kind == "joint":
        res = joint_search(cfg, replace(opts, vary=JOINT_VARY, lighter=True), workers)
    else:
        res = search(cfg, opts, workers)
    wall, (here, kids) = time.perf_counter() - t0, (b - a for a, b in zip(c0, _cpu_s()))
    cpu = here + kids
    r = res.recommended
    log = compiled.COMPILE_LOG[n0:]
    return {"kind": kind, "runs": runs, "workers": workers, "wall_s": wall, "cpu_s": cpu, "cpu_here_s": here, "cpu_workers_s": kids,
            "two_core_bound_s": cpu / 2, "idle_estimate_s": here + kids / 2,
            "load_average_start": load, "load_average_end": os.getloadavg()[0],
            "now_share": res.now.share, "recommended": None if r is None else describe(r, res.now),
            "verified_share": None if r is None else r.share, "answer": res.sentence(),
            "compile_s": sum(c[1] for c in log if not c[2]), "compiled": sum(1 for c in log if not c[2])}


def _baseline(folder: str, kinds, runs: int, workers: int, log) -> dict | None:
    """The same figures of the package in ``folder``, measured in a child process."""
    with tempfile.TemporaryDirectory() as tmp:
        out = Path(tmp) / "baseline.json"
        env = {**os.environ, "PYTHONPATH": str(Path(folder).resolve())}
        cmd = [sys.executable, str(Path(__file__).resolve()), "--runs", str(runs), "--workers", str(workers),
               "--kinds", ",".join(kinds), "--json", str(out), "--quiet"]
        log(f"design search of the package in {folder} (baseline) ...")
        p = subprocess.run(cmd, env=env, cwd=tmp, capture_output=True, text=True)
        if p.returncode != 0 or not out.is_file():
            log(f"baseline failed: {(p.stderr or p.stdout).strip().splitlines()[-1:] or ['no output']}")
            return None
        return json.loads(out.read_text())


def design_figures(quick: bool = False, runs: int | None = None, workers: int = 2, kinds=("plain", "joint"),
                   baseline: str | None = None, log=print) -> dict:
    """Measure the figures of the module docstring (``quick``: 40 flights, a check that it runs).

    Parameters
    ----------
    quick : bool
        40 dispersed flights instead of 500.
    runs : int, optional
        Dispersed flights (default 500, the command's default).
    workers : int
        Local processes.
    kinds : tuple of str
        ``plain`` (plates and ballast) and/or ``joint`` (motor, fins, ballast, plates).
    baseline : str, optional
        A folder holding another checkout of ``apogee_ctl``, measured the same way.
    log : callable
        Progress lines.

    Returns
    -------
    dict
        JSON-ready figures.
    """
    runs = runs or (40 if quick else 500)
    out: dict = {"goal_s": GOAL_S, "cpu_count": os.cpu_count(), "runs": runs}
    for kind in kinds:
        log(f"design search ({kind}) of RORO1 with air brakes: {runs} flights on {workers} processes ...")
        out[kind] = _one(kind, runs, workers)
    if baseline:
        base = _baseline(baseline, kinds, runs, workers, log)
        out["baseline"] = base
        if base:
            out["baseline_folder"] = str(baseline)
            for kind in kinds:
                if kind in base:
                    out[kind]["baseline_over_this_wall"] = base[kind]["wall_s"] / out[kind]["wall_s"]
                    out[kind]["baseline_over_this_cpu"] = base[kind]["cpu_s"] / out[kind]["cpu_s"]
    return out


def _line(f: dict, goal: float) -> str:
    rec = f["recommended"] or "none"
    share = "" if f["verified_share"] is None else f", {100 * f['verified_share']:.1f} % verified"
    return (f"{f['wall_s']:.1f} s wall (goal {goal:.0f} s), load average {f['load_average_start']:.1f} -> "
            f"{f['load_average_end']:.1f}; CPU {f['cpu_here_s']:.0f} s here + {f['cpu_workers_s']:.0f} s in the workers: "
            f"~{f['idle_estimate_s']:.0f} s on two idle cores; "
            f"compiled {f['compiled']} functions in {f['compile_s']:.1f} s here; now {100 * f['now_share']:.1f} %, "
            f"recommended: {rec}{share}")


def format_design(r: dict | None) -> list[str]:
    """Printed lines of :func:`design_figures`."""
    if not r:
        return []
    lines = []
    base = r.get("baseline") or {}
    for kind, label in (("plain", "plates and ballast"), ("joint", "motor, fins, ballast and plates")):
        f = r.get(kind)
        if not f:
            continue
        lines.append(f"design search, {label} ({f['runs']} flights, {f['workers']} processes): {_line(f, r['goal_s'])}")
        if kind in base:
            lines.append(f"  baseline ({r['baseline_folder']}): {_line(base[kind], r['goal_s'])}; "
                         f"x{f['baseline_over_this_wall']:.2f} wall, x{f['baseline_over_this_cpu']:.2f} CPU")
    return lines


def _main(argv=None) -> None:
    ap = argparse.ArgumentParser(description="design search of the shipped RORO1 with air brakes on two processes")
    ap.add_argument("--runs", type=int, default=None, help="dispersed flights (default 500; --quick 40)")
    ap.add_argument("--workers", type=int, default=2)
    ap.add_argument("--kinds", default="plain,joint", help="plain and/or joint (comma-separated)")
    ap.add_argument("--baseline", metavar="FOLDER", help="another checkout of the package, measured the same way")
    ap.add_argument("--json", metavar="OUT", help="write the figures as JSON")
    ap.add_argument("--quick", action="store_true")
    ap.add_argument("--quiet", action="store_true", help="no printed lines (the JSON only)")
    a = ap.parse_args(argv)
    kinds = tuple(k for k in a.kinds.split(",") if k)
    bad = [k for k in kinds if k not in ("plain", "joint")]
    if bad:
        ap.error(f"--kinds: expected plain and/or joint, found {', '.join(bad)}")
    r = design_figures(a.quick, a.runs, a.workers, kinds, a.baseline, log=(lambda s: None) if a.quiet else print)
    if a.json:
        Path(a.json).write_text(json.dumps(r, indent=1))
    if not a.quiet:
        print("\n".join(format_design(r)))


if __name__ == "__main__":
    _main()
