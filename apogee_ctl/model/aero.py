"""Aerodynamic coefficients of the seed report's section 3, as expressions.

Every function accepts floats or CasADi SX alike and cites its equation in the seed report
(Arif 2017). Coefficients are referred to the body cross-section ``geo.aref`` unless stated.
Angles in [rad], lengths in [m].
"""
from __future__ import annotations

import math

import casadi as ca
import numpy as np

from apogee_ctl.numerics._math import if_else, interp_clamped
from .config import FIN_PROFILES
from .geometry import Geometry

__all__ = ["MANDELL_FINENESS_ETA", "MANDELL_ETA", "MANDELL_FINENESS_DELTA", "MANDELL_DELTA", "RE_CRIT", "LUG_CD",
           "MACH_CAP", "FORM_FACTOR_POWER", "beta", "fin_cn_alpha_single", "fin_body_interference", "fin_cn_alpha",
           "normal_force_parts", "normal_coefficient", "center_of_pressure", "cn_alpha_total", "pitch_damping_parts",
           "pitch_damping_aero", "pitch_damping_thrust", "roll_damping", "fin_roll_moment_arm", "skin_friction",
           "drag_zero_alpha", "stagnation_pressure_ratio", "friction_compressibility", "skin_friction_turbulent",
           "cd_friction", "cd_base_bullet", "cd_base", "cd_boattail", "cd_nose_pressure", "cd_fin_pressure",
           "cd_protuberance", "drag_components", "mandell_factors", "drag_alpha", "ALPHA_EQ37_MAX",
           "axial_from_total", "drag_table_lookup", "boundary_layer_thickness", "brake_cd0", "brake_plate_cd",
           "brake_plate_cl", "aileron_effectiveness", "aileron_lift", "aileron_induced_drag"]

#: Mandell (1973), Fig. 35-36 p. 405: cross-flow factors against body fineness ratio l/d,
#: as digitised in the EPFL Rocket Team's simulator (successor of the seed's code).
MANDELL_FINENESS_ETA = (4, 6, 8, 10, 12, 14, 16, 18, 20, 22, 24)
MANDELL_ETA = (0.60, 0.63, 0.66, 0.68, 0.71, 0.725, 0.74, 0.75, 0.758, 0.77, 0.775)
MANDELL_FINENESS_DELTA = (4, 6, 8, 10, 12, 14, 16, 18, 20)
MANDELL_DELTA = (0.78, 0.86, 0.92, 0.94, 0.96, 0.97, 0.975, 0.98, 0.982)

RE_CRIT = 1.0e5        #: laminar-turbulent transition Reynolds number, seed section 3.4
LUG_CD = 0.8           #: drag of a pin protruding from a flat surface, on its frontal area [14]
MACH_CAP = 0.9         #: Prandtl-Glauert factor held at its M = 0.9 value above (not transonic)
#: Hoerner's forebody form factor 1 + 60/(l/d)^3 + 0.0025 l/d; the seed's eq. 25 prints the
#: power 1, which multiplies skin friction by 4.6 on RORO1 (see tests/test_aero.py).
FORM_FACTOR_POWER = 3.0


def beta(mach):
    """Subsonic compressibility factor sqrt(1 - M^2) (eq. 11 and 38).

    The seed prints sqrt(M^2 - 1), the supersonic form; below Mach 1 the Prandtl-Glauert factor is
    sqrt(1 - M^2). It is held at its Mach 0.9 value above Mach 0.9, where the model is outside its
    validity (the simulator reports the maximum Mach so the user can see it).

    Parameters
    ----------
    mach : float or casadi.SX/MX
        Mach number [-].

    Returns
    -------
    float or casadi.SX/MX
        sqrt(1 - M^2), held above Mach 0.9 [-].
    """
    m = ca.fmin(mach, MACH_CAP)
    return ca.sqrt(1 - m * m)


# --------------------------------------------------------------------------- normal force
def fin_cn_alpha_single(geo: Geometry, mach):
    """Normal-force slope of one fin, eq. 10, referred to A_ref [1/rad].

    Parameters
    ----------
    geo : Geometry
        The rocket's geometry (SI units).
    mach : float or casadi.SX/MX
        Mach number [-].

    Returns
    -------
    float or casadi.SX/MX
        Normal-force slope of one fin on A_ref [1/rad].
    """
    s, af = geo.fin_span, geo.fin_area
    return (2 * math.pi * s * s / geo.aref) / (
        1 + ca.sqrt(1 + (beta(mach) * s * s / (af * math.cos(geo.fin_midchord_sweep))) ** 2))


def fin_body_interference(geo: Geometry) -> float:
    """K_T(B) = 1 + d / (2 l_s + d), eq. 14, with d the body diameter under the fins.

    Parameters
    ----------
    geo : Geometry
        The rocket's geometry (SI units).

    Returns
    -------
    float
        K_T(B) [-].
    """
    d = geo.fin_body_diameter
    return 1 + d / (2 * geo.fin_span + d)


def fin_cn_alpha(geo: Geometry, mach):
    """Normal-force slope of the fin set with body interference, eqs. 12-13 [1/rad].

    Parameters
    ----------
    geo : Geometry
        The rocket's geometry (SI units).
    mach : float or casadi.SX/MX
        Mach number [-].

    Returns
    -------
    float or casadi.SX/MX
        Normal-force slope of the fin set on A_ref [1/rad].
    """
    return fin_body_interference(geo) * geo.fin_count / 2 * fin_cn_alpha_single(geo, mach)


def normal_force_parts(geo: Geometry, alpha, sin_alpha, mach, body_lift_k: float):
    """Normal-force parts as ``(x [m], g)`` pairs with C_N,i = g_i sin(alpha).

    Writing each part's C_N as g_i sin(alpha) lets the force vector be built from the body-frame
    cross velocity without dividing by it: sin(alpha) e_perp = v_perp / |v|.
    nose / boat-tail eq. 8 (C_N = C_Na,pot sin(alpha)); body lift eq. 9 at the planform
    centroids (eqs. 18-19); fins eqs. 10-14 (C_N = C_Na alpha).

    Parameters
    ----------
    geo : Geometry
        The rocket's geometry (SI units).
    alpha : float or casadi.SX/MX
        Angle of attack [rad] (> 0: pass a small floor at zero).
    sin_alpha : float or casadi.SX/MX
        sin(alpha) [-], with the caller's small floor.
    mach : float or casadi.SX/MX
        Mach number [-].
    body_lift_k : float
        Body-lift coefficient K of eq. 9 [-] (0: no body lift).

    Returns
    -------
    list of tuple
        ``(x, g)`` per part: centre of pressure from the tip [m] and g_i [-] with C_N,i = g_i
        sin(alpha).
    """
    parts = []
    for p in geo.parts:
        if p.cn_alpha_potential != 0.0:
            parts.append((p.x_cp, p.cn_alpha_potential))
        if body_lift_k > 0:
            parts.append((p.planform_x, body_lift_k * p.planform_area / geo.aref * sin_alpha))
    # alpha / sin(alpha) -> 1 at alpha = 0; sin_alpha carries a small floor from the caller
    parts.append((geo.fin_x_cp, fin_cn_alpha(geo, mach) * alpha / sin_alpha))
    return parts


def normal_coefficient(geo, alpha, sin_alpha, mach, body_lift_k):
    """Total C_N (eq. 5) [-].

    Parameters
    ----------
    geo : Geometry
        The rocket's geometry (SI units).
    alpha : float or casadi.SX/MX
        Angle of attack [rad] (> 0: pass a small floor at zero).
    sin_alpha : float or casadi.SX/MX
        sin(alpha) [-], with the caller's small floor.
    mach : float or casadi.SX/MX
        Mach number [-].
    body_lift_k : float
        Body-lift coefficient K of eq. 9 [-] (0: no body lift).

    Returns
    -------
    float or casadi.SX/MX
        C_N on A_ref [-].
    """
    return sum(g for _, g in normal_force_parts(geo, alpha, sin_alpha, mach, body_lift_k)) * sin_alpha


def center_of_pressure(geo, alpha, sin_alpha, mach, body_lift_k):
    """X_cp from the nose tip, eq. 15 [m] (the common factor sin(alpha)/alpha cancels).

    Parameters
    ----------
    geo : Geometry
        The rocket's geometry (SI units).
    alpha : float or casadi.SX/MX
        Angle of attack [rad] (> 0: pass a small floor at zero).
    sin_alpha : float or casadi.SX/MX
        sin(alpha) [-], with the caller's small floor.
    mach : float or casadi.SX/MX
        Mach number [-].
    body_lift_k : float
        Body-lift coefficient K of eq. 9 [-] (0: no body lift).

    Returns
    -------
    float or casadi.SX/MX
        Centre of pressure from the nose tip [m].
    """
    parts = normal_force_parts(geo, alpha, sin_alpha, mach, body_lift_k)
    return sum(x * g for x, g in parts) / sum(g for _, g in parts)


def cn_alpha_total(geo, alpha, sin_alpha, mach, body_lift_k):
    """C_N / alpha, the stability derivative of eq. 4 [1/rad] (``alpha`` > 0: pass a floor).

    Parameters
    ----------
    geo : Geometry
        The rocket's geometry (SI units).
    alpha : float or casadi.SX/MX
        Angle of attack [rad] (> 0: pass a small floor at zero).
    sin_alpha : float or casadi.SX/MX
        sin(alpha) [-], with the caller's small floor.
    mach : float or casadi.SX/MX
        Mach number [-].
    body_lift_k : float
        Body-lift coefficient K of eq. 9 [-] (0: no body lift).

    Returns
    -------
    float or casadi.SX/MX
        C_N / alpha [1/rad].
    """
    return normal_coefficient(geo, alpha, sin_alpha, mach, body_lift_k) / alpha


# --------------------------------------------------------------------------- damping
def pitch_damping_parts(geo, mach):
    """Small-angle C_Na,i and x_i of each part for the damping sums of eq. 20.

    Parameters
    ----------
    geo : Geometry
        The rocket's geometry (SI units).
    mach : float or casadi.SX/MX
        Mach number [-].

    Returns
    -------
    list of tuple
        ``(x, C_Na)`` per part: position from the tip [m] and small-angle normal-force slope
        [1/rad].
    """
    out = [(p.x_cp, p.cn_alpha_potential) for p in geo.parts if p.cn_alpha_potential != 0.0]
    out.append((geo.fin_x_cp, fin_cn_alpha(geo, mach)))
    return out


def pitch_damping_aero(geo, rho, speed, mach, x_ref):
    """Aerodynamic pitch-damping coefficient about ``x_ref``, eq. 20 [N m s].

    The seed prints (rho/2) v^2; the moment of a part at arm l in a rotation omega is
    (rho/2) v^2 A C_Na (l omega / v) l, so the coefficient multiplying omega is (rho/2) v A C_Na l^2.

    Parameters
    ----------
    geo : Geometry
        The rocket's geometry (SI units).
    rho : float or casadi.SX/MX
        Air density [kg/m^3].
    speed : float or casadi.SX/MX
        Airspeed [m/s].
    mach : float or casadi.SX/MX
        Mach number [-].
    x_ref : float or casadi.SX/MX
        Reference point (centre of mass) from the tip [m].

    Returns
    -------
    float or casadi.SX/MX
        Pitch-damping coefficient multiplying the pitch rate [N m s].
    """
    return 0.5 * rho * speed * geo.aref * sum(c * (x - x_ref) ** 2 for x, c in pitch_damping_parts(geo, mach))


def pitch_damping_thrust(mass_flow, l_nozzle, l_propellant):
    """Thrust (jet) damping coefficient, eq. 21 [N m s]: mdot (l_cn^2 - l_cc^2).

    Parameters
    ----------
    mass_flow : float or casadi.SX/MX
        Propellant mass flow [kg/s].
    l_nozzle : float or casadi.SX/MX
        Nozzle exit to centre of mass [m].
    l_propellant : float or casadi.SX/MX
        Propellant centre of mass to centre of mass [m].

    Returns
    -------
    float or casadi.SX/MX
        Jet-damping coefficient [N m s].
    """
    return mass_flow * (l_nozzle**2 - l_propellant**2)


def roll_damping(geo, rho, speed, mach):
    """Roll-damping coefficient multiplying the roll rate, eqs. 22-24 [N m s].

    Moment = -(rho/2) v N C_Na0 sum(c xi dxi) omega, with C_Na0 = 2 pi / beta.

    Parameters
    ----------
    geo : Geometry
        The rocket's geometry (SI units).
    rho : float or casadi.SX/MX
        Air density [kg/m^3].
    speed : float or casadi.SX/MX
        Airspeed [m/s].
    mach : float or casadi.SX/MX
        Mach number [-].

    Returns
    -------
    float or casadi.SX/MX
        Roll-damping coefficient multiplying the roll rate [N m s].
    """
    return 0.5 * rho * speed * geo.fin_count * 2 * math.pi / beta(mach) * geo.fin_roll_integral


def fin_roll_moment_arm(geo) -> float:
    """Distance from the axis to the fins' mean aerodynamic chord, r + y_MAC [m].

    Parameters
    ----------
    geo : Geometry
        The rocket's geometry (SI units).

    Returns
    -------
    float
        Axis to the fins' mean aerodynamic chord [m].
    """
    return geo.fin_body_diameter / 2 + geo.fin_y_mac


# --------------------------------------------------------------------------- drag
def skin_friction(re):
    """Skin-friction coefficient with transition, eqs. 29-30 (Mandell's form
    C_f = 0.074 Re^-0.2 - B / Re, B = Re_c (0.074 Re_c^-0.2 - 1.328 Re_c^-0.5); the seed's print
    of the turbulent branch is garbled).

    Parameters
    ----------
    re : float or casadi.SX/MX
        Reynolds number [-].

    Returns
    -------
    float or casadi.SX/MX
        Skin-friction coefficient C_f [-].
    """
    b = RE_CRIT * (0.074 / RE_CRIT**0.2 - 1.328 / RE_CRIT**0.5)
    re_t = ca.fmax(re, RE_CRIT)
    re_l = ca.fmax(re, 1.0)
    return if_else(re <= RE_CRIT, 1.328 / ca.sqrt(re_l), 0.074 / re_t**0.2 - b / re_t)


def drag_zero_alpha(geo, re_body, re_fin):
    """Zero-angle drag build-up, eqs. 25-28 and 31 with the launch lug [-].

    Eq. 31 lists C_D,fb twice; the forebody term is counted once here.

    Parameters
    ----------
    geo : Geometry
        The rocket's geometry (SI units).
    re_body : float or casadi.SX/MX
        Reynolds number on the body length [-].
    re_fin : float or casadi.SX/MX
        Reynolds number on the fins' mean chord [-].

    Returns
    -------
    float or casadi.SX/MX
        Zero-angle C_D on A_ref [-].
    """
    d = geo.diameter
    cf_b, cf_f = skin_friction(re_body), skin_friction(re_fin)
    wet_ratio = sum(p.wetted_area for p in geo.parts) / geo.aref
    form = 1 + 60 / (geo.length / d) ** FORM_FACTOR_POWER + 0.0025 * geo.cylinder_length / d
    cd_fb = form * wet_ratio * cf_b                                                   # eq. 25
    cd_base = 0.029 * (geo.base_diameter / d) ** 3 / ca.sqrt(cd_fb)                    # eq. 26
    thick = 1 + 2 * geo.fin_thickness / geo.fin_mean_chord
    k_area = 4 * geo.fin_count / (math.pi * d * d)
    cd_fin = 2 * cf_f * thick * k_area * geo.fin_planform_area                          # eq. 27
    cd_int = cf_f * thick * k_area * (geo.fin_planform_area - geo.fin_area)             # eq. 28
    cd_lug = LUG_CD * geo.lug_area / geo.aref
    return cd_fb + cd_base + cd_fin + cd_int + cd_lug


# --------------------------------------------------------------------------- component build-up
# Zero-angle drag with each component's own Mach law, after OpenRocket's technical documentation
# (S. Niskanen, "OpenRocket technical documentation", v13.05, 2013, section "Drag forces" and the
# appendix "Blunt cylinder"; built on Barrowman's thesis/TIR-100 and Hoerner's "Fluid-Dynamic
# Drag", 1965). Cited below as "Niskanen, <subsection>".
# Each ``cd_*`` is referred to ``geo.aref`` and valid subsonically (the model stops at Mach 0.9).

def stagnation_pressure_ratio(mach):
    """q_stag / q = 1 + M^2/4 + M^4/40 below Mach 1 [-] (Hoerner pp. 15-2, 16-3, as quoted by
    Niskanen, "Blunt cylinder"): the pressure on a face normal to the flow, for blunt parts whose
    drag does not follow the Prandtl factor.

    Parameters
    ----------
    mach : float or casadi.SX/MX
        Mach number [-].

    Returns
    -------
    float or casadi.SX/MX
        q_stag / q [-].
    """
    m2 = mach * mach
    return 1 + m2 / 4 + m2 * m2 / 40


def friction_compressibility(mach):
    """Subsonic compressibility factor of turbulent skin friction, 1 - 0.1 M^2 [-]
    (Niskanen, "Compressibility corrections").

    Parameters
    ----------
    mach : float or casadi.SX/MX
        Mach number [-].

    Returns
    -------
    float or casadi.SX/MX
        Factor on C_f [-].
    """
    return 1 - 0.1 * mach * mach


def skin_friction_turbulent(re, roughness_ratio):
    """Turbulent skin-friction coefficient on the wetted area [-] (Niskanen, "Skin friction
    coefficients"; roughness heights of finishes there, from Hoerner p. 5-3).

    The smooth-wall law C_f = (1.50 ln Re - 5.6)^-2, held at its Re = 1e4 value below, or the
    roughness-limited C_f = 0.032 (R_s/L)^0.2 when larger (above the roughness's critical
    Reynolds number 51 (R_s/L)^-1.039 the friction no longer falls with Re; the two laws are
    about equal there, so taking the larger switches without a jump). ``roughness_ratio`` = R_s / L.

    Parameters
    ----------
    re : float or casadi.SX/MX
        Reynolds number on the part's length [-].
    roughness_ratio : float
        Roughness height over that length R_s / L [-].

    Returns
    -------
    float or casadi.SX/MX
        Turbulent C_f on the wetted area [-].
    """
    r = ca.fmax(re, 1.0e4)
    smooth = 1 / (1.50 * ca.log(r) - 5.6) ** 2
    return ca.fmax(smooth, 0.032 * roughness_ratio**0.2)


def cd_friction(geo, re_body, re_fin, mach, roughness_m):
    """Skin-friction drag of body and fins, Niskanen, "Skin friction drag
    coefficient" [-]:
    C_f,c [(1 + 1/(2 f_B)) A_wet,body + (1 + 2 t / c) A_wet,fins] / A_ref, with C_f of the body
    on its length and of the fins on their mean chord, each times (1 - 0.1 M^2).

    Parameters
    ----------
    geo : Geometry
        The rocket's geometry (SI units).
    re_body : float or casadi.SX/MX
        Reynolds number on the body length [-].
    re_fin : float or casadi.SX/MX
        Reynolds number on the fins' mean chord [-].
    mach : float or casadi.SX/MX
        Mach number [-].
    roughness_m : float
        Surface roughness height [m].

    Returns
    -------
    float or casadi.SX/MX
        Friction C_D on A_ref [-].
    """
    fb = geo.length / geo.diameter
    body = skin_friction_turbulent(re_body, roughness_m / geo.length) * (1 + 1 / (2 * fb)) \
        * geo.body_wetted_area
    fins = skin_friction_turbulent(re_fin, roughness_m / geo.fin_mean_chord) \
        * (1 + 2 * geo.fin_thickness / geo.fin_mean_chord) * geo.fin_wetted_area
    return friction_compressibility(mach) * (body + fins) / geo.aref


def cd_base_bullet(mach):
    """Base drag on the base's own area, 0.12 + 0.13 M^2 below Mach 1 [-] (Fleeman, "Tactical
    missile design", p. 23, as used by Niskanen, "Base drag").

    Parameters
    ----------
    mach : float or casadi.SX/MX
        Mach number [-].

    Returns
    -------
    float or casadi.SX/MX
        Base C_D on the base's own area [-].
    """
    return 0.12 + 0.13 * mach * mach


def cd_base(geo, mach, base_area):
    """Base drag referred to A_ref [-]; ``base_area`` is the aft end's area, less the motor's
    while it fires (Niskanen, "Base drag": the jet fills that part of the base).

    Parameters
    ----------
    geo : Geometry
        The rocket's geometry (SI units).
    mach : float or casadi.SX/MX
        Mach number [-].
    base_area : float or casadi.SX/MX
        Area of the aft end [m^2], less the motor's while it fires.

    Returns
    -------
    float or casadi.SX/MX
        Base C_D on A_ref [-].
    """
    return cd_base_bullet(mach) * base_area / geo.aref


def cd_boattail(geo, mach):
    """Pressure drag of the boat-tail and of any mid-body narrowing, referred to A_ref [-]
    (Niskanen, "Boattail pressure drag", from Hoerner's wedges): the base drag of each
    narrowing's aft area, times 1 for a length/height ratio gamma = l / (d_1 - d_2) below 1,
    (3 - gamma)/2 between 1 and 3, 0 above.

    Parameters
    ----------
    geo : Geometry
        The rocket's geometry (SI units).
    mach : float or casadi.SX/MX
        Mach number [-].

    Returns
    -------
    float or casadi.SX/MX
        Boat-tail (and narrowing) pressure C_D on A_ref [-].
    """
    out = 0.0
    for length, d_fore, d_aft in geo.reductions:
        gam = length / (d_fore - d_aft)
        share = min(max((3 - gam) / 2, 0.0), 1.0)
        out = out + share * cd_base_bullet(mach) * math.pi * d_aft**2 / 4 / geo.aref
    return out


def cd_nose_pressure(geo, mach):
    """Nose pressure drag referred to A_ref [-]: 0.8 sin^2(phi) of the joint angle phi between
    nose and body (Niskanen, "Nose cone pressure drag", from the Handbook of Supersonic
    Aerodynamics p. 237; zero for the tangent ogive and the von Karman shape), scaled with the
    stagnation pressure since it comes from flow separation at the joint, not from a potential
    flow (ibid.: it "cannot be corrected ... using the Prandtl coefficient").

    Parameters
    ----------
    geo : Geometry
        The rocket's geometry (SI units).
    mach : float or casadi.SX/MX
        Mach number [-].

    Returns
    -------
    float or casadi.SX/MX
        Nose pressure C_D on A_ref [-].
    """
    return 0.8 * math.sin(geo.nose_joint_angle) ** 2 * stagnation_pressure_ratio(mach)


def cd_fin_pressure(geo, mach, profile: str):
    """Fin pressure drag (leading and trailing edges) referred to A_ref [-], Niskanen, "Fin
    pressure drag", on the fins' frontal area N t s.

    Leading edge normal to the flow: rounded or airfoil profiles (1 - M^2)^-0.417 - 1
    (Barrowman's empirical law, M < 0.9), a square profile the blunt face 0.85 q_stag/q.
    A swept edge sees the flow's component normal to it (cross-flow principle, Hoerner p. 3-11):
    its dynamic pressure, cos^2 Gamma_L of the free stream's (as Niskanen), and its Mach number
    M cos Gamma_L, at which the normal-edge laws are evaluated (Niskanen takes M itself, which
    puts the drag rise of a 40-degree swept fin at the Mach number of an unswept one).
    Trailing edge: the base drag (square), half of it (rounded), none (airfoil).

    Parameters
    ----------
    geo : Geometry
        The rocket's geometry (SI units).
    mach : float or casadi.SX/MX
        Mach number [-].
    profile : str
        Fin edge profile, one of :data:`~apogee_ctl.model.config.FIN_PROFILES`.

    Returns
    -------
    float or casadi.SX/MX
        Fin edge pressure C_D on A_ref [-].
    """
    if profile not in FIN_PROFILES:
        raise ValueError(f"unknown fin profile {profile!r}")
    m_normal = ca.fmin(mach, MACH_CAP) * math.cos(geo.fin_le_sweep)
    if profile == "square":
        le = 0.85 * stagnation_pressure_ratio(m_normal)
    else:
        le = (1 - m_normal * m_normal) ** -0.417 - 1
    te = {"square": 1.0, "rounded": 0.5, "airfoil": 0.0}[profile] * cd_base_bullet(mach)
    return (le * math.cos(geo.fin_le_sweep) ** 2 + te) * geo.fin_frontal_area / geo.aref


def cd_protuberance(geo, mach):
    """Launch lugs and rail buttons referred to A_ref [-]: a pin protruding from the body,
    C_D 0.80 on its frontal area at low speed (Hoerner p. 5-8), varying with the stagnation
    pressure (Niskanen, "Parasitic drag": 0.85 q_stag/q for a guide as long as it is wide).

    Parameters
    ----------
    geo : Geometry
        The rocket's geometry (SI units).
    mach : float or casadi.SX/MX
        Mach number [-].

    Returns
    -------
    float or casadi.SX/MX
        Launch lug and rail button C_D on A_ref [-].
    """
    return 0.85 * stagnation_pressure_ratio(mach) * geo.lug_area / geo.aref


def drag_components(geo, re_body, re_fin, mach, base_area, roughness_m, fin_profile):
    """Zero-angle drag build-up with each part's own Mach law, as ``{part: C_D}`` on A_ref.

    Parts: ``friction`` (body and fins), ``base``, ``boattail``, ``nose`` (pressure drag),
    ``fins`` (pressure drag of the edges), ``protuberances`` (lugs, buttons). Their sum is the
    zero-angle C_D (the seed's eq. 38 correction is not applied on top).

    Parameters
    ----------
    geo : Geometry
        The rocket's geometry (SI units).
    re_body : float or casadi.SX/MX
        Reynolds number on the body length [-].
    re_fin : float or casadi.SX/MX
        Reynolds number on the fins' mean chord [-].
    mach : float or casadi.SX/MX
        Mach number [-].
    base_area : float or casadi.SX/MX
        Area of the aft end [m^2], less the motor's while it fires.
    roughness_m : float
        Surface roughness height [m].
    fin_profile : str
        Fin edge profile, one of :data:`~apogee_ctl.model.config.FIN_PROFILES`.

    Returns
    -------
    dict
        Part name -> C_D on A_ref [-] (floats or CasADi expressions).
    """
    return {
        "friction": cd_friction(geo, re_body, re_fin, mach, roughness_m),
        "base": cd_base(geo, mach, base_area),
        "boattail": cd_boattail(geo, mach),
        "nose": cd_nose_pressure(geo, mach),
        "fins": cd_fin_pressure(geo, mach, fin_profile),
        "protuberances": cd_protuberance(geo, mach),
    }


def mandell_factors(fineness: float) -> tuple[float, float]:
    """(delta, eta) of Mandell's Fig. 35-36 at body fineness l/d, held at the table's ends.

    Parameters
    ----------
    fineness : float
        Body length over diameter [-].

    Returns
    -------
    tuple of float
        ``(delta, eta)`` [-].
    """
    return (float(np.interp(fineness, MANDELL_FINENESS_DELTA, MANDELL_DELTA)),
            float(np.interp(fineness, MANDELL_FINENESS_ETA, MANDELL_ETA)))


def drag_alpha(geo, alpha):
    """Drag increment at angle of attack, eqs. 32-35 [-].

    Parameters
    ----------
    geo : Geometry
        The rocket's geometry (SI units).
    alpha : float or casadi.SX/MX
        Angle of attack [rad] (> 0: pass a small floor at zero).

    Returns
    -------
    float or casadi.SX/MX
        C_D increment on A_ref [-].
    """
    d = geo.diameter
    delta, eta = mandell_factors(geo.length / d)
    cd_body = 2 * delta * alpha**2 + 3.6 * eta * (1.36 * geo.length - 0.55 * geo.nose_length) * alpha**3 / (math.pi * d)
    rs = geo.fin_body_diameter / (2 * geo.fin_span + geo.fin_body_diameter)
    kfb = 0.8065 * rs**2 + 1.1553 * rs
    kbf = 0.1935 * rs**2 + 0.8174 * rs + 1
    cd_fin = alpha**2 * (1.2 * 4 * geo.fin_planform_area / (math.pi * d * d)
                         + 3.12 * (kfb + kbf - 1) * 4 * geo.fin_area / (math.pi * d * d))
    return cd_body + cd_fin


ALPHA_EQ37_MAX = math.radians(60.0)  #: eq. 37 is singular at 90 deg; held here (see below)


def axial_from_total(cd, cn, alpha):
    """Axial coefficient from total drag and normal force, eq. 37 (= (C_D - C_N sin a) / cos a).

    Eq. 37 is singular at 90 deg, far past the build-up's validity (a few degrees): there C_D and
    C_N come from separate formulas and their difference divided by cos(alpha) is meaningless.
    The angle in this formula is held at 60 deg; that only acts at near-zero airspeed (on the pad
    with a cross wind), where the dynamic pressure makes the force negligible.

    Parameters
    ----------
    cd : float or casadi.SX/MX
        Total drag coefficient [-].
    cn : float or casadi.SX/MX
        Normal-force coefficient [-].
    alpha : float or casadi.SX/MX
        Angle of attack [rad] (> 0: pass a small floor at zero).

    Returns
    -------
    float or casadi.SX/MX
        Axial-force coefficient [-].
    """
    a = ca.fmin(alpha, ALPHA_EQ37_MAX)
    c = ca.cos(a)
    return (cd * c - 0.5 * cn * ca.sin(2 * a)) / (c * c)


def drag_table_lookup(table, mach):
    """Cd(Mach) from a user table (linear, held at the ends).

    Parameters
    ----------
    table : Table
        The rocket file's ``mach``, ``cd`` table.
    mach : float or casadi.SX/MX
        Mach number [-].

    Returns
    -------
    float or casadi.SX/MX
        C_D from the table [-].
    """
    return interp_clamped(mach, table.column("mach"), table.column("cd"))


# --------------------------------------------------------------------------- air brakes
def boundary_layer_thickness(x, re_x):
    """Turbulent flat-plate boundary-layer thickness 0.37 x Re_x^-0.2 [m].

    The seed's eq. 44 prints Re_x^0.25; the classical 1/7-power-law result (Schlichting,
    Boundary-Layer Theory, eq. 21.7) has the power 1/5, used here.

    Parameters
    ----------
    x : float or casadi.SX/MX
        Distance from the nose tip [m].
    re_x : float or casadi.SX/MX
        Reynolds number on ``x`` [-].

    Returns
    -------
    float or casadi.SX/MX
        Boundary-layer thickness [m].
    """
    return 0.37 * x / ca.fmax(re_x, 1.0) ** 0.2


def brake_cd0(cd0, angle_k, theta, theta_max):
    """Plate C_D0 with its angle trend: ``C_D0 (1 + k (theta/theta_max - 1/2))`` [-] (the model's
    ``brake_angle_k`` law; k = 0 is the seed's constant C_D0).

    Parameters
    ----------
    cd0 : float or symbol
        C_D0 at mid-travel [-].
    angle_k : float or symbol
        Relative slope over the travel [-].
    theta, theta_max : float, array or symbol
        Plate angle and its largest value [rad].

    Returns
    -------
    float, array or symbol
        C_D0 at ``theta`` [-].
    """
    return cd0 * (1 + angle_k * (theta / theta_max - 0.5))



PLATE_SIN_FLOOR = 1e-9  #: sin(theta) floor under a non-integer power: finite derivatives at theta = 0


def _plate_power(theta, exponent):
    """``sin^(n - 3) theta`` with its base floored: a symbolic power of zero has a NaN derivative."""
    return ca.fmax(ca.sin(theta), PLATE_SIN_FLOOR) ** (exponent - 3)


def brake_plate_cd(cd0, theta, delta, height, exponent=3):
    """Drag coefficient of one plate on its own area, eq. 45: C_D0 (1 - 0.25 delta/h) sin^n theta
    (n = 3 in the seed; another exponent is a plate law of another shape, same C_D0 at 90 deg).

    Parameters
    ----------
    cd0 : float or casadi.SX/MX
        Plate C_D0 [-].
    theta : float or casadi.SX/MX
        Plate angle [rad].
    delta : float or casadi.SX/MX
        Boundary-layer thickness at the plates [m].
    height : float
        Plate height [m].
    exponent : float or casadi.SX/MX
        Power n of sin(theta) [-] (3 in the seed).

    Returns
    -------
    float or casadi.SX/MX
        Plate C_D on its own area [-].
    """
    return cd0 * (1 - 0.25 * delta / height) * ca.sin(theta) ** 3 * _plate_power(theta, exponent)


def brake_plate_cl(cd0, theta, delta, height, exponent=3):
    """Lift (radial) coefficient of one plate on its own area, eq. 42 with the eq. 43 correction
    (sin^(n-1) theta cos theta: the plate's force normal to it, n = 3 in the seed).

    Parameters
    ----------
    cd0 : float or casadi.SX/MX
        Plate C_D0 [-].
    theta : float or casadi.SX/MX
        Plate angle [rad].
    delta : float or casadi.SX/MX
        Boundary-layer thickness at the plates [m].
    height : float
        Plate height [m].
    exponent : float or casadi.SX/MX
        Power n of sin(theta) [-] (3 in the seed).

    Returns
    -------
    float or casadi.SX/MX
        Plate radial-force coefficient on its own area [-].
    """
    return cd0 * (1 - 0.25 * delta / height) * ca.sin(theta) ** 2 * ca.cos(theta) * _plate_power(theta, exponent)


# --------------------------------------------------------------------------- ailerons
def aileron_effectiveness(chord_ratio: float) -> float:
    """Theoretical d(alpha)/d(eta) = sqrt(c_f/c) 4/pi, eq. 46.

    Parameters
    ----------
    chord_ratio : float
        Aileron chord over fin chord c_f / c [-].

    Returns
    -------
    float
        d(alpha)/d(eta) [-].
    """
    return math.sqrt(chord_ratio) * 4 / math.pi


def aileron_lift(geo, mach, deflection_equiv):
    """Normal force of one fin to an equivalent angle, eq. 47, referred to A_ref [-].

    Parameters
    ----------
    geo : Geometry
        The rocket's geometry (SI units).
    mach : float or casadi.SX/MX
        Mach number [-].
    deflection_equiv : float or casadi.SX/MX
        Equivalent angle of attack of the deflection [rad].

    Returns
    -------
    float or casadi.SX/MX
        Normal-force coefficient of one fin on A_ref [-].
    """
    return fin_cn_alpha_single(geo, mach) * deflection_equiv


def aileron_induced_drag(cl, deflection_equiv):
    """Induced drag of a deflected aileron, eq. 48 [-].

    Parameters
    ----------
    cl : float or casadi.SX/MX
        Aileron lift coefficient [-].
    deflection_equiv : float or casadi.SX/MX
        Equivalent angle of attack of the deflection [rad].

    Returns
    -------
    float or casadi.SX/MX
        Induced drag coefficient [-].
    """
    return cl * ca.tan(deflection_equiv)
