"""Solid rocket motor: thrust curve, propellant mass and a hollow-cylinder grain.

Thrust curves are read from RASP ``.eng`` files (:func:`read_eng`), RockSim ``.rse`` XML files
(:func:`read_rse`) and CSV tables of time [s] and thrust [N] (:func:`read_thrust_csv`, the
masses and size given by the rocket file), all checked point by point alike (one-line errors
naming the file and the line); :func:`read_motor_file` picks the reader by the file's suffix.

The propellant burnt is proportional to the impulse delivered (seed report, eq. 49); the grain
burns from its core outwards at fixed outer radius and length. Every function of time since
ignition ``t`` [s] accepts a float, a NumPy array or a CasADi symbol.
"""
from __future__ import annotations

import math
import xml.etree.ElementTree as ET
from dataclasses import dataclass, field
from pathlib import Path

import casadi as ca
import numpy as np

from apogee_ctl.numerics._math import as_real, clip, if_else, integral_clamped, interp_clamped, is_symbolic
from apogee_ctl.errors import ModelError
from .tables import read_text

__all__ = ["BURNOUT_STEP_S", "APCP_DENSITY_KG_M3", "MAX_FOLDER_FILES", "EngFile", "read_eng", "read_eng_motors",
           "motor_key", "folder_motors",
           "read_thrust_csv", "read_rse",
           "read_motor_file", "Grain", "Motor"]

BURNOUT_STEP_S = 1e-3
"""When a curve does not end at zero thrust, a zero point is appended this long after its last
point [s]: RASP files end with the burnout point at 0 N, and a short step changes the file's
impulse by at most ``F_last * 0.5 ms``."""
APCP_DENSITY_KG_M3 = 1750.0
"""Density of ammonium perchlorate composite propellant assumed by :meth:`Grain.default_for`."""
_R2_EPS_M2 = 1e-12
"""Floor on squared radii [m^2] (1 um), so square roots keep finite derivatives."""


def _fmax(x, lo):
    return clip(x, lo, math.inf)


def _sqrt(x):
    return ca.sqrt(x) if is_symbolic(x) else np.sqrt(x)


def _number(token, source, where, name):
    try:
        value = float(token)
    except ValueError:
        raise ModelError(source, where, f"{name}: expected a number, got {token!r}") from None
    if not math.isfinite(value):
        raise ModelError(source, where, f"{name}: expected a finite number, got {token!r}")
    return value


@dataclass(frozen=True)
class EngFile:
    """The contents of one RASP ``.eng`` motor file, in SI units.

    ``time_s`` and ``thrust_N`` are the curve as used: the file's points with ``(0, 0)`` prepended
    when the first point is after ignition, and a zero-thrust point appended
    :data:`BURNOUT_STEP_S` after the last one when the file does not end at 0 N.

    Parameters
    ----------
    name : str
        Motor designation, e.g. ``M2400T``.
    diameter_m, length_m : float
        Motor casing diameter and length [m].
    delays : str
        Available ejection delays as written, e.g. ``6-10-14-18`` or ``P``.
    propellant_mass_kg, total_mass_kg : float
        Propellant mass and loaded motor mass [kg].
    manufacturer : str
        Manufacturer code.
    time_s, thrust_N : tuple of float
        Thrust curve: time since ignition [s] and thrust [N].
    comments : tuple of str
        The file's ``;`` comment lines, without the ``;``.
    path : str
        The file read.
    """

    name: str
    diameter_m: float
    length_m: float
    delays: str
    propellant_mass_kg: float
    total_mass_kg: float
    manufacturer: str
    time_s: tuple
    thrust_N: tuple
    comments: tuple
    path: str


def _read_header(tokens, source, where):
    if len(tokens) < 7:
        raise ModelError(source, where, "header needs 7 fields: NAME DIAMETER_mm LENGTH_mm "
                                        f"DELAYS PROPELLANT_kg TOTAL_kg MANUFACTURER, got {len(tokens)}")
    name, diam, length, delays, prop, total = tokens[:6]
    values = {}
    for key, token in (("diameter", diam), ("length", length), ("propellant mass", prop),
                       ("total mass", total)):
        values[key] = _number(token, source, where, key)
        if values[key] <= 0.0:
            raise ModelError(source, where, f"{key}: expected > 0, got {token}")
    if values["propellant mass"] > values["total mass"]:
        raise ModelError(source, where, f"propellant mass {prop} kg exceeds total mass {total} kg")
    return dict(name=name, diameter_m=values["diameter"] * 1e-3, length_m=values["length"] * 1e-3,
                delays=delays, propellant_mass_kg=values["propellant mass"],
                total_mass_kg=values["total mass"], manufacturer=" ".join(tokens[6:]))


def read_eng(path, designation: str | None = None) -> EngFile:
    """Read a RASP ``.eng`` thrust-curve file: its one motor, or the motor named ``designation``
    among the several of a multi-motor file (OpenRocket's ``RASAero_Motors.eng`` holds 867).

    Parameters
    ----------
    path : str or pathlib.Path
        The file.
    designation : str, optional
        The motor to take from a file of several (matched as :func:`motor_key` does: ``H669N``,
        ``AeroTech_H669N`` and ``H669N-14A`` are one motor); ignored for a one-motor file.

    Returns
    -------
    EngFile

    Raises
    ------
    ModelError
        ``<path>: line N: <what>`` for a missing or short header, a non-numeric or non-positive
        dimension or mass, propellant heavier than the motor, times not strictly increasing or
        negative, negative thrust, fewer than two points; a file of several motors without a
        ``designation``, or without that one.
    """
    skipped = None if designation is None else []
    motors = read_eng_motors(path, first_only=designation is None, skipped=skipped)
    if designation is None or (len(motors) == 1 and not skipped):
        return motors[0]
    want = motor_key(designation)
    hits = [m for m in motors if motor_key(m.name) == want]
    if not hits:
        near = sorted({m.name for m in motors if motor_key(m.name)[:1] == want[:1]})[:8]
        raise ModelError(str(path), "motor", f"no motor {designation!r} among its {len(motors)} readable motors"
                                             + (f" (class {want[:1]}: {', '.join(near)})" if near else "")
                                             + (f"; {len(skipped)} refused, the first: {skipped[0]}" if skipped else ""))
    return hits[0]


def read_eng_motors(path, first_only: bool = False, skipped: list | None = None) -> list[EngFile]:
    """Every motor of a RASP ``.eng`` file, in file order (a motor's ``;`` comment lines are those
    after the previous motor's points).

    Parameters
    ----------
    path : str or pathlib.Path
        The file.
    first_only : bool
        Refuse a second motor (the file must hold one: :func:`read_eng` without a designation).
    skipped : list, optional
        When given, a motor that fails the checks is left out and its one-line error appended here
        (a library file of many motors stays usable); when None, the first failure raises.

    Returns
    -------
    list of EngFile

    Raises
    ------
    ModelError
        The checks of :func:`read_eng`, for every motor (unless ``skipped``); no readable motor.
    """
    source = str(path)
    try:
        lines = read_text(path, "RASP .eng motor file").splitlines()
    except OSError as err:
        raise ModelError(source, "file", f"cannot read: {err.strerror}") from None
    blocks, comments = [], []          # (header tokens, header line, [(line, tokens)], comments)
    for n, line in enumerate(lines, start=1):
        text = line.strip()
        if text.startswith(";"):
            comments.append(text[1:].strip())
            continue
        tokens = text.split(";", 1)[0].split()
        if not tokens:
            continue
        if not blocks or (len(tokens) >= 7 and not _is_number(tokens[0])):
            if blocks and first_only:
                raise ModelError(source, f"line {n}", f"the file holds more than one motor: a second motor "
                                                      f"{tokens[0]!r} follows {blocks[0][0][0]!r}; name the one "
                                                      "to fly with [motor] designation")
            blocks.append((tokens, n, [], comments))
            comments = []
            continue
        blocks[-1][2].append((n, tokens, text))
    if not blocks:
        raise ModelError(source, f"line {len(lines) or 1}", "no header line: expected NAME "
                                                            "DIAMETER_mm LENGTH_mm DELAYS "
                                                            "PROPELLANT_kg TOTAL_kg MANUFACTURER")
    motors = []
    for tokens, n, points, notes in blocks:
        try:
            header = _read_header(tokens, source, f"line {n}")
            times, thrusts = [], []
            for k, ptoks, text in points:
                if len(ptoks) != 2:
                    raise ModelError(source, f"line {k}", f"expected 'time thrust', got {text!r}")
                _add_point(ptoks[0], ptoks[1], times, thrusts, source, f"line {k}")
            motors.append(_eng_file(times, thrusts, notes, source, f"line {n}", header))
        except ModelError as err:
            if skipped is None:
                raise
            skipped.append(str(err))
    if not motors:
        raise ModelError(source, "file", f"no readable motor ({len(skipped or [])} refused)")
    return motors


_MAKERS = ("AEROTECH", "AT", "CESARONI", "CTI", "LOKI", "AMW", "ANIMALMOTORWORKS", "ESTES", "ES", "QUEST", "QU",
           "APOGEE", "AP", "PML", "KLIMA", "HYPERTEK", "RATT", "CONTRAIL", "KOSDON", "GORILLA", "PRO38", "PRO54",
           "PRO75", "PRO98", "ELLISMOUNTAIN", "RCS", "WCOOR")


def motor_key(designation: str) -> str:
    """A motor designation reduced to what manufacturers' spellings share: upper case, no spaces,
    no manufacturer prefix (``AeroTech_H669N``, ``Cesaroni-L1395``), no leading total impulse
    (Cesaroni's ``4895L1395``), no delay or variant suffix (``-14A``, ``-P``, ``-BS``).

    Parameters
    ----------
    designation : str
        As written in a design, a motor file's header or its file name.

    Returns
    -------
    str
        E.g. ``H669N`` for ``AeroTech_H669N-14A``, ``L1395`` for ``4895L1395-P``.
    """
    words = designation.strip().upper().split()
    if len(words) > 1 and words[0].replace("-", "") in _MAKERS:      # 'AeroTech H669N'
        words = words[1:]
    n = "".join(words)
    for sep in ("_", "/"):
        if sep in n:
            head, tail = n.split(sep, 1)
            if head.replace("-", "") in _MAKERS or head.isalpha():
                n = tail
    for mk in sorted(_MAKERS, key=len, reverse=True):
        if n.startswith(mk + "-") and len(n) > len(mk) + 1:
            n = n[len(mk) + 1:]
            break
    parts = [p for p in n.split("-") if p]
    if not parts:
        return n
    head = parts[0]
    if head.isdigit() and len(parts) > 1:          # Cesaroni's '2245-K1075-SK-P'
        head = parts[1]
    j = 0
    while j < len(head) and head[j].isdigit():      # Cesaroni's '4895L1395': the impulse first
        j += 1
    if 0 < j < len(head) and head[j].isalpha():
        head = head[j:]
    return head


def _add_point(t_token, f_token, times, thrusts, source, where):
    """Check one thrust-curve point and append it: times strictly increasing from >= 0, thrust >= 0."""
    t = _number(t_token, source, where, "time")
    f = _number(f_token, source, where, "thrust")
    if t < 0.0 or (times and t <= times[-1]):
        previous = f" after {times[-1]:g} s" if times else ""
        raise ModelError(source, where, f"time {t:g} s: expected strictly increasing times "
                                        f">= 0{previous}")
    if f < 0.0:
        raise ModelError(source, where, f"thrust {f:g} N: expected >= 0")
    times.append(t)
    thrusts.append(f)


def _eng_file(times, thrusts, comments, source, where, header) -> "EngFile":
    """The :class:`EngFile` of checked points: at least two, (0, 0) prepended when the curve
    starts after ignition, a zero point appended when it does not end at 0 N."""
    if len(times) < 2:
        raise ModelError(source, where, f"motor {header['name']!r} has {len(times)} thrust points, expected >= 2")
    if sum(0.5 * (a + b) * (tb - ta) for a, b, ta, tb in zip(thrusts, thrusts[1:], times, times[1:])) <= 0.0:
        raise ModelError(source, where, f"motor {header['name']!r}: the thrust curve has no impulse")
    times, thrusts = list(times), list(thrusts)
    if times[0] > 0.0:
        times.insert(0, 0.0)
        thrusts.insert(0, 0.0)
    if thrusts[-1] != 0.0:
        times.append(times[-1] + BURNOUT_STEP_S)
        thrusts.append(0.0)
    return EngFile(time_s=tuple(times), thrust_N=tuple(thrusts), comments=tuple(comments),
                   path=source, **header)


def _masses(source, where, name, diameter_m, length_m, propellant_kg, total_kg):
    for key, v in (("diameter", diameter_m), ("length", length_m), ("propellant mass", propellant_kg),
                   ("total mass", total_kg)):
        if not (math.isfinite(v) and v > 0.0):
            raise ModelError(source, where, f"{key}: expected > 0, got {v:g}")
    if propellant_kg > total_kg:
        raise ModelError(source, where, f"propellant mass {propellant_kg:g} kg exceeds total mass {total_kg:g} kg")
    return dict(name=name, diameter_m=diameter_m, length_m=length_m, propellant_mass_kg=propellant_kg,
                total_mass_kg=total_kg)


def read_thrust_csv(path, propellant_mass_kg: float, casing_mass_kg: float, diameter_m: float,
                    length_m: float, name: str | None = None) -> "EngFile":
    """Read a thrust curve given as CSV rows ``time_s, thrust_N`` (RocketPy's and OpenRocket's
    export; a header line and ``#`` comments allowed); the masses and size come from the rocket
    file, as the CSV holds none.

    Parameters
    ----------
    path : str or pathlib.Path
        The CSV file.
    propellant_mass_kg : float
        Propellant mass [kg].
    casing_mass_kg : float
        Motor mass without propellant [kg].
    diameter_m : float
        Motor diameter [m].
    length_m : float
        Motor length [m].
    name : str, optional
        Motor designation; the file's stem when None.

    Returns
    -------
    EngFile
        The thrust curve [s, N] with the given masses and size.

    Raises
    ------
    ModelError
        ``<path>: line N: <what>``: a row that is not two numbers, times not strictly increasing
        or negative, negative thrust, fewer than two points, no impulse; or a non-positive mass or size.
    """
    source = str(path)
    try:
        lines = read_text(path, "motor thrust-curve CSV").splitlines()
    except OSError as err:
        raise ModelError(source, "file", f"cannot read: {err.strerror}") from None
    times, thrusts, comments, seen_row = [], [], [], False
    for n, line in enumerate(lines, start=1):
        text = line.strip()
        if not text or text.startswith("#") or text.startswith(";"):
            if text:
                comments.append(text[1:].strip())
            continue
        cells = [c.strip() for c in text.replace(";", ",").split(",")] if "," in text or ";" in text else text.split()
        first_row, seen_row = not seen_row, True
        if first_row and len(cells) == 2 and not (_is_number(cells[0]) and _is_number(cells[1])):
            continue   # the header line
        if len(cells) != 2:
            raise ModelError(source, f"line {n}", f"expected 'time_s, thrust_N', got {text!r}")
        _add_point(cells[0], cells[1], times, thrusts, source, f"line {n}")
    header = _masses(source, "motor", name or Path(path).stem, diameter_m, length_m, propellant_mass_kg,
                     propellant_mass_kg + casing_mass_kg)
    return _eng_file(times, thrusts, comments, source, f"line {len(lines) or 1}",
                     dict(header, delays="P", manufacturer=""))


def read_rse(path) -> "EngFile":
    """Read a RockSim ``.rse`` motor file (XML; one ``<engine>``): ``code``, ``mfg``, ``dia`` and
    ``len`` [mm], ``initWt`` and ``propWt`` [g], and the ``<eng-data t=.. f=..>`` points [s, N].
    Format: RockSim's XML engine format as documented on the OpenRocket wiki (RSE File).

    Parameters
    ----------
    path : str or pathlib.Path
        The ``.rse`` file.

    Returns
    -------
    EngFile
        The thrust curve [s, N], masses [kg] and size [m] of the one engine.

    Raises
    ------
    ModelError
        ``<path>: line N: <what>``: not XML, no or several engines, a missing or non-numeric
        attribute, the point checks of :func:`read_eng`.
    """
    source = str(path)
    try:
        text = read_text(path, "RockSim .rse motor file")
    except OSError as err:
        raise ModelError(source, "file", f"cannot read: {err.strerror}") from None
    try:
        parser = ET.XMLParser()
        root = ET.fromstring(text, parser=parser)
    except ET.ParseError as err:
        line = err.position[0] if hasattr(err, "position") else "?"
        raise ModelError(source, f"line {line}", f"not a RockSim XML motor file: {err}") from None
    lines = _element_lines(text)
    engines = root.findall(".//engine")
    if len(engines) != 1:
        raise ModelError(source, "engine", f"expected one <engine> element, found {len(engines)}"
                                           + ("; keep one motor per file" if engines else ""))
    eng = engines[0]
    where = f"line {lines.get('engine', 1)}"

    def attr(el, key, where):
        if key not in el.attrib:
            raise ModelError(source, where, f"<{el.tag}> has no {key}= attribute")
        return _number(el.attrib[key], source, where, key)

    name = eng.attrib.get("code", "").strip()
    if not name:
        raise ModelError(source, where, "<engine> has no code= (motor designation)")
    header = _masses(source, where, name, attr(eng, "dia", where) * 1e-3, attr(eng, "len", where) * 1e-3,
                     attr(eng, "propWt", where) * 1e-3, attr(eng, "initWt", where) * 1e-3)
    header.update(delays=eng.attrib.get("delays", "P").replace(",", "-"), manufacturer=eng.attrib.get("mfg", ""))
    times, thrusts = [], []
    points = eng.findall("./data/eng-data")
    point_lines = lines.get("eng-data-lines", [])
    for k, el in enumerate(points):
        w = f"line {point_lines[k]}" if k < len(point_lines) else f"eng-data {k + 1}"
        for key in ("t", "f"):
            if key not in el.attrib:
                raise ModelError(source, w, f"<eng-data> has no {key}= attribute")
        _add_point(el.attrib["t"], el.attrib["f"], times, thrusts, source, w)
    comments = tuple(c.text.strip() for c in eng.findall("comments") if c.text and c.text.strip())
    return _eng_file(times, thrusts, comments, source, where, header)


def _element_lines(text):
    """Line numbers of the ``<engine`` tag and of each ``<eng-data`` tag in ``text``."""
    out = {"eng-data-lines": []}
    for n, line in enumerate(text.splitlines(), start=1):
        for _ in range(line.count("<eng-data")):
            out["eng-data-lines"].append(n)
        if "<engine " in line or "<engine>" in line:
            out.setdefault("engine", n)
    return out


def read_motor_file(path, spec=None) -> "EngFile":
    """The thrust curve of ``path`` by its suffix: ``.eng`` (RASP), ``.rse`` (RockSim XML) or
    ``.csv`` (time, thrust; masses and size from ``spec``, a :class:`~apogee_ctl.model.config.MotorSpec`);
    of a RASP file of several motors, or of a folder of motor files, the one ``spec.designation`` names.

    Parameters
    ----------
    path : str or pathlib.Path
        Motor file (``.eng``, ``.rse`` or ``.csv``).
    spec : MotorSpec, optional
        The rocket file's motor entry; its masses and size are required for a ``.csv`` curve.

    Returns
    -------
    EngFile
        The thrust curve, masses and size.
    """
    if Path(path).is_dir():         # a folder of the user's: the motor named by [motor] designation
        designation = getattr(spec, "designation", None)
        if not designation:
            raise ModelError(str(path), "motor.designation", "the motor file is a folder: name the motor to fly")
        hits = [e for _, e in folder_motors(path) if motor_key(e.name) == motor_key(designation)]
        if not hits:
            raise ModelError(str(path), "motor.designation", f"no motor {designation!r} in the folder")
        return hits[0]
    suffix = Path(path).suffix.lower()
    if suffix == ".rse":
        return read_rse(path)
    if suffix == ".csv":
        need = ("propellant_mass_kg", "casing_mass_kg", "diameter_m", "length_m")
        missing = [k for k in need if spec is None or getattr(spec, k, None) is None]
        if missing:
            raise ModelError(str(path), "motor", f"a CSV thrust curve needs motor.{', motor.'.join(missing)} "
                                                 "in the rocket file")
        return read_thrust_csv(path, spec.propellant_mass_kg, spec.casing_mass_kg, spec.diameter_m,
                               spec.length_m, getattr(spec, "designation", None))
    if suffix != ".eng":
        raise ModelError(str(path), "file", f"unknown motor file type {suffix!r} (expected .eng, .rse or .csv)")
    return read_eng(path, getattr(spec, "designation", None))


MAX_FOLDER_FILES = 5000
"""Motor files read from one folder at most [-] (a folder of more is refused)."""


def folder_motors(folder, notes: list | None = None) -> list[tuple[Path, EngFile]]:
    """Every motor of the ``.eng`` and ``.rse`` files of ``folder``, with its file, in name order.

    Parameters
    ----------
    folder : str or pathlib.Path
        A folder of motor files.
    notes : list, optional
        When given, a file or a motor of a file of many that fails the checks is left out and its
        one-line error appended here; when None, the first failure raises.

    Returns
    -------
    list of (Path, EngFile)

    Raises
    ------
    ModelError
        More than :data:`MAX_FOLDER_FILES` files; a file's error when ``notes`` is None.
    """
    folder = Path(folder)
    files = sorted(p for p in folder.iterdir() if p.is_file() and p.suffix.lower() in (".eng", ".rse"))
    if len(files) > MAX_FOLDER_FILES:
        raise ModelError(str(folder), "motor folder", f"{len(files)} motor files, more than the {MAX_FOLDER_FILES} read")
    out = []
    for p in files:
        try:
            if p.suffix.lower() == ".rse":
                out.append((p, read_rse(p)))
                continue
            skipped = [] if notes is not None else None
            out += [(p, e) for e in read_eng_motors(p, skipped=skipped)]
            if notes is not None:
                notes += [f"skipped: {x}" for x in skipped]
        except ModelError as err:
            if notes is None:
                raise
            notes.append(f"skipped: {err}")
    return out


def _is_number(token):
    try:
        float(token)
    except ValueError:
        return False
    return True


@dataclass(frozen=True)
class Grain:
    """Propellant grain as one hollow cylinder, burning from the core outwards.

    Parameters
    ----------
    outer_radius_m : float
        Outer radius [m], fixed during the burn.
    inner_radius_m : float
        Core radius before ignition [m], in [0, outer_radius_m).
    length_m : float
        Total propellant length [m], fixed during the burn.
    density_kg_m3 : float
        Propellant density [kg/m^3].
    center_from_nozzle_m : float
        Distance from the nozzle exit to the grain's centre [m].
    """

    outer_radius_m: float
    inner_radius_m: float
    length_m: float
    density_kg_m3: float
    center_from_nozzle_m: float

    def __post_init__(self):
        for name in ("outer_radius_m", "length_m", "density_kg_m3"):
            value = getattr(self, name)
            if not (math.isfinite(value) and value > 0.0):
                raise ModelError("grain", name, f"expected > 0, got {value}")
        if not 0.0 <= self.inner_radius_m < self.outer_radius_m:
            raise ModelError("grain", "inner_radius_m", f"expected 0 <= inner radius < outer "
                                                        f"radius {self.outer_radius_m}, got "
                                                        f"{self.inner_radius_m}")
        if not math.isfinite(self.center_from_nozzle_m):
            raise ModelError("grain", "center_from_nozzle_m", "expected a finite number")

    @property
    def mass_kg(self) -> float:
        """Propellant mass before ignition [kg]."""
        return self.density_kg_m3 * math.pi * (self.outer_radius_m ** 2 - self.inner_radius_m ** 2) \
            * self.length_m

    @classmethod
    def default_for(cls, eng: EngFile) -> Grain:
        """A grain for a motor file that gives no grain geometry (an assumption, not data).

        Outer radius 0.45 x motor diameter (the rest is casing and liner), length 0.85 x motor
        length (the rest is closure and nozzle), centre at half the motor length from the nozzle,
        and the core radius that makes the grain weigh the file's propellant mass at the APCP
        density :data:`APCP_DENSITY_KG_M3`. When even a solid cylinder that size is too light, the
        core radius is 0 and the density is raised to match the mass.

        Parameters
        ----------
        eng : EngFile
            The motor file (propellant mass, diameter and length).

        Returns
        -------
        Grain
            The assumed grain.
        """
        Ro, L = 0.45 * eng.diameter_m, 0.85 * eng.length_m
        m, rho = eng.propellant_mass_kg, APCP_DENSITY_KG_M3
        Ri2 = Ro ** 2 - m / (rho * math.pi * L)
        if Ri2 < 0.0:
            Ri2, rho = 0.0, m / (math.pi * Ro ** 2 * L)
        return cls(Ro, math.sqrt(Ri2), L, rho, 0.5 * eng.length_m)


@dataclass(frozen=True)
class Motor:
    """A motor ready for flight models: thrust, impulse, propellant mass and inertia vs time.

    Build with :meth:`from_eng`.

    Parameters
    ----------
    eng : EngFile
        The thrust curve and masses.
    grain : Grain
        Propellant geometry; its mass must match the file's propellant mass within 1 %.
    thrust_scale : float
        Factor on the whole thrust curve [-] (e.g. identified from a flight); the propellant mass
        is unchanged, so the impulse per kilogram scales with it.
    """

    eng: EngFile
    grain: Grain
    thrust_scale: float = 1.0
    _F: tuple = field(init=False, repr=False, compare=False)
    _I: tuple = field(init=False, repr=False, compare=False)

    def __post_init__(self):
        if not (math.isfinite(self.thrust_scale) and self.thrust_scale > 0.0):
            raise ModelError(self.eng.path, "thrust_scale", f"expected > 0, got {self.thrust_scale}")
        m_grain, m_file = self.grain.mass_kg, self.eng.propellant_mass_kg
        if abs(m_grain / m_file - 1.0) > 0.01:
            raise ModelError("grain", "density_kg_m3", f"grain mass {m_grain:.4g} kg differs from "
                                                       f"the motor file's propellant mass "
                                                       f"{m_file:.4g} kg by more than 1 %")
        t = np.asarray(self.eng.time_s)
        F = self.thrust_scale * np.asarray(self.eng.thrust_N)
        cumulative = np.concatenate([[0.0], np.cumsum(0.5 * (F[1:] + F[:-1]) * np.diff(t))])
        object.__setattr__(self, "_F", tuple(float(f) for f in F))
        object.__setattr__(self, "_I", tuple(float(i) for i in cumulative))

    @classmethod
    def from_eng(cls, eng: EngFile, grain: Grain | None = None, thrust_scale: float = 1.0) -> Motor:
        """The motor of ``eng``, with :meth:`Grain.default_for` when ``grain`` is None.

        Parameters
        ----------
        eng : EngFile
            The thrust curve and masses.
        grain : Grain, optional
            Grain geometry; :meth:`Grain.default_for` when None.
        thrust_scale : float
            Factor on the file's thrust [-] (1 as filed).

        Returns
        -------
        Motor
            The motor.
        """
        return cls(eng, Grain.default_for(eng) if grain is None else grain, thrust_scale)

    @property
    def name(self) -> str:
        """Motor designation."""
        return self.eng.name

    @property
    def total_impulse_Ns(self) -> float:
        """Total impulse [N s]: the exact integral of the piecewise-linear thrust curve."""
        return self._I[-1]

    @property
    def burn_time_s(self) -> float:
        """Time of the curve's last point [s]."""
        return self.eng.time_s[-1]

    @property
    def impulse_centroid_s(self) -> float:
        """Impulse-weighted mean time of the burn, ``int t F dt / int F dt`` [s] (exact for the
        linear segments): where a tilt of the curve about it leaves the impulse unchanged."""
        t, F = np.asarray(self.eng.time_s, float), np.asarray(self._F, float)
        h = np.diff(t)
        moment = float(np.sum(h * (F[:-1] * (2 * t[:-1] + t[1:]) + F[1:] * (t[:-1] + 2 * t[1:])) / 6.0))
        return moment / self.total_impulse_Ns

    @property
    def propellant_mass_kg(self) -> float:
        """Propellant mass before ignition [kg]."""
        return self.eng.propellant_mass_kg

    @property
    def casing_mass_kg(self) -> float:
        """Mass of the motor without propellant [kg]."""
        return self.eng.total_mass_kg - self.eng.propellant_mass_kg

    def thrust(self, t):
        """Thrust [N] at ``t`` [s] since ignition; zero before ignition and after burnout.

        Parameters
        ----------
        t : float or casadi.SX/MX
            Time since ignition [s].

        Returns
        -------
        float or casadi.SX/MX
            Thrust [N].
        """
        t = as_real(t)
        return if_else(t < 0.0, 0.0, interp_clamped(t, self.eng.time_s, self._F))

    def impulse_burnt(self, t):
        """Impulse delivered from ignition to ``t`` [s], [N s]; exact for the linear segments.

        Parameters
        ----------
        t : float or casadi.SX/MX
            Time since ignition [s].

        Returns
        -------
        float or casadi.SX/MX
            Impulse delivered [N s].
        """
        return integral_clamped(as_real(t), self.eng.time_s, self._F, self._I)

    def propellant_mass(self, t):
        """Propellant left at ``t`` [s], [kg]: ``m_p (1 - I(t)/I_total)`` (seed eq. 49).

        Parameters
        ----------
        t : float or casadi.SX/MX
            Time since ignition [s].

        Returns
        -------
        float or casadi.SX/MX
            Propellant left [kg].
        """
        return self.propellant_mass_kg * (1.0 - self.impulse_burnt(t) / self.total_impulse_Ns)

    def mass(self, t):
        """Motor mass, casing plus propellant left, at ``t`` [s], [kg].

        Parameters
        ----------
        t : float or casadi.SX/MX
            Time since ignition [s].

        Returns
        -------
        float or casadi.SX/MX
            Motor mass [kg].
        """
        return self.casing_mass_kg + self.propellant_mass(t)

    def mass_flow(self, t):
        """Propellant mass burnt per second at ``t`` [s], [kg/s], positive while burning.

        Parameters
        ----------
        t : float or casadi.SX/MX
            Time since ignition [s].

        Returns
        -------
        float or casadi.SX/MX
            Propellant mass flow [kg/s].
        """
        return self.propellant_mass_kg * self.thrust(t) / self.total_impulse_Ns

    def _inner_radius_sq(self, t):
        g = self.grain
        Ri2 = g.outer_radius_m ** 2 - self.propellant_mass(t) / (g.density_kg_m3 * math.pi * g.length_m)
        return _fmax(Ri2, _R2_EPS_M2)

    def grain_inner_radius(self, t):
        """Core radius of the burning grain at ``t`` [s], [m]; the outer radius at burnout.

        Parameters
        ----------
        t : float or casadi.SX/MX
            Time since ignition [s].

        Returns
        -------
        float or casadi.SX/MX
            Core radius [m].
        """
        return _sqrt(self._inner_radius_sq(t))

    def propellant_inertia(self, t):
        """Moments of inertia of the propellant left at ``t`` [s] about the grain's centre.

        Parameters
        ----------
        t : float or casadi.SX/MX
            Time since ignition [s].

        Returns
        -------
        I_axial, I_transverse : float or casadi.SX
            About the motor axis and about a transverse axis through the grain's centre
            [kg m^2]: ``m (Ro^2 + Ri^2) / 2`` and ``m (3 (Ro^2 + Ri^2) + L^2) / 12``.
        """
        g, m = self.grain, self.propellant_mass(t)
        r2 = g.outer_radius_m ** 2 + self._inner_radius_sq(t)
        return 0.5 * m * r2, m * (3.0 * r2 + g.length_m ** 2) / 12.0
