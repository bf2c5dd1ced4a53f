"""OpenRocket designs (``.ork``) read into a rocket description (the TOML schema of
:mod:`apogee_ctl.model.config`).

An ``.ork`` file is a ZIP archive holding the design as XML (``rocket.ork``), or (older files)
gzipped or plain XML. The format was learnt from OpenRocket's public file specification and checked
element by element against the units its own loader (``file/openrocket/importt``) reads and its
saver (``file/openrocket/savers``, ``OpenRocketSaver``) writes (github.com/openrocket/openrocket,
commit 8fa969d); no OpenRocket code is used. The units, as OpenRocket writes them:

- lengths, radii, positions, thicknesses [m]; a radius written ``auto 0.0245`` is OpenRocket's
  automatic radius with its value, which is taken; masses (``overridemass``, ``mass``) [kg];
  ``overridecg`` [m from the component's fore end]; material densities: ``bulk`` [kg/m^3],
  ``surface`` [kg/m^2], ``line`` [kg/m];
- the fin ``cant`` [deg] (the saver writes ``Math.toDegrees``), ``launchrodangle`` (from the
  vertical) and ``launchroddirection`` (clockwise from north) [deg] (the loader multiplies both by
  pi/180); ``winddirection`` [rad], the direction the wind comes from (OpenRocket's wind vector,
  ``speed (sin d, cos d)``, is added to the rocket's velocity to give its airspeed);
  ``windaverage`` [m/s], ``launchaltitude`` [m], ``basetemperature`` [K], ``basepressure`` [Pa];
- the ``finish`` as OpenRocket's roughness heights (rough 500 um, rough unfinished 250, unfinished
  150, regular paint 60, smooth paint 20, optimum paint 5, polished 2), the fin ``crosssection``
  (square, rounded, airfoil) as ours of the same name;
- recovery devices: ``diameter`` [m], ``cd`` (or ``auto``), ``deployevent``, ``deployaltitude``
  [m above the launch site], ``deploydelay`` [s].

What is mapped: the nose cone (shape and length), the body tubes (the largest radius is the
reference diameter, the aft end the body length), an aft transition that narrows as the boat-tail,
a narrowing mid-body transition as ``[transition]``, the aft trapezoidal fin set on the body
(freeform and elliptical sets as the trapezoid of the same root chord, span and area), launch lugs
and rail buttons, recovery devices as ``[[recovery]]``, and the masses of every part: from the
material density and the part's geometry (shells of revolution sliced along the axis with their
shoulders, fin plates with tabs and fillets, tubes, rings, discs), a mass component's own mass, a
recovery device's canopy, lines and cord, each part's ``overridemass``/``overridecg`` and their
``overridesubcomponents...`` forms (the override of a part with everything inside it).

A design of several stages is imported as the stack from the top down to one stage (the first
that carries a motor and fins, or the one asked for); the stages below are dropped with a note.
What cannot be expressed is refused with the component's name (a tube fin set or fins on a pod as
the only fins, a cluster of motors, an air start) or listed as dropped.

Hostile files: the archive member and a gzipped file are read in chunks up to
:data:`MAX_XML_BYTES` (a zip bomb fails at the limit, not after decompressing); element nesting
deeper than :data:`MAX_DEPTH` and more than :data:`MAX_ELEMENTS` elements are refused; a document
type declaration (entities) is refused; every number read is checked (finite, its range), the
error naming the file, the component and the element.
"""
from __future__ import annotations

import math
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np

from apogee_ctl.errors import ModelError
from apogee_ctl.logs.ork_mass import (SLICES, Part, combine, fin_parts, lumped, nose_profile, revolution, tube,
                                      with_overrides)
from apogee_ctl.logs.ork_xml import (LENGTH_MAX_M, MAX_DEPTH, MAX_ELEMENTS, MAX_NAME_CHARS, MAX_XML_BYTES,
                                     component_name, parse_xml, part_top, read_count, read_density, read_flag,
                                     read_length, read_number, read_placement, read_value, safe_text, where,
                                     xml_text)

__all__ = ["SLICES", "MAX_XML_BYTES", "MAX_DEPTH", "MAX_ELEMENTS", "MAX_NAME_CHARS", "BODY_TAGS", "NOSE_SHAPES",
           "FINISH_ROUGHNESS_M", "PARACHUTE_AUTO_CD", "Part", "Imported", "combine", "read_ork", "recovery_tables",
           "safe_text"]

BODY_TAGS = ("nosecone", "bodytube", "transition")
NOSE_SHAPES = {"conical": "cone", "ogive": "tangent_ogive", "haack": "von_karman"}
FINISH_ROUGHNESS_M = {"rough": 500e-6, "roughunfinished": 250e-6, "unfinished": 150e-6, "normal": 60e-6,
                      "smooth": 20e-6, "optimum": 5e-6, "polished": 2e-6, "mirror": 0.0}
"""OpenRocket's finishes as roughness heights [m] (its ``ExternalComponent.Finish``)."""
PARACHUTE_AUTO_CD = 0.8
"""A parachute's C_D when OpenRocket's file says ``auto`` (OpenRocket's default) [-]."""
_FIN_PROFILES = {"square": "square", "rounded": "rounded", "airfoil": "airfoil"}
_FIN_TAGS = ("trapezoidfinset", "freeformfinset", "ellipticalfinset")




@dataclass
class Imported:
    """The result of :func:`read_ork`: the TOML sections, what was mapped, approximated and
    dropped (rows of (component, status, detail)), the parts' masses, the recovery devices found
    (rows for :func:`recovery_tables`), and the results of OpenRocket's own simulation stored in
    the file (``comparable``: the stored flight is of the imported stack and motor)."""

    source: str
    sections: dict
    rows: list = field(default_factory=list)
    parts: list = field(default_factory=list)
    stored: dict = field(default_factory=dict)
    recovery: list = field(default_factory=list)

    def note(self, component, status, detail):
        self.rows.append((component, status, detail))




# ------------------------------------------------------------------------------ the design
class _Walker:
    """Walks the component tree, collecting parts and the geometry of the external shape."""

    def __init__(self, src, imp: Imported):
        self.src, self.imp = src, imp
        self.body = []        # (tag, element, top, length, fore radius, aft radius)
        self.fins = []        # (element, top, root, tip, sweep, span, approximated, on_body)
        self.lugs = []        # (element, kind, height, diameter, count)
        self.mounts = []      # (element, top, length)
        self.finishes = []    # (element, finish)

    def shoulder(self, el, name, rho, top_fore, which, src):
        """A nose cone's or transition's shoulder (``aftshoulder...``/``foreshoulder...``): a tube
        beyond the part's end, with its cap disc; ``top_fore`` its fore end [m]."""
        L = read_length(el, f"{which}shoulderlength", src, default=0.0)
        R = read_length(el, f"{which}shoulderradius", src, default=0.0)
        t = read_length(el, f"{which}shoulderthickness", src, default=0.0)
        if L <= 0 or R <= 0:
            return []
        parts = [tube(f"{name} {which} shoulder", "shoulder", rho, top_fore, L, R, max(R - t, 0.0))]
        if read_flag(el, f"{which}shouldercapped") and t > 0:
            cap_top = top_fore + L - t if which == "aft" else top_fore
            parts.append(tube(f"{name} {which} shoulder cap", "shoulder", rho, cap_top, min(t, L), max(R - t, 0.0), 0.0))
        return parts

    def own_part(self, el, top, length, parent_r):
        """The component's own mass (no children, shoulders included) and its fore and aft radii."""
        tag, name, src = el.tag, component_name(el), self.src
        rho, _, _ = read_density(el, src)
        filled = (el.findtext("thickness") or "").strip().lower() == "filled" or read_flag(el, "filled")
        t = 0.0 if filled else read_length(el, "thickness", src, default=0.0)
        fin = (el.findtext("finish") or "").strip().lower()
        if fin:
            self.finishes.append((el, fin))
        if tag == "nosecone":
            R = read_length(el, "aftradius", src, auto=parent_r, positive=True)
            shape = (el.findtext("shape") or "ogive").strip().lower()
            prof = nose_profile(shape, read_number(el, "shapeparameter", src, default=0.0, lo=0.0, hi=1.0), length, R)
            if read_flag(el, "isflipped"):      # a tail cone: its tip aft (refused as the rocket's nose, in _shape)
                fwd = prof
                prof = lambda s: fwd(length - np.asarray(s))   # noqa: E731
            parts = [revolution(name, tag, rho, top, length, prof, t, filled)]
            parts += self.shoulder(el, name, rho, top + length, "aft", src)
            return parts, R, R
        if tag == "bodytube":
            R = read_length(el, "radius", src, auto=parent_r)       # 0: a pod's phantom body
            return [tube(name, tag, rho, top, length, R, 0.0 if filled else max(R - t, 0.0))], R, R
        if tag == "transition":
            r0 = read_length(el, "foreradius", src, auto=parent_r)
            r1 = read_length(el, "aftradius", src, auto=parent_r)
            parts = [revolution(name, tag, rho, top, length, lambda s: r0 + (r1 - r0) * np.asarray(s) / length, t, filled)]
            fl = read_length(el, "foreshoulderlength", src, default=0.0)
            parts += self.shoulder(el, name, rho, top - fl, "fore", src)
            parts += self.shoulder(el, name, rho, top + length, "aft", src)
            return parts, r0, r1
        raise AssertionError(tag)

    def children(self, el, top, length, r_inner, on_body):
        out = []
        tubes = []                    # the inner tubes here: an 'auto' centering ring fits around them
        for child in el.findall("./subcomponents/innertube"):
            tl = read_length(child, "length", self.src, default=0.0)
            tubes.append((part_top(child, top, length, tl, self.src), tl,
                          read_length(child, "outerradius", self.src, default=0.0, auto=0.0)))
        self.sibling_tubes = tubes
        for child in el.findall("./subcomponents/*"):
            self.sibling_tubes = tubes
            out += self.component(child, top, length, r_inner, on_body)
        return out

    def component(self, el, ptop, plen, pr, on_body=True):
        """An internal or attached component of a part at ``ptop`` of length ``plen``, inner
        radius ``pr`` (``on_body``: the parent is the outer body); returns its parts (with its children)."""
        tag, name, src = el.tag, component_name(el), self.src
        rho, _, _ = read_density(el, src)
        parts, status, detail = [], "mapped", ""
        child_on_body = False
        if tag in ("innertube", "tubecoupler", "centeringring", "bulkhead", "engineblock"):
            length = read_length(el, "length", src, default=0.0)
            top = part_top(el, ptop, plen, length, src)
            ro = read_length(el, "outerradius", src, default=pr, auto=pr)
            if tag == "centeringring":
                fits = [r for t0, tl, r in getattr(self, "sibling_tubes", [])
                        if r < ro and t0 - 1e-9 <= top + length and top <= t0 + tl + 1e-9]
                ri = read_length(el, "innerradius", src, default=0.0, auto=max(fits, default=0.0))
            elif tag == "bulkhead":
                ri = 0.0
            else:
                ri = max(ro - read_length(el, "thickness", src, default=0.0), 0.0)
            count = read_count(el, "instancecount", src)
            sep = read_length(el, "instanceseparation", src, default=0.0) if count > 1 else 0.0
            if tag == "innertube":
                cluster = (el.findtext("clusterconfiguration") or "single").strip().lower()
                n_cluster = {"single": 1, "double": 2, "3-row": 3, "3-ring": 3, "4-ring": 4, "4-row": 4, "5-ring": 5,
                             "6-row": 6, "6-ring": 6, "7-ring": 7, "8-ring": 8, "9-square": 9}.get(cluster)
                if n_cluster is None:
                    raise ModelError(src, where(el), f"<clusterconfiguration>: unknown {safe_text(cluster, 20)!r}")
                count *= n_cluster
                if el.find("motormount") is not None:
                    self.mounts.append((el, top, length, n_cluster))
            p = tube(name, tag, rho, top, length, ro, ri)
            x = p.x + 0.5 * sep * (count - 1) if tag != "innertube" else p.x
            parts.append(Part(name, tag, p.mass * count, x, p.ixx * count, p.iyy * count))
            detail = f"{parts[0].mass * 1e3:.1f} g at {parts[0].x:.3f} m"
            own_top, own_len, own_r = top, length, ri
        elif tag in _FIN_TAGS:
            part, top, root, tip, sweep, span, approx = self._finset(el, ptop, plen, pr)
            parts.append(part)
            self.fins.append((el, top, root, tip, sweep, span, approx, on_body))
            status = "approximated" if approx else "mapped"
            detail = (approx + "; " if approx else "") + f"{part.mass * 1e3:.1f} g"
            if not on_body:
                status, detail = "dropped", f"fins not on the outer body: their aerodynamics dropped, mass kept ({detail})"
            own_top, own_len, own_r = top, root, pr
        elif tag in ("launchlug", "railbutton"):
            count = read_count(el, "instancecount", src)
            sep = read_length(el, "instanceseparation", src, default=0.0) if count > 1 else 0.0
            if tag == "launchlug":
                r = read_length(el, "radius", src, positive=True)
                length = read_length(el, "length", src)
                t = read_length(el, "thickness", src, default=0.0)
                top = part_top(el, ptop, plen, length, src)
                p = tube(name, tag, rho, top, length, r, max(r - t, 0.0))
                h, d = 2 * r, 2 * r
                status, detail = "approximated", f"a lug of radius {r * 1e3:.1f} mm as a pin {h * 1e3:.1f} mm high, {d * 1e3:.1f} mm wide"
            else:
                d = read_length(el, "outerdiameter", src, positive=True)
                di = read_length(el, "innerdiameter", src, default=d)
                h = read_length(el, "height", src, positive=True)
                hb = read_length(el, "baseheight", src, default=0.0)
                hf = read_length(el, "flangeheight", src, default=0.0)
                top = part_top(el, ptop, plen, d, src)
                vol = math.pi / 4 * (d * d * (hb + hf) + di * di * max(h - hb - hf, 0.0)) if hb + hf > 0 else \
                    math.pi / 4 * d * d * h
                p = lumped(name, tag, rho * vol, top, d, d / 2)
                detail = f"{count} x {d * 1e3:.1f} mm, {h * 1e3:.1f} mm high"
            x = p.x + 0.5 * sep * (count - 1)
            parts.append(Part(name, tag, p.mass * count, x, p.mass * count * (pr + h / 2) ** 2, p.iyy * count))
            if on_body:
                self.lugs.append((el, tag, h, d, count))
            own_top, own_len, own_r = top, 0.0, pr
        elif tag in ("masscomponent", "parachute", "streamer", "shockcord"):
            length = read_length(el, "packedlength", src, default=0.0, auto=0.0)
            radius = read_length(el, "packedradius", src, default=0.0, auto=pr)
            top = part_top(el, ptop, plen, length, src)
            if tag == "masscomponent":
                m = read_number(el, "mass", src, lo=0.0, hi=1e5)
            elif tag == "parachute":
                d = read_length(el, "diameter", src, positive=True)
                lrho, _, _ = read_density(el, src, "linematerial")
                lines = read_number(el, "linecount", src, default=0.0, lo=0.0, hi=1000.0)
                m = rho * math.pi * d * d / 4 + lrho * lines * read_length(el, "linelength", src, default=0.0)
                self.imp.recovery.append(("parachute", el, d * d * math.pi / 4))
            elif tag == "streamer":
                sl, sw = read_length(el, "striplength", src, positive=True), read_length(el, "stripwidth", src, positive=True)
                m = rho * sl * sw
                self.imp.recovery.append(("streamer", el, sl * sw))
            else:
                m = rho * read_length(el, "cordlength", src, default=0.0)
            parts.append(lumped(name, tag, m, top, length, radius, read_length(el, "radialposition", src, default=0.0)))
            detail = f"{m * 1e3:.1f} g at {parts[0].x:.3f} m"
            if tag in ("parachute", "streamer"):
                detail += " (mass here; the device in [[recovery]])"
            own_top, own_len, own_r = top, length, radius
        elif tag == "podset":
            count = read_count(el, "instancecount", src, hi=100)
            top = part_top(el, ptop, plen, 0.0, src)
            pod, x, r_prev = [], top, pr
            for sub in el.findall("./subcomponents/*"):
                if sub.tag not in BODY_TAGS:
                    pod += self.component(sub, x, 0.0, r_prev, on_body=False)
                    continue
                length = read_length(sub, "length", src)
                sub_top = part_top(sub, x, 0.0, length, src) if read_placement(sub, src)[0] == "absolute" else \
                    x + (read_placement(sub, src)[1] if read_placement(sub, src)[0] == "after" else 0.0)
                own, r0, r1 = self.own_part(sub, sub_top, length, r_prev)
                kids = self.children(sub, sub_top, length, r1, on_body=False)
                got, _ = with_overrides(sub, combine(own, component_name(sub), sub.tag), kids, sub_top, src)
                pod += got
                x, r_prev = sub_top + length, r1
            total = combine(pod, name, tag)
            parts.append(Part(name, tag, total.mass * count, total.x, total.ixx * count, total.iyy * count))
            status, detail = "approximated", (f"{count} pod(s): their mass kept ({parts[0].mass * 1e3:.1f} g at "
                                              f"{parts[0].x:.3f} m), their aerodynamics and any fins on them dropped")
            self.imp.note(name, status, detail)
            return parts
        elif tag == "parallelstage":
            self.imp.note(name, "dropped", "parallel boosters: not expressible, their mass and motors not counted "
                                           "(OpenRocket's stored flight then not compared)")
            self.imp.stored["upper_motor_dropped"] = True
            return []
        elif tag == "tubefinset":
            self.imp.note(name, "dropped", "a tube fin set is not expressible (the rocket file has flat fins only)")
            self.tube_fins = getattr(self, "tube_fins", []) + [name]
            return []
        else:
            self.imp.note(name, "dropped", f"<{safe_text(tag, 30)}> is not expressible in the rocket file")
            return []
        self.imp.note(name, status, detail)
        row = len(self.imp.rows) - 1
        kids = self.children(el, own_top, own_len, own_r, child_on_body)
        out, why = with_overrides(el, parts[0], parts[1:] + kids, own_top, src)
        if why:
            self.imp.rows[row] = (name, "mapped" if status != "dropped" else status, why)
        return out

    def _finset(self, el, ptop, plen, pr):
        src, name, tag = self.src, component_name(el), el.tag
        rho, _, _ = read_density(el, src)
        count = _fin_count(el, src)
        t = read_length(el, "thickness", src)
        approx = None
        if tag == "trapezoidfinset":
            root, tip = read_length(el, "rootchord", src, positive=True), read_length(el, "tipchord", src)
            sweep = read_number(el, "sweeplength", src, default=0.0, lo=-LENGTH_MAX_M, hi=LENGTH_MAX_M)
            span = read_length(el, "height", src, positive=True)
        elif tag == "ellipticalfinset":
            root, span = read_length(el, "rootchord", src, positive=True), read_length(el, "height", src, positive=True)
            tip = root * (math.pi / 2 - 1)          # the trapezoid of the same area pi c h / 4
            sweep = 0.5 * (root - tip)
            approx = "elliptical fins as the trapezoid of the same root chord, span and area"
        else:
            pts = []
            for k, p in enumerate(el.findall("./finpoints/point")):
                w = f"{where(el)} <point> {k + 1}"
                pts.append((read_value(p.get("x", ""), src, w, "point x=", lo=-LENGTH_MAX_M, hi=LENGTH_MAX_M),
                            read_value(p.get("y", ""), src, w, "point y=", lo=-LENGTH_MAX_M, hi=LENGTH_MAX_M)))
                if k > 10000:
                    raise ModelError(src, where(el), "more than 10000 fin points")
            if len(pts) < 3:
                raise ModelError(src, where(el), "fewer than three fin points")
            pts = np.array(pts)
            x, y = pts[:, 0], pts[:, 1]
            area = 0.5 * abs(float(np.dot(x, np.roll(y, -1)) - np.dot(y, np.roll(x, -1))))
            base = y <= 1e-9
            root = float(x[base].max() - x[base].min()) if base.sum() >= 2 else float(x.max() - x.min())
            span = float(y.max())
            if root <= 0 or span <= 0 or area <= 0:
                raise ModelError(src, where(el), f"fin points enclose no fin (root chord {root:g} m, span {span:g} m)")
            tip = max(2 * area / span - root, 0.0)
            sweep = float(x[np.argmax(y)] - x[base].min()) if base.any() else 0.0
            approx = (f"freeform fins ({len(pts)} points) as the trapezoid of the same root chord, span and "
                      f"area {area * 1e4:.1f} cm^2")
        profile = (el.findtext("crosssection") or "square").strip().lower()
        if profile not in _FIN_PROFILES:
            raise ModelError(src, where(el), f"<crosssection>: unknown {safe_text(profile, 20)!r} (square, rounded, airfoil)")
        top = part_top(el, ptop, plen, root, src)
        # the cross-section's share of the plate's volume: OpenRocket's square 1, rounded 0.99, airfoil 0.85
        vf = {"square": 1.0, "rounded": 0.99, "airfoil": 0.85}[profile]
        part, _ = fin_parts(name, rho, t, count, root, tip, sweep, span, top, pr, vf)
        extra = []
        th, tl = read_length(el, "tabheight", src, default=0.0), read_length(el, "tablength", src, default=0.0)
        if th > 0 and tl > 0:    # tabs inside the body, centred on the root (their position offset ignored)
            extra.append(Part(name + " tabs", "fins", rho * th * tl * t * count, top + 0.5 * root, 0.0, 0.0))
        fr = read_length(el, "filletradius", src, default=0.0)
        if fr > 0:               # two concave fillets per fin along the root
            frho, _, _ = read_density(el, src, "filletmaterial")
            extra.append(Part(name + " fillets", "fins", frho * 2 * (1 - math.pi / 4) * fr * fr * root * count,
                              top + 0.5 * root, 0.0, 0.0))
        if extra:
            part = combine([part] + extra, name, "fins")
        self.finishes.append((el, (el.findtext("finish") or "").strip().lower()))
        return part, top, root, tip, sweep, span, approx


def _fin_count(el, src) -> int:
    """Fins in the set: ``fincount`` (older files and OpenRocket's saver), else ``instancecount``."""
    if el.find("fincount") is None and el.find("instancecount") is None:
        raise ModelError(src, where(el), "no <fincount>")
    return read_count(el, "fincount" if el.find("fincount") is not None else "instancecount", src, hi=64)


def _stages(rocket, src, stage):
    stages = rocket.findall("./subcomponents/stage") if rocket is not None else []
    if not stages:
        raise ModelError(src, "<rocket>", "no stage")
    if stage is None:
        return stages, None
    names = [component_name(s) for s in stages]
    if str(stage).isdigit() and 1 <= int(stage) <= len(stages):
        return stages, int(stage) - 1
    if stage in names:
        return stages, names.index(stage)
    raise ModelError(src, "--stage", f"{safe_text(str(stage), 40)!r}: expected a stage number 1-{len(stages)} "
                                     f"or a name ({', '.join(repr(n) for n in names)})")


def _has(el, tags) -> bool:
    return any(e.tag in tags for e in el.iter())


def read_ork(path, stage=None) -> Imported:
    """Read an OpenRocket design; see the module docstring for what is mapped.

    Parameters
    ----------
    path : str or pathlib.Path
        The ``.ork`` file.
    stage : str or int, optional
        The lowest stage of the stack imported (its number from the top, 1 the sustainer, or its
        name); default the first stage from the top carrying a motor mount and fins.

    Returns
    -------
    Imported
        ``sections``: the rocket file's tables except ``[motor]``'s ``file``, the mapping table,
        the parts, the recovery devices and the stored results.

    Raises
    ------
    ModelError
        Not an OpenRocket file, too large or too deeply nested, no stage, no nose cone, body tube
        or fin set, a malformed or out-of-range value (naming the component and element).
    """
    path = Path(path)
    src = str(path)
    root = parse_xml(xml_text(path), src)
    if root.tag != "openrocket":
        raise ModelError(src, "root", f"expected an <openrocket> document, found <{safe_text(root.tag, 40)}>")
    rocket = root.find("rocket")
    stages, chosen = _stages(rocket, src, stage)
    if chosen is None:
        chosen = next((k for k, s in enumerate(stages) if _has(s, ("motormount",)) and _has(s, _FIN_TAGS)),
                      len(stages) - 1)
    flown = stages[:chosen + 1]
    name = safe_text(rocket.findtext("name") or "") or safe_text(path.stem) or "imported design"
    imp = Imported(src, {"name": name, "description": f"imported from the OpenRocket design {safe_text(path.name)}"})
    if chosen > 0:
        imp.note(", ".join(component_name(s) for s in flown), "mapped",
                 f"the stack of {chosen + 1} stages down to {component_name(stages[chosen])!r}, flown on its motor")
    for st in stages[chosen + 1:]:
        imp.note(component_name(st), "dropped", "a stage below the imported stack (--stage to choose another)")
    w = _Walker(src, imp)
    parts = []
    x, r_prev = 0.0, _first_radius(flown[0], src)   # an 'auto' nose radius is the next tube's
    for st in flown:
        stage_top, stage_parts, parts = x, parts, []
        for el in st.findall("./subcomponents/*"):
            if el.tag not in BODY_TAGS:
                imp.note(component_name(el), "dropped", f"<{safe_text(el.tag, 30)}> on the stage is not expressible in the rocket file")
                continue
            length = read_length(el, "length", src, positive=True)
            method, off = read_placement(el, src)
            top = off if method == "absolute" else x + (off if method == "after" else 0.0)
            own, r0, r1 = w.own_part(el, top, length, r_prev)
            part = combine(own, component_name(el), el.tag)
            row = len(imp.rows)
            imp.note(component_name(el), "mapped", f"{part.mass * 1e3:.1f} g at {part.x:.3f} m")
            if (el.findtext("overridecd") or "").strip():
                imp.note(component_name(el), "dropped", "a drag coefficient override (the drag comes from the geometry)")
            w.body.append((el.tag, el, top, length, r0, r1))
            if el.find("motormount") is not None:
                w.mounts.append((el, top, length, 1))
            wall = (el.findtext("thickness") or "0").strip().lower()
            inner = 0.0 if wall == "filled" else max(r1 - read_length(el, "thickness", src, default=0.0), 0.0)
            kids = w.children(el, top, length, inner, on_body=el.tag == "bodytube")
            got, why = with_overrides(el, part, kids, top, src)
            if why:
                imp.rows[row] = (component_name(el), "mapped", why)
            parts += got
            x, r_prev = top + length, r1
        got, why = with_overrides(st, Part(component_name(st), "stage", 0.0, stage_top, 0.0, 0.0), parts, stage_top, src)
        if why:                       # a stage's override of its whole mass or CG
            imp.note(component_name(st), "mapped", why)
        parts = stage_parts + got
    imp.parts = parts
    _shape(imp, w, src, rocket.findall("motorconfiguration"), root, flown)
    _stored_results(imp, root, comparable=chosen == len(stages) - 1)
    _conditions(imp, root)
    return imp


def _first_radius(stage, src) -> float:
    for el in stage.iter():
        for tag in ("radius", "foreradius", "aftradius"):
            text = (el.findtext(tag) or "").strip()
            if text and text.lower() != "auto":
                v = read_value(text, src, where(el), tag, lo=0.0, hi=LENGTH_MAX_M)
                if v > 0:
                    return v
    raise ModelError(src, "stage", "no body radius given anywhere (every radius 'auto')")


def _shape(imp: Imported, w: _Walker, src, configs, doc, flown):
    """``[body]``, ``[nose]``, ``[boattail]``, ``[transition]``, ``[fins]``, ``[launch_lug]``,
    ``[mass]``, ``[aero]`` and the motor mount of the walked design."""
    s = imp.sections
    if not w.body or w.body[0][0] != "nosecone":
        raise ModelError(src, "stage", "the first component is not a nose cone")
    tubes = [b for b in w.body if b[0] == "bodytube"]
    if not tubes:
        raise ModelError(src, "stage", "no body tube")
    nose = w.body[0]
    if read_flag(nose[1], "isflipped"):
        raise ModelError(src, where(nose[1]), "a flipped nose cone (a tail cone) at the front is not expressible")
    shape = (nose[1].findtext("shape") or "ogive").strip().lower()
    param = read_number(nose[1], "shapeparameter", src, default=1.0 if shape == "ogive" else 0.0, lo=0.0, hi=1.0)
    ours = NOSE_SHAPES.get(shape)
    if shape == "ogive" and abs(param - 1.0) > 1e-6:
        ours = None
    if shape == "haack" and abs(param) > 1e-6:
        ours = None
    if ours is None:
        ours = "von_karman" if shape in ("haack", "power", "parabolic") else "tangent_ogive"
        imp.note(component_name(nose[1]), "approximated", f"nose shape {safe_text(shape, 20)} (parameter {param:g}) as {ours}")
    length = w.body[-1][2] + w.body[-1][3]
    R = max(b[4] for b in tubes)
    s["body"] = {"length_m": length, "diameter_m": 2 * R}
    s["nose"] = {"shape": ours, "length_m": nose[3]}
    last = w.body[-1]
    if last[0] == "transition" and last[5] < last[4] - 1e-9:
        s["boattail"] = {"length_m": last[3], "aft_diameter_m": 2 * last[5]}
    elif last[0] == "transition":
        imp.note(component_name(last[1]), "approximated", "an aft transition that does not narrow: the body keeps its diameter")
    mid = [b for b in w.body[1:-1] if b[0] == "transition"]
    narrowing = [b for b in mid if b[5] < b[4] - 1e-9 and abs(b[4] - R) < 1e-6]
    if len(narrowing) == 1 and all(b[4] <= narrowing[0][5] + 1e-6 for b in w.body if b[2] > narrowing[0][2] and b[0] == "bodytube"):
        b = narrowing[0]
        s["transition"] = {"position_m": b[2], "length_m": b[3], "aft_diameter_m": 2 * b[5]}
        imp.note(component_name(b[1]), "mapped", f"a narrowing to {2 * b[5] * 1e3:.1f} mm at {b[2]:.3f} m")
        mid = [m for m in mid if m is not b]
    for b in mid:
        imp.note(component_name(b[1]), "approximated", "a mid-body transition: the body has one diameter "
                                             f"({2 * R * 1e3:.1f} mm) in the rocket file")
    body_fins = [f for f in w.fins if f[7]]
    if not body_fins:
        others = [component_name(f[0]) for f in w.fins] + getattr(w, "tube_fins", [])
        raise ModelError(src, "stage", "no fin set on the outer body" + (
            f" ({', '.join(repr(o) for o in others)}: on a pod or an inner tube, or tube fins, not expressible)"
            if others else ""))
    fin = max(body_fins, key=lambda f: f[1])     # the aft set
    el, top, root, tip, sweep, span, _, _ = fin
    same = [f for f in body_fins if np.allclose(f[1:6], fin[1:6], rtol=0, atol=1e-6)]   # single fins making one set
    count = sum(_fin_count(f[0], src) for f in same)
    if len(same) > 1:
        imp.note(", ".join(component_name(f[0]) for f in same), "mapped", f"{len(same)} fin sets of one shape at one position "
                                                                f"as one set of {count} fins")
    if not 3 <= count <= 8:
        raise ModelError(src, where(el), f"{count} fins in the aft set: the rocket file's fin model (Barrowman's "
                                          "interference for a set around the body) takes 3 to 8")
    for other in body_fins:
        if not any(other is f for f in same):
            imp.note(component_name(other[0]), "dropped", "a further fin set (only the aft one is modelled aerodynamically; its mass is kept)")
    s["fins"] = {"count": count,
                 "root_chord_m": root, "tip_chord_m": tip,
                 "span_m": span, "sweep_deg": math.degrees(math.atan2(sweep, span)),
                 "thickness_m": read_length(el, "thickness", src), "position_m": top,
                 "cant_deg": read_number(el, "cant", src, default=0.0, lo=-15.0, hi=15.0)}   # degrees, as OpenRocket saves it
    if w.lugs:
        el_l, tag, h, d, count = w.lugs[0]
        s["launch_lug"] = {"height_m": h, "diameter_m": d, "count": count}
        for other in w.lugs[1:]:
            imp.note(component_name(other[0]), "dropped", "a further lug/button set (drag of the first only; its mass is kept)")
    tot = combine(imp.parts, "rocket without motor")
    if not all(math.isfinite(v) for v in (tot.mass, tot.x, tot.ixx, tot.iyy)):
        bad = next((p.name for p in imp.parts if not all(math.isfinite(v) for v in (p.mass, p.x, p.ixx, p.iyy))), "?")
        raise ModelError(src, repr(bad), "its mass or centre is not a finite number (a degenerate shape)")
    if tot.mass <= 0:
        raise ModelError(src, "stage", "the design weighs nothing (no material densities or masses)")
    s["mass"] = {"mass_kg": tot.mass, "ixx_kg_m2": tot.ixx, "iyy_kg_m2": tot.iyy, "cm_m": tot.x,
                 "includes_motor_casing": False}
    aero = {}
    fins_finish = (el.findtext("finish") or "").strip().lower()
    body_finishes = [f for e, f in w.finishes if e.tag in BODY_TAGS and f]
    finish = max(set(body_finishes), key=body_finishes.count) if body_finishes else fins_finish
    if finish:
        if finish not in FINISH_ROUGHNESS_M:
            raise ModelError(src, where(el), f"<finish>: unknown {safe_text(finish, 20)!r}")
        aero["surface_roughness_m"] = FINISH_ROUGHNESS_M[finish]
        if len(set(body_finishes + [fins_finish]) - {""}) > 1:
            imp.note("finish", "approximated", f"several finishes: the body's commonest, {finish}, for the whole rocket")
    aero["fin_profile"] = _FIN_PROFILES[(el.findtext("crosssection") or "square").strip().lower()]
    s["aero"] = aero
    _motor(imp, w, src, configs, doc, flown)


def _motor(imp, w, src, configs, doc, flown):
    s = imp.sections
    sim_id = (doc.findtext("./simulations/simulation/conditions/configid") or "").strip()
    default_id = next((c.get("configid") for c in configs if c.get("default") == "true"), None)
    ids = [c.get("configid") for c in configs]
    config = sim_id if sim_id in ids or not ids else (default_id or ids[0])
    loaded = []
    for mount, mtop, mlen, n in w.mounts:
        mm = mount.find("motormount")
        m = next((m for m in mm.findall("motor") if m.get("configid") == config), None)
        if m is not None and (m.findtext("designation") or "").strip():
            loaded.append((mount, mtop, mlen, n, mm, m))
    if not loaded:
        if not w.mounts:
            raise ModelError(src, "motormount", "no motor mount")
        raise ModelError(src, f"<motormount> of {component_name(w.mounts[-1][0])!r}", "no motor in the mount for the "
                                                                            "imported configuration")
    aft = [lm for lm in loaded if any(lm[0] in st.iter() for st in flown[-1:])] or loaded
    if len(aft) > 1 or aft[0][3] > 1:
        names = ", ".join(repr(component_name(lm[0])) for lm in aft)
        raise ModelError(src, "motormount", f"a cluster or an air start ({sum(lm[3] for lm in aft)} motors in {names}): "
                                            "the rocket file flies one motor")
    for lm in loaded:
        if lm not in aft:
            imp.note(f"motor in {component_name(lm[0])!r}", "dropped", "the motor of an upper stage: not ignited, its mass not counted")
            imp.stored["upper_motor_dropped"] = True
    mount, mtop, mlen, _, mm, motor = aft[0]
    overhang = read_number(mm, "overhang", src, default=0.0, lo=-LENGTH_MAX_M, hi=LENGTH_MAX_M)
    s["motor"] = {"nozzle_position_m": mtop + mlen + overhang}
    imp.stored["motor_designation"] = safe_text(motor.findtext("designation") or "", 60)
    imp.stored["motor_manufacturer"] = safe_text(motor.findtext("manufacturer") or "", 60)
    delay = (motor.findtext("delay") or "none").strip().lower()
    imp.stored["motor_delay_s"] = None if delay in ("none", "") else read_value(delay, src, where(mount), "delay", lo=0.0, hi=1000.0)
    imp.stored["configid"] = config
    ign = (mm.findtext("ignitionevent") or "automatic").strip().lower()
    if ign not in ("automatic", "launch", "") or read_number(mm, "ignitiondelay", src, default=0.0, lo=0.0, hi=1e4) > 0:
        imp.note(f"motor in {component_name(mount)!r}", "approximated", f"ignition '{safe_text(ign, 20)}' with a delay: flown from the pad")
    imp.note(f"motor in {component_name(mount)!r}", "mapped", f"{imp.stored['motor_manufacturer']} "
                                                     f"{imp.stored['motor_designation']}, nozzle at {s['motor']['nozzle_position_m']:.3f} m")


def _simulation(root, config):
    sims = root.findall("./simulations/simulation")
    return next((s for s in sims if (s.findtext("./conditions/configid") or "").strip() == config), sims[0] if sims else None)


def _stored_results(imp: Imported, root, comparable: bool):
    """OpenRocket's stored flight: apogee, mass and CG at t = 0 (its first datapoint with them), CP and margin at the first
    instant OpenRocket gives them (with their time and Mach number)."""
    src = imp.source
    imp.stored["comparable"] = comparable and not imp.stored.get("upper_motor_dropped")
    sim = _simulation(root, imp.stored.get("configid"))
    if sim is None:
        return
    fd = sim.find("flightdata")
    if fd is None:
        return
    imp.stored["simulation"] = safe_text(sim.findtext("name") or "", 60)
    for key, attr in (("apogee_m", "maxaltitude"), ("t_apogee_s", "timetoapogee"), ("max_mach", "maxmach"),
                      ("rail_exit_speed_mps", "launchrodvelocity")):
        if fd.get(attr) not in (None, "", "NaN"):
            imp.stored[key] = read_value(fd.get(attr), src, "<flightdata>", f"{attr}=", lo=-1e7, hi=1e7)
    br = fd.find("databranch")
    if br is None:
        return
    types = [t.strip() for t in (br.get("types") or "").split(",")]
    col = {n: types.index(n) for n in ("Time", "Mass", "Motor mass", "CG location", "CP location", "Stability margin calibers",
                                       "Mach number", "Angle of attack") if n in types}
    for k, dp in enumerate(br.findall("datapoint")):
        cells = (dp.text or "").split(",")
        if len(cells) != len(types):
            continue

        def val(n):
            if n not in col:
                return math.nan
            c = cells[col[n]].strip()
            return math.nan if c in ("NaN", "") else read_value(c, src, f"<datapoint> {k + 1}", n, lo=-1e7, hi=1e7)
        for key, n in (("or_mass_kg", "Mass"), ("or_cg_m", "CG location"),
                       ("or_motor_mass_kg", "Motor mass")):                       # at the first instant given
            if key not in imp.stored and math.isfinite(val(n)):
                imp.stored[key] = val(n)
        cp, margin = val("CP location"), val("Stability margin calibers")
        if math.isfinite(cp) and math.isfinite(margin):
            imp.stored.update(or_cp_m=cp, or_margin_cal=margin, or_at_t_s=val("Time"), or_at_mach=val("Mach number"),
                              or_at_alpha_rad=val("Angle of attack"), or_cg_at_m=val("CG location"))
            break
        if k > 100000:
            break


def _conditions(imp: Imported, root):
    s = imp.sections
    src = imp.source
    sim = _simulation(root, imp.stored.get("configid"))
    cond = sim.find("conditions") if sim is not None else None
    if cond is None:
        s["site"] = {"elevation_m": 0.0, "rail_length_m": 5.2, "rail_angle_deg": 90.0}
        imp.note("launch conditions", "approximated", "none stored: sea level, a 5.2 m vertical rail (edit [site])")
        return
    rod = read_number(cond, "launchrodlength", src, default=5.2, lo=0.0, hi=1000.0, lo_open=True)
    angle = read_number(cond, "launchrodangle", src, default=0.0, lo=-90.0, hi=90.0)          # [deg] from the vertical
    heading = read_number(cond, "launchroddirection", src, default=0.0, lo=-3600.0, hi=3600.0) % 360.0   # [deg] from north
    if angle < 0:               # OpenRocket's rod tilted 'backwards': the same rod, the other way
        angle, heading = -angle, (heading + 180.0) % 360.0
    if angle >= 90.0:
        raise ModelError(src, "<launchrodangle>", f"{angle:g} deg from the vertical: expected below 90 deg")
    site = {"elevation_m": read_number(cond, "launchaltitude", src, default=0.0, lo=-500.0, hi=1e4),
            "rail_length_m": rod, "rail_angle_deg": 90.0 - angle, "heading_deg": heading}
    atm = cond.find("atmosphere")
    if atm is not None and atm.get("model", "isa") != "isa":
        t = read_number(atm, "basetemperature", src, default=math.inf, lo=150.0, hi=400.0) if atm.find("basetemperature") is not None else None
        p = read_number(atm, "basepressure", src, default=math.inf, lo=1e3, hi=2e5) if atm.find("basepressure") is not None else None
        if t is not None:
            site["temperature_C"] = t - 273.15
        if p is not None:
            site["pressure_Pa"] = p
    s["site"] = site
    imp.note("launch conditions", "mapped", f"rod {rod:g} m at {angle:.1f} deg from the vertical (elevation "
                                            f"{90 - angle:.1f} deg), heading {heading:.0f} deg, site {site['elevation_m']:g} m "
                                            "(the rail length is the rod's: our rail_length_m is the travel while guided)")
    if read_flag(cond, "launchintowind"):
        imp.note("launch conditions", "approximated", "'launch into the wind': the rod's heading is kept as written")
    v = read_number(cond, "windaverage", src, default=0.0, lo=0.0, hi=200.0)
    if v > 0:
        d = read_number(cond, "winddirection", src, default=0.0, lo=-100.0, hi=100.0)        # [rad], where it comes from
        s["wind"] = {"u_mps": _clean(-v * math.sin(d)), "v_mps": _clean(-v * math.cos(d))}
        imp.note("wind", "approximated", f"average {v:g} m/s from {math.degrees(d) % 360:.0f} deg as a constant wind "
                                         f"(turbulence {read_number(cond, 'windturbulence', src, default=0.0, lo=0.0, hi=10.0):g} dropped)")
        model = (cond.findtext("windmodeltype") or "average").strip().lower()
        if model != "average":
            imp.note("wind", "approximated", f"OpenRocket's wind model '{safe_text(model, 20)}': its average wind taken")


def _clean(v: float) -> float:
    """A wind component without the rounding residue of a cosine (below 1 um/s is zero)."""
    return 0.0 if abs(v) < 1e-6 else v


def recovery_tables(imp: Imported, burn_time_s: float) -> list[dict]:
    """The design's parachutes and streamers as ``[[recovery]]`` tables (the schema of the
    descent model: name, kind, cd, diameter_m or area_m2, deploy, delay_s, altitude_m, time_s),
    with a row in the import table for each; OpenRocket's motor 'ejection' event becomes
    ``deploy = "time"`` at burnout plus the motor's delay.

    Parameters
    ----------
    imp : Imported
        The read design.
    burn_time_s : float
        The motor's burn time [s] (for the ejection charge).

    Returns
    -------
    list of dict
    """
    src, out = imp.source, []
    config = imp.stored.get("configid")
    for kind, el, area in imp.recovery:
        name = component_name(el)
        dep = next((d for d in el.findall("deploymentconfiguration") if d.get("configid") == config), el)
        event = (dep.findtext("deployevent") or "ejection").strip().lower()
        delay = read_number(dep, "deploydelay", src, default=0.0, lo=0.0, hi=1e4)
        cd_text = (el.findtext("cd") or "auto").strip()
        if cd_text.lower().startswith("auto") and not cd_text[4:].strip():
            if kind == "parachute":
                cd, why = PARACHUTE_AUTO_CD, f"C_D 'auto': OpenRocket's default {PARACHUTE_AUTO_CD}"
            else:
                imp.note(name, "dropped", "a streamer of C_D 'auto' (OpenRocket estimates it): give its C_D in "
                                          "OpenRocket, or add it to [[recovery]] by hand")
                continue
        else:
            cd, why = read_value(cd_text, src, where(el), "cd", lo=0.0, hi=10.0, lo_open=True), None
        t = {"name": name, "kind": kind, "cd": cd}
        if kind == "parachute":
            t["diameter_m"] = read_length(el, "diameter", src, positive=True)
        else:
            t["area_m2"] = area
        if event == "apogee":
            t.update(deploy="apogee", delay_s=delay)
        elif event == "altitude":
            t.update(deploy="altitude", altitude_m=read_number(dep, "deployaltitude", src, lo=0.0, hi=1e5), delay_s=delay)
        elif event == "ejection":
            d = imp.stored.get("motor_delay_s")
            if d is None:
                imp.note(name, "dropped", "deployed by the motor's ejection charge, but the motor has no delay ('none')")
                continue
            t.update(deploy="time", time_s=burn_time_s + d + delay)
            why = (why + "; " if why else "") + f"the ejection charge: burnout {burn_time_s:.2f} s + delay {d:g} s"
        elif event == "launch":
            t.update(deploy="time", time_s=delay)
        else:
            imp.note(name, "dropped", f"deployment event '{safe_text(event, 30)}' is not expressible "
                                      "(apogee, altitude, the ejection charge or launch are)")
            continue
        out.append(t)
        imp.note(name, "mapped", f"[[recovery]] {kind}, C_D {cd:g}, deploy {t['deploy']}"
                 + (f" at {t.get('altitude_m', t.get('time_s')):g}" if t["deploy"] != "apogee" else "")
                 + (f" + {delay:g} s" if delay else "") + (f" ({why})" if why else ""))
    return out
