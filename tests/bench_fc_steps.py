"""The flight computer's step time, stated: ``python tests/bench_fc_steps.py [FLIGHTS]``.

The generated C flight computer flown in the C closed loop (:func:`apogee_ctl.fc_export.loop.fly_loop`,
20 Hz, dispersed flights, the default sensors) at the target and at two unreachable ones (below
the full-brake apogee and above the unbraked one, where each step skips the QP). Each call of
``apc_step`` is timed by the thread's CPU time (what a board running nothing else would spend;
a shared machine's wall clock adds whatever else runs); per case: the median and the largest
step, unlocked (the controller's real-time iterations) and locked (the pad, the boost and the
settling after burnout, where the first plan is made), and the largest over the median.
The QP's iterations a step (``qrqp``'s, at most ``MpcSettings.qp_max_iter``) are counted by the
Python flight computer flown on the same flights (the same QP as the C one: its commands agree
to 1e-9 rad, tests/test_fc_export.py), with the QPs stopped at the cap (each a fallback).
Timings are printed, never asserted (they are this machine's).
"""
from __future__ import annotations

import os
import sys
from pathlib import Path

import numpy as np

HERE = Path(__file__).resolve().parent
sys.path.insert(0, str(HERE.parent))

from apogee_ctl import FlightModel, load_rocket  # noqa: E402
from apogee_ctl.control.mpc import MpcSettings  # noqa: E402
from apogee_ctl.fc_export.loop import fly_loop  # noqa: E402
from apogee_ctl.flight import dispersed_samples, fly, make_controller  # noqa: E402

MODEL = FlightModel.from_config(load_rocket(HERE.parent / "models" / "roro1_airbrakes.toml"))
TARGETS = {"target 3048 m": 3048.0, "unreachable (2000 m)": 2000.0, "unreachable (3600 m)": 3600.0}


def qp_iterations(p, target, seed, settings=MpcSettings()):
    """The Python flight computer's QP iterations of each QP of one flight, and its QPs stopped
    at the cap (:class:`~apogee_ctl.control.mpc.Nmpc`'s ``qp_iters``, ``qp_capped``)."""
    ctrl = make_controller("mpc", MODEL, target, mpc_settings=settings)
    fly(MODEL, p, ctrl, target, 20.0, seed=seed)
    return np.asarray(ctrl.nmpc.qp_iters, int), ctrl.nmpc.qp_capped


def main(flights: int = 20):
    samples = dispersed_samples(MODEL, flights + 2, 11)
    worst, ratios = 0.0, {}
    print(f"load average {os.getloadavg()[0]:.1f}; QP iteration cap {MpcSettings().qp_max_iter}, warm start "
          f"{MpcSettings().qp_warm_start}", flush=True)
    for name, target in TARGETS.items():
        unlocked, locked, iters, capped = [], [], [], 0
        for i, p in enumerate(samples):
            try:
                f = fly_loop(MODEL, p, target, 20.0, seed=[11, i])
                it, cp = qp_iterations(p, target, [11, i])
            except Exception:          # a dispersed flight the truth cannot fly (no brakes either)
                continue
            lk = f.log["locked"] > 0.5
            unlocked.append(f.step_ms)
            locked.append(1e3 * f.log["step_s"][lk] if "step_s" in f.log else np.zeros(0))
            iters.append(it)
            capped += cp
        u, lo, it = np.concatenate(unlocked), np.concatenate(locked), np.concatenate(iters)
        worst = max(worst, u.max(), lo.max(initial=0.0))
        ratios[name] = u.max() / np.median(u)
        its = (f"QP iterations a QP: median {np.median(it):.0f}, mean {it.mean():.2f}, p99 {np.percentile(it, 99):.0f}, "
               f"max {it.max()} over {len(it)} QPs, {capped} at the cap") if len(it) else "no QP"
        print(f"{name:22s} unlocked steps: median {np.median(u):.3f} ms, max {u.max():.3f} ms ({ratios[name]:.1f}x "
              f"the median); locked: max {lo.max(initial=0.0):.3f} ms ({lo.max(initial=0.0) / np.median(u):.1f}x)  "
              f"[{len(unlocked)} flights]; {its}", flush=True)
    print(f"worst-case step over the cases: {worst:.3f} ms; the largest unlocked step over the median "
          f"{max(ratios.values()):.1f}x ({', '.join(f'{k}: {v:.1f}x' for k, v in ratios.items())})")


if __name__ == "__main__":
    main(int(sys.argv[1]) if len(sys.argv) > 1 else 20)
