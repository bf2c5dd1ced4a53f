"""The report's analysis sections, each a pure function of the model: it returns its section and
its own figures (nothing shared is changed), and draws its plots through
:mod:`apogee_ctl.plotting.report`.

- :func:`nominal_section`: the nominal flight (:func:`~apogee_ctl.model.simulate.simulate`);
- :func:`stability_section`: static margins and the pitch stability along that flight
  (:func:`~apogee_ctl.control.linear.stability_along`, Bode data from :func:`~apogee_ctl.control.linear.linearise`);
- :func:`optimal_section`: the optimal brake schedule and the reachable-apogee envelope
  (:mod:`apogee_ctl.control.optimize`).

A section whose analysis fails (``ModelError`` or ``SolverError``) is returned "not available",
with ``<name>_reason`` saying why.
"""
from __future__ import annotations

import math

import control as ct
import numpy as np

from apogee_ctl.errors import ModelError, SolverError
from apogee_ctl.control.linear import OperatingPoint, default_instants, linearise, stability_along, wind_at
from apogee_ctl.control.optimize import envelope, optimize_schedule
from apogee_ctl.model.plausibility import validity_figures, worst_margin
from apogee_ctl.plotting.report import plot_nominal, plot_optimal, plot_static_margin_only, plot_stability
from apogee_ctl.model.simulate import simulate
from .result import Plot, Section

__all__ = ["nominal_section", "stability_section", "optimal_section", "reason", "wind_speed_at_rail_top"]


def reason(exc) -> str:
    """Why an analysis failed, in one line."""
    return f"{type(exc).__name__}: {exc}"


def _downsample(t, n=300):
    return np.unique(np.linspace(0, len(t) - 1, min(n, len(t))).round().astype(int))


def _rail_top_m(model) -> float:
    site = model.cfg.site
    return site.rail_length_m * math.sin(math.radians(site.rail_angle_deg))


def wind_speed_at_rail_top(model, p) -> float:
    """Horizontal wind at the top of the rail [m/s]."""
    w = wind_at(model, _rail_top_m(model), p)
    return float(math.hypot(w[0], w[1]))


def _static_margins(model, times, mach) -> tuple[np.ndarray, np.ndarray]:
    out = np.array([[float(v) for v in model.stability(float(t), 1e-4, float(m), model.p_default)[:2]]
                    for t, m in zip(times, mach)])
    return out[:, 0], out[:, 1]


def nominal_section(model, plots_dir) -> tuple[Section, dict, object]:
    """The nominal flight: ``(section, its figures, the flight or None)``."""
    F = {}
    labels = {"apogee_agl_m": "apogee AGL [m]", "t_apogee_s": "time to apogee [s]", "v_max_mps": "max speed [m/s]",
              "mach_max": "max Mach [-]", "accel_max_mps2": "max axial acceleration [m/s²]",
              "v_rail_exit_mps": "rail exit speed [m/s]", "t_rail_exit_s": "rail exit time [s]",
              "wind_speed_rail_mps": "wind at the rail top [m/s]", "t_burnout_s": "burnout [s]",
              "alpha_max_deg": "max angle of attack [deg]", "apogee_drift_m": "apogee drift from the pad [m]",
              "alpha_max_flow_deg": "max angle of attack off the rail, where the flow matters [deg]"}
    F["t_burnout_s"] = float(model.motor.burn_time_s)
    F["wind_speed_rail_mps"] = wind_speed_at_rail_top(model, model.p_default)
    sm, t_sm, mach_sm = worst_margin(model)
    if not sm >= 0:    # an unstable rocket's flight is no prediction: no figures from it
        F["nominal_reason"] = (f"not flown: static margin {sm:.2f} cal at t = {t_sm:.2f} s (Mach {mach_sm:.2f}), "
                               "an unstable rocket's flight cannot be predicted")
        return Section("nominal", "Nominal flight", False, ("t_burnout_s", "wind_speed_rail_mps"), labels), F, None
    try:
        res = simulate(model)
    except (ModelError, SolverError) as exc:
        F["nominal_reason"] = reason(exc)
        return Section("nominal", "Nominal flight", False, ("t_burnout_s", "wind_speed_rail_mps"), labels), F, None
    s = res.summary()
    for k in ("apogee_agl_m", "t_apogee_s", "v_max_mps", "mach_max", "accel_max_mps2", "v_rail_exit_mps",
              "t_rail_exit_s", "alpha_max_deg"):
        F[k] = float(s[k])
    F["apogee_drift_m"] = float(math.hypot(s["apogee_east_m"], s["apogee_north_m"]))
    V = validity_figures(res)           # where the flight leaves the model's range, as simulate warns
    F.update({k: V[k] for k in ("t_mach_max_s", "alpha_max_flow_deg", "t_alpha_max_flow_s", "mach_alpha_max_flow")
              if k in V})
    i = _downsample(res.t)
    data = {"t_s": res.t[i], "altitude_agl_m": res.series("altitude_agl")[i], "speed_mps": res.series("speed")[i],
            "mach": res.series("mach")[i], "accel_axial_mps2": res.series("accel_axial")[i],
            "alpha_deg": np.degrees(res.series("alpha")[i])}
    plots = tuple(Plot(n, str(p), c) for n, p, c in plot_nominal(res, plots_dir))
    keys = ("apogee_agl_m", "t_apogee_s", "v_max_mps", "mach_max", "v_rail_exit_mps", "t_rail_exit_s",
            "accel_max_mps2", "alpha_max_deg", "alpha_max_flow_deg", "t_burnout_s", "wind_speed_rail_mps",
            "apogee_drift_m")
    summ = ("apogee {apogee_agl_m} m AGL at {t_apogee_s} s; max speed {v_max_mps} m/s (Mach {mach_max}); "
            "rail exit {v_rail_exit_mps} m/s")
    return Section("nominal", "Nominal flight", True, keys, labels, plots, (), data, summ), F, res


#: Row labels of the stability section's figures.
STABILITY_LABELS = {
    "static_margin_pad_cal": "static margin at lift-off [cal]",
    "static_margin_pad_no_body_lift_cal": "static margin at lift-off, no body lift [cal]",
    "static_margin_burnout_cal": "static margin at burnout [cal]",
    "static_margin_pad_mach0_cal": "static margin at lift-off, Mach zero (RocketPy, OpenRocket) [cal]",
    "static_margin_burnout_mach0_cal": "static margin at burnout, Mach zero (RocketPy, OpenRocket) [cal]",
    "static_margin_min_cal": "static margin, min in flight [cal]",
    "static_margin_max_cal": "static margin, max in flight [cal]",
    "static_margin_no_body_lift_min_cal": "static margin no body lift, min [cal]",
    "static_margin_no_body_lift_max_cal": "static margin no body lift, max [cal]",
    "zeta_min": "pitch damping ratio, min [-]", "zeta_max": "pitch damping ratio, max [-]",
    "zeta_closed_form_min": "damping ratio closed form, min [-]",
    "zeta_closed_form_max": "damping ratio closed form, max [-]",
    "wn_min_rad_s": "pitch natural frequency, min [rad/s]",
    "wn_max_rad_s": "pitch natural frequency, max [rad/s]",
}
STATIC_KEYS = ("static_margin_pad_cal", "static_margin_pad_no_body_lift_cal", "static_margin_burnout_cal",
               "static_margin_pad_mach0_cal", "static_margin_burnout_mach0_cal")


def _static_figures(model, res) -> dict:
    """Static margins need no flight: at lift-off (low Mach) and at burnout, and both at Mach 0."""
    tb = model.motor.burn_time_s
    mach_pad = (res.v_rail_exit_mps if res is not None else 30.0) / float(model.atmosphere.speed_of_sound(0.0))
    mach_b = float(np.interp(tb, res.t, res.series("mach"))) if res is not None else mach_pad
    F = {"mach_pad": mach_pad}
    sm, nbl = _static_margins(model, (0.0, tb), (mach_pad, mach_b))
    F["static_margin_pad_cal"], F["static_margin_pad_no_body_lift_cal"] = float(sm[0]), float(nbl[0])
    F["static_margin_burnout_cal"] = float(sm[1])
    sm0, _ = _static_margins(model, (0.0, tb), (0.0, 0.0))   # the peers' convention: Mach 0
    F["static_margin_pad_mach0_cal"], F["static_margin_burnout_mach0_cal"] = float(sm0[0]), float(sm0[1])
    return F


def _static_only(model, F, plots_dir) -> Section:
    """The section of a rocket with no flight to linearise along: its static margin against time."""
    tt = np.linspace(0.0, 1.5 * model.motor.burn_time_s, 40)
    a, b = _static_margins(model, tt, np.full_like(tt, F["mach_pad"]))
    p = plot_static_margin_only(tt, a, b, plots_dir)
    data = {"t_s": tt, "static_margin_cal": a, "static_margin_cal_no_body_lift": b, "mach": F["mach_pad"]}
    return Section("stability", "Stability", False, STATIC_KEYS, dict(STABILITY_LABELS),
                   (Plot("static_margin", str(p), "Static margin against time at Mach {mach_pad}, from the "
                         "geometry and the mass properties (no flight)."),), (), data,
                   "static margin {static_margin_pad_cal} cal at lift-off, "
                   "{static_margin_burnout_cal} cal at burnout")


def _bode_data(lins) -> list:
    """Pitch rate per gust angle of each linearisation, over 0.1-316 rad/s."""
    omega = np.logspace(-1, 2.5, 60)
    bode = []
    for lin in lins:
        h = np.asarray(ct.frequency_response(lin.pitch[1, 0], omega).complex).ravel()
        bode.append({"t_s": lin.op.t_s, "omega_rad_s": omega, "magnitude_db": 20 * np.log10(np.abs(h)),
                     "phase_deg": np.degrees(np.unwrap(np.angle(h)))})
    return bode


def stability_section(model, res, plots_dir, nominal_reason: str = "") -> tuple[Section, dict]:
    """Static margins, and the pitch stability along the nominal flight ``res`` (None: it failed,
    for ``nominal_reason``): ``(section, its figures)``."""
    F = _static_figures(model, res)
    if res is None:
        F["stability_reason"] = "no nominal flight to linearise along (" + nominal_reason + ")"
        return _static_only(model, F, plots_dir), F
    try:
        times = default_instants(res, 12)
        pts = stability_along(model, res, times)
        lins = [linearise(model, OperatingPoint.from_flight(res, t)) for t in times[::4]]
    except (ModelError, SolverError) as exc:
        F["stability_reason"] = reason(exc)
        return Section("stability", "Stability", False, STATIC_KEYS, dict(STABILITY_LABELS),
                       summary="static margin {static_margin_pad_cal} cal at lift-off"), F
    col = {k: np.array([getattr(p, k) for p in pts]) for k in vars(pts[0])}
    for k, name, unit in (("static_margin_cal", "static_margin", "_cal"),
                          ("static_margin_cal_no_body_lift", "static_margin_no_body_lift", "_cal"),
                          ("zeta", "zeta", ""), ("zeta_closed_form", "zeta_closed_form", ""),
                          ("wn_rad_s", "wn", "_rad_s")):
        v = col[k][np.isfinite(col[k])]
        F[f"{name}_min{unit}"] = float(v.min()) if v.size else math.nan
        F[f"{name}_max{unit}"] = float(v.max()) if v.size else math.nan
    F["stability_t_from_s"], F["stability_t_to_s"] = float(times[0]), float(times[-1])
    data = {"points": {k: v for k, v in col.items()}, "bode_pitch_rate_per_gust_angle": _bode_data(lins)}
    plots = tuple(Plot(n, str(p), c) for n, p, c in plot_stability(pts, lins, plots_dir))
    keys = STATIC_KEYS + ("static_margin_min_cal", "static_margin_max_cal", "static_margin_no_body_lift_min_cal",
                          "static_margin_no_body_lift_max_cal", "zeta_min", "zeta_max", "zeta_closed_form_min",
                          "zeta_closed_form_max", "wn_min_rad_s", "wn_max_rad_s")
    notes = ("Linearised along the nominal flight from {stability_t_from_s} s to {stability_t_to_s} s "
             "after ignition (exact CasADi Jacobians of the flight model). Recommended: static margin "
             "{limit_margin_low_cal} to {limit_margin_high_cal} cal, damping ratio {limit_zeta_low} to "
             "{limit_zeta_high} (Mandell).",)
    summ = ("static margin {static_margin_min_cal} to {static_margin_max_cal} cal in flight "
            "({static_margin_pad_cal} at lift-off); damping ratio {zeta_min} to {zeta_max}")
    return Section("stability", "Stability", True, keys, dict(STABILITY_LABELS), plots, notes, data, summ), F


def optimal_section(model, target_m, plots_dir) -> tuple[Section, dict, object]:
    """The optimal brake schedule to ``target_m`` [m] and the reachable-apogee envelope:
    ``(section, its figures, the optimisation result or None)``."""
    F = {}
    labels = {"target_m": "target apogee [m]", "opt_apogee_verified_m": "apogee of the schedule, full simulator [m]",
              "opt_apogee_predicted_m": "apogee of the schedule, NLP [m]", "opt_feasible": "target reachable",
              "unbraked_apogee_m": "apogee with brakes shut [m]", "full_brakes_apogee_m": "apogee with full brakes [m]",
              "brake_authority_m": "brake authority [m]", "opt_t_unlock_s": "brakes allowed from [s]",
              "opt_solver_status": "solver status", "envelope_min_m": "envelope: lowest apogee [m]",
              "envelope_max_m": "envelope: highest apogee [m]"}
    if model.cfg.air_brakes is None:
        F["optimal_reason"] = "the rocket file has no [air_brakes] table"
        return Section("optimal", "Optimal brake schedule and envelope", False, ("target_m",), labels), F, None
    try:
        opt = optimize_schedule(model, target_m)
        env = envelope(model)
    except (ModelError, SolverError) as exc:
        F["optimal_reason"] = reason(exc)
        return Section("optimal", "Optimal brake schedule and envelope", False, ("target_m",), labels), F, None
    F.update({"opt_apogee_verified_m": opt.apogee_verified_m, "opt_apogee_predicted_m": opt.apogee_predicted_m,
              "opt_feasible": bool(opt.feasible), "unbraked_apogee_m": opt.unbraked_apogee_m,
              "full_brakes_apogee_m": opt.full_brakes_apogee_m,
              "brake_authority_m": opt.unbraked_apogee_m - opt.full_brakes_apogee_m,
              "opt_t_unlock_s": float(opt.plan.t_unlock_s), "opt_solver_status": opt.solver_status,
              "envelope_min_m": float(env.apogee_m.min()), "envelope_max_m": float(env.apogee_m.max())})
    data = {"schedule_t_s": np.asarray(opt.schedule.t_s), "schedule_angle_deg": np.asarray(opt.schedule.angle_deg),
            "envelope_t_on_s": env.t_on_s, "envelope_angle_deg": env.angle_deg, "envelope_apogee_m": env.apogee_m}
    plots = tuple(Plot(n, str(p), c) for n, p, c in plot_optimal(opt, env, target_m, plots_dir))
    keys = ("target_m", "opt_feasible", "opt_apogee_verified_m", "opt_apogee_predicted_m", "unbraked_apogee_m",
            "full_brakes_apogee_m", "brake_authority_m", "opt_t_unlock_s", "envelope_min_m", "envelope_max_m",
            "opt_solver_status")
    notes = ("The schedule is solved on the planar coast model (IPOPT) and flown in the full simulator (six "
             "degrees of freedom); the envelope is the full simulator's apogee when the brakes open in one step "
             "at a given time and angle.",)
    summ = ("target {target_m} m reachable: {opt_feasible}; the schedule flies to {opt_apogee_verified_m} m; "
            "brakes span {full_brakes_apogee_m} to {unbraked_apogee_m} m")
    return Section("optimal", "Optimal brake schedule and envelope", True, keys, labels, plots, notes, data,
                   summ), F, opt
