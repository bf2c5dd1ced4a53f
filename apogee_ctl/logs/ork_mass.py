"""The masses of an OpenRocket design's parts: shells and solids of revolution sliced along the
axis, tubes, fin plates with their tabs and fillets, lumped masses, and OpenRocket's mass and CG
overrides (of a part alone, or of a part with everything inside it), combined by the parallel axes.
"""
from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

from apogee_ctl.logs.ork_xml import LENGTH_MAX_M, read_flag, read_value, where

__all__ = ["SLICES", "Part", "combine", "revolution", "tube", "nose_profile", "fin_parts", "lumped",
           "override_mass", "override_cg", "with_overrides"]

SLICES = 200  #: axial slices of a shell of revolution [-]


@dataclass(frozen=True)
class Part:
    """One mass of the design: ``mass`` [kg], centre ``x`` [m from the tip], inertia about the
    rocket axis ``ixx`` and about a transverse axis through its own centre ``iyy`` [kg m^2]."""

    name: str
    kind: str
    mass: float
    x: float
    ixx: float
    iyy: float




# ------------------------------------------------------------------------------ mass of shapes
def revolution(name, kind, density, x_top, length, r_out, thickness, filled=False):
    """A shell (or solid) of revolution: outer radius ``r_out(s)`` for s in [0, length] from its
    fore end, wall ``thickness`` normal to the surface, sliced into :data:`SLICES` rings."""
    if length <= 0 or density <= 0:
        return Part(name, kind, 0.0, x_top + 0.5 * max(length, 0.0), 0.0, 0.0)
    edges = np.linspace(0.0, length, SLICES + 1)
    s = 0.5 * (edges[1:] + edges[:-1])
    dx = length / SLICES
    ro = np.asarray(r_out(s), float)
    slope = np.gradient(np.asarray(r_out(edges), float), edges)
    slope = 0.5 * (slope[1:] + slope[:-1])
    ri = np.zeros_like(ro) if filled else np.clip(ro - thickness * np.sqrt(1.0 + slope ** 2), 0.0, None)
    m = density * math.pi * (ro ** 2 - ri ** 2) * dx
    M = float(m.sum())
    if M <= 0:
        return Part(name, kind, 0.0, x_top + 0.5 * length, 0.0, 0.0)
    xc = float((m * (x_top + s)).sum() / M)
    ixx = float((m * (ro ** 2 + ri ** 2) / 2).sum())
    iyy = float((m * ((ro ** 2 + ri ** 2) / 4 + dx ** 2 / 12 + (x_top + s - xc) ** 2)).sum())
    return Part(name, kind, M, xc, ixx, iyy)


def tube(name, kind, density, x_top, length, r_out, r_in):
    """A straight tube (or a disc, ``r_in`` 0) of outer radius ``r_out`` and bore ``r_in``."""
    t = max(r_out - r_in, 0.0)
    return revolution(name, kind, density, x_top, length, lambda s: np.full_like(np.asarray(s, float), r_out), t,
                       filled=r_in <= 0)


def nose_profile(shape, param, length, radius):
    """Outer radius of a nose cone of OpenRocket ``shape`` at s [m] from its tip (the laws of
    the usual nose-cone families: cone, tangent ogive, power series, parabolic series, ellipsoid,
    Haack series with OpenRocket's shape parameter)."""
    L, R = length, radius
    if shape == "conical":
        return lambda s: R * np.asarray(s) / L
    if shape == "ogive":
        rho = (R * R + L * L) / (2 * R)
        return lambda s: np.sqrt(np.clip(rho ** 2 - (L - np.asarray(s)) ** 2, 0, None)) + R - rho
    if shape == "ellipsoid":
        return lambda s: R * np.sqrt(np.clip(2 * np.asarray(s) / L - (np.asarray(s) / L) ** 2, 0, None))
    if shape == "power":
        return lambda s: R * np.clip(np.asarray(s) / L, 0, 1) ** max(param, 1e-3)
    if shape == "parabolic":
        return lambda s: R * (2 * np.asarray(s) / L - param * (np.asarray(s) / L) ** 2) / (2 - param)

    def haack(s):
        th = np.arccos(np.clip(1 - 2 * np.asarray(s) / L, -1, 1))
        return R / math.sqrt(math.pi) * np.sqrt(np.clip(th - np.sin(2 * th) / 2 + param * np.sin(th) ** 3, 0, None))
    return haack


def fin_parts(name, density, thickness, count, root, tip, sweep, span, x_le, r_body, volume_factor=1.0):
    """Mass, centre and inertias of ``count`` flat trapezoidal fins (plates of ``thickness``, the
    cross-section's share ``volume_factor`` of the plate)."""
    area = 0.5 * (root + tip) * span
    m1 = density * area * thickness * volume_factor
    xbar = (sweep * (root + 2 * tip) + root ** 2 + root * tip + tip ** 2) / (3 * (root + tip))
    ybar = span * (root + 2 * tip) / (3 * (root + tip))
    rc = r_body + ybar
    M = count * m1
    ixx = M * (rc ** 2 + span ** 2 / 18)
    iyy = M * (rc ** 2 / 2 + ((root + tip) / 2) ** 2 / 12)  # n >= 3 fins: half the radial spread
    return Part(name, "fins", M, x_le + xbar, ixx, iyy), area


def lumped(name, kind, mass, x_top, length, radius, r_axis=0.0):
    """A mass spread as a solid cylinder (packed recovery devices, mass components)."""
    return Part(name, kind, mass, x_top + 0.5 * length,
                mass * (radius ** 2 / 2 + r_axis ** 2), mass * (radius ** 2 / 4 + length ** 2 / 12))


def combine(parts, name="sum", kind="sum") -> Part:
    """The parts as one: total mass, centre, inertias (parallel axes)."""
    M = sum(p.mass for p in parts)
    if M <= 0:
        return Part(name, kind, 0.0, 0.0, 0.0, 0.0)
    x = sum(p.mass * p.x for p in parts) / M
    return Part(name, kind, M, x, sum(p.ixx for p in parts), sum(p.iyy + p.mass * (p.x - x) ** 2 for p in parts))


def override_mass(el, part: Part, src) -> tuple[Part, str | None]:
    m_el = el.find("overridemass")
    if m_el is None or not (m_el.text or "").strip():
        return part, None
    m = read_value(m_el.text, src, where(el), "overridemass", lo=0.0, hi=1e5)
    k = m / part.mass if part.mass > 0 else 0.0
    if part.mass <= 0 < m:      # a massless part given a mass: a point at its centre, its own size unknown
        return Part(part.name, part.kind, m, part.x, 0.0, 0.0), f"mass overridden {m:.4g} kg"
    return Part(part.name, part.kind, m, part.x, part.ixx * k, part.iyy * k), f"mass overridden {m:.4g} kg"


def override_cg(el, part: Part, top: float, src) -> tuple[Part, str | None]:
    cg_el = el.find("overridecg")
    if cg_el is None or not (cg_el.text or "").strip():
        return part, None
    x = read_value(cg_el.text, src, where(el), "overridecg", lo=-LENGTH_MAX_M, hi=LENGTH_MAX_M)
    return Part(part.name, part.kind, part.mass, top + x, part.ixx, part.iyy), f"CG overridden {x:.4g} m from its top"


def with_overrides(el, own: Part, children: list, top: float, src) -> tuple[list, str | None]:
    """Own part and children with the component's overrides: of itself alone, or (the
    ``overridesubcomponents...`` flags) of itself with everything inside it."""
    sub_m, sub_cg = read_flag(el, "overridesubcomponentsmass"), read_flag(el, "overridesubcomponentscg")
    if read_flag(el, "overridesubcomponents"):          # the older single flag
        sub_m = sub_cg = True
    notes = []
    if not sub_m:
        own, why = override_mass(el, own, src)
        notes.append(why)
    if not sub_cg:
        own, why = override_cg(el, own, top, src)
        notes.append(why)
    if not (sub_m or sub_cg):
        return [own] + children, ", ".join(n for n in notes if n) or None
    total = combine([own] + children, own.name, own.kind)
    if sub_m:
        total, why = override_mass(el, total, src)
        notes.append(why and why + " with its subcomponents")
    if sub_cg:
        total, why = override_cg(el, total, top, src)
        notes.append(why and why + " with its subcomponents")
    return [total], ", ".join(n for n in notes if n) or None
