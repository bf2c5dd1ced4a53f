"""Plausibility before physics: what a rocket file can say that the schema cannot refuse.

The schema (:mod:`apogee_ctl.model.config`) checks each key on its own. A rocket can pass it and still
be nonsense the equations will happily integrate: a 10 m fin on a 0.16 m body, two square-metre
brake plates, a motor poking out of the nose, a centre of mass behind the centre of pressure.
:func:`check_rocket` refuses these before any flight is flown (one-line
:class:`~apogee_ctl.errors.ModelError`, exit 2), using the flight model's own centre of pressure
and centre of mass (:attr:`FlightModel.stability`, the expressions of the 6-DoF).

:func:`flight_warnings` reads a flown flight for where it left the aerodynamic model's range
(Mach beyond the subsonic model, angle of attack beyond the small-angle laws, the margin
crossing zero); the commands print each as ``warning: ...`` and carry them in their JSON.
"""
from __future__ import annotations

import math

import numpy as np

from .aero import MACH_CAP
from apogee_ctl.errors import ModelError

__all__ = ["FIN_SPAN_MAX_CAL", "FINENESS_MIN", "BRAKE_AREA_MAX_AREF", "BRAKE_CD0_MAX", "DRAG_CD_MAX",
           "BRAKE_TABLE_CD_MAX", "THRUST_WEIGHT_MAX", "WIND_MAX_MPS", "MACH_VALID", "ALPHA_VALID_DEG", "SPEED_DIVERGED_MPS", "RATE_DIVERGED_RAD_S",
           "check_geometry", "worst_margin", "check_stability",
           "check_rocket", "validity_figures", "flight_warnings"]

FIN_SPAN_MAX_CAL = 5.0       #: fin span at most 5 body diameters (real sets: 0.5-2)
FINENESS_MIN = 3.0           #: body length at least 3 diameters (real rockets: 10-25)
BRAKE_AREA_MAX_AREF = 3.0    #: total plate area at most 3 body cross-sections (RORO1-AB: 1.0)
BRAKE_CD0_MAX = 3.0          #: a flat plate normal to the flow: 1.2 (Hoerner); seed eq. 74: 0.94
DRAG_CD_MAX = 10.0           #: body drag coefficient (subsonic rockets: 0.3-0.8)
#: brake-table Cd (referred to the body cross-section) at most the plate rules' largest
#: (3 cross-sections of plates at Cd 3) plus a body's: the table may hold the whole rocket's drag
BRAKE_TABLE_CD_MAX = BRAKE_AREA_MAX_AREF * BRAKE_CD0_MAX + DRAG_CD_MAX
#: peak thrust at most 300 lift-off weights (the most violent hobby motors: about 100 g)
THRUST_WEIGHT_MAX = 300.0
WIND_MAX_MPS = 100.0         #: the strongest jet-stream winds; no launch happens in 50 m/s
MACH_VALID = MACH_CAP        #: Prandtl-Glauert held above this Mach: no transonic/supersonic model
ALPHA_VALID_DEG = 10.0       #: small-angle normal-force laws (seed eqs. 8-14)
ALPHA_CHECK_MACH = 0.15      #: angle of attack is judged where the flow matters (not at apogee)
#: a flight whose speed passes this has diverged numerically, whatever apogee it returns: Mach 15
#: at sea level, four times the six-fold motor of the hostile suite (Mach 4) [m/s]
SPEED_DIVERGED_MPS = 5000.0
#: nor does any rocket turn faster than this about any axis (a spin-stabilised sounding rocket
#: rolls at 10-30 rev/s, 60-190 rad/s; a tumbling airframe pitches at a few rad/s) [rad/s]
RATE_DIVERGED_RAD_S = 1000.0


def check_geometry(model) -> None:
    """Refuse geometry the schema cannot express: fins, plates, motor and body against each other."""
    cfg = model.cfg
    s, b, fi = cfg.source, cfg.body, cfg.fins
    d = b.diameter_m
    if b.length_m < FINENESS_MIN * d:
        raise ModelError(s, "body.diameter_m", f"{d:g} m on a {b.length_m:g} m body (length {b.length_m / d:.3g} "
                         f"diameters): expected a body at least {FINENESS_MIN:g} diameters long")
    if fi.span_m > FIN_SPAN_MAX_CAL * d:
        raise ModelError(s, "fins.span_m", f"{fi.span_m:g} m is {fi.span_m / d:.3g} body diameters: expected at most "
                         f"{FIN_SPAN_MAX_CAL:g} ({FIN_SPAN_MAX_CAL * d:.3g} m)")
    ab = cfg.air_brakes
    if ab is not None:
        if ab.count * ab.width_m > math.pi * d:
            raise ModelError(s, "air_brakes.width_m", f"{ab.count} plates of {ab.width_m:g} m do not fit around the "
                             f"body's circumference ({math.pi * d:.3g} m)")
        area = ab.count * ab.width_m * ab.height_m
        if area > BRAKE_AREA_MAX_AREF * model.geo.aref:
            raise ModelError(s, "air_brakes.height_m", f"plate area {area:.3g} m^2 is {area / model.geo.aref:.3g} body "
                             f"cross-sections: expected at most {BRAKE_AREA_MAX_AREF:g}")
        if ab.cd0 > BRAKE_CD0_MAX:
            raise ModelError(s, "air_brakes.cd0", f"{ab.cd0:g}: expected a plate drag coefficient up to "
                             f"{BRAKE_CD0_MAX:g} (a flat plate normal to the flow: 1.2)")
    bt = cfg.aero.brake_drag_table
    if bt is not None and max(bt.column("cd")) > BRAKE_TABLE_CD_MAX:
        raise ModelError(bt.source, "aero.brake_drag_table", f"brake Cd up to {max(bt.column('cd')):g}: expected at "
                         f"most {BRAKE_TABLE_CD_MAX:g} (referred to the body cross-section: plates of 3 "
                         f"cross-sections at Cd {BRAKE_CD0_MAX:g}, plus a body's {DRAG_CD_MAX:g})")
    for key in ("drag_table_power_off", "drag_table_power_on"):
        t = getattr(cfg.aero, key)
        if t is not None and max(t.column("cd")) > DRAG_CD_MAX:
            raise ModelError(t.source, f"aero.{key}", f"Cd up to {max(t.column('cd')):g}: expected at most "
                             f"{DRAG_CD_MAX:g} for a rocket body")
    eng = model.motor.eng
    front = cfg.motor.nozzle_position_m - eng.length_m
    if front < -1e-6:
        raise ModelError(s, "motor.nozzle_position_m", f"{cfg.motor.nozzle_position_m:g} m with a {eng.length_m:g} m "
                         f"motor puts its front {-front:.3g} m ahead of the nose tip: expected the motor inside "
                         "the body")
    if eng.diameter_m > d + 1e-6:
        raise ModelError(eng.path, "diameter", f"{eng.diameter_m * 1e3:g} mm motor in a {d * 1e3:g} mm body: "
                         "expected a motor that fits")
    w = math.hypot(cfg.wind.u_mps, cfg.wind.v_mps)
    if w > WIND_MAX_MPS:
        raise ModelError(s, "wind.u_mps", f"a {w:g} m/s wind: expected at most {WIND_MAX_MPS:g} m/s")
    if cfg.wind.profile is not None:
        prof = cfg.wind.profile
        top = max(math.hypot(u, v) for u, v in zip(prof.column("u_mps"), prof.column("v_mps")))
        if top > WIND_MAX_MPS:
            raise ModelError(prof.source, "wind.profile", f"a {top:g} m/s wind: expected at most {WIND_MAX_MPS:g} m/s")
    from .dynamics import mass_properties
    weight = float(mass_properties(cfg, model.motor, 0.0).mass) * float(model.atmosphere.gravity(0.0))
    peak = max(eng.thrust_N) * model.motor.thrust_scale * float(model.p_default[model.param_names.index("thrust_scale")])
    if peak < weight:
        raise ModelError(s, "mass.mass_kg", f"lift-off weight {weight:.0f} N exceeds the motor's peak thrust "
                         f"{peak:.0f} N: the rocket cannot leave the pad")
    if not peak <= THRUST_WEIGHT_MAX * weight:
        scaled = " (with the file's thrust_scale)" if peak != max(eng.thrust_N) else ""
        raise ModelError(eng.path, "thrust", f"peak thrust {peak:.4g} N{scaled} is {peak / weight:.3g} times the "
                         f"lift-off weight {weight:.0f} N: expected at most {THRUST_WEIGHT_MAX:g} (the most "
                         "violent hobby motors: about 100)")


def worst_margin(model, p=None) -> tuple[float, float, float]:
    """Smallest small-angle static margin [cal] over the burn and the coast and Mach 0.05-0.9,
    from the model's own C_P and C_G; returns ``(margin, t [s], Mach)``."""
    p = model.p_default if p is None else p
    tb = model.motor.burn_time_s
    times = np.r_[np.linspace(0.0, tb, 16), tb + 1.0]
    machs = np.array([0.05, 0.3, 0.6, MACH_VALID])
    tt, mm = np.meshgrid(times, machs)
    n = tt.size
    sm = np.array(model.stability.map(n)(tt.ravel()[None, :], 1e-4, mm.ravel()[None, :], p)[0]).ravel()
    if not np.isfinite(sm).all():
        i = int(np.argmin(np.isfinite(sm)))
        return math.nan, float(tt.ravel()[i]), float(mm.ravel()[i])
    i = int(np.argmin(sm))
    return float(sm[i]), float(tt.ravel()[i]), float(mm.ravel()[i])


def check_stability(model, allow_unstable: bool = False) -> list[str]:
    """Refuse a rocket whose static margin is negative at any instant (``allow_unstable``: a
    warning instead); returns the warnings."""
    sm, t, mach = worst_margin(model)
    if math.isfinite(sm) and sm >= 0:
        return []
    what = (f"static margin {sm:.2f} cal at t = {t:.2f} s, Mach {mach:.2f}: the centre of mass is behind the "
            f"centre of pressure, the rocket is unstable" if math.isfinite(sm) else
            f"the static margin is not finite at t = {t:.2f} s, Mach {mach:.2f}")
    if not allow_unstable:
        raise ModelError(model.cfg.source, "mass.cm_m", what + " (--allow-unstable flies it anyway)")
    return [what]


def check_rocket(model, allow_unstable: bool = False) -> list[str]:
    """:func:`check_geometry` then :func:`check_stability`; returns the warnings."""
    check_geometry(model)
    return check_stability(model, allow_unstable)


def validity_figures(result) -> dict:
    """Where a flown flight stands against the aerodynamic model's range: the highest Mach
    ``mach_max`` [-] at ``t_mach_max_s`` [s] (and the span above :data:`MACH_VALID`,
    ``t_above_mach_valid_s``), the largest angle of attack where the flow matters
    ``alpha_max_flow_deg`` [deg] (off the rail, Mach >= 0.15) at ``t_alpha_max_flow_s`` [s] and
    its Mach, the lowest in-flight static margin ``static_margin_flight_min_cal`` [cal] at
    ``t_static_margin_flight_min_s`` [s]; the limits ``mach_valid``, ``alpha_valid_deg``."""
    t = result.t
    mach = result.series("mach")
    i = int(np.argmax(mach))
    F = {"mach_valid": MACH_VALID, "alpha_valid_deg": ALPHA_VALID_DEG, "mach_max": float(mach[i]),
         "t_mach_max_s": float(t[i])}
    above = t[mach > MACH_VALID]
    if len(above):
        F["t_above_mach_valid_s"] = (float(above[0]), float(above[-1]))
    off = (t > result.t_rail_exit_s) & (mach >= ALPHA_CHECK_MACH)
    if off.any():
        alpha = np.degrees(result.series("alpha"))
        j = int(np.argmax(np.where(off, alpha, -np.inf)))
        F.update(alpha_max_flow_deg=float(alpha[j]), t_alpha_max_flow_s=float(t[j]), mach_alpha_max_flow=float(mach[j]))
    after = t > result.t_rail_exit_s
    if after.any():
        sm = result.series("static_margin_cal")
        k = int(np.argmin(np.where(after, sm, np.inf)))
        F.update(static_margin_flight_min_cal=float(sm[k]), t_static_margin_flight_min_s=float(t[k]))
    return F


def flight_warnings(result) -> list[str]:
    """Where a flown flight leaves the aerodynamic model's range, one sentence each (from
    :func:`validity_figures`)."""
    F = validity_figures(result)
    out = []
    if F["mach_max"] > MACH_VALID:
        t0, t1 = F["t_above_mach_valid_s"]
        out.append(f"the flight reaches Mach {F['mach_max']:.2f} at t = {F['t_mach_max_s']:.2f} s (above Mach "
                   f"{MACH_VALID:g} from {t0:.2f} to {t1:.2f} s): the aerodynamics are subsonic, valid to Mach "
                   f"{MACH_VALID:g}")
    if F.get("alpha_max_flow_deg", -math.inf) > ALPHA_VALID_DEG:
        out.append(f"the angle of attack reaches {F['alpha_max_flow_deg']:.1f} deg at t = {F['t_alpha_max_flow_s']:.2f} s "
                   f"(Mach {F['mach_alpha_max_flow']:.2f}): the normal-force laws are valid to about "
                   f"{ALPHA_VALID_DEG:g} deg")
    if F.get("static_margin_flight_min_cal", math.inf) < 0:
        out.append(f"the static margin falls to {F['static_margin_flight_min_cal']:.2f} cal at t = "
                   f"{F['t_static_margin_flight_min_s']:.2f} s: unstable in flight")
    return out
