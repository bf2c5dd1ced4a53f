"""Reading an OpenRocket design's XML without trusting it: the archive or gzip member read in
bounded chunks, the XML parsed with limits on size, nesting and element count and no document type
declarations, and every number, count, length, material and placement checked as it is read, the
error naming the file, the component and the element (:class:`~apogee_ctl.errors.ModelError`).
"""
from __future__ import annotations

import gzip
import math
import re
import xml.etree.ElementTree as ET
import zipfile
import zlib
from pathlib import Path

from apogee_ctl.errors import ModelError

__all__ = ["MAX_XML_BYTES", "MAX_DEPTH", "MAX_ELEMENTS", "MAX_NAME_CHARS", "LENGTH_MAX_M", "safe_text",
           "bounded_read", "xml_text", "parse_xml", "where", "read_value", "read_number", "read_count",
           "read_length", "component_name", "read_density", "read_placement", "part_top", "read_flag"]

MAX_XML_BYTES = 64 * 2 ** 20  #: largest design XML read, decompressed [bytes] (OpenRocket's examples: 0.3-1.6 MB)
MAX_DEPTH = 64  #: deepest element nesting read [-] (OpenRocket's examples: 14)
MAX_ELEMENTS = 200_000  #: most XML elements read [-] (OpenRocket's examples: up to 4,816)
MAX_NAME_CHARS = 200  #: longest design or component name kept [characters]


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
def bounded_read(stream, src, what) -> bytes:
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


def xml_text(path: Path) -> str:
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
                    raw = bounded_read(member, src, f"zip member {safe_text(info.filename)!r}")
        except (zipfile.BadZipFile, zlib.error, EOFError, NotImplementedError, RuntimeError, OSError) as err:
            raise ModelError(src, "zip", f"a corrupt or unsupported ZIP archive ({type(err).__name__})") from None
    else:
        with path.open("rb") as f:
            head = f.read(2)
        if head == b"\x1f\x8b":
            with gzip.open(path, "rb") as g:
                raw = bounded_read(g, src, "gzip")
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


def parse_xml(text, src):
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


def where(el) -> str:
    return f"<{el.tag}> {component_name(el)!r}"


def read_value(text, src, where, tag, auto=None, lo=-math.inf, hi=math.inf, lo_open=False):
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


def read_number(el, tag, src, default=None, auto=None, lo=-math.inf, hi=math.inf, lo_open=False):
    """The number in child ``tag`` of ``el``; ``auto`` for the value 'auto'; ``default`` if absent."""
    c = el.find(tag)
    if c is None or c.text is None or not c.text.strip():
        if default is None:
            raise ModelError(src, where(el), f"no <{tag}>")
        return default
    return read_value(c.text, src, where(el), tag, auto, lo, hi, lo_open)


def read_count(el, tag, src, default=1, hi=1000):
    v = read_number(el, tag, src, default=float(default), lo=1, hi=hi)
    if v != int(v):
        raise ModelError(src, where(el), f"<{tag}>: expected a whole number, found {v:g}")
    return int(v)


LENGTH_MAX_M = 1000.0   #: no length read is larger [m]


def read_length(el, tag, src, default=None, auto=None, positive=False):
    return read_number(el, tag, src, default=default, auto=auto, lo=0.0, hi=LENGTH_MAX_M, lo_open=positive)


def component_name(el) -> str:
    n = el.find("name")
    return safe_text(n.text) if n is not None and n.text and safe_text(n.text) else el.tag


def read_density(el, src, tag="material"):
    m = el.find(tag)
    if m is None:
        return 0.0, "bulk", "no material"
    d = m.get("density")
    rho = 0.0 if d is None else read_value(d, src, where(el), f"{tag} density=", lo=0.0, hi=1e5)
    return rho, m.get("type", "bulk"), safe_text(m.text or "")


def read_placement(el, src):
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
        raise ModelError(src, where(el), f"<{a.tag}>: unknown method {safe_text(method, 20)!r} "
                                          "(expected top, middle, bottom, absolute or after)")
    return method, read_value(a.text or "0", src, where(el), a.tag, lo=-LENGTH_MAX_M, hi=LENGTH_MAX_M)


def part_top(el, parent_top, parent_len, own_len, src):
    method, off = read_placement(el, src)
    if method == "absolute":
        return off
    if method == "bottom":
        return parent_top + parent_len - own_len + off
    if method == "middle":
        return parent_top + 0.5 * (parent_len - own_len) + off
    return parent_top + off


def read_flag(el, tag) -> bool:
    return (el.findtext(tag) or "").strip().lower() == "true"
