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

import gzip
import math
import re
import xml.etree.ElementTree as ET
import zipfile
import zlib
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np

from apogee_ctl.errors import ModelError

__all__ = ["SLICES", "MAX_XML_BYTES", "MAX_DEPTH", "MAX_ELEMENTS", "MAX_NAME_CHARS", "BODY_TAGS", "NOSE_SHAPES",
           "FINISH_ROUGHNESS_M", "PARACHUTE_AUTO_CD", "Part", "Imported", "combine", "read_ork", "recovery_tables",
           "safe_text"]

SLICES = 200  #: axial slices of a shell of revolution [-]
MAX_XML_BYTES = 64 * 2 ** 20  #: largest design XML read, decompressed [bytes] (OpenRocket's examples: 0.3-1.6 MB)
MAX_DEPTH = 64  #: deepest element nesting read [-] (OpenRocket's examples: 14)
MAX_ELEMENTS = 200_000  #: most XML elements read [-] (OpenRocket's examples: up to 4,816)
MAX_NAME_CHARS = 200  #: longest design or component name kept [characters]
BODY_TAGS = ("nosecone", "bodytube", "transition")
NOSE_SHAPES = {"conical": "cone", "ogive": "tangent_ogive", "haack": "von_karman"}
FINISH_ROUGHNESS_M = {"rough": 500e-6, "roughunfinished": 250e-6, "unfinished": 150e-6, "normal": 60e-6,
                      "smooth": 20e-6, "optimum": 5e-6, "polished": 2e-6, "mirror": 0.0}
"""OpenRocket's finishes as roughness heights [m] (its ``ExternalComponent.Finish``)."""
PARACHUTE_AUTO_CD = 0.8
"""A parachute's C_D when OpenRocket's file says ``auto`` (OpenRocket's default) [-]."""
_FIN_PROFILES = {"square": "square", "rounded": "rounded", "airfoil": "airfoil"}
_FIN_TAGS = ("trapezoidfinset", "freeformfinset", "ellipticalfinset")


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


def safe_text(text: str, limit: int = MAX_NAME_CHARS) -> str:
    """A name from the file as one printable line: control characters (newlines, tabs, NUL)
    become spaces, runs of spaces one, at most ``limit`` characters.

    Parameters
    ----------
    text : str
        As written in the file.
    limit : int
        Characters kept [-].

    Returns
    -------
    str
    """
    out = "".join(" " if (ord(c) < 32 or 127 <= ord(c) < 160 or c in "\u2028\u2029") else c for c in text)
    out = re.sub(r"\s+", " ", out).strip()
    return out[:limit]


# ------------------------------------------------------------------------------ reading the file
def _bounded(stream, src, what) -> bytes:
    """Read ``stream`` in chunks, refusing more than :data:`MAX_XML_BYTES`."""
    chunks, total = [], 0
    while True:
        try:
            chunk = stream.read(1 << 20)
        except (EOFError, zlib.error, zipfile.BadZipFile, gzip.BadGzipFile, OSError) as err:
            raise ModelError(src, what, f"truncated or corrupt compressed data ({type(err).__name__})") from None
        if not chunk:
            return b"".join(chunks)
        total += len(chunk)
        if total > MAX_XML_BYTES:
            raise ModelError(src, what, f"decompresses to more than {MAX_XML_BYTES // 2 ** 20} MB: "
                                        "not an OpenRocket design (the largest example is 1.6 MB)")
        chunks.append(chunk)


def _xml_text(path: Path) -> str:
    src = str(path)
    if not path.is_file():
        raise ModelError(src, "file", "OpenRocket design not found")
    if zipfile.is_zipfile(path):
        try:
            with zipfile.ZipFile(path) as z:
                infos = [i for i in z.infolist() if not i.is_dir()]
                names = [i for i in infos if i.filename.lower().endswith((".ork", ".xml"))] or infos
                if not names:
                    raise ModelError(src, "zip", "an empty archive: expected rocket.ork inside")
                info = next((i for i in names if i.filename == "rocket.ork"), names[0])
                if info.flag_bits & 0x1:
                    raise ModelError(src, f"zip member {safe_text(info.filename)!r}", "encrypted: save the design "
                                                                                     "from OpenRocket without a password")
                with z.open(info) as member:
                    raw = _bounded(member, src, f"zip member {safe_text(info.filename)!r}")
        except (zipfile.BadZipFile, zlib.error, EOFError, NotImplementedError, RuntimeError, OSError) as err:
            raise ModelError(src, "zip", f"a corrupt or unsupported ZIP archive ({type(err).__name__})") from None
    else:
        with path.open("rb") as f:
            head = f.read(2)
        if head == b"\x1f\x8b":
            with gzip.open(path, "rb") as g:
                raw = _bounded(g, src, "gzip")
        else:
            if path.stat().st_size > MAX_XML_BYTES:
                raise ModelError(src, "file", f"larger than {MAX_XML_BYTES // 2 ** 20} MB: not an OpenRocket design")
            raw = path.read_bytes()
    try:
        text = raw.decode("utf-8-sig")
    except UnicodeDecodeError:
        raise ModelError(src, "file", "neither a ZIP, gzip nor UTF-8 XML file: not an OpenRocket design") from None
    if "<!DOCTYPE" in text or "<!ENTITY" in text:
        raise ModelError(src, "file", "a document type declaration: OpenRocket writes none (entities refused)")
    return text


def _parse(text, src):
    """The XML tree, its nesting and size bounded while parsing (an iterative parser: no recursion)."""
    parser = ET.XMLPullParser(events=("start", "end"))
    depth, count, root = 0, 0, None
    try:
        for k in range(0, len(text), 1 << 20):
            parser.feed(text[k:k + (1 << 20)])
            for event, el in parser.read_events():
                if event == "start":
                    depth, count = depth + 1, count + 1
                    root = el if root is None else root
                    if depth > MAX_DEPTH:
                        raise ModelError(src, f"<{safe_text(el.tag, 40)}>", f"elements nested deeper than {MAX_DEPTH} levels: "
                                                                          "not an OpenRocket design")
                    if count > MAX_ELEMENTS:
                        raise ModelError(src, "file", f"more than {MAX_ELEMENTS} XML elements")
                else:
                    depth -= 1
        parser.close()
    except ET.ParseError as err:
        raise ModelError(src, f"line {err.position[0]}", f"not XML ({err.msg if hasattr(err, 'msg') else 'malformed'})") from None
    if root is None:
        raise ModelError(src, "file", "no XML element")
    return root


def _where(el) -> str:
    return f"<{el.tag}> {_name(el)!r}"


def _value(text, src, where, tag, auto=None, lo=-math.inf, hi=math.inf, lo_open=False):
    """A number as written (``auto`` and ``auto VALUE`` handled), checked finite and within range."""
    t = text.strip()
    if t.lower().startswith("auto"):
        rest = t[4:].strip()
        if rest:
            t = rest                    # OpenRocket's automatic value, as it computed it
        elif auto is None:
            raise ModelError(src, where, f"<{tag}> is 'auto' where a value is needed")
        else:
            return auto
    try:
        v = float(t)
    except ValueError:
        raise ModelError(src, where, f"<{tag}>: expected a number, found {safe_text(t, 40)!r}") from None
    if not math.isfinite(v):
        raise ModelError(src, where, f"<{tag}>: expected a finite number, found {safe_text(t, 40)!r}")
    if v < lo or (lo_open and v <= lo) or v > hi:
        rng = f"{'(' if lo_open else '['}{lo:g}, {hi:g}]"
        raise ModelError(src, where, f"<{tag}>: {v:g} is outside {rng}")
    return v


def _num(el, tag, src, default=None, auto=None, lo=-math.inf, hi=math.inf, lo_open=False):
    """The number in child ``tag`` of ``el``; ``auto`` for the value 'auto'; ``default`` if absent."""
    c = el.find(tag)
    if c is None or c.text is None or not c.text.strip():
        if default is None:
            raise ModelError(src, _where(el), f"no <{tag}>")
        return default
    return _value(c.text, src, _where(el), tag, auto, lo, hi, lo_open)


def _count(el, tag, src, default=1, hi=1000):
    v = _num(el, tag, src, default=float(default), lo=1, hi=hi)
    if v != int(v):
        raise ModelError(src, _where(el), f"<{tag}>: expected a whole number, found {v:g}")
    return int(v)


_LENGTH_MAX_M = 1000.0   #: no length read is larger [m]


def _length(el, tag, src, default=None, auto=None, positive=False):
    return _num(el, tag, src, default=default, auto=auto, lo=0.0, hi=_LENGTH_MAX_M, lo_open=positive)


def _name(el) -> str:
    n = el.find("name")
    return safe_text(n.text) if n is not None and n.text and safe_text(n.text) else el.tag


def _density(el, src, tag="material"):
    m = el.find(tag)
    if m is None:
        return 0.0, "bulk", "no material"
    d = m.get("density")
    rho = 0.0 if d is None else _value(d, src, _where(el), f"{tag} density=", lo=0.0, hi=1e5)
    return rho, m.get("type", "bulk"), safe_text(m.text or "")


def _placement(el, src):
    a = el.find("axialoffset")
    if a is None:
        a = el.find("position")
        method = a.get("type", "top") if a is not None else "after"
    else:
        method = a.get("method", "top")
    if a is None:
        return "after", 0.0
    method = method.strip().lower()
    if method not in ("top", "bottom", "middle", "absolute", "after"):
        raise ModelError(src, _where(el), f"<{a.tag}>: unknown method {safe_text(method, 20)!r} "
                                          "(expected top, middle, bottom, absolute or after)")
    return method, _value(a.text or "0", src, _where(el), a.tag, lo=-_LENGTH_MAX_M, hi=_LENGTH_MAX_M)


def _top(el, parent_top, parent_len, own_len, src):
    method, off = _placement(el, src)
    if method == "absolute":
        return off
    if method == "bottom":
        return parent_top + parent_len - own_len + off
    if method == "middle":
        return parent_top + 0.5 * (parent_len - own_len) + off
    return parent_top + off


def _flag(el, tag) -> bool:
    return (el.findtext(tag) or "").strip().lower() == "true"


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


def _tube(name, kind, density, x_top, length, r_out, r_in):
    """A straight tube (or a disc, ``r_in`` 0) of outer radius ``r_out`` and bore ``r_in``."""
    t = max(r_out - r_in, 0.0)
    return _revolution(name, kind, density, x_top, length, lambda s: np.full_like(np.asarray(s, float), r_out), t,
                       filled=r_in <= 0)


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

    def haack(s):
        th = np.arccos(np.clip(1 - 2 * np.asarray(s) / L, -1, 1))
        return R / math.sqrt(math.pi) * np.sqrt(np.clip(th - np.sin(2 * th) / 2 + param * np.sin(th) ** 3, 0, None))
    return haack


def _fin_parts(name, density, thickness, count, root, tip, sweep, span, x_le, r_body, volume_factor=1.0):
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


def _override_mass(el, part: Part, src) -> tuple[Part, str | None]:
    m_el = el.find("overridemass")
    if m_el is None or not (m_el.text or "").strip():
        return part, None
    m = _value(m_el.text, src, _where(el), "overridemass", lo=0.0, hi=1e5)
    k = m / part.mass if part.mass > 0 else 0.0
    if part.mass <= 0 < m:      # a massless part given a mass: a point at its centre, its own size unknown
        return Part(part.name, part.kind, m, part.x, 0.0, 0.0), f"mass overridden {m:.4g} kg"
    return Part(part.name, part.kind, m, part.x, part.ixx * k, part.iyy * k), f"mass overridden {m:.4g} kg"


def _override_cg(el, part: Part, top: float, src) -> tuple[Part, str | None]:
    cg_el = el.find("overridecg")
    if cg_el is None or not (cg_el.text or "").strip():
        return part, None
    x = _value(cg_el.text, src, _where(el), "overridecg", lo=-_LENGTH_MAX_M, hi=_LENGTH_MAX_M)
    return Part(part.name, part.kind, part.mass, top + x, part.ixx, part.iyy), f"CG overridden {x:.4g} m from its top"


def _with_overrides(el, own: Part, children: list, top: float, src) -> tuple[list, str | None]:
    """Own part and children with the component's overrides: of itself alone, or (the
    ``overridesubcomponents...`` flags) of itself with everything inside it."""
    sub_m, sub_cg = _flag(el, "overridesubcomponentsmass"), _flag(el, "overridesubcomponentscg")
    if _flag(el, "overridesubcomponents"):          # the older single flag
        sub_m = sub_cg = True
    notes = []
    if not sub_m:
        own, why = _override_mass(el, own, src)
        notes.append(why)
    if not sub_cg:
        own, why = _override_cg(el, own, top, src)
        notes.append(why)
    if not (sub_m or sub_cg):
        return [own] + children, ", ".join(n for n in notes if n) or None
    total = combine([own] + children, own.name, own.kind)
    if sub_m:
        total, why = _override_mass(el, total, src)
        notes.append(why and why + " with its subcomponents")
    if sub_cg:
        total, why = _override_cg(el, total, top, src)
        notes.append(why and why + " with its subcomponents")
    return [total], ", ".join(n for n in notes if n) or None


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
        L = _length(el, f"{which}shoulderlength", src, default=0.0)
        R = _length(el, f"{which}shoulderradius", src, default=0.0)
        t = _length(el, f"{which}shoulderthickness", src, default=0.0)
        if L <= 0 or R <= 0:
            return []
        parts = [_tube(f"{name} {which} shoulder", "shoulder", rho, top_fore, L, R, max(R - t, 0.0))]
        if _flag(el, f"{which}shouldercapped") and t > 0:
            cap_top = top_fore + L - t if which == "aft" else top_fore
            parts.append(_tube(f"{name} {which} shoulder cap", "shoulder", rho, cap_top, min(t, L), max(R - t, 0.0), 0.0))
        return parts

    def own_part(self, el, top, length, parent_r):
        """The component's own mass (no children, shoulders included) and its fore and aft radii."""
        tag, name, src = el.tag, _name(el), self.src
        rho, _, _ = _density(el, src)
        filled = (el.findtext("thickness") or "").strip().lower() == "filled" or _flag(el, "filled")
        t = 0.0 if filled else _length(el, "thickness", src, default=0.0)
        fin = (el.findtext("finish") or "").strip().lower()
        if fin:
            self.finishes.append((el, fin))
        if tag == "nosecone":
            R = _length(el, "aftradius", src, auto=parent_r, positive=True)
            shape = (el.findtext("shape") or "ogive").strip().lower()
            prof = _nose_profile(shape, _num(el, "shapeparameter", src, default=0.0, lo=0.0, hi=1.0), length, R)
            if _flag(el, "isflipped"):      # a tail cone: its tip aft (refused as the rocket's nose, in _shape)
                fwd = prof
                prof = lambda s: fwd(length - np.asarray(s))   # noqa: E731
            parts = [_revolution(name, tag, rho, top, length, prof, t, filled)]
            parts += self.shoulder(el, name, rho, top + length, "aft", src)
            return parts, R, R
        if tag == "bodytube":
            R = _length(el, "radius", src, auto=parent_r)       # 0: a pod's phantom body
            return [_tube(name, tag, rho, top, length, R, 0.0 if filled else max(R - t, 0.0))], R, R
        if tag == "transition":
            r0 = _length(el, "foreradius", src, auto=parent_r)
            r1 = _length(el, "aftradius", src, auto=parent_r)
            parts = [_revolution(name, tag, rho, top, length, lambda s: r0 + (r1 - r0) * np.asarray(s) / length, t, filled)]
            fl = _length(el, "foreshoulderlength", src, default=0.0)
            parts += self.shoulder(el, name, rho, top - fl, "fore", src)
            parts += self.shoulder(el, name, rho, top + length, "aft", src)
            return parts, r0, r1
        raise AssertionError(tag)

    def children(self, el, top, length, r_inner, on_body):
        out = []
        tubes = []                    # the inner tubes here: an 'auto' centering ring fits around them
        for child in el.findall("./subcomponents/innertube"):
            tl = _length(child, "length", self.src, default=0.0)
            tubes.append((_top(child, top, length, tl, self.src), tl,
                          _length(child, "outerradius", self.src, default=0.0, auto=0.0)))
        self.sibling_tubes = tubes
        for child in el.findall("./subcomponents/*"):
            self.sibling_tubes = tubes
            out += self.component(child, top, length, r_inner, on_body)
        return out

    def component(self, el, ptop, plen, pr, on_body=True):
        """An internal or attached component of a part at ``ptop`` of length ``plen``, inner
        radius ``pr`` (``on_body``: the parent is the outer body); returns its parts (with its children)."""
        tag, name, src = el.tag, _name(el), self.src
        rho, _, _ = _density(el, src)
        parts, status, detail = [], "mapped", ""
        child_on_body = False
        if tag in ("innertube", "tubecoupler", "centeringring", "bulkhead", "engineblock"):
            length = _length(el, "length", src, default=0.0)
            top = _top(el, ptop, plen, length, src)
            ro = _length(el, "outerradius", src, default=pr, auto=pr)
            if tag == "centeringring":
                fits = [r for t0, tl, r in getattr(self, "sibling_tubes", [])
                        if r < ro and t0 - 1e-9 <= top + length and top <= t0 + tl + 1e-9]
                ri = _length(el, "innerradius", src, default=0.0, auto=max(fits, default=0.0))
            elif tag == "bulkhead":
                ri = 0.0
            else:
                ri = max(ro - _length(el, "thickness", src, default=0.0), 0.0)
            count = _count(el, "instancecount", src)
            sep = _length(el, "instanceseparation", src, default=0.0) if count > 1 else 0.0
            if tag == "innertube":
                cluster = (el.findtext("clusterconfiguration") or "single").strip().lower()
                n_cluster = {"single": 1, "double": 2, "3-row": 3, "3-ring": 3, "4-ring": 4, "4-row": 4, "5-ring": 5,
                             "6-row": 6, "6-ring": 6, "7-ring": 7, "8-ring": 8, "9-square": 9}.get(cluster)
                if n_cluster is None:
                    raise ModelError(src, _where(el), f"<clusterconfiguration>: unknown {safe_text(cluster, 20)!r}")
                count *= n_cluster
                if el.find("motormount") is not None:
                    self.mounts.append((el, top, length, n_cluster))
            p = _tube(name, tag, rho, top, length, ro, ri)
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
            count = _count(el, "instancecount", src)
            sep = _length(el, "instanceseparation", src, default=0.0) if count > 1 else 0.0
            if tag == "launchlug":
                r = _length(el, "radius", src, positive=True)
                length = _length(el, "length", src)
                t = _length(el, "thickness", src, default=0.0)
                top = _top(el, ptop, plen, length, src)
                p = _tube(name, tag, rho, top, length, r, max(r - t, 0.0))
                h, d = 2 * r, 2 * r
                status, detail = "approximated", f"a lug of radius {r * 1e3:.1f} mm as a pin {h * 1e3:.1f} mm high, {d * 1e3:.1f} mm wide"
            else:
                d = _length(el, "outerdiameter", src, positive=True)
                di = _length(el, "innerdiameter", src, default=d)
                h = _length(el, "height", src, positive=True)
                hb = _length(el, "baseheight", src, default=0.0)
                hf = _length(el, "flangeheight", src, default=0.0)
                top = _top(el, ptop, plen, d, src)
                vol = math.pi / 4 * (d * d * (hb + hf) + di * di * max(h - hb - hf, 0.0)) if hb + hf > 0 else \
                    math.pi / 4 * d * d * h
                p = _lumped(name, tag, rho * vol, top, d, d / 2)
                detail = f"{count} x {d * 1e3:.1f} mm, {h * 1e3:.1f} mm high"
            x = p.x + 0.5 * sep * (count - 1)
            parts.append(Part(name, tag, p.mass * count, x, p.mass * count * (pr + h / 2) ** 2, p.iyy * count))
            if on_body:
                self.lugs.append((el, tag, h, d, count))
            own_top, own_len, own_r = top, 0.0, pr
        elif tag in ("masscomponent", "parachute", "streamer", "shockcord"):
            length = _length(el, "packedlength", src, default=0.0, auto=0.0)
            radius = _length(el, "packedradius", src, default=0.0, auto=pr)
            top = _top(el, ptop, plen, length, src)
            if tag == "masscomponent":
                m = _num(el, "mass", src, lo=0.0, hi=1e5)
            elif tag == "parachute":
                d = _length(el, "diameter", src, positive=True)
                lrho, _, _ = _density(el, src, "linematerial")
                lines = _num(el, "linecount", src, default=0.0, lo=0.0, hi=1000.0)
                m = rho * math.pi * d * d / 4 + lrho * lines * _length(el, "linelength", src, default=0.0)
                self.imp.recovery.append(("parachute", el, d * d * math.pi / 4))
            elif tag == "streamer":
                sl, sw = _length(el, "striplength", src, positive=True), _length(el, "stripwidth", src, positive=True)
                m = rho * sl * sw
                self.imp.recovery.append(("streamer", el, sl * sw))
            else:
                m = rho * _length(el, "cordlength", src, default=0.0)
            parts.append(_lumped(name, tag, m, top, length, radius, _length(el, "radialposition", src, default=0.0)))
            detail = f"{m * 1e3:.1f} g at {parts[0].x:.3f} m"
            if tag in ("parachute", "streamer"):
                detail += " (mass here; the device in [[recovery]])"
            own_top, own_len, own_r = top, length, radius
        elif tag == "podset":
            count = _count(el, "instancecount", src, hi=100)
            top = _top(el, ptop, plen, 0.0, src)
            pod, x, r_prev = [], top, pr
            for sub in el.findall("./subcomponents/*"):
                if sub.tag not in BODY_TAGS:
                    pod += self.component(sub, x, 0.0, r_prev, on_body=False)
                    continue
                length = _length(sub, "length", src)
                sub_top = _top(sub, x, 0.0, length, src) if _placement(sub, src)[0] == "absolute" else \
                    x + (_placement(sub, src)[1] if _placement(sub, src)[0] == "after" else 0.0)
                own, r0, r1 = self.own_part(sub, sub_top, length, r_prev)
                kids = self.children(sub, sub_top, length, r1, on_body=False)
                got, _ = _with_overrides(sub, combine(own, _name(sub), sub.tag), kids, sub_top, src)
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
        out, why = _with_overrides(el, parts[0], parts[1:] + kids, own_top, src)
        if why:
            self.imp.rows[row] = (name, "mapped" if status != "dropped" else status, why)
        return out

    def _finset(self, el, ptop, plen, pr):
        src, name, tag = self.src, _name(el), el.tag
        rho, _, _ = _density(el, src)
        count = _fin_count(el, src)
        t = _length(el, "thickness", src)
        approx = None
        if tag == "trapezoidfinset":
            root, tip = _length(el, "rootchord", src, positive=True), _length(el, "tipchord", src)
            sweep = _num(el, "sweeplength", src, default=0.0, lo=-_LENGTH_MAX_M, hi=_LENGTH_MAX_M)
            span = _length(el, "height", src, positive=True)
        elif tag == "ellipticalfinset":
            root, span = _length(el, "rootchord", src, positive=True), _length(el, "height", src, positive=True)
            tip = root * (math.pi / 2 - 1)          # the trapezoid of the same area pi c h / 4
            sweep = 0.5 * (root - tip)
            approx = "elliptical fins as the trapezoid of the same root chord, span and area"
        else:
            pts = []
            for k, p in enumerate(el.findall("./finpoints/point")):
                w = f"{_where(el)} <point> {k + 1}"
                pts.append((_value(p.get("x", ""), src, w, "point x=", lo=-_LENGTH_MAX_M, hi=_LENGTH_MAX_M),
                            _value(p.get("y", ""), src, w, "point y=", lo=-_LENGTH_MAX_M, hi=_LENGTH_MAX_M)))
                if k > 10000:
                    raise ModelError(src, _where(el), "more than 10000 fin points")
            if len(pts) < 3:
                raise ModelError(src, _where(el), "fewer than three fin points")
            pts = np.array(pts)
            x, y = pts[:, 0], pts[:, 1]
            area = 0.5 * abs(float(np.dot(x, np.roll(y, -1)) - np.dot(y, np.roll(x, -1))))
            base = y <= 1e-9
            root = float(x[base].max() - x[base].min()) if base.sum() >= 2 else float(x.max() - x.min())
            span = float(y.max())
            if root <= 0 or span <= 0 or area <= 0:
                raise ModelError(src, _where(el), f"fin points enclose no fin (root chord {root:g} m, span {span:g} m)")
            tip = max(2 * area / span - root, 0.0)
            sweep = float(x[np.argmax(y)] - x[base].min()) if base.any() else 0.0
            approx = (f"freeform fins ({len(pts)} points) as the trapezoid of the same root chord, span and "
                      f"area {area * 1e4:.1f} cm^2")
        profile = (el.findtext("crosssection") or "square").strip().lower()
        if profile not in _FIN_PROFILES:
            raise ModelError(src, _where(el), f"<crosssection>: unknown {safe_text(profile, 20)!r} (square, rounded, airfoil)")
        top = _top(el, ptop, plen, root, src)
        # the cross-section's share of the plate's volume: OpenRocket's square 1, rounded 0.99, airfoil 0.85
        vf = {"square": 1.0, "rounded": 0.99, "airfoil": 0.85}[profile]
        part, _ = _fin_parts(name, rho, t, count, root, tip, sweep, span, top, pr, vf)
        extra = []
        th, tl = _length(el, "tabheight", src, default=0.0), _length(el, "tablength", src, default=0.0)
        if th > 0 and tl > 0:    # tabs inside the body, centred on the root (their position offset ignored)
            extra.append(Part(name + " tabs", "fins", rho * th * tl * t * count, top + 0.5 * root, 0.0, 0.0))
        fr = _length(el, "filletradius", src, default=0.0)
        if fr > 0:               # two concave fillets per fin along the root
            frho, _, _ = _density(el, src, "filletmaterial")
            extra.append(Part(name + " fillets", "fins", frho * 2 * (1 - math.pi / 4) * fr * fr * root * count,
                              top + 0.5 * root, 0.0, 0.0))
        if extra:
            part = combine([part] + extra, name, "fins")
        self.finishes.append((el, (el.findtext("finish") or "").strip().lower()))
        return part, top, root, tip, sweep, span, approx


def _fin_count(el, src) -> int:
    """Fins in the set: ``fincount`` (older files and OpenRocket's saver), else ``instancecount``."""
    if el.find("fincount") is None and el.find("instancecount") is None:
        raise ModelError(src, _where(el), "no <fincount>")
    return _count(el, "fincount" if el.find("fincount") is not None else "instancecount", src, hi=64)


def _stages(rocket, src, stage):
    stages = rocket.findall("./subcomponents/stage") if rocket is not None else []
    if not stages:
        raise ModelError(src, "<rocket>", "no stage")
    if stage is None:
        return stages, None
    names = [_name(s) for s in stages]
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
    root = _parse(_xml_text(path), src)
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
        imp.note(", ".join(_name(s) for s in flown), "mapped",
                 f"the stack of {chosen + 1} stages down to {_name(stages[chosen])!r}, flown on its motor")
    for st in stages[chosen + 1:]:
        imp.note(_name(st), "dropped", "a stage below the imported stack (--stage to choose another)")
    w = _Walker(src, imp)
    parts = []
    x, r_prev = 0.0, _first_radius(flown[0], src)   # an 'auto' nose radius is the next tube's
    for st in flown:
        stage_top, stage_parts, parts = x, parts, []
        for el in st.findall("./subcomponents/*"):
            if el.tag not in BODY_TAGS:
                imp.note(_name(el), "dropped", f"<{safe_text(el.tag, 30)}> on the stage is not expressible in the rocket file")
                continue
            length = _length(el, "length", src, positive=True)
            method, off = _placement(el, src)
            top = off if method == "absolute" else x + (off if method == "after" else 0.0)
            own, r0, r1 = w.own_part(el, top, length, r_prev)
            part = combine(own, _name(el), el.tag)
            row = len(imp.rows)
            imp.note(_name(el), "mapped", f"{part.mass * 1e3:.1f} g at {part.x:.3f} m")
            if (el.findtext("overridecd") or "").strip():
                imp.note(_name(el), "dropped", "a drag coefficient override (the drag comes from the geometry)")
            w.body.append((el.tag, el, top, length, r0, r1))
            if el.find("motormount") is not None:
                w.mounts.append((el, top, length, 1))
            wall = (el.findtext("thickness") or "0").strip().lower()
            inner = 0.0 if wall == "filled" else max(r1 - _length(el, "thickness", src, default=0.0), 0.0)
            kids = w.children(el, top, length, inner, on_body=el.tag == "bodytube")
            got, why = _with_overrides(el, part, kids, top, src)
            if why:
                imp.rows[row] = (_name(el), "mapped", why)
            parts += got
            x, r_prev = top + length, r1
        got, why = _with_overrides(st, Part(_name(st), "stage", 0.0, stage_top, 0.0, 0.0), parts, stage_top, src)
        if why:                       # a stage's override of its whole mass or CG
            imp.note(_name(st), "mapped", why)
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
                v = _value(text, src, _where(el), tag, lo=0.0, hi=_LENGTH_MAX_M)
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
    if _flag(nose[1], "isflipped"):
        raise ModelError(src, _where(nose[1]), "a flipped nose cone (a tail cone) at the front is not expressible")
    shape = (nose[1].findtext("shape") or "ogive").strip().lower()
    param = _num(nose[1], "shapeparameter", src, default=1.0 if shape == "ogive" else 0.0, lo=0.0, hi=1.0)
    ours = NOSE_SHAPES.get(shape)
    if shape == "ogive" and abs(param - 1.0) > 1e-6:
        ours = None
    if shape == "haack" and abs(param) > 1e-6:
        ours = None
    if ours is None:
        ours = "von_karman" if shape in ("haack", "power", "parabolic") else "tangent_ogive"
        imp.note(_name(nose[1]), "approximated", f"nose shape {safe_text(shape, 20)} (parameter {param:g}) as {ours}")
    length = w.body[-1][2] + w.body[-1][3]
    R = max(b[4] for b in tubes)
    s["body"] = {"length_m": length, "diameter_m": 2 * R}
    s["nose"] = {"shape": ours, "length_m": nose[3]}
    last = w.body[-1]
    if last[0] == "transition" and last[5] < last[4] - 1e-9:
        s["boattail"] = {"length_m": last[3], "aft_diameter_m": 2 * last[5]}
    elif last[0] == "transition":
        imp.note(_name(last[1]), "approximated", "an aft transition that does not narrow: the body keeps its diameter")
    mid = [b for b in w.body[1:-1] if b[0] == "transition"]
    narrowing = [b for b in mid if b[5] < b[4] - 1e-9 and abs(b[4] - R) < 1e-6]
    if len(narrowing) == 1 and all(b[4] <= narrowing[0][5] + 1e-6 for b in w.body if b[2] > narrowing[0][2] and b[0] == "bodytube"):
        b = narrowing[0]
        s["transition"] = {"position_m": b[2], "length_m": b[3], "aft_diameter_m": 2 * b[5]}
        imp.note(_name(b[1]), "mapped", f"a narrowing to {2 * b[5] * 1e3:.1f} mm at {b[2]:.3f} m")
        mid = [m for m in mid if m is not b]
    for b in mid:
        imp.note(_name(b[1]), "approximated", "a mid-body transition: the body has one diameter "
                                             f"({2 * R * 1e3:.1f} mm) in the rocket file")
    body_fins = [f for f in w.fins if f[7]]
    if not body_fins:
        others = [_name(f[0]) for f in w.fins] + getattr(w, "tube_fins", [])
        raise ModelError(src, "stage", "no fin set on the outer body" + (
            f" ({', '.join(repr(o) for o in others)}: on a pod or an inner tube, or tube fins, not expressible)"
            if others else ""))
    fin = max(body_fins, key=lambda f: f[1])     # the aft set
    el, top, root, tip, sweep, span, _, _ = fin
    same = [f for f in body_fins if np.allclose(f[1:6], fin[1:6], rtol=0, atol=1e-6)]   # single fins making one set
    count = sum(_fin_count(f[0], src) for f in same)
    if len(same) > 1:
        imp.note(", ".join(_name(f[0]) for f in same), "mapped", f"{len(same)} fin sets of one shape at one position "
                                                                f"as one set of {count} fins")
    if not 3 <= count <= 8:
        raise ModelError(src, _where(el), f"{count} fins in the aft set: the rocket file's fin model (Barrowman's "
                                          "interference for a set around the body) takes 3 to 8")
    for other in body_fins:
        if not any(other is f for f in same):
            imp.note(_name(other[0]), "dropped", "a further fin set (only the aft one is modelled aerodynamically; its mass is kept)")
    s["fins"] = {"count": count,
                 "root_chord_m": root, "tip_chord_m": tip,
                 "span_m": span, "sweep_deg": math.degrees(math.atan2(sweep, span)),
                 "thickness_m": _length(el, "thickness", src), "position_m": top,
                 "cant_deg": _num(el, "cant", src, default=0.0, lo=-15.0, hi=15.0)}   # degrees, as OpenRocket saves it
    if w.lugs:
        el_l, tag, h, d, count = w.lugs[0]
        s["launch_lug"] = {"height_m": h, "diameter_m": d, "count": count}
        for other in w.lugs[1:]:
            imp.note(_name(other[0]), "dropped", "a further lug/button set (drag of the first only; its mass is kept)")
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
            raise ModelError(src, _where(el), f"<finish>: unknown {safe_text(finish, 20)!r}")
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
        raise ModelError(src, f"<motormount> of {_name(w.mounts[-1][0])!r}", "no motor in the mount for the "
                                                                            "imported configuration")
    aft = [lm for lm in loaded if any(lm[0] in st.iter() for st in flown[-1:])] or loaded
    if len(aft) > 1 or aft[0][3] > 1:
        names = ", ".join(repr(_name(lm[0])) for lm in aft)
        raise ModelError(src, "motormount", f"a cluster or an air start ({sum(lm[3] for lm in aft)} motors in {names}): "
                                            "the rocket file flies one motor")
    for lm in loaded:
        if lm not in aft:
            imp.note(f"motor in {_name(lm[0])!r}", "dropped", "the motor of an upper stage: not ignited, its mass not counted")
            imp.stored["upper_motor_dropped"] = True
    mount, mtop, mlen, _, mm, motor = aft[0]
    overhang = _num(mm, "overhang", src, default=0.0, lo=-_LENGTH_MAX_M, hi=_LENGTH_MAX_M)
    s["motor"] = {"nozzle_position_m": mtop + mlen + overhang}
    imp.stored["motor_designation"] = safe_text(motor.findtext("designation") or "", 60)
    imp.stored["motor_manufacturer"] = safe_text(motor.findtext("manufacturer") or "", 60)
    delay = (motor.findtext("delay") or "none").strip().lower()
    imp.stored["motor_delay_s"] = None if delay in ("none", "") else _value(delay, src, _where(mount), "delay", lo=0.0, hi=1000.0)
    imp.stored["configid"] = config
    ign = (mm.findtext("ignitionevent") or "automatic").strip().lower()
    if ign not in ("automatic", "launch", "") or _num(mm, "ignitiondelay", src, default=0.0, lo=0.0, hi=1e4) > 0:
        imp.note(f"motor in {_name(mount)!r}", "approximated", f"ignition '{safe_text(ign, 20)}' with a delay: flown from the pad")
    imp.note(f"motor in {_name(mount)!r}", "mapped", f"{imp.stored['motor_manufacturer']} "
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
            imp.stored[key] = _value(fd.get(attr), src, "<flightdata>", f"{attr}=", lo=-1e7, hi=1e7)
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
            return math.nan if c in ("NaN", "") else _value(c, src, f"<datapoint> {k + 1}", n, lo=-1e7, hi=1e7)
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
    rod = _num(cond, "launchrodlength", src, default=5.2, lo=0.0, hi=1000.0, lo_open=True)
    angle = _num(cond, "launchrodangle", src, default=0.0, lo=-90.0, hi=90.0)          # [deg] from the vertical
    heading = _num(cond, "launchroddirection", src, default=0.0, lo=-3600.0, hi=3600.0) % 360.0   # [deg] from north
    if angle < 0:               # OpenRocket's rod tilted 'backwards': the same rod, the other way
        angle, heading = -angle, (heading + 180.0) % 360.0
    if angle >= 90.0:
        raise ModelError(src, "<launchrodangle>", f"{angle:g} deg from the vertical: expected below 90 deg")
    site = {"elevation_m": _num(cond, "launchaltitude", src, default=0.0, lo=-500.0, hi=1e4),
            "rail_length_m": rod, "rail_angle_deg": 90.0 - angle, "heading_deg": heading}
    atm = cond.find("atmosphere")
    if atm is not None and atm.get("model", "isa") != "isa":
        t = _num(atm, "basetemperature", src, default=math.inf, lo=150.0, hi=400.0) if atm.find("basetemperature") is not None else None
        p = _num(atm, "basepressure", src, default=math.inf, lo=1e3, hi=2e5) if atm.find("basepressure") is not None else None
        if t is not None:
            site["temperature_C"] = t - 273.15
        if p is not None:
            site["pressure_Pa"] = p
    s["site"] = site
    imp.note("launch conditions", "mapped", f"rod {rod:g} m at {angle:.1f} deg from the vertical (elevation "
                                            f"{90 - angle:.1f} deg), heading {heading:.0f} deg, site {site['elevation_m']:g} m "
                                            "(the rail length is the rod's: our rail_length_m is the travel while guided)")
    if _flag(cond, "launchintowind"):
        imp.note("launch conditions", "approximated", "'launch into the wind': the rod's heading is kept as written")
    v = _num(cond, "windaverage", src, default=0.0, lo=0.0, hi=200.0)
    if v > 0:
        d = _num(cond, "winddirection", src, default=0.0, lo=-100.0, hi=100.0)        # [rad], where it comes from
        s["wind"] = {"u_mps": _clean(-v * math.sin(d)), "v_mps": _clean(-v * math.cos(d))}
        imp.note("wind", "approximated", f"average {v:g} m/s from {math.degrees(d) % 360:.0f} deg as a constant wind "
                                         f"(turbulence {_num(cond, 'windturbulence', src, default=0.0, lo=0.0, hi=10.0):g} dropped)")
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
        name = _name(el)
        dep = next((d for d in el.findall("deploymentconfiguration") if d.get("configid") == config), el)
        event = (dep.findtext("deployevent") or "ejection").strip().lower()
        delay = _num(dep, "deploydelay", src, default=0.0, lo=0.0, hi=1e4)
        cd_text = (el.findtext("cd") or "auto").strip()
        if cd_text.lower().startswith("auto") and not cd_text[4:].strip():
            if kind == "parachute":
                cd, why = PARACHUTE_AUTO_CD, f"C_D 'auto': OpenRocket's default {PARACHUTE_AUTO_CD}"
            else:
                imp.note(name, "dropped", "a streamer of C_D 'auto' (OpenRocket estimates it): give its C_D in "
                                          "OpenRocket, or add it to [[recovery]] by hand")
                continue
        else:
            cd, why = _value(cd_text, src, _where(el), "cd", lo=0.0, hi=10.0, lo_open=True), None
        t = {"name": name, "kind": kind, "cd": cd}
        if kind == "parachute":
            t["diameter_m"] = _length(el, "diameter", src, positive=True)
        else:
            t["area_m2"] = area
        if event == "apogee":
            t.update(deploy="apogee", delay_s=delay)
        elif event == "altitude":
            t.update(deploy="altitude", altitude_m=_num(dep, "deployaltitude", src, lo=0.0, hi=1e5), delay_s=delay)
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
