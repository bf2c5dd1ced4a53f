"""The readiness report's design section: the share of dispersed flights whose target lies inside
the brake envelope, against the requested share, and the smallest change of plates and ballast
that reaches it (:func:`apogee_ctl.design.search.search`), in plain words."""
from __future__ import annotations

from apogee_ctl.design.envelope import Margins
from dataclasses import replace

from apogee_ctl.design.joint import joint_search
from apogee_ctl.design.search import DesignOptions, describe, search
from apogee_ctl.errors import ModelError, SolverError
from .result import Plot, Section
from .sections import reason

__all__ = ["DESIGN_RUNS", "REQUESTED_SHARE", "JOINT_VARY", "design_section"]

DESIGN_RUNS = 200          #: dispersed flights of the report's design search
REQUESTED_SHARE = 0.99     #: the share of reachable flights the report asks for
#: what the joint search may change when the plates and ballast alone do not reach the share (mass
#: may also come out of the fin can: ``lighter``)
JOINT_VARY = ("motor", "fin_span", "ballast", "plate_width")

_LABELS = {"design_share_pct": "reachable flights, brakes as designed [%]",
           "design_requested_pct": "requested [%]", "design_short_unbraked_pct": "short with the brakes shut [%]",
           "design_brakes_too_weak_pct": "above the target with full brakes [%]",
           "design_failed_pct": "failed flights [%]", "design_recommendation": "smallest change that reaches it",
           "design_recommended_share_pct": "reachable with that change (verified) [%]",
           "design_added_mass_kg": "mass it adds [kg]", "design_plate_load_n": "largest load on one plate [N]",
           "design_runs": "dispersed flights"}


def design_section(cfg, target_m: float, seed: int, preset, workers=None, runs: int = DESIGN_RUNS,
                   requested: float = REQUESTED_SHARE, margins: Margins = Margins(), plots_dir=None) -> tuple[Section, dict]:
    """The design section and its figures.

    Parameters
    ----------
    cfg : RocketConfig
    target_m : float
        Target apogee AGL [m].
    seed : int
        Seed of the dispersions (the closed-loop study's).
    preset : str
        Structural errors of the flights.
    workers : int, optional
    runs : int
        Dispersed flights (0: the section is not run).
    requested : float
        Requested share of reachable flights [-].
    margins : Margins
    plots_dir : str or Path, optional
        Folder of the section's plot (none without).

    Returns
    -------
    tuple
        ``(Section, figures)``.
    """
    F = {"design_runs": int(runs), "design_requested_pct": 100.0 * requested}
    keys = tuple(_LABELS)
    if cfg.air_brakes is None or runs <= 0:
        F["design_reason"] = "the rocket file has no [air_brakes] table" if cfg.air_brakes is None else "not run"
        return Section("design", "Design for reachability", False, ("design_runs",), _LABELS), F
    opts = DesignOptions(target=float(target_m), reachable=requested, preset=preset,
                         runs=int(runs), seed=int(seed), margins=margins)
    try:
        res = search(cfg, opts, workers)
        if res.now.share < requested and res.recommended is None:
            # plates and ballast alone do not reach it: the motor, the fins and the ballast together
            res = joint_search(cfg, replace(opts, vary=JOINT_VARY, lighter=True), workers)
    except (ModelError, SolverError) as exc:
        F["design_reason"] = reason(exc)
        return Section("design", "Design for reachability", False, ("design_runs",), _LABELS), F
    n, r = res.now, res.recommended
    F.update({"design_share_pct": 100.0 * n.share, "design_short_unbraked_pct": 100.0 * n.short_unbraked,
              "design_brakes_too_weak_pct": 100.0 * n.brakes_too_weak, "design_failed_pct": 100.0 * n.failed,
              "design_shortfall_pct": 100.0 * max(0.0, requested - n.share),
              "design_answer": res.sentence(),
              "design_recommendation": "none needed" if n.share >= requested else (
                  describe(r, n) if r is not None else "none of the motor, fins, plates and ballast"),
              "design_advice": (f"Recommended: {describe(r, n)} ({100 * r.share:.1f} % reachable with it, every flight "
                                f"flown again)." if r is not None else
                                f"No change of the motor, fins, plates and ballast reaches it: {100 * n.short_unbraked:.1f} % "
                                f"of the flights fall short with the brakes shut and {100 * n.failed:.1f} % fail; it needs "
                                "more impulse, less mass or more static margin."),
              "design_recommended_share_pct": 100.0 * r.share if r is not None else float("nan"),
              "design_added_mass_kg": r.added_mass_kg if r is not None else float("nan"),
              "design_plate_load_n": (r or n).plate_load_max_n})
    F.update({"design_margin_top_m": margins.top_m, "design_margin_bottom_m": margins.bottom_m})
    notes = ("{design_answer}",
             "A flight is reachable when its unbraked apogee clears the target by {design_margin_top_m} m and full "
             "brakes bring it {design_margin_bottom_m} m below (the controller's headroom); the flights carry the "
             "rocket's spreads and the study preset's structural errors, without gusts. The plate load is one plate "
             "fully open at the highest dynamic pressure the plates start to open in (a bound).")
    summ = "{design_share_pct} % of {design_runs} flights reachable (requested {design_requested_pct} %): {design_recommendation}"
    plots = () if plots_dir is None else tuple(Plot("design", str(p), "Each dispersed flight's brake envelope (full brakes "
                                                     "to shut) against the target and its margins; the share of reachable "
                                                     "flights against the plates' drag area.") for p in res.plot(plots_dir))
    data = {"unbraked_m": list(res.unbraked_m), "full_brakes_m": list(res.full_brakes_m),
            "share_curve": [list(c) for c in res.share_curve]}
    return Section("design", "Design for reachability", True, keys, _LABELS, plots, notes, data, summ), F
