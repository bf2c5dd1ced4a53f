"""The flight computer's step time, stated: ``python tests/bench_fc_steps.py [FLIGHTS] [REPLAYS]``.

The generated C flight computer flown in the C closed loop (:func:`apogee_ctl.fc_export.loop.fly_loop`,
20 Hz, dispersed flights, the default sensors) at the target and at two unreachable ones (below
the full-brake apogee and above the unbraked one, where each step skips the QP). Each call of
``apc_step`` is run ``REPLAYS`` times (default 7) from the same saved state and timed by the
least of their thread CPU times: the step's own cost, not the preemptions of a shared host (the
commands are those of a flight flown once). Per case: the median, 99th percentile and largest
step, unlocked (the controller's real-time iterations) and locked (the pad, the boost and the
settling after burnout, where the first plan is made), the largest over the unlocked median, and
how long before the unlock the first plan was made.
The QP's iterations a step (``qrqp``'s, at most ``MpcSettings.qp_step_iter``) are counted by the
Python flight computer flown on the same flights (the same QP as the C one: its commands agree
to 1e-9 rad, tests/test_fc_export.py), with the steps held for a QP gone on with the next step.
The cost of one QP iteration against one roll-out with its Jacobian, in isolation: operation
counts (CasADi's instructions of the expanded roll-out, the KKT's sparse QR:
:func:`apogee_ctl.control.qp.iteration_operations`) and the least CPU time of 200 calls
(the compiled roll-out; ``qrqp`` on a recorded QP at 1 and at 17 iterations).
Timings are printed, never asserted (they are this machine's).
"""
from __future__ import annotations

import os
import sys
import time
from pathlib import Path

import numpy as np

HERE = Path(__file__).resolve().parent
sys.path.insert(0, str(HERE.parent))

from apogee_ctl import FlightModel, load_rocket  # noqa: E402
from apogee_ctl.control.mpc import MpcSettings, Nmpc, _roll_function  # noqa: E402
from apogee_ctl.control.qp import iteration_operations, qp_constraint_sparsity  # noqa: E402
from apogee_ctl.fc_export.loop import fly_loop  # noqa: E402
from apogee_ctl.flight import dispersed_samples, fly, make_controller  # noqa: E402

MODEL = FlightModel.from_config(load_rocket(HERE.parent / "models" / "roro1_airbrakes.toml"))
TARGETS = {"target 3048 m": 3048.0, "unreachable (2000 m)": 2000.0, "unreachable (3600 m)": 3600.0}


def qp_iterations(p, target, seed, settings=MpcSettings(), record=None):
    """The Python flight computer's QP iterations of each QP call of one flight (a step's), its
    steps held for a QP gone on with the next step and its QPs stopped at the cap
    (:class:`~apogee_ctl.control.mpc.Nmpc`'s ``qp_iters``, ``qp_resumed``, ``qp_capped``);
    ``record``: a list given each QP's inputs with its iterations."""
    ctrl = make_controller("mpc", MODEL, target, mpc_settings=settings)
    if record is not None:
        qp = ctrl.nmpc._qp

        class Recorded:
            def __call__(self, **kw):
                sol = qp(**kw)
                record.append((kw, int(qp.stats()["iter_count"])))
                return sol

            def stats(self):
                return qp.stats()
        ctrl.nmpc._qp = Recorded()
    fly(MODEL, p, ctrl, target, 20.0, seed=seed)
    return np.asarray(ctrl.nmpc.qp_iters, int), ctrl.nmpc.qp_resumed, ctrl.nmpc.qp_capped


def first_plan_before_unlock_s(log) -> float:
    """How long before the brakes unlock the C flight computer made its first plan (negative:
    after), from a :func:`~apogee_ctl.fc_export.loop.fly_loop` log: the unlock is the first
    unlocked step after the launch, the plan's the first step with ``has_plan`` [s]."""
    t, unlocked = log["t"], log["locked"] < 0.5
    t_unlock = t[np.nonzero(unlocked & (t > 0.0))[0][0]]
    return float(t_unlock - t[np.nonzero(log["has_plan"] > 0.5)[0][0]])


def least_time_ms(f, k: int = 200) -> float:
    """The least thread CPU time of ``k`` calls of ``f`` [ms]."""
    best = float("inf")
    for _ in range(k):
        t0 = time.thread_time()
        f()
        best = min(best, time.thread_time() - t0)
    return 1e3 * best


def costs_in_isolation(record) -> None:
    """One QP iteration against one roll-out with its Jacobian: operation counts and CPU times."""
    s = MpcSettings()
    N = s.n_intervals
    nm = Nmpc(MODEL, 3048.0, s)
    os.environ["APOGEE_CTL_NO_COMPILE"] = "1"
    try:
        roll_ops = _roll_function(MODEL, N, s.substeps)[0].expand().n_instructions()
    finally:
        del os.environ["APOGEE_CTL_NO_COMPILE"]
    it_ops = iteration_operations(qp_constraint_sparsity(N, False))
    print(f"operations: roll-out with its Jacobian {roll_ops}, one QP iteration {it_ops} ({roll_ops / it_ops:.1f} "
          f"iterations a roll-out); the worst step (the roll-out and {s.qp_step_cap()} iterations) "
          f"{(roll_ops + s.qp_step_cap() * it_ops) / roll_ops:.2f}x a step without a QP")
    pv = np.r_[1500.0, 30.0, 150.0, 0.2, 0.0, 0.0]
    t_roll = least_time_ms(lambda: nm._roll(pv, np.full(N, 0.3), 12.0))
    one = next((kw for kw, n in record if n == 1), None)
    many = max(record, key=lambda r: r[1], default=(None, 0))
    line = f"CPU (least of 200 calls, Python calling the compiled code): roll-out with its Jacobian {t_roll:.3f} ms"
    if one is not None and many[1] > 1:
        qp = nm._qp
        t1, tn = least_time_ms(lambda: qp(**one)), least_time_ms(lambda: qp(**many[0]))
        per = (tn - t1) / (many[1] - 1)
        line += (f"; a QP of 1 iteration {t1:.3f} ms, of {many[1]} {tn:.3f} ms: {1e3 * per:.1f} us an iteration "
                 f"({t_roll / per:.1f} iterations a roll-out)")
    print(line, flush=True)


def main(flights: int = 20, replays: int = 7):
    samples = dispersed_samples(MODEL, flights + 2, 11)
    s = MpcSettings()
    worst, ratios, record = 0.0, {}, []
    print(f"load average {os.getloadavg()[0]:.1f}; QP iterations at most {s.qp_step_cap()} a step ({s.qp_step_cap(True)} a step of the "
          f"first plan), {s.qp_max_iter} a QP; "
          f"warm start {s.qp_warm_start}; each step the least of {replays} runs from its state", flush=True)
    for name, target in TARGETS.items():
        unlocked, locked, iters, resumed, capped, before = [], [], [], 0, 0, []
        for i, p in enumerate(samples):
            try:
                f = fly_loop(MODEL, p, target, 20.0, seed=[11, i], replays=replays)
                it, rs, cp = qp_iterations(p, target, [11, i], record=record if len(record) < 4000 else None)
            except Exception:          # a dispersed flight the truth cannot fly (no brakes either)
                continue
            lk = f.log["locked"] > 0.5
            before.append(first_plan_before_unlock_s(f.log))
            unlocked.append(f.step_ms)
            locked.append(1e3 * f.log["step_s"][lk])
            iters.append(it)
            resumed += rs
            capped += cp
        u, lo, it = np.concatenate(unlocked), np.concatenate(locked), np.concatenate(iters)
        med = np.median(u)
        worst = max(worst, u.max(), lo.max(initial=0.0))
        ratios[name] = max(u.max(), lo.max(initial=0.0)) / med
        its = (f"QP iterations a step: median {np.median(it):.0f}, mean {it.mean():.2f}, p99 {np.percentile(it, 99):.0f}, "
               f"max {it.max()} over {len(it)} QP calls, {resumed} steps held for a QP gone on, {capped} QPs at the cap"
               if len(it) else "no QP")
        print(f"{name:22s} unlocked steps: median {med:.3f} ms, p99 {np.percentile(u, 99):.3f} ms, max {u.max():.3f} ms "
              f"({u.max() / med:.2f}x the median); locked: max {lo.max(initial=0.0):.3f} ms ({lo.max(initial=0.0) / med:.2f}x)"
              f"  [{len(unlocked)} flights]; {its}; the first plan made {np.min(before):.2f}-{np.max(before):.2f} s "
              f"before the unlock", flush=True)
    print(f"worst-case step over the cases: {worst:.3f} ms; the largest step over its case's unlocked median "
          f"{max(ratios.values()):.2f}x ({', '.join(f'{k}: {v:.2f}x' for k, v in ratios.items())})", flush=True)
    costs_in_isolation(record)


if __name__ == "__main__":
    main(int(sys.argv[1]) if len(sys.argv) > 1 else 20, int(sys.argv[2]) if len(sys.argv) > 2 else 7)
