"""The flight computer's step time, stated: ``python tests/bench_fc_steps.py [FLIGHTS]``.

The generated C flight computer flown in the C closed loop (:func:`apogee_ctl.fc_export.loop.fly_loop`,
20 Hz, dispersed flights, the default sensors) at the target and at two unreachable ones (below
the full-brake apogee and above the unbraked one, where each step skips the QP). Each call of
``apc_step`` is timed by the thread's CPU time (what a board running nothing else would spend;
a shared machine's wall clock adds whatever else runs); per case: the median and the largest
step, unlocked (the controller's real-time iterations) and locked (the pad, the boost and the
settling after burnout, where the first plan is made), and the largest over the median.
Timings are printed, never asserted (they are this machine's).
"""
from __future__ import annotations

import sys
from pathlib import Path

import numpy as np

HERE = Path(__file__).resolve().parent
sys.path.insert(0, str(HERE.parent))

from apogee_ctl import FlightModel, load_rocket  # noqa: E402
from apogee_ctl.fc_export.loop import fly_loop  # noqa: E402
from apogee_ctl.flight import dispersed_samples  # noqa: E402

MODEL = FlightModel.from_config(load_rocket(HERE.parent / "models" / "roro1_airbrakes.toml"))
TARGETS = {"target 3048 m": 3048.0, "unreachable (2000 m)": 2000.0, "unreachable (3600 m)": 3600.0}


def main(flights: int = 20):
    samples = dispersed_samples(MODEL, flights + 2, 11)
    worst = 0.0
    for name, target in TARGETS.items():
        unlocked, locked = [], []
        for i, p in enumerate(samples):
            try:
                f = fly_loop(MODEL, p, target, 20.0, seed=[11, i])
            except Exception:          # a dispersed flight the truth cannot fly (no brakes either)
                continue
            lk = f.log["locked"] > 0.5
            unlocked.append(f.step_ms)
            locked.append(1e3 * f.log["step_s"][lk] if "step_s" in f.log else np.zeros(0))
        u, lo = np.concatenate(unlocked), np.concatenate(locked)
        worst = max(worst, u.max(), lo.max(initial=0.0))
        print(f"{name:22s} unlocked steps: median {np.median(u):.3f} ms, max {u.max():.3f} ms ({u.max() / np.median(u):.1f}x "
              f"the median); locked: max {lo.max(initial=0.0):.3f} ms  [{len(unlocked)} flights]", flush=True)
    print(f"worst-case step over the cases: {worst:.3f} ms")


if __name__ == "__main__":
    main(int(sys.argv[1]) if len(sys.argv) > 1 else 20)
