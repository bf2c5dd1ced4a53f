"""The report's Monte Carlo section: the dispersed flights of the closed-loop study (MPC and its
baselines, :func:`apogee_ctl.flight.run_study`) or, open loop, the optimal schedule and no brakes
flown by :func:`~apogee_ctl.studies.montecarlo.run_montecarlo`; errors over the flights whose target is
inside the brakes' band. Returns its section and its own figures.
"""
from __future__ import annotations

import math

import numpy as np

from apogee_ctl.model.config import load_rocket
from apogee_ctl.model.dispersion import study_dispersion
from apogee_ctl.flight.presets import load_preset
from apogee_ctl.errors import ModelError, SolverError
from apogee_ctl.flight import StudyOptions, run_study
from apogee_ctl.studies.montecarlo import run_montecarlo
from apogee_ctl.plotting.report import plot_errors, plot_study_errors
from apogee_ctl.model.simulate import BrakeStep
from .figures import CONTROLLER_LABELS
from .result import Plot, Section
from .rules import LIMITS
from .sections import reason, wind_speed_at_rail_top

__all__ = ["montecarlo_section"]

def _error_figures(F, name, apogee, reach, target_m):
    e = apogee - target_m
    ok = np.isfinite(e) & reach
    F[f"mc_{name}_n"] = int(ok.sum())
    F[f"mc_{name}_failed"] = int((~np.isfinite(e)).sum())
    for k, v in (("mean_error_m", np.mean(e[ok]) if ok.any() else math.nan),
                 ("p95_abs_error_m", np.percentile(np.abs(e[ok]), 95) if ok.any() else math.nan),
                 ("max_abs_error_m", np.max(np.abs(e[ok])) if ok.any() else math.nan)):
        F[f"mc_{name}_{k}"] = float(v)


def _describe_dispersion(disp, F):
    parts = []
    for i, s in enumerate(disp.spreads):
        k = f"mc_dispersion_{i}"
        if s.distribution == "normal":
            F[k] = f"{s.name} {'nominal' if s.a is None else f'{s.a:g}'} +- {s.b:g}"
        else:
            F[k] = f"{s.name} uniform {s.a:g} to {s.b:g}"
        parts.append("{" + k + "}")
    return ", ".join(parts)


def montecarlo_section(model, path, target_m, runs, seed, opt, nominal, plots_dir, progress, mode="auto",
                       workers=None, preset="realistic") -> tuple[Section, dict]:
    """Dispersed flights: the closed-loop study (``mode`` "closed_loop", or "auto" with air brakes) or the
    open-loop optimal schedule ``opt`` and no brakes ("open_loop", or "auto" without air brakes); ``nominal`` is the nominal
    flight (for the rail exit against the dispersed winds), ``progress(n)`` is told of ``n`` more
    flights done. Returns ``(section, its figures)``."""
    F = {}
    labels = {"mc_runs": "flights", "mc_seed": "seed", "mc_controllers": "controllers shown",
              "mc_reachable_n": "flights with the target inside the brakes' band",
              "mc_reachable_pct": "reachable [%]", "mc_wall_s": "wall time [s]"}
    F.update({"mc_runs": int(runs), "mc_seed": int(seed)})
    if mode == "auto":   # a rocket without brakes has no closed loop to study: its dispersed flights open loop
        mode = "closed_loop" if model.cfg.air_brakes is not None else "open_loop"
    title = "Monte Carlo (closed loop)" if mode == "closed_loop" else "Monte Carlo (open loop)"
    try:
        if mode == "closed_loop":
            runs_ = _closed_loop_runs(path, target_m, runs, seed, progress, workers, F, preset)
        else:
            runs_ = _open_loop_runs(model, runs, seed, opt, progress, workers, F)
    except (ModelError, SolverError) as exc:
        F["montecarlo_reason"] = reason(exc)
        return Section("montecarlo", title, False, ("mc_runs", "mc_seed"), labels), F
    disp, names, apogee, full, unbraked, P, wall, failed, study = runs_
    reach = (full <= target_m) & (target_m <= unbraked)
    F["mc_controllers"] = ", ".join(CONTROLLER_LABELS.get(n, n) for n in names)
    F["mc_reachable_n"] = int(reach.sum())
    F["mc_reachable_pct"] = 100.0 * reach.mean()
    F["mc_wall_s"] = float(wall)
    for n in names:
        _error_figures(F, n, apogee[n], reach, target_m)
    for i, (n, e) in enumerate(failed.items()):
        F[f"mc_failed_{i}"] = f"{CONTROLLER_LABELS.get(n, n)}: {e}"
    # rail exit against the dispersed winds (the nominal rail exit speed)
    if nominal is not None:
        winds = np.array([wind_speed_at_rail_top(model, p) for p in P])
        F["mc_wind_max_mps"] = float(winds.max())
        F["mc_rail_wind_exceeded_n"] = int((winds * LIMITS["limit_rail_wind_ratio"] > nominal.v_rail_exit_mps).sum())
    disp_text = _describe_dispersion(disp, F)
    data = {"controllers": names, "apogee_m": {n: apogee[n] for n in names}, "full_brakes_m": full,
            "unbraked_m": unbraked, "reachable": reach.astype(int), "target_m": target_m}
    if study is not None:
        drawn = plot_study_errors(study, plots_dir)
    else:
        drawn = plot_errors(apogee, reach, target_m, plots_dir, {n: CONTROLLER_LABELS.get(n, n) for n in names})
    plots = tuple(Plot(n, str(p), c) for n, p, c in drawn)
    keys = ["mc_controllers", "mc_runs", "mc_seed", "mc_reachable_n", "mc_reachable_pct"]   # per controller: table
    if "mc_mpc_step_ms_median" in F:
        keys += ["mc_mpc_step_ms_median"]
        labels["mc_mpc_step_ms_median"] = "MPC step, median [ms]"
    keys += ["mc_wall_s"]
    notes = ["Shown: {mc_mode}.", "Dispersed: " + disp_text + ".",
             "Errors are apogee minus target over the flights whose target lies between their full-brake and "
             "unbraked apogees (reachable)."]
    notes += ["Failed flights: {" + f"mc_failed_{i}" + "}." for i in range(len(failed))]
    table = [{"controller": n, "keys": [f"mc_{n}_{k}" for k in ("n", "mean_error_m", "p95_abs_error_m",
                                                                "max_abs_error_m", "failed")]} for n in names]
    data["table"] = table
    summ = "{mc_runs} flights, target reachable in {mc_reachable_pct} %; |error| p95: " + ", ".join(
        f"{n} {{mc_{n}_p95_abs_error_m}} m" for n in names)
    return Section("montecarlo", title, True, tuple(keys), labels, plots, tuple(notes), data, summ), F


def _closed_loop_runs(path, target_m, runs, seed, progress, workers, F, preset="realistic"):
    """The closed-loop study's flights under ``preset`` (see :func:`montecarlo_section`)."""
    pre = load_preset(preset) if isinstance(preset, str) else preset
    disp = pre.spreads(load_rocket(path))
    done = [0]

    def count(n):
        progress(n - done[0])
        done[0] = n
    st = run_study(str(path), runs, seed=seed, opts=StudyOptions(target=float(target_m), preset=pre), workers=workers,
                   progress=count)
    progress(runs - done[0])
    names = [n for n in st.apogee]
    apogee = {n: np.asarray(st.apogee[n], float) for n in names}
    failed = {n: e for n, e in st.errors.items() if e}
    F["mc_mode"] = ("closed loop: MPC and baselines flown with simulated sensors, estimator and servo, "
                    + (f"under the {pre.name} preset (structural errors of the flown rocket, truth side "
                       f"only: {', '.join(e.name.replace('_', ' ') for e in pre.errors)})" if pre.errors
                       else f"under the {pre.name} preset (the model family is the truth)"))
    if len(st.step_ms):
        F["mc_mpc_step_ms_median"] = float(np.median(st.step_ms))
        F["mc_mpc_step_ms_max"] = float(np.max(st.step_ms))
    return (disp, names, apogee, np.asarray(st.full_brakes_m), np.asarray(st.unbraked_m), st.P, st.wall_s, failed,
            st)


def _open_loop_runs(model, runs, seed, opt, progress, workers, F):
    """No brakes, the optimal schedule ``opt`` and full brakes flown open loop (see :func:`montecarlo_section`)."""
    disp = study_dispersion(model.cfg)
    w = 1 if runs <= 200 else workers
    mc = {"no_brakes": run_montecarlo(model, disp, runs, seed, workers=w, progress=False, descent=False)}
    progress(runs // 3)
    if opt is not None:
        mc["offline"] = run_montecarlo(model, disp, runs, seed, workers=w, brake=opt.schedule, progress=False,
                                       descent=False)
        progress(runs // 3)
        full_mc = run_montecarlo(model, disp, runs, seed, workers=w, progress=False, descent=False,
                                 brake=BrakeStep(math.degrees(model.brake_angle_max_rad), float(opt.plan.t_unlock_s)))
        full = full_mc.column("apogee_agl_m")
    else:
        full = np.full(runs, math.nan)
    progress(runs - 2 * (runs // 3))
    names = list(mc)
    apogee = {n: r.column("apogee_agl_m") for n, r in mc.items()}
    wall = sum(r.wall_s for r in mc.values())
    failed = {n: "; ".join(sorted({e for e in r.errors if e}))[:300] for n, r in mc.items() if not r.ok.all()}
    F["mc_mode"] = ("open loop, as chosen: no brakes, the optimal schedule of the nominal flight and full brakes "
                    "from the unlock flown on the dispersed flights, without sensors or estimator" if opt is not None else
                    "open loop, as chosen: no brakes flown on the dispersed flights (the optimal schedule could not be "
                    "computed)")
    return disp, names, apogee, full, apogee["no_brakes"], mc["no_brakes"].P, wall, failed, None
