"""The exported C flight computer's goal table in two loops that are not ours: ``python tests/bench_fc_foreign.py``.

Each case is flown at 20 Hz over noise seeds in RocketPy's 6-DoF (the flight computer as its
air-brake controller) and in the independent simulator (tests/rocketpy_fc_loop.py); the
flight computer is ``apogee-ctl export-fc`` built with make and loaded with ctypes (one export
per target). One row per case and loop: |miss| median / p95 / max [m] on the target's scale,
the signed median miss, command reversals per flight (mean, max), commanded servo travel per
flight [deg] (mean), the median and the largest ``apc_step`` (thread CPU time, pad and locked
steps included) [ms], and the goals met (p95 |miss|, step <= 2 ms, reversals <= 10 on every flight).

Options: ``--scale geometric|altimeter`` (the target's scale), ``--play M`` (the command's play
in apogee [m], ``export-fc --play``; default 0, off), ``--seeds N`` (seeds 0..N-1,
default 20), ``--cases a,b`` (case names or their
numbers in ``--list``), ``--loops rocketpy,independent``, ``--json FILE`` (default
``bench_fc_foreign.json`` in the working folder): every flight is written there as it lands,
and a rerun with the same file flies only the flights it lacks, with the libraries exported
next to it (``FILE.libs/``); ``--fresh`` forgets both. A file flown before apogee_ctl/ or models/
changed (git) is refused unless ``--fresh`` or ``--keep``, and so is a library whose hash
differs from the file's. Slow (minutes): not part of the tests.
"""
from __future__ import annotations

import argparse
import json
import shutil
import subprocess
import sys
from pathlib import Path

import numpy as np

HERE = Path(__file__).resolve().parent
sys.path.insert(0, str(HERE))
sys.path.insert(0, str(HERE.parent))

from independent_sim import Hidden  # noqa: E402
from rocketpy_fc_loop import (RATE_HZ, FlightComputerC, Instruments, export_library, fly_independent_fc,  # noqa: E402
                              fly_rocketpy_fc)

TARGET = 3048.0
#: case -> (the truth's departures, the board's instruments, target [m], goal on the p95 |miss| [m] or None)
CASES = {
    "nominal": (Hidden(), Instruments(), TARGET, 1.5),
    "air +10 K (file's air)": (Hidden(air_temp_delta_K=10.0), Instruments(baro="file"), TARGET, 5.0),
    "air -10 K (file's air)": (Hidden(air_temp_delta_K=-10.0), Instruments(baro="file"), TARGET, 5.0),
    "standard-atmosphere altimeter": (Hidden(), Instruments(baro="standard"), TARGET, 5.0),
    "accel bias 0.3 m/s^2": (Hidden(), Instruments(accel_bias=0.3), TARGET, 5.0),
    "baro lag 0.2 s": (Hidden(), Instruments(baro_lag_s=0.2), TARGET, 5.0),
    "drag x1.08": (Hidden(drag_scale=1.08), Instruments(), TARGET, 5.0),
    "drag x0.92": (Hidden(drag_scale=0.92), Instruments(), TARGET, 5.0),
    "brake C_D x0.8": (Hidden(brake_cd0_scale=0.8), Instruments(), TARGET, 5.0),
    "thrust x0.96": (Hidden(thrust_scale=0.96), Instruments(), TARGET, 5.0),
    "mass x1.05": (Hidden(mass_scale=1.05), Instruments(), TARGET, 5.0),
    "unreachable (target 2000 m)": (Hidden(), Instruments(), 2000.0, None),
    "unreachable (target 3600 m)": (Hidden(), Instruments(), 3600.0, None),
}
LOOPS = {"rocketpy": fly_rocketpy_fc, "independent": fly_independent_fc}
GOAL_STEP_MS, GOAL_REVERSALS = 2.0, 10


def _commit() -> str:
    try:
        head = subprocess.run(["git", "rev-parse", "--short", "HEAD"], cwd=HERE, capture_output=True, text=True).stdout.strip()
        dirty = subprocess.run(["git", "status", "--porcelain", "apogee_ctl"], cwd=HERE.parent, capture_output=True,
                               text=True).stdout.strip()
        return head + ("+dirty" if dirty else "")
    except OSError:
        return "?"


def _sources_changed(commit: str) -> bool:
    """Whether apogee_ctl/ or models/ differ from ``commit`` (uncommitted changes included)."""
    base = commit.replace("+dirty", "")
    res = subprocess.run(["git", "diff", "--quiet", base, "--", "apogee_ctl", "models"], cwd=HERE.parent,
                         capture_output=True)
    return commit.endswith("+dirty") or res.returncode != 0


def _select(spec: str | None) -> list[str]:
    names = list(CASES)
    if not spec:
        return names
    out = []
    for tok in (t.strip() for t in spec.split(",") if t.strip()):
        if tok.isdigit() and int(tok) < len(names):
            out.append(names[int(tok)])
        elif tok in CASES:
            out.append(tok)
        else:
            hits = [n for n in names if tok.lower() in n.lower()]
            if not hits:
                raise SystemExit(f"--cases: no case {tok!r} (see --list)")
            out += hits
    return list(dict.fromkeys(out))


def _load(path: Path, fresh: bool) -> dict:
    if fresh:
        path.unlink(missing_ok=True)
        shutil.rmtree(path.with_suffix(path.suffix + ".libs"), ignore_errors=True)
    if path.exists():
        return json.loads(path.read_text())
    return {"rate_hz": RATE_HZ, "commit": _commit(), "libraries": {}, "flights": {}, "play_m": 0.0}


def _library(db: dict, libs: Path, target: float) -> FlightComputerC:
    fc = FlightComputerC(export_library(libs / f"target_{target:g}", target=target, rate_hz=RATE_HZ,
                                        play_m=db.get("play_m", 0.0)))
    known = db["libraries"].get(f"{target:g}")
    if known is not None and known != fc.sha256:
        raise SystemExit(f"the library for {target:g} m differs from the one {db.get('commit')} flew: rerun with --fresh")
    db["libraries"][f"{target:g}"] = fc.sha256
    return fc


def row(name: str, loop: str, flights: list[dict], scale: str = "geometric") -> str:
    """One printed line of the table; the miss on ``scale`` (``geometric``: the true height above
    the pad, ``altimeter``: a standard-atmosphere altimeter zeroed on the pad)."""
    _, _, target, goal = CASES[name]
    m = np.array([f["apogee_m" if scale == "geometric" else "apogee_altimeter_m"] - target for f in flights])
    e = np.abs(m)
    rev = [f["reversals"] for f in flights]
    p95 = float(np.percentile(e, 95))
    step = max(f["step_ms_max"] for f in flights)
    flags = [f"miss {'ok' if p95 <= goal else 'NO'}" if goal is not None else "miss -",
             f"step {'ok' if step <= GOAL_STEP_MS else 'NO'}", f"rev {'ok' if max(rev) <= GOAL_REVERSALS else 'NO'}"]
    return (f"{name:30s} {loop:11s} n={len(flights):2d} miss med {np.median(m):+7.1f} |miss| med {np.median(e):6.1f} "
            f"p95 {p95:6.1f} max {e.max():6.1f} m  rev {np.mean(rev):4.0f} (max {max(rev):3d})  "
            f"travel {np.mean([f['travel_deg'] for f in flights]):5.0f} deg  "
            f"step med/max {np.median([f['step_ms_median'] for f in flights]):4.2f}/{step:5.2f} ms  "
            f"[goal p95 {'-' if goal is None else f'{goal:g}'} m: {', '.join(flags)}]")


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--seeds", type=int, default=20)
    ap.add_argument("--cases", default=None, help="comma-separated names, parts of names or numbers (see --list)")
    ap.add_argument("--loops", default="rocketpy,independent")
    ap.add_argument("--json", default="bench_fc_foreign.json")
    ap.add_argument("--scale", choices=("geometric", "altimeter"), default="geometric",
                    help="the target's scale the miss is measured on (default geometric)")
    ap.add_argument("--play", type=float, default=0.0, help="the command's play in apogee [m] (export-fc --play; default 0)")
    ap.add_argument("--fresh", action="store_true", help="forget the JSON's flights and the exported libraries")
    ap.add_argument("--keep", action="store_true", help="resume even if the flight computer's sources changed")
    ap.add_argument("--list", action="store_true", help="list the cases and stop")
    args = ap.parse_args(argv)
    if args.list:
        for i, n in enumerate(CASES):
            print(i, n)
        return 0
    loops = [s.strip() for s in args.loops.split(",") if s.strip()]
    bad = [s for s in loops if s not in LOOPS]
    if bad:
        raise SystemExit(f"--loops: unknown {', '.join(bad)} (expected {', '.join(LOOPS)})")
    path = Path(args.json)
    db = _load(path, args.fresh)
    if not db["flights"]:
        db["play_m"] = args.play
    elif db.get("play_m", 0.0) != args.play:
        raise SystemExit(f"{path} was flown with a play of {db.get('play_m', 0.0):g} m, not {args.play:g}: --fresh or "
                         "another --json")
    if db["flights"] and not args.keep and _sources_changed(db.get("commit", "")):
        raise SystemExit(f"{path} was flown at {db.get('commit')}; the flight computer's sources (apogee_ctl/, "
                         f"models/) have changed since (now {_commit()}): --fresh to fly it again, --keep to resume")
    libs = path.with_suffix(path.suffix + ".libs")
    fcs: dict = {}
    names = _select(args.cases)
    for name in names:
        hidden, ins, target, _ = CASES[name]
        for loop in loops:
            rows = []
            for seed in range(args.seeds):
                key = f"{loop}|{name}|{seed}"
                if key not in db["flights"]:
                    if target not in fcs:
                        fcs[target] = _library(db, libs, target)
                    f = LOOPS[loop](fcs[target], hidden, ins, seed=seed, target=target, rate_hz=RATE_HZ)
                    db["flights"][key] = f.summary()
                    path.write_text(json.dumps(db, indent=1))
                rows.append(db["flights"][key])
            print(row(name, loop, rows, args.scale), flush=True)
    return 0


if __name__ == "__main__":
    sys.exit(main())
