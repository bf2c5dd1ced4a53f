"""Recovery devices, the rocket's sections after separation, and the range: read strictly.

A rocket file describes its parachutes and streamers as an array of tables::

    [[recovery]]
    name = "drogue"
    kind = "parachute"            # or "streamer"
    cd = 1.5                      # with diameter_m or area_m2; or cd_area_m2 alone (C_D S)
    diameter_m = 0.61
    deploy = "apogee"             # "apogee", "altitude" (altitude_m AGL, on the way down) or "time" (time_s since ignition)
    delay_s = 1.0                 # after the event (default 0)
    opening_s = 0.5               # filling time: the drag area grows linearly over it (default 0)

the masses of the sections the rocket separates into (for the landing energy of each)::

    [[section]]
    name = "nose and payload"
    mass_kg = 6.2

and the limits of the competition's recovery checks (``[recovery_limits]``, each optional; the
defaults are :data:`RECOVERY_LIMITS`). The range's edge is a circle ``[site] range_radius_m`` or
a polygon ``range_polygon_m = [[east, north], ...]`` about the pad (:class:`Range`).
"""
from __future__ import annotations

import math
from dataclasses import dataclass
from typing import Any

from apogee_ctl.errors import ModelError

__all__ = ["DEVICE_KINDS", "DEPLOY_EVENTS", "RECOVERY_LIMITS", "RecoveryDevice", "Section", "Range",
           "parse_recovery", "parse_sections", "parse_recovery_limits", "parse_range"]

DEVICE_KINDS = ("parachute", "streamer")
DEPLOY_EVENTS = ("apogee", "altitude", "time")
FT = 0.3048

#: The recovery checks' limits (a rocket file's ``[recovery_limits]`` overrides each): the drogue's
#: descent rate band and the main's highest rate and deployment altitude after the Spaceport
#: America Cup's Design, Test and Evaluation Guide (75-150 ft/s under the drogue, at most 30 ft/s
#: under the main, the main out by 1500 ft AGL), the kinetic energy of each section at landing
#: and the drift after NASA Student Launch (75 ft lbf, 2500 ft). Check your competition's current
#: rules: these are the defaults a team overrides.
RECOVERY_LIMITS = {
    "drogue_rate_min_mps": 75 * FT,
    "drogue_rate_max_mps": 150 * FT,
    "main_rate_max_mps": 30 * FT,
    "main_altitude_max_m": 1500 * FT,
    "landing_energy_max_J": 75 * FT * 4.4482216152605,
    "drift_max_m": 2500 * FT,
}

_DEVICE_KEYS = {"name": str, "kind": str, "cd": float, "diameter_m": float, "area_m2": float, "cd_area_m2": float,
                "deploy": str, "delay_s": float, "altitude_m": float, "time_s": float, "opening_s": float}


@dataclass(frozen=True)
class RecoveryDevice:
    """One parachute or streamer (``[[recovery]]``).

    Attributes
    ----------
    name : str
        Its name (unique in the file).
    kind : str
        ``"parachute"`` or ``"streamer"``.
    cd_area_m2 : float
        Drag coefficient times reference area, C_D S [m^2] (from ``cd`` and ``diameter_m`` or
        ``area_m2``, or given).
    deploy : str
        ``"apogee"``, ``"altitude"`` (on the way down through ``altitude_m``) or ``"time"``.
    delay_s : float
        Time from the event to the deployment [s].
    altitude_m : float or None
        Height above the pad that triggers an ``"altitude"`` device [m].
    time_s : float or None
        Time since ignition of a ``"time"`` device [s].
    opening_s : float
        Filling time: the drag area grows linearly from 0 over it [s] (0: at once).
    cd : float or None
        Drag coefficient as the file gives it [-].
    """

    name: str
    kind: str
    cd_area_m2: float
    deploy: str
    delay_s: float = 0.0
    altitude_m: float | None = None
    time_s: float | None = None
    opening_s: float = 0.0
    cd: float | None = None


@dataclass(frozen=True)
class Section:
    """A part of the rocket after separation (``[[section]]``): ``name``, ``mass_kg`` [kg]."""

    name: str
    mass_kg: float


@dataclass(frozen=True)
class Range:
    """The range's edge about the pad: a circle of ``radius_m`` [m], or a polygon of
    ``(east, north)`` vertices [m] (``polygon_m``)."""

    radius_m: float | None = None
    polygon_m: tuple | None = None


def _number(src, key, v, low=0.0, allow_zero=False) -> float:
    if isinstance(v, bool) or not isinstance(v, (int, float)) or not math.isfinite(v):
        raise ModelError(src, key, f"expected a finite number, found {v!r}")
    if not (v > low or (allow_zero and v == low)):
        raise ModelError(src, key, f"expected a {'non-negative' if allow_zero else 'positive'} number, found {v}")
    return float(v)


def _device(src: str, n: int, d: Any) -> RecoveryDevice:
    where = f"recovery[{n}]"
    if not isinstance(d, dict):
        raise ModelError(src, where, "expected a table of keys ([[recovery]])")
    for k in d:
        if k not in _DEVICE_KEYS:
            raise ModelError(src, f"{where}.{k}", f"unknown key (known: {', '.join(sorted(_DEVICE_KEYS))})")
    for k in ("name", "kind", "deploy"):
        if k not in d:
            raise ModelError(src, f"{where}.{k}", "required key missing")
        if not isinstance(d[k], str):
            raise ModelError(src, f"{where}.{k}", f"expected a string, found {d[k]!r}")
    where = f"recovery[{n}] ({' '.join(d['name'].split())[:40]})"   # the name on one line
    if d["kind"] not in DEVICE_KINDS:
        raise ModelError(src, f"{where}.kind", f"expected one of {', '.join(DEVICE_KINDS)}, found {d['kind']!r}")
    if d["deploy"] not in DEPLOY_EVENTS:
        raise ModelError(src, f"{where}.deploy", f"expected one of {', '.join(DEPLOY_EVENTS)}, found {d['deploy']!r}")
    num = {k: _number(src, f"{where}.{k}", d[k], allow_zero=k in ("delay_s", "opening_s", "time_s"))
           for k in _DEVICE_KEYS if _DEVICE_KEYS[k] is float and k in d}
    sizes = [k for k in ("diameter_m", "area_m2") if k in num]
    if "cd_area_m2" in num:
        if sizes or "cd" in num:
            raise ModelError(src, f"{where}.cd_area_m2", "given with cd, diameter_m or area_m2: give cd_area_m2 "
                                                         "alone, or cd with diameter_m or area_m2")
        cda = num["cd_area_m2"]
    else:
        if "cd" not in num or len(sizes) != 1:
            raise ModelError(src, where, "expected cd with one of diameter_m or area_m2, or cd_area_m2 alone")
        area = num["area_m2"] if "area_m2" in num else math.pi * num["diameter_m"] ** 2 / 4
        cda = num["cd"] * area
    if num.get("cd", 1.0) > 10:
        raise ModelError(src, f"{where}.cd", f"expected a drag coefficient up to 10, found {num['cd']}")
    need = {"altitude": "altitude_m", "time": "time_s"}
    for event, key in need.items():
        if d["deploy"] == event and key not in num:
            raise ModelError(src, f"{where}.{key}", f"required with deploy = \"{event}\"")
        if d["deploy"] != event and key in num:
            raise ModelError(src, f"{where}.{key}", f"only with deploy = \"{event}\" (this one deploys at "
                                                    f"\"{d['deploy']}\")")
    return RecoveryDevice(name=d["name"], kind=d["kind"], cd_area_m2=cda, deploy=d["deploy"],
                          delay_s=num.get("delay_s", 0.0), altitude_m=num.get("altitude_m"),
                          time_s=num.get("time_s"), opening_s=num.get("opening_s", 0.0), cd=num.get("cd"))


def parse_recovery(data: Any, src: str) -> tuple[RecoveryDevice, ...]:
    """The ``[[recovery]]`` array of a rocket file.

    Parameters
    ----------
    data : list
        The parsed TOML array of tables.
    src : str
        The file, for the errors.

    Returns
    -------
    tuple of RecoveryDevice

    Raises
    ------
    ModelError
        One line naming the device and the key: an unknown or missing key, a wrong type, a value out
        of range, a size given twice or not at all, a trigger without its altitude or time, a name twice.
    """
    if not isinstance(data, list) or not data:
        raise ModelError(src, "recovery", "expected an array of tables ([[recovery]]), one per device")
    out = tuple(_device(src, n, d) for n, d in enumerate(data))
    names = [d.name for d in out]
    for n, name in enumerate(names):
        if names.index(name) != n:
            raise ModelError(src, f"recovery[{n}].name", f"{name!r} is already the name of recovery[{names.index(name)}]")
    return out


def parse_sections(data: Any, src: str) -> tuple[Section, ...]:
    """The ``[[section]]`` array: the rocket's parts after separation.

    Parameters
    ----------
    data : list
        The parsed TOML array of tables.
    src : str
        The file, for the errors.

    Returns
    -------
    tuple of Section

    Raises
    ------
    ModelError
        An unknown or missing key, a mass that is not positive, a name twice.
    """
    if not isinstance(data, list) or not data:
        raise ModelError(src, "section", "expected an array of tables ([[section]]), one per section")
    out = []
    for n, d in enumerate(data):
        where = f"section[{n}]"
        if not isinstance(d, dict):
            raise ModelError(src, where, "expected a table of keys ([[section]])")
        for k in d:
            if k not in ("name", "mass_kg"):
                raise ModelError(src, f"{where}.{k}", "unknown key (known: mass_kg, name)")
        for k in ("name", "mass_kg"):
            if k not in d:
                raise ModelError(src, f"{where}.{k}", "required key missing")
        if not isinstance(d["name"], str):
            raise ModelError(src, f"{where}.name", f"expected a string, found {d['name']!r}")
        if d["name"] in [s.name for s in out]:
            raise ModelError(src, f"{where}.name", f"{d['name']!r} given twice")
        out.append(Section(d["name"], _number(src, f"{where}.mass_kg", d["mass_kg"])))
    return tuple(out)


def parse_recovery_limits(data: Any, src: str) -> dict:
    """The ``[recovery_limits]`` table: the recovery checks' limits, each defaulting to
    :data:`RECOVERY_LIMITS`.

    Parameters
    ----------
    data : dict
        The parsed TOML table.
    src : str
        The file, for the errors.

    Returns
    -------
    dict
        Every limit of :data:`RECOVERY_LIMITS` [its unit in its name].

    Raises
    ------
    ModelError
        An unknown key, or a limit that is not a positive number; a drogue band whose low end is
        above its high end.
    """
    if not isinstance(data, dict):
        raise ModelError(src, "recovery_limits", "expected a table of keys")
    out = dict(RECOVERY_LIMITS)
    for k, v in data.items():
        if k not in RECOVERY_LIMITS:
            raise ModelError(src, f"recovery_limits.{k}", f"unknown key (known: {', '.join(RECOVERY_LIMITS)})")
        out[k] = _number(src, f"recovery_limits.{k}", v)
    if out["drogue_rate_min_mps"] >= out["drogue_rate_max_mps"]:
        raise ModelError(src, "recovery_limits.drogue_rate_min_mps",
                         f"expected below drogue_rate_max_mps ({out['drogue_rate_max_mps']:g} m/s)")
    return out


def parse_range(radius: Any, polygon: Any, src: str) -> Range | None:
    """The range's edge from ``[site] range_radius_m`` or ``range_polygon_m``.

    Parameters
    ----------
    radius : float or None
        Radius about the pad [m].
    polygon : list or None
        Vertices ``[[east, north], ...]`` about the pad [m], at least three, the pad inside.
    src : str
        The file, for the errors.

    Returns
    -------
    Range or None
        None when neither is given.

    Raises
    ------
    ModelError
        Both given, a radius that is not positive, a polygon of fewer than three finite vertices or
        one that does not hold the pad.
    """
    if radius is None and polygon is None:
        return None
    if radius is not None and polygon is not None:
        raise ModelError(src, "site.range_radius_m", "give range_radius_m or range_polygon_m, not both")
    if radius is not None:
        return Range(radius_m=_number(src, "site.range_radius_m", radius))
    if not isinstance(polygon, (list, tuple)) or len(polygon) < 3:
        raise ModelError(src, "site.range_polygon_m", "expected at least three vertices [[east_m, north_m], ...]")
    pts = []
    for n, v in enumerate(polygon):
        if (not isinstance(v, (list, tuple)) or len(v) != 2
                or not all(isinstance(c, (int, float)) and not isinstance(c, bool) and math.isfinite(c) for c in v)):
            raise ModelError(src, f"site.range_polygon_m[{n}]", f"expected [east_m, north_m], found {list(v) if isinstance(v, tuple) else v!r}")
        pts.append((float(v[0]), float(v[1])))
    from .landing import inside_polygon
    if not inside_polygon((0.0, 0.0), pts):
        raise ModelError(src, "site.range_polygon_m", "the pad (0, 0) lies outside the polygon")
    return Range(polygon_m=tuple(pts))
