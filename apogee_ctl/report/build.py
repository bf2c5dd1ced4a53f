"""The report from one rocket file: every section in order, the rules, the files."""
from __future__ import annotations

import datetime as _dt
import math
import time
from pathlib import Path

import numpy as np
from tqdm import tqdm

from apogee_ctl.model.config import load_rocket
from apogee_ctl.constants import REPORT_RUNS, TARGET_APOGEE_AGL_M
from apogee_ctl.model.dynamics import FlightModel
from apogee_ctl.errors import ModelError
from .design import DESIGN_RUNS, design_section
from .montecarlo import montecarlo_section
from .recovery import recovery_section
from .page import write_html
from .result import Report, Section
from .rules import LIMITS, evaluate, headline
from .sections import nominal_section, optimal_section, stability_section

__all__ = ["build_report", "write_report"]



def _check_options(target_m, runs, seed, monte_carlo):
    """One-line errors for options out of range."""
    if not (isinstance(target_m, (int, float)) and math.isfinite(target_m) and target_m > 0):
        raise ModelError("report", "target_m", f"expected an apogee > 0 m, got {target_m!r}")
    if isinstance(runs, bool) or not isinstance(runs, (int, np.integer)) or runs < 0:
        raise ModelError("report", "runs", f"expected a number of flights >= 0, got {runs!r}")
    if isinstance(seed, bool) or not isinstance(seed, (int, np.integer)) or seed < 0:
        raise ModelError("report", "seed", f"expected a non-negative integer, got {seed!r}")
    if monte_carlo not in ("auto", "closed_loop", "open_loop"):
        raise ModelError("report", "monte_carlo", f"expected auto, closed_loop or open_loop, got {monte_carlo!r}")


def build_report(model_path, target_m: float = TARGET_APOGEE_AGL_M, runs: int = REPORT_RUNS, seed: int = 0,
                 out_dir="report", progress: bool = False, monte_carlo: str = "auto",
                 workers: int | None = None, preset="realistic", design: bool = True) -> Report:
    """Run every analysis on a rocket file and gather the figures.

    Parameters
    ----------
    model_path : str or Path
        Rocket TOML file.
    target_m : float
        Target apogee AGL [m].
    runs : int
        Monte Carlo flights (0: no Monte Carlo section).
    seed : int
        Seed of the dispersions (and sensor noise of the closed-loop study).
    out_dir : str or Path
        Folder for the plots (``out_dir/plots``).
    progress : bool
        Show a tqdm progress bar.
    monte_carlo : {"auto", "closed_loop", "open_loop"}
        Closed-loop MPC study when available ("auto"), or the open-loop optimal schedule and no brakes.
    workers : int, optional
        Processes of the Monte Carlo (default: the CPU count).
    preset : str or Preset
        Structural errors of the closed-loop study (:mod:`apogee_ctl.flight.presets`; default
        ``realistic``: the rocket is not the model; ``nominal``: parameter spreads only).
    design : bool
        Run the design search for reachability (:mod:`.design`: ten times the Monte Carlo's
        flights, at most :data:`~apogee_ctl.report.design.DESIGN_RUNS`; rockets with air brakes).

    Returns
    -------
    Report

    Raises
    ------
    ModelError
        Bad rocket file or options (the analyses' own failures are kept in the report).
    """
    t0 = time.perf_counter()
    _check_options(target_m, runs, seed, monte_carlo)
    model_path = Path(model_path)
    cfg = load_rocket(model_path)
    model = FlightModel.from_config(cfg)
    plots_dir = Path(out_dir) / "plots"
    plots_dir.mkdir(parents=True, exist_ok=True)
    F = {"rocket": cfg.name, "rocket_description": cfg.description or cfg.name, "model_file": model_path.name,
         "target_m": float(target_m), "target_ft": float(target_m) / 0.3048, "runs": int(runs), "seed": int(seed),
         "generated_utc": _dt.datetime.now(_dt.timezone.utc).strftime("%Y-%m-%d %H:%M UTC"), **LIMITS}
    bar = tqdm(total=4 + runs, disable=not progress, unit="step", desc="report", leave=False)
    try:
        sections = []

        def add(section, figures, steps=1):
            sections.append(section)
            F.update(figures)
            bar.update(steps)
        bar.set_postfix_str("nominal flight")
        sec, G, res = nominal_section(model, plots_dir)
        add(sec, G)
        bar.set_postfix_str("stability")
        add(*stability_section(model, res, plots_dir, F.get("nominal_reason", "")))
        bar.set_postfix_str("brake schedule")
        sec, G, opt = optimal_section(model, float(target_m), plots_dir)
        add(sec, G)
        if runs > 0:                 # like the Monte Carlo: a report without dispersed flights has none
            bar.set_postfix_str("design for reachability")
            add(*design_section(cfg, float(target_m), int(seed), preset, workers,
                                runs=min(DESIGN_RUNS, max(20, 10 * int(runs))) if design else 0,
                                plots_dir=plots_dir), steps=0)
        if runs > 0 and res is None:
            F["montecarlo_reason"] = "not run: the nominal flight failed"
            add(Section("montecarlo", "Monte Carlo", False, (), {}), {}, runs)
        elif runs > 0:
            bar.set_postfix_str("Monte Carlo")
            add(*montecarlo_section(model, model_path, float(target_m), int(runs), int(seed), opt, res, plots_dir,
                                    bar.update, monte_carlo, workers, preset), steps=0)
        if cfg.recovery:   # parachutes and streamers: the descent and where the rocket lands
            bar.set_postfix_str("recovery")
            add(*recovery_section(model, res, int(runs), int(seed), plots_dir, workers), steps=0)
        bar.set_postfix_str("warnings")
        W, stable, G = evaluate(F, sections)
        F.update(G)
        F["n_warnings"] = len(W)
        head = headline(W, stable)
        bar.update()
    finally:
        bar.close()
    F["report_wall_s"] = time.perf_counter() - t0
    return Report(head, bool(stable), F, tuple(W), tuple(sections), str(out_dir))


def write_report(report: Report, out_dir=None) -> tuple[Path, Path]:
    """Write ``report.html`` and ``report.json`` into ``out_dir`` (default the report's)."""
    out = Path(out_dir or report.out_dir)
    out.mkdir(parents=True, exist_ok=True)
    return write_html(report, out / "report.html"), report.write_json(out / "report.json")
