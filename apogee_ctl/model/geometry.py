"""Fixed geometric quantities of a rocket, computed once from its description (floats only).

Everything that varies with the flight (angle of attack, Mach, Reynolds number) is in
:mod:`apogee_ctl.model.aero`; this module holds lengths, areas and centroids [m, m^2].
Positions are from the nose tip, positive aft.
"""
from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

from .config import RocketConfig

__all__ = ["nose_radius", "Part", "Geometry"]

_N_PROFILE = 2001


def nose_radius(shape: str, x: np.ndarray, length: float, radius: float) -> np.ndarray:
    """Radius of the nose profile at distance ``x`` from the tip [m].

    ``ogive`` and ``tangent_ogive`` are both the tangent ogive (the usual meaning of "ogive" in
    model rocketry); ``von_karman`` is the Haack series with C = 0.

    Parameters
    ----------
    shape : str
        ``cone``, ``ogive`` (or ``tangent_ogive``) or ``von_karman``.
    x : ndarray
        Distance from the tip [m], clipped to the nose.
    length : float
        Nose length [m].
    radius : float
        Base radius [m].

    Returns
    -------
    ndarray
        Radius [m] at each ``x``.
    """
    x = np.clip(np.asarray(x, dtype=float), 0.0, length)
    if shape == "cone":
        return radius * x / length
    if shape in ("ogive", "tangent_ogive"):
        rho = (radius**2 + length**2) / (2 * radius)
        return np.sqrt(np.maximum(rho**2 - (length - x) ** 2, 0.0)) + radius - rho
    if shape == "von_karman":
        th = np.arccos(1 - 2 * x / length)
        return radius / math.sqrt(math.pi) * np.sqrt(np.maximum(th - np.sin(2 * th) / 2, 0.0))
    raise ValueError(f"unknown nose shape {shape!r}")


@dataclass(frozen=True)
class Part:
    """A body part for Barrowman: planform area [m^2] and its centroid [m], potential-flow
    normal-force slope (eq. 8) [-] and its centre of pressure [m]."""

    name: str
    planform_area: float
    planform_x: float
    cn_alpha_potential: float
    x_cp: float
    wetted_area: float


@dataclass(frozen=True)
class Geometry:
    """Lengths and areas of one rocket; see the field docstrings in the class body."""

    diameter: float          #: body (reference) diameter [m]
    aref: float              #: reference area, body cross-section [m^2]
    length: float            #: nose tip to aft end [m]
    nose_length: float       #: [m]
    cylinder_length: float   #: body tube length between nose and boat-tail [m]
    boattail_length: float   #: [m] (0 without)
    base_diameter: float     #: aft-end diameter [m]
    parts: tuple[Part, ...]  #: nose, body tube(s), transition, boat-tail
    fin_count: int
    fin_root: float
    fin_tip: float
    fin_span: float
    fin_thickness: float
    fin_x: float             #: root leading edge [m]
    fin_tip_le_offset: float  #: axial offset of the tip leading edge from the root's [m]
    fin_midchord_sweep: float  #: Gamma_c [rad]
    fin_area: float          #: exposed area of one fin A_fe [m^2]
    fin_mean_chord: float    #: l_m [m]
    fin_x_cp: float          #: eq. 17 [m]
    fin_y_mac: float         #: spanwise position of the mean aerodynamic chord from the root [m]
    fin_roll_integral: float  #: eq. 24 [m^4]
    lug_area: float          #: frontal area of all launch lugs [m^2]
    fin_le_sweep: float = 0.0       #: leading-edge sweep Gamma_L [rad]
    fin_body_diameter: float = 0.0  #: body diameter under the fins [m]
    reductions: tuple = ()          #: (length, fore and aft diameter) [m] of each narrowing
    nose_joint_angle: float = 0.0   #: angle of the nose profile to the body at their joint [rad]

    @property
    def base_area(self) -> float:
        """Area of the aft end [m^2]."""
        return math.pi * self.base_diameter**2 / 4

    @property
    def body_wetted_area(self) -> float:
        """Wetted area of nose, tube and boat-tail [m^2]."""
        return sum(p.wetted_area for p in self.parts)

    @property
    def fin_wetted_area(self) -> float:
        """Wetted area of the fin set, both sides of every fin [m^2]."""
        return 2 * self.fin_count * self.fin_area

    @property
    def fin_frontal_area(self) -> float:
        """Frontal area of the fin set, N t s [m^2]."""
        return self.fin_count * self.fin_thickness * self.fin_span

    @property
    def radius(self) -> float:
        """Body radius [m]."""
        return self.diameter / 2

    @property
    def fin_planform_area(self) -> float:
        """A_fp = A_fe + d l_r / 2, the fin extended to the axis (eq. 27) [m^2]."""
        return self.fin_area + 0.5 * self.fin_body_diameter * self.fin_root

    @property
    def body_planform_area(self) -> float:
        """Planform area of nose, tube and boat-tail together [m^2]."""
        return sum(p.planform_area for p in self.parts)

    @classmethod
    def from_config(cls, cfg: RocketConfig) -> "Geometry":
        """Derive the geometry of ``cfg``.

        Parameters
        ----------
        cfg : RocketConfig
            The rocket file.

        Returns
        -------
        Geometry
            Reference area, lengths, fins and brakes in SI units.
        """
        d = cfg.body.diameter_m
        r = d / 2
        aref = math.pi * r * r
        ln = cfg.nose.length_m
        L = cfg.body.length_m
        lbt = cfg.boattail.length_m if cfg.boattail else 0.0
        d_aft = cfg.boattail.aft_diameter_m if cfg.boattail else d
        lc = L - ln - lbt

        x = np.linspace(0.0, ln, _N_PROFILE)
        rx = nose_radius(cfg.nose.shape, x, ln, r)
        drdx = np.gradient(rx, x)
        plan_n = float(np.trapezoid(2 * rx, x))
        plan_xn = float(np.trapezoid(2 * rx * x, x) / plan_n)
        vol_n = float(np.trapezoid(math.pi * rx**2, x))
        wet_n = float(np.trapezoid(2 * math.pi * rx * np.sqrt(1 + drdx**2), x))
        # Barrowman: X_cp of a body of revolution = l - V / A(l); 2/3 l for a cone,
        # about 0.466 l for the tangent ogives of model rockets (eq. 16).
        nose = Part("nose", plan_n, plan_xn, 2.0, ln - vol_n / aref, wet_n)
        parts = [nose]
        reductions = []  # (length, fore diameter, aft diameter) of each narrowing, for its drag
        tr = cfg.transition
        d_body = d   # tube diameter ahead of the boat-tail
        if tr:
            x1, x2 = ln, tr.position_m
            parts.append(_tube("body", x1, x2, d))
            parts.append(_conical("transition", tr.position_m, tr.length_m, d, tr.aft_diameter_m, aref))
            reductions.append((tr.length_m, d, tr.aft_diameter_m))
            d_body = tr.aft_diameter_m
            x1 = tr.position_m + tr.length_m
        else:
            x1 = ln
        x2 = L - lbt
        parts.append(_tube("aft body" if tr else "body", x1, x2, d_body))
        if cfg.boattail:
            parts.append(_conical("boattail", L - lbt, lbt, d_body, d_aft, aref))
            reductions.append((lbt, d_body, d_aft))
        elif tr:
            d_aft = d_body

        f = cfg.fins
        cr, ct, s = f.root_chord_m, f.tip_chord_m, f.span_m
        xt = s * math.tan(math.radians(f.sweep_deg))
        gam_c = math.atan2(xt + ct / 2 - cr / 2, s)
        area = (cr + ct) / 2 * s
        # eq. 17 with Barrowman's tip offset x_t (the seed prints l_m in its place)
        xcp_f = f.position_m + xt * (cr + 2 * ct) / (3 * (cr + ct)) + (cr + ct - cr * ct / (cr + ct)) / 6
        y_mac = s / 3 * (cr + 2 * ct) / (cr + ct)
        # body radius at the fins (none over a boat-tail or a transition: config checks)
        rf = d_body / 2 if tr and f.position_m >= tr.position_m else r
        roll_int = (cr + ct) / 2 * rf**2 * s + (cr + 2 * ct) / 3 * rf * s**2 + (cr + 3 * ct) / 12 * s**3
        # the nose meets the body at the slope of its profile there (0 for tangent shapes)
        joint = math.atan(max(float(drdx[-1]), 0.0)) if cfg.nose.shape == "cone" else 0.0
        lug = cfg.launch_lug
        lug_area = lug.count * lug.height_m * lug.diameter_m if lug else 0.0
        return cls(
            diameter=d, aref=aref, length=L, nose_length=ln, cylinder_length=lc,
            boattail_length=lbt, base_diameter=d_aft, parts=tuple(parts),
            fin_count=f.count, fin_root=cr, fin_tip=ct, fin_span=s, fin_thickness=f.thickness_m,
            fin_x=f.position_m, fin_tip_le_offset=xt, fin_midchord_sweep=gam_c, fin_area=area,
            fin_mean_chord=area / s, fin_x_cp=xcp_f, fin_y_mac=y_mac, fin_roll_integral=roll_int,
            lug_area=lug_area, fin_le_sweep=math.radians(f.sweep_deg), nose_joint_angle=joint,
            fin_body_diameter=2 * rf, reductions=tuple(reductions),
        )


def _tube(name, x1, x2, diameter) -> Part:
    """A cylindrical tube from ``x1`` to ``x2`` [m]: no potential-flow normal force (eq. 8)."""
    return Part(name, diameter * (x2 - x1), (x1 + x2) / 2, 0.0, (x1 + x2) / 2, math.pi * diameter * (x2 - x1))


def _conical(name, x0, length, d_fore, d_aft, aref) -> Part:
    """Barrowman's conical transition from ``d_fore`` to ``d_aft`` over ``length`` from ``x0``:
    C_N_alpha = 2 (A_aft - A_fore) / A_ref (eq. 8), its centre of pressure, planform and
    wetted area."""
    a_fore, a_aft = math.pi * d_fore**2 / 4, math.pi * d_aft**2 / 4
    ratio = d_fore / d_aft
    xcp = x0 + length / 3 * (1 + (1 - ratio) / (1 - ratio**2))
    plan = (d_fore + d_aft) / 2 * length
    xc = x0 + length * (d_fore + 2 * d_aft) / (3 * (d_fore + d_aft))
    slant = math.hypot(length, (d_fore - d_aft) / 2)
    return Part(name, plan, xc, 2 * (a_aft - a_fore) / aref, xcp, math.pi * (d_fore + d_aft) / 2 * slant)
