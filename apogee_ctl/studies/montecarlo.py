"""Monte Carlo flights (seed section 4.5): dispersed parameters, many flights, apogee statistics.

All samples are drawn up front from the seed (:func:`~apogee_ctl.model.dispersion.draw_samples`), and
each flight is deterministic, so the results do not depend on the number of workers or on where
the flights run: in this process (``workers=1``), on local processes (default, one model built
per worker) or on a Dask cluster (``scheduler="tcp://HOST:PORT"`` or a ``distributed.Client``).
"""
from __future__ import annotations

import csv
import math
import os
import time
from dataclasses import dataclass
from pathlib import Path
from typing import Callable

import numpy as np
from tqdm import tqdm

from apogee_ctl.model.accept import rocket_config
from apogee_ctl.model.batch import fly_batch
from apogee_ctl.model.dispersion import Dispersion, draw_samples, study_dispersion
from apogee_ctl.model.dynamics import FlightModel
from apogee_ctl.errors import ModelError, SolverError
from .runner import StudyRunner, remember_model, worker_model
from apogee_ctl.model.simulate import BrakeSchedule, BrakeStep, simulate
from apogee_ctl.model.descent import descend
from apogee_ctl.model.landing import landing_dispersion

__all__ = ["OUTPUT_COLUMNS", "LANDING_COLUMNS", "PERCENTILES", "MonteCarloResult", "descent_columns", "descent_row",
           "run_montecarlo"]

#: Per-flight outputs, in table order.
OUTPUT_COLUMNS = ("apogee_agl_m", "t_apogee_s", "apogee_east_m", "apogee_north_m", "v_rail_exit_mps", "v_max_mps")
#: Per-flight outputs of the descent (a rocket with ``[[recovery]]``), before one rate per device.
LANDING_COLUMNS = ("t_landing_s", "landing_east_m", "landing_north_m", "drift_m", "landing_rate_mps")


def descent_columns(cfg) -> tuple:
    """The descent's per-flight columns of a rocket: :data:`LANDING_COLUMNS` and the descent rate
    under each device ``rate_<name>_mps``; none without recovery devices."""
    if not cfg.recovery:
        return ()
    return LANDING_COLUMNS + tuple(f"rate_{d.name}_mps" for d in cfg.recovery)


def descent_row(model, p, t_apogee: float, s_apogee) -> tuple[list, str]:
    """The descent columns (:func:`descent_columns`) of one flight from its apogee state
    (:func:`~apogee_ctl.model.descent.descend`) and its error ("" when it landed)."""
    cfg = model.cfg
    try:
        d = descend(model, p, t_apogee, s_apogee)
    except (SolverError, ModelError) as exc:
        return [math.nan] * len(descent_columns(cfg)), f"descent: {exc}"
    return [d.t_landing_s, d.landing_east_m, d.landing_north_m, d.drift_m, d.landing_rate_mps,
            *(d.rate_under(dev.name) for dev in cfg.recovery)], ""


PERCENTILES = (1, 5, 25, 50, 75, 95, 99)


@dataclass(frozen=True)
class MonteCarloResult:
    """The flights of one Monte Carlo study.

    ``values`` holds the drawn quantities (each in its own unit, see
    :data:`~apogee_ctl.model.dispersion.QUANTITIES`), ``P`` the model parameter matrix
    (``runs x n_params``), ``out`` the per-flight outputs (:data:`OUTPUT_COLUMNS`, NaN where the
    flight failed) and ``errors`` the failure message per flight ("" when it flew).
    """

    rocket: str
    seed: int
    runs: int
    dispersion: Dispersion
    values: dict
    P: np.ndarray
    out: np.ndarray
    errors: tuple
    wall_s: float
    where: str
    columns: tuple = OUTPUT_COLUMNS  #: the names of ``out``'s columns (the descent's after the ascent's)
    range: object = None             #: the range's edge (:class:`~apogee_ctl.model.recovery.Range`) or None
    surface_wind: tuple = (0.0, 0.0)  #: mean wind at the pad over the flights, east, north [m/s]

    def column(self, name: str) -> np.ndarray:
        """An output or a drawn quantity by name."""
        if name in self.columns:
            return self.out[:, self.columns.index(name)]
        return self.values[name]

    @property
    def landed(self) -> np.ndarray:
        """Mask of the flights that were flown to the ground."""
        if "t_landing_s" not in self.columns:
            return np.zeros(self.runs, dtype=bool)
        return self.ok & np.isfinite(self.column("t_landing_s"))

    def landing(self) -> dict:
        """The landing points' figures (:func:`~apogee_ctl.model.landing.landing_dispersion`: ellipses
        of 68, 95, 99.7 %, their distance to the range's edge) and the descent's statistics; empty
        without recovery devices."""
        if "t_landing_s" not in self.columns:
            return {}
        ok = self.landed
        out = landing_dispersion(self.column("landing_east_m")[ok], self.column("landing_north_m")[ok], self.range)
        for name in self.columns[len(OUTPUT_COLUMNS):]:
            if name.startswith("rate_") or name in ("landing_rate_mps", "t_landing_s"):
                v = self.column(name)[ok]
                v = v[np.isfinite(v)]
                if len(v):
                    out[f"{name}_mean"] = float(v.mean())
                    out[f"{name}_min"] = float(v.min())
                    out[f"{name}_max"] = float(v.max())
        return out

    @property
    def ok(self) -> np.ndarray:
        """Mask of the flights that reached apogee."""
        return np.array([e == "" for e in self.errors], dtype=bool)

    def stats(self) -> dict:
        """Apogee statistics over the flights that reached apogee [m, s]."""
        ok = self.ok
        a = self.column("apogee_agl_m")[ok]
        drift = np.hypot(self.column("apogee_east_m"), self.column("apogee_north_m"))[ok]
        ta = self.column("t_apogee_s")[ok]
        s = {"runs": self.runs, "failed": int((~ok).sum()), "seed": self.seed}
        if len(a) == 0:
            return s
        s.update({
            "apogee_mean_m": float(a.mean()),
            "apogee_std_m": float(a.std(ddof=1)) if len(a) > 1 else 0.0,
            "apogee_min_m": float(a.min()),
            "apogee_max_m": float(a.max()),
            **{f"apogee_p{q:02d}_m": float(v) for q, v in zip(PERCENTILES, np.percentile(a, PERCENTILES))},
            "t_apogee_mean_s": float(ta.mean()),
            "t_apogee_std_s": float(ta.std(ddof=1)) if len(ta) > 1 else 0.0,
            "apogee_drift_mean_m": float(drift.mean()),
            "apogee_drift_p95_m": float(np.percentile(drift, 95)),
        })
        return s

    def summary(self) -> dict:
        """Statistics plus what was run (JSON-ready); ``landing`` with recovery devices."""
        out = {"rocket": self.rocket, **self.stats(), "wall_s": self.wall_s, "where": self.where,
               "dispersed": list(self.dispersion.names)}
        if "t_landing_s" in self.columns:
            out["landing"] = self.landing()
        return out

    def table(self) -> tuple[list, list]:
        """``(header, columns)``: run index, drawn quantities, outputs, error."""
        head = ["run", *self.values, *self.columns, "error"]
        cols = [np.arange(self.runs), *self.values.values(), *self.out.T, list(self.errors)]
        return head, cols

    def to_csv(self, path):
        """Write one row per flight."""
        head, cols = self.table()
        with open(path, "w", newline="") as fh:
            w = csv.writer(fh)
            w.writerow(head)
            for i in range(self.runs):
                w.writerow([c[i] if isinstance(c[i], (str, np.integer)) else f"{c[i]:.10g}" for c in cols])

    def to_parquet(self, path):
        """Write one row per flight as Parquet (needs ``pyarrow``)."""
        try:
            import pyarrow as pa
            import pyarrow.parquet as pq
        except ImportError:
            raise ModelError(str(path), "parquet", "writing Parquet needs pyarrow (pip install pyarrow)") from None
        head, cols = self.table()
        pq.write_table(pa.table({h: np.asarray(c) if h != "error" else list(c) for h, c in zip(head, cols)}), str(path))

    def plot(self, folder) -> list[Path]:
        """Apogee scatter (east/north) and apogee histogram (see :mod:`apogee_ctl.plotting.montecarlo`),
        and the landing points with their ellipses when the flights were flown to the ground."""
        from apogee_ctl.plotting.montecarlo import plot_montecarlo
        paths = plot_montecarlo(self, folder)
        if self.landed.any():
            from apogee_ctl.plotting.descent import plot_landing
            ok = self.landed
            paths.append(plot_landing(self.column("landing_east_m")[ok], self.column("landing_north_m")[ok],
                                      self.landing().get("ellipses", []), folder, self.range, self.surface_wind,
                                      f"{self.rocket}: landing points, {int(ok.sum())} of {self.runs} flights",
                                      "montecarlo_landing.png"))
        return paths


# ------------------------------------------------------------------------------ flights
def _fly(model, p, brake, controller_factory, dt, descent=True):
    cmd = controller_factory(model, p) if controller_factory is not None else brake
    n_desc = len(descent_columns(model.cfg)) if descent else 0
    try:
        r = simulate(model, p, brake=cmd, dt=dt)
    except SolverError as exc:
        return [math.nan] * (len(OUTPUT_COLUMNS) + n_desc), str(exc) or "solver failed"
    v = np.linalg.norm(r.x[:, 3:6], axis=1).max()
    row = [r.apogee_agl_m, r.t_apogee_s, r.x[-1, 0], r.x[-1, 1], r.v_rail_exit_mps, float(v)]
    if not n_desc:
        return row, ""
    land, err = descent_row(model, p, r.t_apogee_s, r.x[-1, 0:6])
    return row + land, err


def _run_chunk(cfg, brake, controller_factory, dt, descent, idx, P):
    """Fly the rows ``P`` (indices ``idx``); returns ``(idx, out rows, errors)``. Without a brake
    command the flights of the chunk are flown together in one compiled call per chunk of steps
    (:func:`~apogee_ctl.model.batch.fly_batch`, the same flights as one by one); a flight that
    fails there is flown alone, for the simulator's own message. With ``descent`` and recovery
    devices each flight goes on from its apogee state to the ground."""
    model = worker_model(cfg)
    if brake is None and controller_factory is None:
        b = fly_batch(model, P, 0.0, dt=dt, threads=1)
        rows = np.column_stack([getattr(b, name) for name in OUTPUT_COLUMNS])
        errs = [""] * len(P)
        if descent and cfg.recovery:
            land = np.full((len(P), len(descent_columns(cfg))), np.nan)
            for j in np.nonzero(b.status == 0)[0]:
                s_ap = np.r_[b.apogee_east_m[j], b.apogee_north_m[j], b.apogee_agl_m[j], b.apogee_velocity[j]]
                land[j], errs[j] = descent_row(model, P[j], float(b.t_apogee_s[j]), s_ap)
            rows = np.hstack([rows, land])
        for j in np.nonzero(b.status != 0)[0]:
            row, errs[j] = _fly(model, P[j], None, None, dt, descent)
            rows[j] = row
        return idx, rows, errs
    rows, errs = zip(*(_fly(model, p, brake, controller_factory, dt, descent) for p in P))
    return idx, np.array(rows, dtype=float), list(errs)


def _chunks(runs: int, size: int):
    return [np.arange(i, min(i + size, runs)) for i in range(0, runs, size)]


# ------------------------------------------------------------------------------ runner
def _check_options(runs, seed, brake, controller_factory):
    """One-line errors for options out of range."""
    if isinstance(runs, bool) or not isinstance(runs, (int, np.integer)) or runs < 1:
        raise ModelError("montecarlo", "runs", f"expected a positive integer, found {runs!r}")
    if isinstance(seed, bool) or not isinstance(seed, (int, np.integer)) or seed < 0:
        raise ModelError("montecarlo", "seed", f"expected a non-negative integer, found {seed!r}")
    if brake is not None and controller_factory is not None:
        raise ModelError("montecarlo", "brake", "give a brake command or a controller factory, not both")
    if brake is not None and not isinstance(brake, (BrakeStep, BrakeSchedule)):
        raise ModelError("montecarlo", "brake", "expected a BrakeStep or BrakeSchedule; pass a controller "
                         "as controller_factory(model, p) -> brake(t, x)")


def run_montecarlo(rocket, dispersion: Dispersion | None = None, runs: int = 100, seed: int = 0,
                   workers: int | None = None, scheduler=None, brake: BrakeStep | BrakeSchedule | None = None,
                   controller_factory: Callable | None = None, dt: float | None = None, progress: bool = True,
                   chunk_size: int | None = None, descent: bool = True) -> MonteCarloResult:
    """Fly ``runs`` dispersed flights of ``rocket`` to apogee, and on to the ground when it has
    recovery devices (``descent``).

    Parameters
    ----------
    rocket : RocketConfig, FlightModel or path
        The rocket (its TOML file, its config or its model).
    dispersion : Dispersion, optional
        The spreads; the rocket file's ``[dispersion]`` table when omitted, else the packaged
        typical spreads (:func:`~apogee_ctl.model.dispersion.study_dispersion`).
    runs : int
        Number of flights.
    seed : int
        Seed of every draw: the same seed gives the same flights whatever ``workers``/``scheduler``.
    workers : int, optional
        Local processes (default: the number of CPUs); 1 runs in this process.
    scheduler : str or distributed.Client, optional
        Run on a Dask cluster instead: its address ``"tcp://HOST:PORT"`` or a client. The workers
        must be able to read the rocket's motor file at the same path.
    brake : BrakeStep or BrakeSchedule, optional
        The same brake command for every flight.
    controller_factory : callable, optional
        ``controller_factory(model, p) -> brake(t, x) -> angle [rad]``, called once per flight
        (a fresh controller each time); must be picklable (a module-level function or class)
        to run on processes.
    dt : float, optional
        Longest boost step [s]; None: the rocket's own steps, chosen from its error
        (:func:`~apogee_ctl.model.simulate.open_loop_steps`; 0.01 s with a brake command or a controller).
    progress : bool
        Show a tqdm progress bar.
    chunk_size : int, optional
        Flights per task (default: about 8 tasks per worker).
    descent : bool
        Fly each flight from apogee to the ground under its ``[[recovery]]`` devices (the landing
        columns, :data:`LANDING_COLUMNS`); no effect without them.

    Returns
    -------
    MonteCarloResult
    """
    cfg, local_model = rocket_config(rocket), rocket if isinstance(rocket, FlightModel) else None
    _check_options(runs, seed, brake, controller_factory)
    dispersion = study_dispersion(cfg, dispersion)
    values, P = draw_samples(cfg, dispersion, runs, seed)
    if brake is not None:
        brake.check(local_model or worker_model(cfg))
    columns = OUTPUT_COLUMNS + (descent_columns(cfg) if descent else ())
    out = np.full((runs, len(columns)), np.nan)
    errors = [""] * runs
    if scheduler is None:
        workers = (os.cpu_count() or 1) if workers is None else workers
        if isinstance(workers, bool) or not isinstance(workers, (int, np.integer)) or workers < 1:
            raise ModelError("montecarlo", "workers", f"expected a positive integer, found {workers!r}")
        if workers == 1 and local_model is not None:
            remember_model(local_model)
    t0 = time.perf_counter()
    with StudyRunner(workers, scheduler, "montecarlo") as runner:
        size = chunk_size or max(1, math.ceil(runs / (8 * runner.slots)))
        bar = _bar(runs, progress)
        items = [(idx, P[idx]) for idx in _chunks(runs, size)]
        for idx, rows, errs in runner.map(_run_chunk, (cfg, brake, controller_factory, dt, descent), items, cfg,
                                          flights=[len(i) for i, _ in items]):
            out[idx] = rows
            for i, e in zip(idx, errs):
                errors[i] = e
            bar.update(len(idx))
        bar.close()
        where = runner.where
    return MonteCarloResult(cfg.name, int(seed), int(runs), dispersion, values, P, out, tuple(errors),
                            time.perf_counter() - t0, where, columns, cfg.range, _surface_wind(local_model or worker_model(cfg), P)
                            if len(columns) > len(OUTPUT_COLUMNS) else (0.0, 0.0))


def _surface_wind(model, P) -> tuple:
    """The mean wind at the pad over the drawn parameters, east and north [m/s]."""
    w = np.mean([np.asarray(model.wind(2.0, p)).ravel()[:2] for p in P[: min(len(P), 200)]], axis=0)
    return float(w[0]), float(w[1])


def _bar(total, on):
    return tqdm(total=total, disable=not on, unit="flight", desc="Monte Carlo")
