"""Benchmark figure of a long thrust curve: a test stand's 100,000 rows against the shipped file.

The main rocket's motor curve is resampled onto ``rows`` points through the file's own knots (the
same piecewise-linear thrust, so the same flight), written as a RASP ``.eng`` file and flown with
:func:`~apogee_ctl.model.simulate.simulate`, interleaved with the shipped motor's flights. The
rows reach the compiled code as lookup tables (data), so a flight costs what the shipped motor's
costs; reading the file, building the model and compiling its steps once (cached) are reported
apart, as is the apogee difference.
"""
from __future__ import annotations

import dataclasses
import statistics
import tempfile
import time
from pathlib import Path

import numpy as np

from apogee_ctl.model.config import RocketConfig
from apogee_ctl.model.dynamics import FlightModel, build_motor
from apogee_ctl.model.simulate import simulate

__all__ = ["LONG_CURVE_ROWS", "write_resampled_curve", "long_curve_figures", "format_curve"]

LONG_CURVE_ROWS = 100_000  #: rows of the benchmark's thrust curve [-]


def write_resampled_curve(cfg: RocketConfig, rows: int, path: Path) -> Path:
    """Write ``cfg``'s motor curve resampled onto ``rows`` points (the file's knots kept) as RASP.

    Parameters
    ----------
    cfg : RocketConfig
        The rocket whose motor is resampled.
    rows : int
        Points of the written curve [-].
    path : Path
        The ``.eng`` file to write.

    Returns
    -------
    Path
        ``path``.
    """
    eng = build_motor(cfg).eng
    t, f = np.asarray(eng.time_s), np.asarray(eng.thrust_N)
    tt = np.union1d(t, np.linspace(t[0], t[-1], max(rows - t.size + 2, 2)))
    body = "\n".join(f"{a:.12f} {b:.12f}" for a, b in zip(tt, np.interp(tt, t, f)))
    path.write_text(f"; {eng.name} resampled onto {tt.size} rows\nLong{tt.size} {eng.diameter_m * 1e3:.1f} "
                    f"{eng.length_m * 1e3:.1f} 0 {eng.propellant_mass_kg!r} {eng.total_mass_kg!r} X\n{body}\n")
    return path


def long_curve_figures(cfg: RocketConfig, rows: int = LONG_CURVE_ROWS, reps: int = 20, pair=None) -> dict:
    """A flight with a ``rows``-row thrust curve beside the shipped curve's flight.

    Parameters
    ----------
    cfg : RocketConfig
        The rocket (its motor file is the shipped curve).
    rows : int
        Rows of the long curve [-].
    reps : int
        Flights of each, interleaved [-].
    pair : callable
        :func:`apogee_ctl.bench.bench.pair` (interleaved timing).

    Returns
    -------
    dict
        Medians [ms], their ratio, the first flight's reading, building and compiling times [s]
        and the apogee difference [m].
    """
    with tempfile.TemporaryDirectory() as tmp:
        path = write_resampled_curve(cfg, rows, Path(tmp) / "long.eng")
        t0 = time.perf_counter()
        long = FlightModel.from_config(dataclasses.replace(cfg, motor=dataclasses.replace(cfg.motor, file=str(path))))
        t1 = time.perf_counter()
        simulate(long)
        t2 = time.perf_counter()
    ship = FlightModel.from_config(cfg)
    simulate(ship)
    tl, _, rl, ts, _, rs = pair(lambda: simulate(long), reps, lambda: simulate(ship), reps)
    ms_long, ms_ship = 1e3 * statistics.median(tl), 1e3 * statistics.median(ts)
    return {"rows": len(long.motor.eng.time_s), "shipped_rows": len(ship.motor.eng.time_s),
            "read_and_build_s": t1 - t0, "first_flight_s": t2 - t1, "flight_ms_median": ms_long,
            "shipped_flight_ms_median": ms_ship, "ratio": ms_long / ms_ship,
            "apogee_diff_m": rl.apogee_agl_m - rs.apogee_agl_m, "reps": reps}


def format_curve(c: dict | None) -> list[str]:
    """The long-curve figure as one printed line."""
    if not c:
        return []
    return [f"thrust curve of {c['rows']} rows vs the shipped {c['shipped_rows']}: one flight "
            f"{c['flight_ms_median']:.2f} vs {c['shipped_flight_ms_median']:.2f} ms = {c['ratio']:.2f}x "
            f"(goal <= 2x); reading + model {c['read_and_build_s']:.1f} s, first flight (compiling, cached) "
            f"{c['first_flight_s']:.1f} s; apogee difference {c['apogee_diff_m'] * 1e3:.3f} mm"]
