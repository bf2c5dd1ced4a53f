"""The report's recovery section (a rocket with ``[[recovery]]`` devices): the nominal flight's
descent, the landing points of dispersed flights flown to the ground with their ellipses and the
range's edge, and the figures the competition's recovery checks read (:data:`~apogee_ctl.report.rules.RULES`,
limits :data:`~apogee_ctl.model.recovery.RECOVERY_LIMITS`, each overridable in the rocket file's
``[recovery_limits]``). Returns its section and its own figures.
"""
from __future__ import annotations

import math

import numpy as np

from apogee_ctl.errors import ModelError, SolverError
from apogee_ctl.model.descent import fly_descent
from apogee_ctl.model.dispersion import study_dispersion
from apogee_ctl.plotting.descent import plot_descent, plot_landing
from apogee_ctl.studies.montecarlo import run_montecarlo
from .result import Plot, Section
from .rules import RULES
from .sections import reason

__all__ = ["RECOVERY_RUNS_MAX", "recovery_section"]

RECOVERY_RUNS_MAX = 300  #: most dispersed flights the section flies to the ground
_CHECKS = {"drogue_rate_low": "descent rate under the drogue", "drogue_rate_high": "descent rate under the drogue",
           "main_rate_high": "descent rate under the main", "main_altitude_high": "main deployment height AGL",
           "landing_energy_high": "largest landing energy of a section", "drift_high": "farthest drift from the pad",
           "landing_outside_range": "99.7 % ellipse inside the range's edge by"}
_UNITS = (("_mps", "m/s"), ("_J", "J"), ("_m", "m"))


def _limits(cfg) -> dict:
    return {f"limit_{k}": float(v) for k, v in cfg.recovery_limits}


def recovery_section(model, nominal, runs: int, seed: int, plots_dir, workers=None) -> tuple[Section, dict]:
    """The descent of the nominal flight ``nominal`` (None: it failed) and of ``runs`` dispersed
    flights (at most :data:`RECOVERY_RUNS_MAX`; brakes shut: the highest apogees, the longest
    drifts). Returns ``(section, its figures)``."""
    cfg = model.cfg
    F = _limits(cfg)
    labels = {"rec_descent_time_s": "apogee to landing [s]", "rec_drift_m": "drift from the pad [m]",
              "rec_landing_rate_mps": "landing descent rate [m/s]", "rec_energy_max_J": "largest landing energy [J]",
              "rec_drogue_rate_mps": "descent rate under the drogue [m/s]",
              "rec_main_rate_mps": "descent rate under the main [m/s]",
              "rec_main_altitude_m": "main deployed at [m AGL]"}
    if nominal is None:
        F["recovery_reason"] = "not flown: the nominal flight failed"
        return Section("recovery", "Recovery", False, (), labels), F
    try:
        d = fly_descent(nominal)
    except (ModelError, SolverError) as exc:
        F["recovery_reason"] = reason(exc)
        return Section("recovery", "Recovery", False, (), labels), F
    s = d.summary()
    F.update({"rec_descent_time_s": s["descent_time_s"], "rec_drift_m": s["drift_m"],
              "rec_landing_rate_mps": s["landing_rate_mps"], "rec_t_landing_s": s["t_landing_s"]})
    energy = d.landing_energy_J()
    name, e_max = max(energy.items(), key=lambda kv: kv[1])
    F["rec_energy_max_J"], F["rec_energy_section"] = float(e_max), name
    keys = ["rec_descent_time_s", "rec_drift_m", "rec_landing_rate_mps"]
    notes = []
    deployed = sorted((e for e in d.deployments if math.isfinite(e.t_s)), key=lambda e: e.t_s)
    for i, e in enumerate(d.deployments):
        F[f"rec_device_{i}"] = f"{e.name} ({e.kind}, {e.event})"
        if math.isfinite(e.t_s):
            F[f"rec_device_{i}_altitude_m"], F[f"rec_device_{i}_t_s"] = e.altitude_m, e.t_s
            F[f"rec_device_{i}_rate_mps"] = d.rate_under(e.name)
            notes.append("{rec_device_%d} out at {rec_device_%d_t_s} s, {rec_device_%d_altitude_m} m AGL; descent "
                         "rate under it {rec_device_%d_rate_mps} m/s." % (i, i, i, i))
        else:
            F[f"rec_device_{i}_note"] = e.note
            notes.append("{rec_device_%d}: {rec_device_%d_note}." % (i, i))
    if len(deployed) >= 2:     # the first device out is the drogue, the last the main
        F["rec_drogue_rate_mps"] = d.rate_under(deployed[0].name)
        F["rec_main_rate_mps"] = d.rate_under(deployed[-1].name)
        F["rec_main_altitude_m"] = float(deployed[-1].altitude_m)
        keys += ["rec_drogue_rate_mps", "rec_main_rate_mps", "rec_main_altitude_m"]
    elif deployed:             # a single device lands the rocket: the main's limits apply to it
        F["rec_main_rate_mps"] = d.rate_under(deployed[0].name)
        keys += ["rec_main_rate_mps"]
    keys += ["rec_energy_max_J"]
    for i, (sec, e) in enumerate(energy.items()):
        F[f"rec_section_{i}"], F[f"rec_section_{i}_energy_J"] = sec, float(e)
        notes.append("Landing energy of {rec_section_%d}: {rec_section_%d_energy_J} J (m v_z^2 / 2 at the landing "
                     "descent rate)." % (i, i))
    F["rec_drift_worst_m"] = F["rec_drift_m"]
    wind = np.asarray(model.wind(2.0, model.p_default)).ravel()[:2]
    plots = [Plot("descent", str(plot_descent(d, plots_dir, f"{cfg.name}: descent", ascent=nominal)[0]),
                  "The nominal flight from apogee to the ground: altitude and descent rate, each deployment marked.")]
    data = {"descent": {"t_s": d.t.tolist(), "altitude_m": d.s[:, 2].tolist(), "rate_mps": (-d.s[:, 5]).tolist()}}
    n = min(int(runs), RECOVERY_RUNS_MAX)
    if n >= 3:
        try:
            mc = run_montecarlo(model, study_dispersion(cfg), n, seed, workers=1 if n <= 100 else workers, progress=False)
        except (ModelError, SolverError) as exc:
            F["rec_mc_reason"] = reason(exc)
            notes.append("Landing dispersion not available: {rec_mc_reason}.")
        else:
            L = mc.landing()
            ok = mc.landed
            F["rec_mc_landed_n"], F["rec_mc_runs"] = int(ok.sum()), n
            keys += ["rec_mc_landed_n"]
            labels["rec_mc_landed_n"] = "dispersed flights flown to the ground"
            if L.get("landed"):
                F["rec_mc_drift_p95_m"], F["rec_mc_drift_max_m"] = L["drift_p95_m"], L["drift_max_m"]
                F["rec_drift_worst_m"] = max(F["rec_drift_m"], L["drift_max_m"])
                keys += ["rec_mc_drift_p95_m", "rec_mc_drift_max_m"]
                labels.update({"rec_mc_drift_p95_m": "drift, 95 % of the dispersed flights [m]",
                               "rec_mc_drift_max_m": "drift, the farthest dispersed flight [m]"})
            for e in L.get("ellipses", []):
                tag = f"{100 * e['probability']:g}".replace(".", "")
                F[f"rec_ellipse_{tag}_major_m"], F[f"rec_ellipse_{tag}_minor_m"] = e["semi_major_m"], e["semi_minor_m"]
                if "edge_distance_m" in e:
                    F[f"rec_ellipse_{tag}_edge_m"] = e["edge_distance_m"]
                    keys.append(f"rec_ellipse_{tag}_edge_m")
                    labels[f"rec_ellipse_{tag}_edge_m"] = (f"{100 * e['probability']:g} % ellipse: distance inside "
                                                           "the range's edge [m]")
            if "outside_range_n" in L:
                F["rec_mc_outside_range_n"] = L["outside_range_n"]
            east, north = mc.column("landing_east_m")[ok], mc.column("landing_north_m")[ok]
            path = plot_landing(east, north, L.get("ellipses", []), plots_dir, cfg.range, tuple(wind),
                                f"{cfg.name}: landing points of {int(ok.sum())} dispersed flights", "recovery_landing.png")
            plots.append(Plot("recovery_landing", str(path),
                              "Landing points of {rec_mc_landed_n} dispersed flights (brakes shut) on a pad-centred "
                              "map, north up, with their 68, 95 and 99.7 % ellipses"
                              + (", the range's edge" if cfg.range is not None else "") + " and the wind at the pad."))
            data["landing"] = {"east_m": east.tolist(), "north_m": north.tolist(), "ellipses": L.get("ellipses", [])}
            notes.append("Dispersed flights flown open loop with the brakes shut (the highest apogees, the longest "
                         "drifts), the rocket file's spreads.")
    for r in RULES:            # every recovery check with its figure and its limit, inside or not
        if r.when == "recovery" and r.figure in F and (not isinstance(r.limit, str) or r.limit in F):
            F[f"rec_check_{r.code}"] = "OUTSIDE the limit (a warning)" if r.fires(F) else "inside the limit"
            lim = "{" + r.limit + "}" if isinstance(r.limit, str) else f"{r.limit:g}"
            unit = next((u for suffix, u in _UNITS if r.figure.endswith(suffix)), "")
            notes.append(f"Check: {_CHECKS.get(r.code, r.code)} {{{r.figure}}} {unit}, {'at least' if r.op == '<' else 'at most'} "
                         f"{lim} {unit}: {{rec_check_{r.code}}}.")
    notes.append("Descent: a point mass under the deployed devices' and the body's drag in the site's wind; "
                 "neglected: added mass and opening shock, swing, the sections' separate paths (see models/README.md).")
    summ = "landing {rec_descent_time_s} s after apogee, drift {rec_drift_m} m, {rec_landing_rate_mps} m/s"
    return Section("recovery", "Recovery", True, tuple(keys), labels, tuple(plots), tuple(notes), data, summ), F
