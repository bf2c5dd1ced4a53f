"""The report's rules as data: each a figure, a comparison with a limit, and the message a team
reads when the figure is outside it; and the headline they give.

A rule applies when its section is available (``"stable"``: when the rocket is statically
stable). Its limit is a figure (the recommended ranges of :data:`LIMITS` are figures too) or a
number. A rule may name a figure it adds when it fires (e.g. the shortfall below the target).
"""
from __future__ import annotations

from dataclasses import dataclass
from typing import Callable

from apogee_ctl.model.plausibility import ALPHA_VALID_DEG, MACH_VALID
from apogee_ctl.model.recovery import RECOVERY_LIMITS
from .result import ReportWarning

__all__ = ["LIMITS", "Rule", "RULES", "evaluate", "headline"]

#: Recommended ranges: static margin [cal] (rule of thumb), pitch damping ratio (Mandell), rail
#: exit speed: at least ``limit_rail_speed_mps`` and ``limit_rail_wind_ratio`` times the wind speed;
#: the aerodynamic model's range (the limits of ``simulate``'s validity warnings,
#: :mod:`apogee_ctl.model.plausibility`): Mach and angle of attack where the flow matters.
#: The recovery checks' limits (:data:`~apogee_ctl.model.recovery.RECOVERY_LIMITS`: the drogue's descent rate band, the
#: main's highest rate and deployment altitude, the landing energy per section, the drift) are
#: ``limit_<name>``; a rocket file's ``[recovery_limits]`` overrides each for its report.
LIMITS = {"limit_margin_low_cal": 1.0, "limit_margin_high_cal": 2.0, "limit_zeta_low": 0.05,
          "limit_zeta_high": 0.3, "limit_rail_speed_mps": 15.0, "limit_rail_wind_ratio": 5.0,
          "limit_mach_valid": MACH_VALID, "limit_alpha_valid_deg": ALPHA_VALID_DEG,
          **{f"limit_{k}": v for k, v in RECOVERY_LIMITS.items()}}


@dataclass(frozen=True)
class Rule:
    """One check of the report.

    Attributes
    ----------
    code : str
        The warning's code.
    when : str
        The section that must be available, or ``"stable"``.
    figure : str
        The figure tested (a missing figure never fires).
    op : str
        ``"<"`` or ``">"``: the rule fires when ``figure op limit``.
    limit : str or float
        The limit: a figure's key or a number.
    message : str
        The warning (a template of figures).
    adds : tuple
        ``(key, f(figures))``: a figure set when the rule fires (None: nothing).
    """

    code: str
    when: str
    figure: str
    op: str
    limit: str | float
    message: str
    adds: tuple[str, Callable] | None = None

    def fires(self, F: dict) -> bool:
        """Whether the figures ``F`` break this rule."""
        if self.figure not in F:
            return False
        lim = F[self.limit] if isinstance(self.limit, str) else self.limit
        return F[self.figure] < lim if self.op == "<" else F[self.figure] > lim


RULES = (
    Rule("mach_beyond_model", "nominal", "mach_max", ">", "limit_mach_valid",
         "The nominal flight reaches Mach {mach_max} at {t_mach_max_s} s, beyond the aerodynamic model's range "
         "(subsonic, valid to Mach {limit_mach_valid}): its apogee, drag, stability and brake figures are not "
         "predictions there."),
    Rule("alpha_beyond_model", "nominal", "alpha_max_flow_deg", ">", "limit_alpha_valid_deg",
         "The angle of attack reaches {alpha_max_flow_deg} deg at {t_alpha_max_flow_s} s (Mach "
         "{mach_alpha_max_flow}), beyond the normal-force laws' range (about {limit_alpha_valid_deg} deg): the "
         "flight's figures are not predictions there."),
    Rule("margin_low", "stable", "static_margin_low_cal", "<", "limit_margin_low_cal",
         "The static margin drops to {static_margin_low_cal} cal, below the recommended {limit_margin_low_cal} cal: "
         "the rocket is marginally stable; move mass forward or enlarge the fins."),
    Rule("margin_high", "stable", "static_margin_high_cal", ">", "limit_margin_high_cal",
         "The static margin reaches {static_margin_high_cal} cal, above the recommended {limit_margin_high_cal} cal: "
         "the rocket is overstable and will turn into the wind (weathercock) more than needed."),
    Rule("zeta_low", "stability", "zeta_min", "<", "limit_zeta_low",
         "The pitch damping ratio falls to {zeta_min}, below Mandell's {limit_zeta_low}: pitch oscillations after "
         "a gust die out slowly."),
    Rule("zeta_high", "stability", "zeta_max", ">", "limit_zeta_high",
         "The pitch damping ratio reaches {zeta_max}, above Mandell's {limit_zeta_high}: the rocket is sluggish to "
         "recover its heading."),
    Rule("rail_speed_low", "nominal", "v_rail_exit_mps", "<", "limit_rail_speed_mps",
         "The rail exit speed {v_rail_exit_mps} m/s is below {limit_rail_speed_mps} m/s: the fins have too little "
         "air speed to steer; use a longer rail or a motor with more initial thrust."),
    Rule("rail_wind", "nominal", "wind_speed_rail_mps", ">", "rail_wind_limit_mps",
         "The rail exit speed {v_rail_exit_mps} m/s is less than {limit_rail_wind_ratio} times the wind of "
         "{wind_speed_rail_mps} m/s: the rocket will weathercock off the rail."),
    Rule("rail_wind_mc", "nominal", "mc_rail_wind_exceeded_n", ">", 0,
         "In {mc_rail_wind_exceeded_n} of {mc_runs} Monte Carlo flights the wind (up to {mc_wind_max_mps} m/s) "
         "exceeds {rail_wind_limit_mps} m/s, the most the rail exit speed {v_rail_exit_mps} m/s allows at "
         "{limit_rail_wind_ratio} times the wind."),
    Rule("target_above", "optimal", "target_m", ">", "unbraked_apogee_m",
         "The target {target_m} m is above the apogee with the brakes shut ({unbraked_apogee_m} m): the brakes "
         "cannot help, the rocket falls {target_shortfall_m} m short.",
         ("target_shortfall_m", lambda F: F["target_m"] - F["unbraked_apogee_m"])),
    Rule("target_below", "optimal", "target_m", "<", "full_brakes_apogee_m",
         "The target {target_m} m is below the apogee with full brakes ({full_brakes_apogee_m} m): outside the "
         "brakes' authority by {target_excess_m} m.",
         ("target_excess_m", lambda F: F["full_brakes_apogee_m"] - F["target_m"])),
    Rule("design_short", "design", "design_share_pct", "<", "design_requested_pct",
         "The target is reachable in {design_share_pct} % of {design_runs} dispersed flights, {design_shortfall_pct} "
         "points short of the requested {design_requested_pct} %. {design_advice}"),
    Rule("mc_unreachable", "montecarlo", "mc_reachable_n", "<", "mc_runs",
         "In {mc_unreachable_n} of {mc_runs} dispersed flights the target is outside the brakes' authority (the "
         "flight without brakes is too low, or full brakes too high).",
         ("mc_unreachable_n", lambda F: F["mc_runs"] - F["mc_reachable_n"])),
    Rule("drogue_rate_low", "recovery", "rec_drogue_rate_mps", "<", "limit_drogue_rate_min_mps",
         "Under the drogue the rocket comes down at {rec_drogue_rate_mps} m/s, slower than the {limit_drogue_rate_min_mps} "
         "m/s the rules ask for: it drifts farther in the wind than it needs to; a smaller drogue."),
    Rule("drogue_rate_high", "recovery", "rec_drogue_rate_mps", ">", "limit_drogue_rate_max_mps",
         "Under the drogue the rocket comes down at {rec_drogue_rate_mps} m/s, faster than the {limit_drogue_rate_max_mps} "
         "m/s the rules allow: the main opens at too high a speed; a larger drogue."),
    Rule("main_rate_high", "recovery", "rec_main_rate_mps", ">", "limit_main_rate_max_mps",
         "Under the main the rocket lands at {rec_main_rate_mps} m/s, faster than the {limit_main_rate_max_mps} m/s "
         "the rules allow; a larger main."),
    Rule("main_altitude_high", "recovery", "rec_main_altitude_m", ">", "limit_main_altitude_max_m",
         "The main opens at {rec_main_altitude_m} m AGL, above the {limit_main_altitude_max_m} m the rules allow: "
         "the rocket drifts under it; deploy it lower."),
    Rule("landing_energy_high", "recovery", "rec_energy_max_J", ">", "limit_landing_energy_max_J",
         "The {rec_energy_section} section lands with {rec_energy_max_J} J, more than the {limit_landing_energy_max_J} J "
         "the rules allow; a larger main or a lighter section."),
    Rule("drift_high", "recovery", "rec_drift_worst_m", ">", "limit_drift_max_m",
         "The rocket drifts up to {rec_drift_worst_m} m from the pad, more than the {limit_drift_max_m} m the rules "
         "allow; deploy the main lower or fly in less wind."),
    Rule("landing_outside_range", "recovery", "rec_ellipse_997_edge_m", "<", 0,
         "The 99.7 % landing ellipse reaches {rec_ellipse_997_beyond_m} m beyond the range's edge "
         "({rec_mc_outside_range_n} of {rec_mc_landed_n} dispersed flights land outside it).",
         ("rec_ellipse_997_beyond_m", lambda F: -F["rec_ellipse_997_edge_m"])),
)

UNSTABLE = ("UNSTABLE: the centre of mass is behind the centre of pressure (static margin "
            "{static_margin_worst_cal} cal). The rocket will not fly straight; do not fly it.")


def _derived(F: dict, available: dict) -> dict:
    """The figures the rules compare that no section computes: the worst margins, the rail's wind limit."""
    D = {}
    margins = [F[k] for k in ("static_margin_pad_cal", "static_margin_burnout_cal", "static_margin_min_cal",
                              "static_margin_no_body_lift_min_cal", "static_margin_pad_no_body_lift_cal") if k in F]
    D["static_margin_worst_cal"] = float(min(margins))
    if D["static_margin_worst_cal"] >= 0:
        D["static_margin_low_cal"] = float(min(F.get("static_margin_no_body_lift_min_cal",
                                                     F["static_margin_pad_no_body_lift_cal"]),
                                               F["static_margin_pad_no_body_lift_cal"]))
        D["static_margin_high_cal"] = float(max(F.get("static_margin_max_cal", F["static_margin_burnout_cal"]),
                                                F["static_margin_burnout_cal"]))
    if available.get("nominal"):
        D["rail_wind_limit_mps"] = F["v_rail_exit_mps"] / F["limit_rail_wind_ratio"]
    return D


def evaluate(F: dict, sections, rules=RULES) -> tuple[list[ReportWarning], bool, dict]:
    """Apply ``rules`` to the figures ``F`` of ``sections``: ``(warnings, stable, the figures they add)``.

    An unstable rocket gets one warning first, and the rules of a stable rocket do not apply; a
    section that is not available is a warning of its own (stable rockets only).
    """
    available = {s.name: s.available for s in sections}
    added = _derived(F, available)
    G = {**F, **added}
    stable = G["static_margin_worst_cal"] >= 0
    W = [] if stable else [ReportWarning("unstable", UNSTABLE)]
    for r in rules:
        if (stable if r.when == "stable" else available.get(r.when)) and r.fires(G):
            if r.adds is not None:
                added[r.adds[0]] = G[r.adds[0]] = r.adds[1](G)
            W.append(ReportWarning(r.code, r.message))
    if stable:
        W += [ReportWarning(f"{s.name}_unavailable", s.title + " is not available: {" + s.name + "_reason}")
              for s in sections if not s.available]
    return W, stable, added


def headline(W, stable) -> str:
    """The report's first line (a template): ready, check the warnings, or unstable."""
    if not stable:
        return W[0].text
    if W:
        return "CHECK: " + ("one figure is" if len(W) == 1 else "{n_warnings} figures are") + \
            " outside the recommended range; see the warnings."
    return "READY: every figure is inside its recommended range."
