"""Benchmark figures of one open-loop flight and of the steps it takes.

- one flight of the main rocket from the pad to apogee in one compiled call (the generated C
  truth, :class:`~apogee_ctl.fc_export.loop.OpenFlight`) against the same flight through
  :func:`~apogee_ctl.model.simulate.simulate` and against RocketPy when installed, timed
  interleaved in this process, each as a ratio with the load average beside it;
- its physical limit: the compiled right-hand side's cost (a quarter of an RK4 step) times the
  right-hand sides the flight evaluates (four per step, per substep in the coast), beside the
  one-call time;
- per shipped rocket: the steps chosen from its error, the steps per phase and the apogee's
  error against a tight reference (:func:`apogee_ctl.bench.bench_batch.step_error`).
"""
from __future__ import annotations

import os
import statistics
import time

from apogee_ctl.model.config import load_rocket
from apogee_ctl.model.dynamics import FlightModel
from apogee_ctl.model.shipped import shipped_rockets
from apogee_ctl.model.simulate import simulate, step_choice_of

from .bench_batch import step_cost_us, step_error

__all__ = ["GOAL_MS", "GOAL_OVER_ROCKETPY", "one_flight_figures", "step_table", "format_steps"]

GOAL_MS = 1.0               #: one open-loop flight in one compiled call, at most [ms]
GOAL_OVER_ROCKETPY = 200.0  #: and at least this many times faster than RocketPy [-]


def _ms(ts) -> float:
    return 1e3 * statistics.median(ts)


def one_flight_figures(model: FlightModel, pair, reps: int = 50, rocketpy_flight=None, rocketpy_reps: int = 5) -> dict:
    """One open-loop flight in one compiled call, beside ``simulate`` and RocketPy, and its limit.

    Parameters
    ----------
    model : FlightModel
        The rocket (Calisto for the RocketPy figure).
    pair : callable
        :func:`apogee_ctl.bench.bench.pair` (interleaved timing).
    reps : int
        One-call flights timed [-].
    rocketpy_flight : callable, optional
        Flies RocketPy's same rocket once.
    rocketpy_reps : int
        RocketPy flights timed [-].

    Returns
    -------
    dict
        Medians [ms] (wall and CPU), ratios, load averages, steps, right-hand-side cost [us] and limit [ms].
    """
    from apogee_ctl.fc_export.loop import OpenFlight
    of = OpenFlight(model)
    of()
    simulate(model)
    c = step_choice_of(model)
    out = {"rocket": model.cfg.name, "load_average_start": os.getloadavg()[0],
           "dt_boost_s": c.dt_boost_s, "dt_coast_s": c.dt_coast_s, "boost_steps": c.boost_steps,
           "coast_steps": c.coast_steps, "coast_substeps": c.coast_substeps}
    to, co, (ap, _), ts, cs, res = pair(of, reps, lambda: simulate(model), max(1, reps // 5))
    out.update(one_call_ms=_ms(to), one_call_cpu_ms=_ms(co), simulate_ms=_ms(ts), simulate_cpu_ms=_ms(cs),
               simulate_over_one_call=_ms(ts) / _ms(to), apogee_one_call_m=ap, apogee_simulate_m=res.apogee_agl_m)
    rhs = step_cost_us(model) / 4.0
    evaluations = 4 * (c.boost_steps + c.coast_steps)     # the C truth steps the coast without substeps
    out.update(rhs_cost_us=rhs, rhs_evaluations=evaluations, limit_ms=rhs * evaluations / 1e3)
    out["one_call_over_limit"] = out["one_call_cpu_ms"] / out["limit_ms"]
    out["rocketpy_ms"] = out["rocketpy_over_one_call"] = None
    if rocketpy_flight is not None:
        to, _, _, tr, cr, fl = pair(of, 5 * rocketpy_reps, rocketpy_flight, rocketpy_reps)
        out.update(rocketpy_ms=_ms(tr), rocketpy_cpu_ms=_ms(cr), one_call_ms_beside_rocketpy=_ms(to),
                   rocketpy_over_one_call=_ms(tr) / _ms(to), rocketpy_reps=rocketpy_reps)
    out["load_average_end"] = os.getloadavg()[0]
    return out


def step_table(names=None) -> list[dict]:
    """:func:`~apogee_ctl.bench.bench_batch.step_error` of every shipped rocket (or of ``names``).

    Parameters
    ----------
    names : sequence of str, optional
        Shipped rocket names; all when omitted.

    Returns
    -------
    list of dict
        One row per rocket.
    """
    rows = []
    for r in shipped_rockets():
        if names is None or r.name in names:
            t0 = time.perf_counter()
            row = step_error(FlightModel.from_config(load_rocket(r.path)))
            rows.append({"name": r.name, **row, "s": time.perf_counter() - t0})
    return rows


def format_steps(one: dict | None, table: list | None) -> list[str]:
    """Printed lines of :func:`one_flight_figures` and :func:`step_table`."""
    lines = []
    if one:
        rp = one.get("rocketpy_over_one_call")
        lines.append(
            f"one open-loop flight ({one['rocket']}) in one compiled call: {one['one_call_ms']:.3f} ms "
            f"({one['one_call_cpu_ms']:.3f} ms CPU; goal <= {GOAL_MS:g} ms), simulate {one['simulate_ms']:.2f} ms = "
            f"{one['simulate_over_one_call']:.1f}x" + (
                f", RocketPy {one['rocketpy_ms']:.1f} ms = {rp:.0f}x (goal >= {GOAL_OVER_ROCKETPY:.0f}x)" if rp else
                ", RocketPy not run") +
            f"; load average {one['load_average_start']:.1f} -> {one['load_average_end']:.1f}")
        lines.append(
            f"  physical limit: {one['boost_steps']} boost + {one['coast_steps']} coast steps x 4 right-hand sides x "
            f"{one['rhs_cost_us']:.2f} us = {one['limit_ms']:.3f} ms; the call spends {one['one_call_over_limit']:.2f}x "
            f"the limit (steps {one['dt_boost_s']} / {one['dt_coast_s']} s chosen from the apogee's error)")
    for r in table or []:
        lines.append(f"  steps {r['name']:<16} {r['dt_boost_s']:.3f} / {r['dt_coast_s']:.3f} s: {r['boost_steps']:4d} boost + "
                     f"{r['coast_steps']:4d} coast (x{r['coast_substeps']}); apogee {r['apogee_m']:.3f} m, "
                     f"{r['apogee_error_m'] * 1e3:+.2f} mm from the flight at {r['tight_steps_s'][0]} / {r['tight_steps_s'][1]} s")
    return lines
