"""OpenRocket designs (``.ork``) read into a rocket description (the TOML schema of
:mod:`apogee_ctl.model.config`).

An ``.ork`` file is a ZIP archive holding the design as XML (``rocket.ork``), or (older files)
gzipped or plain XML. The format was learnt from OpenRocket's public file specification
(``docs/source/dev_guide/file_specification.rst`` in github.com/openrocket/openrocket) and its
example designs; no OpenRocket code is used.

What is mapped: the nose cone (shape and length), the body tubes (the largest radius is the
reference diameter, the aft end the body length), an aft transition that narrows as the boat-tail,
the aft trapezoidal fin set (freeform and elliptical sets as the trapezoid of the same root chord,
span and area, with a warning), launch lugs and rail buttons, and the masses of every part: from
the material density and the part's geometry (shells of revolution sliced along the axis, fin
plates, tubes, rings, discs), a mass component's own mass, a recovery device's canopy, lines and
cord, each part's ``overridemass``/``overridecg`` (and ``overridesubcomponentsmass``, the override
of a part with everything inside it). The sums give the mass, centre of mass and inertias of the
rocket without motor. The motor mount's motor designation is resolved against the shipped motors
(or the given files); the launch conditions of the first stored simulation give ``[site]`` and
``[wind]``. What cannot be expressed (a second stage, pods, tube fins, a mid-body transition, an
override of the drag coefficient, the recovery deployment) is listed as dropped.

Axial positions are measured from the nose tip, positive aft (the TOML's convention and
OpenRocket's ``absolute`` one). A part's position follows OpenRocket's methods: ``top``
(its fore end from its parent's fore end), ``bottom`` (aft ends), ``middle`` (centres),
``absolute`` (from the tip), ``after`` (sequential, the stage's external parts).
"""
from __future__ import annotations

import gzip
import math
import xml.etree.ElementTree as ET
import zipfile
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np

from apogee_ctl.errors import ModelError
from apogee_ctl.model.motor import read_motor_file

__all__ = ["SLICES", "BODY_TAGS", "NOSE_SHAPES", "Part", "Imported", "combine", "read_ork", "resolve_motor",
           "to_toml"]

SLICES = 200  #: axial slices of a shell of revolution [-]
BODY_TAGS = ("nosecone", "bodytube", "transition")
NOSE_SHAPES = {"conical": "cone", "ogive": "tangent_ogive", "haack": "von_karman"}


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


@dataclass
class Imported:
    """The result of :func:`read_ork`: the TOML sections, what was mapped, approximated and
    dropped (rows of (component, status, detail)), the parts' masses, and the results of
    OpenRocket's own simulation stored in the file."""

    source: str
    sections: dict
    rows: list = field(default_factory=list)
    parts: list = field(default_factory=list)
    stored: dict = field(default_factory=dict)

    def note(self, component, status, detail):
        self.rows.append((component, status, detail))


# ------------------------------------------------------------------------------ reading the file
def _xml_text(path: Path) -> str:
    src = str(path)
    if not path.is_file():
        raise ModelError(src, "file", "OpenRocket design not found")
    raw = path.read_bytes()
    if zipfile.is_zipfile(path):
        with zipfile.ZipFile(path) as z:
            names = [n for n in z.namelist() if n.lower().endswith((".ork", ".xml"))] or z.namelist()
            if not names:
                raise ModelError(src, "zip", "an empty archive: expected rocket.ork inside")
            raw = z.read("rocket.ork" if "rocket.ork" in names else names[0])
    elif raw[:2] == b"\x1f\x8b":
        raw = gzip.decompress(raw)
    try:
        return raw.decode("utf-8")
    except UnicodeDecodeError:
        raise ModelError(src, "file", "neither a ZIP, gzip nor UTF-8 XML file: not an OpenRocket design") from None


def _num(el, tag, src, default=None, auto=None):
    """The number in child ``tag`` of ``el``; ``auto`` for the value 'auto'; ``default`` if absent."""
    c = el.find(tag)
    if c is None or c.text is None:
        if default is None:
            raise ModelError(src, f"<{el.tag}> {_name(el)!r}", f"no <{tag}>")
        return default
    text = c.text.strip()
    if text.lower().startswith("auto"):
        if auto is None:
            raise ModelError(src, f"<{el.tag}> {_name(el)!r}", f"<{tag}> is 'auto' where a value is needed")
        return auto
    try:
        v = float(text)
    except ValueError:
        raise ModelError(src, f"<{el.tag}> {_name(el)!r}", f"<{tag}>: expected a number, found {text!r}") from None
    if not math.isfinite(v):
        raise ModelError(src, f"<{el.tag}> {_name(el)!r}", f"<{tag}>: expected a finite number, found {text!r}")
    return v


def _name(el) -> str:
    n = el.find("name")
    return n.text.strip() if n is not None and n.text else el.tag


def _density(el, tag="material"):
    m = el.find(tag)
    if m is None:
        return 0.0, "bulk", "no material"
    return float(m.get("density", "0")), m.get("type", "bulk"), (m.text or "").strip()


def _placement(el):
    a = el.find("axialoffset")
    if a is not None:
        return a.get("method", "top"), float(a.text or 0)
    p = el.find("position")
    if p is not None:
        return p.get("type", "top"), float(p.text or 0)
    return "after", 0.0


def _top(el, parent_top, parent_len, own_len):
    method, off = _placement(el)
    if method == "absolute":
        return off
    if method == "bottom":
        return parent_top + parent_len - own_len + off
    if method == "middle":
        return parent_top + 0.5 * (parent_len - own_len) + off
    return parent_top + off


# ------------------------------------------------------------------------------ mass of shapes
def _revolution(name, kind, density, x_top, length, r_out, thickness, filled=False):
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


def _nose_profile(shape, param, length, radius):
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
    # haack
    def haack(s):
        th = np.arccos(np.clip(1 - 2 * np.asarray(s) / L, -1, 1))
        return R / math.sqrt(math.pi) * np.sqrt(np.clip(th - np.sin(2 * th) / 2 + param * np.sin(th) ** 3, 0, None))
    return haack


def _fin_parts(name, density, thickness, count, root, tip, sweep, span, x_le, r_body):
    """Mass, centre and inertias of ``count`` flat trapezoidal fins (plates of ``thickness``)."""
    area = 0.5 * (root + tip) * span
    m1 = density * area * thickness
    xbar = (sweep * (root + 2 * tip) + root ** 2 + root * tip + tip ** 2) / (3 * (root + tip))
    ybar = span * (root + 2 * tip) / (3 * (root + tip))
    rc = r_body + ybar
    M = count * m1
    ixx = M * (rc ** 2 + span ** 2 / 18)
    iyy = M * (rc ** 2 / 2 + ((root + tip) / 2) ** 2 / 12)  # n >= 3 fins: half the radial spread
    return Part(name, "fins", M, x_le + xbar, ixx, iyy), area


def _lumped(name, kind, mass, x_top, length, radius, r_axis=0.0):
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


def _override(el, part: Part, top: float, src) -> tuple[Part, str | None]:
    """Apply ``overridemass`` / ``overridecg`` (cg from the component's fore end)."""
    notes = []
    m_el, cg_el = el.find("overridemass"), el.find("overridecg")
    if m_el is not None and m_el.text:
        m = float(m_el.text)
        k = m / part.mass if part.mass > 0 else 0.0
        part = Part(part.name, part.kind, m, part.x, part.ixx * k, part.iyy * k)
        notes.append(f"mass overridden {m:.4g} kg")
    if cg_el is not None and cg_el.text:
        part = Part(part.name, part.kind, part.mass, top + float(cg_el.text), part.ixx, part.iyy)
        notes.append(f"CG overridden {float(cg_el.text):.4g} m from its top")
    return part, ", ".join(notes) or None


def _overrides_children(el) -> bool:
    for tag in ("overridesubcomponentsmass", "overridesubcomponents"):
        c = el.find(tag)
        if c is not None and (c.text or "").strip().lower() == "true":
            return True
    return False


# ------------------------------------------------------------------------------ the design
class _Walker:
    """Walks the component tree, collecting parts and the geometry of the external shape."""

    def __init__(self, src, imp: Imported):
        self.src, self.imp = src, imp
        self.body = []        # (tag, element, top, length, fore radius, aft radius)
        self.fins = []        # (element, top, root, tip, sweep, span, approximated)
        self.lugs = []        # (element, kind, height, diameter, count)
        self.mounts = []      # (element, top, length)
        self.tube_radii = []  # outer radii of the design's inner tubes (for rings' 'auto' radius)

    def own_part(self, el, top, length, parent_r):
        """The component's own mass (no children) and its length and radii."""
        tag, name, src = el.tag, _name(el), self.src
        rho, mtype, mat = _density(el)
        filled = (el.findtext("thickness") or "").strip().lower() == "filled" or \
            (el.findtext("filled") or "").strip() == "true"
        t = 0.0 if filled else _num(el, "thickness", src, default=0.0)
        if tag == "nosecone":
            R = _num(el, "aftradius", src, auto=parent_r)
            shape = (el.findtext("shape") or "ogive").strip()
            prof = _nose_profile(shape, _num(el, "shapeparameter", src, default=0.0), length, R)
            return _revolution(name, tag, rho, top, length, prof, t, filled), R, R
        if tag == "bodytube":
            R = _num(el, "radius", src, auto=parent_r)
            return _revolution(name, tag, rho, top, length, lambda s: np.full_like(np.asarray(s, float), R), t, filled), R, R
        if tag == "transition":
            r0 = _num(el, "foreradius", src, auto=parent_r)
            r1 = _num(el, "aftradius", src, auto=parent_r)
            return _revolution(name, tag, rho, top, length, lambda s: r0 + (r1 - r0) * np.asarray(s) / length, t), r0, r1
        raise AssertionError(tag)

    def external(self, el, top, length, r_body):
        """Children of a body component."""
        for child in el.findall("./subcomponents/*"):
            self.component(child, top, length, r_body)

    def component(self, el, ptop, plen, pr):
        """An internal or attached component of a body part at ``ptop`` of length ``plen``, inner
        radius ``pr``; returns its parts (with its children)."""
        tag, name, src = el.tag, _name(el), self.src
        rho, mtype, _ = _density(el)
        parts, status, detail = [], "mapped", ""
        if tag in ("innertube", "tubecoupler", "centeringring", "bulkhead", "engineblock"):
            length = _num(el, "length", src, default=0.0)
            top = _top(el, ptop, plen, length)
            ro = _num(el, "outerradius", src, default=pr, auto=pr)
            if tag == "centeringring":
                ri = _num(el, "innerradius", src, default=0.0, auto=self._mount_radius(el))
                t, filled = ro - ri, False
            elif tag == "bulkhead":
                t, filled = 0.0, True
            else:
                t, filled = _num(el, "thickness", src, default=0.0), False
            count = int(_num(el, "instancecount", src, default=1))
            p = _revolution(name, tag, rho, top, length, lambda s: np.full_like(np.asarray(s, float), ro), t, filled)
            parts.append(Part(name, tag, p.mass * count, p.x, p.ixx * count, p.iyy * count))
            if el.find("motormount") is not None:
                self.mounts.append((el, top, length))
            detail = f"{parts[0].mass * 1e3:.1f} g at {parts[0].x:.3f} m"
            own_top, own_len, own_r = top, length, ro - (t if not filled else ro)
        elif tag in ("trapezoidfinset", "freeformfinset", "ellipticalfinset"):
            part, top, root, tip, sweep, span, approx = self._finset(el, ptop, plen, pr)
            parts.append(part)
            self.fins.append((el, top, root, tip, sweep, span, approx))
            status = "approximated" if approx else "mapped"
            detail = (approx + "; " if approx else "") + f"{part.mass * 1e3:.1f} g"
            own_top, own_len, own_r = top, root, pr
        elif tag in ("launchlug", "railbutton"):
            count = int(_num(el, "instancecount", src, default=1))
            if tag == "launchlug":
                r = _num(el, "radius", src)
                length = _num(el, "length", src)
                t = _num(el, "thickness", src, default=0.0)
                top = _top(el, ptop, plen, length)
                p = _revolution(name, tag, rho, top, length, lambda s: np.full_like(np.asarray(s, float), r), t)
                h, d = 2 * r, 2 * r
                status, detail = "approximated", f"a lug of radius {r * 1e3:.1f} mm as a pin {h * 1e3:.1f} mm high, {d * 1e3:.1f} mm wide"
            else:
                d = _num(el, "outerdiameter", src)
                h = _num(el, "height", src)
                top = _top(el, ptop, plen, d)
                p = _lumped(name, tag, rho * math.pi * d * d / 4 * h, top, d, d / 2)   # a pin d wide, h high
                detail = f"{count} x {d * 1e3:.1f} mm, {h * 1e3:.1f} mm high"
            parts.append(Part(name, tag, p.mass * count, p.x, p.mass * count * (pr + h / 2) ** 2, p.iyy * count))
            self.lugs.append((el, tag, h, d, count))
            own_top, own_len, own_r = top, 0.0, pr
        elif tag in ("masscomponent", "parachute", "streamer", "shockcord"):
            length = _num(el, "packedlength", src, default=0.0, auto=0.0)
            radius = _num(el, "packedradius", src, default=0.0, auto=pr)   # 'auto': fills the tube
            top = _top(el, ptop, plen, length)
            if tag == "masscomponent":
                m = _num(el, "mass", src)
            elif tag == "parachute":
                d = _num(el, "diameter", src)
                lrho, _, _ = _density(el, "linematerial")
                m = rho * math.pi * d * d / 4 + lrho * _num(el, "linecount", src, default=0) * _num(el, "linelength", src, default=0)
            elif tag == "streamer":
                m = rho * _num(el, "striplength", src) * _num(el, "stripwidth", src)
            else:
                m = rho * _num(el, "cordlength", src)
            parts.append(_lumped(name, tag, m, top, length, radius, _num(el, "radialposition", src, default=0.0)))
            detail = f"{m * 1e3:.1f} g at {parts[0].x:.3f} m"
            if tag in ("parachute", "streamer"):
                detail += " (mass only; the deployment is not modelled: the flight ends at apogee)"
            own_top, own_len, own_r = top, length, radius
        else:
            self.imp.note(name, "dropped", f"<{tag}> is not expressible in the rocket file")
            return []
        part, why = _override(el, parts[0], own_top, src) if parts else (None, None)
        if part is not None and not _overrides_children(el):
            parts[0] = part
            if why:
                status, detail = "mapped", why
        self.imp.note(name, status, detail)
        children = []
        for child in el.findall("./subcomponents/*"):
            children += self.component(child, own_top, own_len, own_r)
        if part is not None and _overrides_children(el):
            total = combine(parts + children, name, tag)
            total, why = _override(el, total, own_top, src)
            self.imp.rows[-1] = (name, "mapped", f"{why} (with its subcomponents)")
            return [total]
        return parts + children

    def _mount_radius(self, el):
        """An 'auto' inner radius of a centering ring: the largest inner tube inside it."""
        ro = _num(el, "outerradius", self.src, default=0.0, auto=math.inf)
        radii = [r for r in self.tube_radii if r < ro]
        return max(radii, default=0.0)

    def _finset(self, el, ptop, plen, pr):
        src, name, tag = self.src, _name(el), el.tag
        rho, _, _ = _density(el)
        count = int(_num(el, "fincount", src))
        t = _num(el, "thickness", src)
        approx = None
        if tag == "trapezoidfinset":
            root, tip = _num(el, "rootchord", src), _num(el, "tipchord", src)
            sweep, span = _num(el, "sweeplength", src, default=0.0), _num(el, "height", src)
        elif tag == "ellipticalfinset":
            root, span = _num(el, "rootchord", src), _num(el, "height", src)
            tip = root * (math.pi / 2 - 1)          # the trapezoid of the same area pi c h / 4
            sweep = 0.5 * (root - tip)
            approx = "elliptical fins as the trapezoid of the same root chord, span and area"
        else:
            pts = np.array([(float(p.get("x")), float(p.get("y"))) for p in el.findall("./finpoints/point")])
            if len(pts) < 3:
                raise ModelError(src, f"<{tag}> {name!r}", "fewer than three fin points")
            x, y = pts[:, 0], pts[:, 1]
            area = 0.5 * abs(float(np.dot(x, np.roll(y, -1)) - np.dot(y, np.roll(x, -1))))
            root = float(x[y <= 1e-9].max() - x[y <= 1e-9].min()) if (y <= 1e-9).sum() >= 2 else float(x.max() - x.min())
            span = float(y.max())
            tip = max(2 * area / span - root, 0.0)
            sweep = float(x[np.argmax(y)] - x[y <= 1e-9].min()) if (y <= 1e-9).any() else 0.0
            approx = (f"freeform fins ({len(pts)} points) as the trapezoid of the same root chord, span and "
                      f"area {area * 1e4:.1f} cm^2")
        top = _top(el, ptop, plen, root)
        part, _ = _fin_parts(name, rho, t, count, root, tip, sweep, span, top, pr)
        return part, top, root, tip, sweep, span, approx


def read_ork(path) -> Imported:
    """Read an OpenRocket design; see the module docstring for what is mapped.

    Returns
    -------
    Imported
        ``sections``: the rocket file's tables except ``[motor]``'s ``file`` (see
        :func:`resolve_motor`), the mapping table, the parts, and the stored results.

    Raises
    ------
    ModelError
        Not an OpenRocket file, no stage, no nose cone, body tube or fin set, a malformed value.
    """
    path = Path(path)
    src = str(path)
    text = _xml_text(path)
    try:
        root = ET.fromstring(text)
    except ET.ParseError as err:
        raise ModelError(src, f"line {err.position[0]}", f"not XML: {err}") from None
    if root.tag != "openrocket":
        raise ModelError(src, "root", f"expected an <openrocket> document, found <{root.tag}>")
    rocket = root.find("rocket")
    stages = rocket.findall("./subcomponents/stage") if rocket is not None else []
    if not stages:
        raise ModelError(src, "<rocket>", "no stage")
    name = (rocket.findtext("name") or path.stem).strip()
    imp = Imported(src, {"name": name, "description": f"imported from the OpenRocket design {path.name}"})
    for st in stages[1:]:
        imp.note(_name(st), "dropped", "a further stage (only the first, the sustainer, is imported)")
    w = _Walker(src, imp)
    w.tube_radii = [float(t.findtext("outerradius")) for t in stages[0].iter("innertube")
                    if (t.findtext("outerradius") or "auto").strip()[:4].lower() != "auto"]
    parts = []
    x, r_prev = 0.0, _first_radius(stages[0], src)   # an 'auto' nose radius is the next tube's
    for el in stages[0].findall("./subcomponents/*"):
        if el.tag not in BODY_TAGS:
            imp.note(_name(el), "dropped", f"<{el.tag}> on the stage is not expressible in the rocket file")
            continue
        length = _num(el, "length", src)
        method, off = _placement(el)
        top = off if method == "absolute" else x + (off if method == "after" else 0.0)
        part, r0, r1 = w.own_part(el, top, length, r_prev)
        part, why = _override(el, part, top, src)
        own_rows = len(imp.rows)
        imp.note(_name(el), "mapped", why or f"{part.mass * 1e3:.1f} g at {part.x:.3f} m")
        if el.find("overridecd") is not None and (el.findtext("overridecd") or "").strip():
            imp.note(_name(el), "dropped", "a drag coefficient override (the drag comes from the geometry)")
        w.body.append((el.tag, el, top, length, r0, r1))
        if el.find("motormount") is not None:
            w.mounts.append((el, top, length))
        wall = (el.findtext("thickness") or "0").strip()
        inner = r1 - (float(wall) if wall.lower() not in ("filled", "auto") else r1)   # the radius inside the wall
        children = []
        for child in el.findall("./subcomponents/*"):
            children += w.component(child, top, length, inner)
        if _overrides_children(el):
            total, why = _override(el, combine([part] + children, _name(el), el.tag), top, src)
            imp.rows[own_rows] = (_name(el), "mapped", f"{why} (with its subcomponents)")
            parts.append(total)
        else:
            parts += [part] + children
        x, r_prev = top + length, r1
    imp.parts = parts
    _shape(imp, w, src, rocket.findall("motorconfiguration"), root)
    _stored_results(imp, root)
    _conditions(imp, root)
    return imp


def _first_radius(stage, src) -> float:
    for el in stage.findall("./subcomponents/*"):
        for tag in ("radius", "foreradius", "aftradius"):
            text = (el.findtext(tag) or "").strip()
            if text and not text.lower().startswith("auto"):
                return float(text)
    raise ModelError(src, "stage", "no body radius given anywhere (every radius 'auto')")


def _shape(imp: Imported, w: _Walker, src, configs, doc):
    """``[body]``, ``[nose]``, ``[boattail]``, ``[fins]``, ``[launch_lug]``, ``[mass]`` and the
    motor mount of the walked design."""
    s = imp.sections
    if not w.body or w.body[0][0] != "nosecone":
        raise ModelError(src, "stage", "the first component is not a nose cone")
    tubes = [b for b in w.body if b[0] == "bodytube"]
    if not tubes:
        raise ModelError(src, "stage", "no body tube")
    nose = w.body[0]
    shape = (nose[1].findtext("shape") or "ogive").strip()
    param = _num(nose[1], "shapeparameter", src, default=1.0 if shape == "ogive" else 0.0)
    ours = NOSE_SHAPES.get(shape)
    if shape == "ogive" and abs(param - 1.0) > 1e-6:
        ours = None
    if shape == "haack" and abs(param) > 1e-6:
        ours = None
    if ours is None:
        ours = "von_karman" if shape in ("haack", "power", "parabolic") else "tangent_ogive"
        imp.note(_name(nose[1]), "approximated", f"nose shape {shape} (parameter {param:g}) as {ours}")
    length = w.body[-1][2] + w.body[-1][3]
    R = max(b[4] for b in tubes)
    s["body"] = {"length_m": length, "diameter_m": 2 * R}
    s["nose"] = {"shape": ours, "length_m": nose[3]}
    last = w.body[-1]
    if last[0] == "transition" and last[5] < last[4] - 1e-9:
        s["boattail"] = {"length_m": last[3], "aft_diameter_m": 2 * last[5]}
    for b in w.body[1:-1]:
        if b[0] == "transition":
            imp.note(_name(b[1]), "approximated", "a mid-body transition: the body has one diameter "
                                                 f"({2 * R * 1e3:.1f} mm) in the rocket file")
    if not w.fins:
        raise ModelError(src, "stage", "no fin set")
    fin = max(w.fins, key=lambda f: f[1])     # the aft set
    el, top, root, tip, sweep, span, _ = fin
    for other in w.fins:
        if other is not fin:
            imp.note(_name(other[0]), "dropped", "a second fin set (only the aft one is modelled aerodynamically; its mass is kept)")
    s["fins"] = {"count": int(_num(el, "fincount", src)), "root_chord_m": root, "tip_chord_m": tip,
                 "span_m": span, "sweep_deg": math.degrees(math.atan2(sweep, span)),
                 "thickness_m": _num(el, "thickness", src), "position_m": top,
                 "cant_deg": _angle_deg(_num(el, "cant", src, default=0.0))}
    if w.lugs:
        el, tag, h, d, count = w.lugs[0]
        s["launch_lug"] = {"height_m": h, "diameter_m": d, "count": count}
        for other in w.lugs[1:]:
            imp.note(_name(other[0]), "dropped", "a further lug/button set (drag of the first only; its mass is kept)")
    tot = combine(imp.parts, "rocket without motor")
    s["mass"] = {"mass_kg": tot.mass, "ixx_kg_m2": tot.ixx, "iyy_kg_m2": tot.iyy, "cm_m": tot.x,
                 "includes_motor_casing": False}
    if not w.mounts:
        raise ModelError(src, "motormount", "no motor mount")
    mount, mtop, mlen = w.mounts[-1]
    mm = mount.find("motormount")
    overhang = _num(mm, "overhang", src, default=0.0)
    motors = mm.findall("motor")
    if not motors:
        raise ModelError(src, f"<motormount> of {_name(mount)!r}", "no motor in the mount")
    # the motor the stored simulation flew (its results are compared), else the default configuration's
    sim_id = (doc.findtext("./simulations/simulation/conditions/configid") or "").strip()
    default_id = next((c.get("configid") for c in configs if c.get("default") == "true"), None)
    motor = next((m for m in motors if m.get("configid") == sim_id), None) or \
        next((m for m in motors if m.get("configid") == default_id), motors[0])
    s["motor"] = {"nozzle_position_m": mtop + mlen + overhang}
    imp.stored["motor_designation"] = (motor.findtext("designation") or "").strip()
    imp.stored["motor_manufacturer"] = (motor.findtext("manufacturer") or "").strip()
    imp.note(f"motor in {_name(mount)!r}", "mapped", f"{imp.stored['motor_manufacturer']} "
                                                     f"{imp.stored['motor_designation']}, nozzle at {s['motor']['nozzle_position_m']:.3f} m")


def _angle_deg(v):
    """OpenRocket stores angles in radians (its SI units)."""
    return math.degrees(v)


def _stored_results(imp: Imported, root):
    sim = root.find("./simulations/simulation")
    if sim is None:
        return
    fd = sim.find("flightdata")
    if fd is None:
        return
    for key, attr in (("apogee_m", "maxaltitude"), ("t_apogee_s", "timetoapogee"), ("max_mach", "maxmach"),
                      ("rail_exit_speed_mps", "launchrodvelocity")):
        if fd.get(attr) not in (None, "", "NaN"):
            imp.stored[key] = float(fd.get(attr))
    br = fd.find("databranch")
    if br is None:
        return
    types = [t.strip() for t in (br.get("types") or "").split(",")]
    want = {"mass_kg": ("Mass",), "cg_m": ("CG location",), "cp_m": ("CP location",),
            "margin_cal": ("Stability margin calibers", "Stability margin")}
    for dp in br.findall("datapoint"):
        vals = [float(v) if v not in ("NaN", "") else math.nan for v in (dp.text or "").split(",")]
        got = {}
        for key, names in want.items():
            for n in names:
                if n in types and types.index(n) < len(vals) and math.isfinite(vals[types.index(n)]):
                    got[key] = vals[types.index(n)]
                    break
        if "margin_cal" in got and "cg_m" in got:
            imp.stored.update({f"or_{k}": v for k, v in got.items()})
            break


def _conditions(imp: Imported, root):
    s = imp.sections
    cond = root.find("./simulations/simulation/conditions")
    if cond is None:
        s["site"] = {"elevation_m": 0.0, "rail_length_m": 5.2, "rail_angle_deg": 90.0}
        imp.note("launch conditions", "approximated", "none stored: sea level, a 5.2 m vertical rail (edit [site])")
        return
    src = imp.source
    rod = _num(cond, "launchrodlength", src, default=5.2)
    angle = _angle_deg(_num(cond, "launchrodangle", src, default=0.0))
    heading = _angle_deg(_num(cond, "launchroddirection", src, default=0.0)) % 360.0
    site = {"elevation_m": _num(cond, "launchaltitude", src, default=0.0), "rail_length_m": rod,
            "rail_angle_deg": 90.0 - angle, "heading_deg": heading}
    atm = cond.find("atmosphere")
    if atm is not None and atm.get("model", "isa") != "isa":
        t, p = atm.findtext("basetemperature"), atm.findtext("basepressure")
        if t:
            site["temperature_C"] = float(t) - 273.15
        if p:
            site["pressure_Pa"] = float(p)
    s["site"] = site
    imp.note("launch conditions", "mapped", f"rail {rod:g} m at {90 - angle:.1f} deg, heading {heading:.0f} deg, "
                                            f"elevation {site['elevation_m']:g} m (the rail length is the rod's: "
                                            "our rail_length_m is the travel while guided)")
    v = _num(cond, "windaverage", src, default=0.0)
    if v > 0:
        d = _num(cond, "winddirection", src, default=0.0)
        s["wind"] = {"u_mps": -v * math.sin(d), "v_mps": -v * math.cos(d)}
        imp.note("wind", "approximated", f"average {v:g} m/s from {math.degrees(d):.0f} deg as a constant wind "
                                         f"(turbulence {_num(cond, 'windturbulence', src, default=0.0):g} dropped)")


def resolve_motor(imp: Imported, candidates) -> Path:
    """The motor file among ``candidates`` (paths of ``.eng``/``.rse``) whose designation is the
    design's (case-insensitive, a delay suffix such as ``-P`` or ``-14A`` ignored)."""
    want = _designation(imp.stored.get("motor_designation", ""))
    seen = []
    for p in candidates:
        try:
            eng = read_motor_file(p)
        except ModelError:
            continue
        seen.append(eng.name)
        if _designation(eng.name) == want or _designation(Path(p).stem.split("_")[-1]) == want:
            return Path(p)
    raise ModelError(imp.source, "motor", f"motor {imp.stored.get('motor_designation')!r} not among "
                                          f"{', '.join(seen) or 'no motor files'}: give its file with --motor FILE.eng")


def _designation(name: str) -> str:
    n = name.strip().upper().replace(" ", "")
    head = n.split("-")[0]
    return head


def to_toml(sections: dict) -> str:
    """The sections as TOML text (top-level keys first, then one table per section)."""
    def val(v):
        if isinstance(v, bool):
            return "true" if v else "false"
        if isinstance(v, int):
            return str(v)
        if isinstance(v, float):
            return f"{v:.6g}" if abs(v) >= 1e-3 or v == 0 else f"{v:.6e}"
        return '"' + str(v).replace("\\", "\\\\").replace('"', '\\"') + '"'
    lines = [f"{k} = {val(v)}" for k, v in sections.items() if not isinstance(v, dict)]
    for k, v in sections.items():
        if isinstance(v, dict):
            lines += ["", f"[{k}]"] + [f"{kk} = {val(vv)}" for kk, vv in v.items()]
    return "\n".join(lines) + "\n"
