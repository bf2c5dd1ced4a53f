"""Rocket description files: a TOML schema, read strictly into frozen dataclasses.

Every key is known: an unknown key, a missing required key, a wrong type or a value outside
its range raises :class:`~apogee_ctl.errors.ModelError` naming the file and the key path.
The schema is documented for users in ``models/README.md``; positions are measured from the
nose tip, positive towards the tail [m].
"""
from __future__ import annotations

import csv
import math
import warnings
from dataclasses import MISSING, dataclass, field, fields, replace
from datetime import datetime
from pathlib import Path
from typing import Any

import numpy as np

from .dispersion import parse_dispersion
from .recovery import RECOVERY_LIMITS, Range, parse_range, parse_recovery, parse_recovery_limits, parse_sections
from apogee_ctl.errors import ModelError, ModelWarning
from .shipped import resolve_rocket, shipped_rockets
from .tables import Table, read_toml
from .tables import open_text

__all__ = ["NOSE_SHAPES", "DRAG_BUILDUPS", "FIN_PROFILES", "BRAKE_DRAG_MODES", "Body", "Nose", "Boattail",
           "Transition", "Fins", "Mass", "GrainSpec", "MotorSpec", "LaunchLug", "AirBrakes", "Ailerons", "Aero",
           "Site", "Wind", "Effects", "Control", "TARGET_SCALES", "RocketConfig", "load_rocket", "rocket_from_dict", "check_brake_table",
           "brake_table_decreases", "config_warnings", "validate", "EXTRA_SECTIONS"]

NOSE_SHAPES = ("ogive", "tangent_ogive", "von_karman", "cone")
DRAG_BUILDUPS = ("component", "seed")
FIN_PROFILES = ("square", "rounded", "airfoil")
BRAKE_DRAG_MODES = ("increment", "total")
"""How ``[aero] brake_drag_table`` is read (see :class:`Aero`)."""
TARGET_SCALES = ("geometric", "standard_altimeter")
"""Scales a target apogee is stated on (``[control] target_scale``, see :class:`Control`)."""


@dataclass(frozen=True)
class Body:
    """Body tube. ``length_m``: nose tip to aft end [m]; ``diameter_m``: reference diameter [m]."""

    length_m: float
    diameter_m: float


@dataclass(frozen=True)
class Nose:
    """Nose cone: ``shape`` one of ogive, tangent_ogive, von_karman, cone; ``length_m`` [m]."""

    shape: str
    length_m: float


@dataclass(frozen=True)
class Boattail:
    """Conical boat-tail ending at the aft end: ``length_m`` [m], ``aft_diameter_m`` [m]."""

    length_m: float
    aft_diameter_m: float


@dataclass(frozen=True)
class Transition:
    """A conical narrowing of the body to a smaller aft tube, which then runs to the aft end (or to
    the boat-tail): starts ``position_m`` from the nose tip, ``length_m`` long, ends at
    ``aft_diameter_m`` [m]."""

    position_m: float
    length_m: float
    aft_diameter_m: float


@dataclass(frozen=True)
class Fins:
    """Trapezoidal fin set.

    ``position_m`` is the root leading edge from the nose tip [m]; ``sweep_deg`` the leading-edge
    sweep [deg]; ``cant_deg`` a fin cant (roll forcing) [deg].
    """

    count: int
    root_chord_m: float
    tip_chord_m: float
    span_m: float
    sweep_deg: float
    thickness_m: float
    position_m: float
    cant_deg: float = 0.0


@dataclass(frozen=True)
class Mass:
    """Mass properties of the rocket without propellant.

    ``includes_motor_casing``: whether ``mass_kg``, ``cm_m`` and the inertias already include the
    empty motor casing (the seed's Figure 14 convention) or exclude the whole motor.
    Inertias are about the centre of mass [kg m^2]; ``cm_m`` from the nose tip [m].
    """

    mass_kg: float
    ixx_kg_m2: float
    iyy_kg_m2: float
    cm_m: float
    includes_motor_casing: bool = False


@dataclass(frozen=True)
class GrainSpec:
    """Propellant grain as one hollow cylinder (several grains: total length, sum of masses)."""

    outer_radius_m: float
    inner_radius_m: float
    length_m: float
    density_kg_m3: float
    center_from_nozzle_m: float


@dataclass(frozen=True)
class MotorSpec:
    """Motor: thrust-curve ``file`` (relative to the TOML): RASP ``.eng``, RockSim ``.rse`` or a
    CSV of ``time_s, thrust_N``; nozzle exit ``nozzle_position_m`` from the tip.

    A CSV curve holds no masses: ``propellant_mass_kg``, ``casing_mass_kg``, ``diameter_m`` and
    ``length_m`` (the casing's) are then required (``designation`` names it, default the file
    name); with ``.eng``/``.rse`` the file gives them and ``propellant_mass_kg``, ``diameter_m``,
    ``length_m`` must be left out.

    ``casing_mass_kg`` defaults to the file's total minus propellant mass; the casing's centre of
    mass ``casing_cm_from_nozzle_m`` defaults to half the motor length; its inertias default to a
    thin-walled tube of the motor's diameter and length. ``propellant_from_grain``: take the
    propellant mass from the ``[motor.grain]`` geometry instead of the file (RocketPy's
    convention; the casing mass is unchanged).
    """

    file: str
    nozzle_position_m: float
    casing_mass_kg: float | None = None
    casing_cm_from_nozzle_m: float | None = None
    casing_ixx_kg_m2: float | None = None
    casing_iyy_kg_m2: float | None = None
    grain: GrainSpec | None = None
    propellant_from_grain: bool = False
    propellant_mass_kg: float | None = None
    diameter_m: float | None = None
    length_m: float | None = None
    designation: str | None = None


@dataclass(frozen=True)
class LaunchLug:
    """Launch lug or rail button, a pin protruding from the body (seed section 3.4)."""

    height_m: float
    diameter_m: float
    count: int = 1


@dataclass(frozen=True)
class AirBrakes:
    """Air-brake plates (seed section 3.5.1).

    ``position_m``: plate centre from the nose tip [m]; ``width_m``, ``height_m`` of one plate [m];
    ``cd0``: drag coefficient of one plate normal to the flow, referred to its area;
    ``max_angle_deg``; ``rate_deg_s``: servo rate limit; ``azimuth_deg`` of the first plate.
    """

    count: int
    width_m: float
    height_m: float
    position_m: float
    cd0: float
    max_angle_deg: float
    rate_deg_s: float
    azimuth_deg: float = 0.0


@dataclass(frozen=True)
class Ailerons:
    """Ailerons on every fin (seed section 3.5.2): chord ratio c_f/c, span, limit, effectiveness."""

    chord_ratio: float
    span_m: float
    max_deflection_deg: float
    effectiveness_factor: float = 1.0


@dataclass(frozen=True)
class Aero:
    """Optional aerodynamic overrides. ``drag_table_power_off``/``_on``: Mach -> Cd, replacing the
    build-up; ``brake_drag_table``: (deployment level 0-1, Mach) -> Cd referred to the body
    cross-section, replacing the plate law; ``brake_drag_mode``: how that table is read,
    ``"increment"`` (the drag the brakes add to the body's, 0 when closed) or ``"total"`` (the
    whole rocket's drag while the brakes are out, RocketPy's ``override_rocket_drag``; closed,
    the body's own drag); ``brake_drag_decrease_reason``: why the table's Cd falls with opening
    at some Mach (e.g. a measured stall of the plates): without it such a table is refused, with
    it read with a warning; ``body_lift_k``: Galejs' K (eq. 9).

    ``drag_buildup``: the zero-angle drag without a table: ``"component"`` (each part with its
    own Mach law, :func:`apogee_ctl.model.aero.drag_components`) or ``"seed"`` (the seed's eqs. 25-31,
    the whole divided by the Prandtl-Glauert factor, eq. 38: reproduces its Table 1).
    ``surface_roughness_m``: roughness height of the finish [m] (component build-up);
    ``fin_profile``: fin cross-section ``square``, ``rounded`` or ``airfoil`` (component build-up)."""

    drag_table_power_off: Table | None = None
    drag_table_power_on: Table | None = None
    brake_drag_table: Table | None = None
    brake_drag_mode: str = "increment"
    brake_drag_decrease_reason: str = ""
    body_lift_k: float = 1.1
    drag_buildup: str = "component"
    surface_roughness_m: float = 20e-6
    fin_profile: str = "rounded"


@dataclass(frozen=True)
class Site:
    """Launch site and rail. ``rail_angle_deg``: elevation of the rail above the horizon (0, 90];
    ``heading_deg``: azimuth of the launch direction, clockwise from north. Temperature and
    pressure measured at the pad; omitted = standard atmosphere at that elevation.
    ``weather``: a weather profile replacing both (relative to the TOML): an ERA5 pressure-level
    ``.nc`` file, read at ``latitude_deg``, ``longitude_deg`` [deg] and ``launch_time`` (ISO 8601,
    UTC, e.g. ``"2020-02-23T16:00"``), or a CSV table (see :mod:`apogee_ctl.model.weather`); its wind
    becomes the ``[wind]`` profile unless one is given there. ``latitude_deg`` also sets the
    gravity (WGS-84 normal gravity with height; inverse-square from g0 without it).
    ``range_radius_m`` [m] or ``range_polygon_m`` (``[[east_m, north_m], ...]`` about the pad): the
    range's edge the landing points are measured against (:class:`~apogee_ctl.model.recovery.Range`)."""

    elevation_m: float
    rail_length_m: float
    rail_angle_deg: float
    heading_deg: float = 0.0
    temperature_C: float | None = None
    pressure_Pa: float | None = None
    weather: str | None = None
    latitude_deg: float | None = None
    longitude_deg: float | None = None
    launch_time: str | None = None
    range_radius_m: float | None = None
    range_polygon_m: tuple | None = None


@dataclass(frozen=True)
class Wind:
    """Wind the air moves with: constant east/north components [m/s], plus an optional table of
    altitude AGL [m] -> u (east), v (north) [m/s] that replaces the constant when given."""

    u_mps: float = 0.0
    v_mps: float = 0.0
    profile: Table | None = None


@dataclass(frozen=True)
class Effects:
    """Identified departures from the nominal model (written by ``apogee-ctl identify
    --write-model``), each the nominal value when omitted; they set the defaults of the model
    parameters of the same name (:data:`apogee_ctl.model.dynamics.PARAMS`). ``drag_scale``,
    ``thrust_scale``, ``brake_cd0_scale``: multipliers [-]; ``drag_mach_k``: C_A (1 + k M^2);
    ``brake_angle_k``: brake C_D0 (1 + k (theta/theta_max - 1/2)); ``thrust_misalign_deg`` and
    ``thrust_misalign_azimuth_deg``: tilt of the thrust line from the body axis and its body
    azimuth [deg]; ``thrust_tilt``: thrust T (1 + k (t/t_burn - 1/2)) during the burn [-];
    ``burn_time_scale``: the burn stretched in time at the same impulse [-]; ``thrust_warp``: the
    burn's clock warped at the same impulse and burn time, burn fraction u -> u + a u (1 - u) [-]."""

    drag_scale: float = 1.0
    drag_mach_k: float = 0.0
    thrust_scale: float = 1.0
    thrust_tilt: float = 0.0
    thrust_warp: float = 0.0
    burn_time_scale: float = 1.0
    brake_cd0_scale: float = 1.0
    brake_angle_k: float = 0.0
    thrust_misalign_deg: float = 0.0
    thrust_misalign_azimuth_deg: float = 0.0
    brake_exponent_delta: float = 0.0  #: brake plate law sin^(3 + d) theta
    brake_mach_k: float = 0.0          #: brake plate C_D0 (1 + k M^2)
    drag_correction: Table | None = None  #: factor on C_A against Mach: rows [mach, factor]
    thrust_correction: Table | None = None  #: factor on thrust against the motor's clock: rows [time_s, factor]
    brake_correction: Table | None = None  #: factor on the brake plate drag against angle: rows [angle_deg, factor]


@dataclass(frozen=True)
class Identify:
    """The model's accuracy that identification allows (``[identify]``): the RMS discrepancy per
    channel an effect must explain beyond before it is named; each the default of
    :mod:`apogee_ctl.identify.localise` when omitted."""

    floor_altitude_m: float | None = None
    floor_accel_mps2: float | None = None
    floor_vz_mps: float | None = None
    floor_pressure_Pa: float | None = None
    floor_gyro_radps: float | None = None


@dataclass(frozen=True)
class Control:
    """What the flight computer flies to. ``target_scale``: ``"geometric"`` (the target is the
    geometric height above the pad) or ``"standard_altimeter"`` (the reading of a
    standard-atmosphere altimeter zeroed on the pad, what competitions score: on a warm high site
    it reads about 0.9 times the geometric height)."""

    target_scale: str = "geometric"


@dataclass(frozen=True)
class RocketConfig:
    """A whole rocket description, as read from one TOML file."""

    name: str
    body: Body
    nose: Nose
    fins: Fins
    mass: Mass
    motor: MotorSpec
    site: Site
    wind: Wind = field(default_factory=Wind)
    boattail: Boattail | None = None
    transition: Transition | None = None
    launch_lug: LaunchLug | None = None
    air_brakes: AirBrakes | None = None
    ailerons: Ailerons | None = None
    aero: Aero = field(default_factory=Aero)
    description: str = ""
    source: str = "<memory>"
    dispersion: Any = None  #: :class:`~apogee_ctl.model.dispersion.Dispersion` of the ``[dispersion]`` table
    effects: Effects = field(default_factory=Effects)  #: identified model departures (``[effects]``)
    control: Control = field(default_factory=Control)  #: the target's scale (``[control]``)
    identify: Identify = field(default_factory=Identify)  #: the model's accuracy for identification
    recovery: tuple = ()  #: :class:`~apogee_ctl.model.recovery.RecoveryDevice` of each ``[[recovery]]``
    sections: tuple = ()  #: :class:`~apogee_ctl.model.recovery.Section` of each ``[[section]]``
    recovery_limits: tuple = tuple(RECOVERY_LIMITS.items())  #: ``(name, value)`` of the recovery checks' limits

    @property
    def range(self) -> Range | None:
        """The range's edge (``[site] range_radius_m`` or ``range_polygon_m``), None when not given."""
        return parse_range(self.site.range_radius_m, self.site.range_polygon_m, self.source)

    @property
    def base_dir(self) -> Path:
        """Folder relative paths in the file are resolved against."""
        return Path(self.source).resolve().parent

    def motor_path(self) -> Path:
        """Absolute path of the motor's RASP file."""
        p = Path(self.motor.file)
        return p if p.is_absolute() else self.base_dir / p

    def with_changes(self, **sections) -> "RocketConfig":
        """A copy with whole sections replaced (e.g. ``fins=replace(cfg.fins, span_m=0.2)``)."""
        out = replace(self, **sections)
        validate(out)
        return out


# ---------------------------------------------------------------------------------------------
# reading

_SECTIONS = {
    "body": Body, "nose": Nose, "boattail": Boattail, "transition": Transition, "fins": Fins, "mass": Mass,
    "motor": MotorSpec, "launch_lug": LaunchLug, "air_brakes": AirBrakes, "ailerons": Ailerons,
    "aero": Aero, "site": Site, "wind": Wind, "effects": Effects,
    "identify": Identify, "control": Control,
}
_REQUIRED_SECTIONS = ("body", "nose", "fins", "mass", "motor", "site")
#: Sections read by their own modules rather than a dataclass of :data:`_SECTIONS`.
EXTRA_SECTIONS = ("dispersion", "recovery", "section", "recovery_limits")
_TABLE_FIELDS = {
    ("aero", "drag_table_power_off"): ("mach", "cd"),
    ("aero", "drag_table_power_on"): ("mach", "cd"),
    ("aero", "brake_drag_table"): ("deployment_level", "mach", "cd"),
    ("wind", "profile"): ("altitude_m", "u_mps", "v_mps"),
    ("effects", "drag_correction"): ("mach", "factor"),
    ("effects", "thrust_correction"): ("time_s", "factor"),
    ("effects", "brake_correction"): ("angle_deg", "factor"),
}


def _type_ok(value: Any, annotation: str) -> bool:
    if "bool" in annotation:
        return isinstance(value, bool)
    if annotation.startswith("int"):
        return isinstance(value, int) and not isinstance(value, bool)
    if "float" in annotation:
        return isinstance(value, (int, float)) and not isinstance(value, bool)
    if "str" in annotation:
        return isinstance(value, str)
    return True


def _read_table(src: str, key: str, value: Any, columns: tuple[str, ...], base: Path) -> Table:
    """A table given as a CSV path (header optional) or an inline list of rows."""
    if isinstance(value, str):
        path = Path(value) if Path(value).is_absolute() else base / value
        if not path.is_file():
            raise ModelError(src, key, f"table file {value!r} not found")
        rows = []
        with open_text(path, "CSV table") as fh:
            for n, raw in enumerate(csv.reader(fh), start=1):
                cells = [c.strip() for c in raw if c.strip() != ""]
                if not cells or cells[0].startswith("#"):
                    continue
                try:
                    rows.append(tuple(float(c) for c in cells))
                except ValueError:
                    if rows:
                        raise ModelError(str(path), f"line {n}", f"expected {len(columns)} numbers") from None
                    continue  # a header line
                if len(cells) != len(columns):
                    raise ModelError(str(path), f"line {n}", f"expected {len(columns)} columns {columns}, found {len(cells)}")
        origin = str(path)
    elif isinstance(value, list):
        rows = []
        for n, r in enumerate(value):
            if not isinstance(r, list) or len(r) != len(columns) or not all(_type_ok(c, "float") for c in r):
                raise ModelError(src, f"{key}[{n}]", f"expected a row of {len(columns)} numbers {columns}")
            rows.append(tuple(float(c) for c in r))
        origin = f"{src}:{key}"
    else:
        raise ModelError(src, key, "expected a CSV file name or a list of rows")
    if len(rows) < 2:
        raise ModelError(origin, key, "a table needs at least two rows")
    return Table(columns=columns, rows=tuple(rows), source=origin)


def _build(src: str, prefix: str, cls, data: Any, base: Path):
    if not isinstance(data, dict):
        raise ModelError(src, prefix, "expected a table of keys")
    known = {f.name: f for f in fields(cls)}
    for k in data:
        if k not in known:
            raise ModelError(src, f"{prefix}.{k}", f"unknown key (known: {', '.join(sorted(known))})")
    kwargs = {}
    for name, f in known.items():
        key = f"{prefix}.{name}"
        if name not in data:
            if f.default is not MISSING or f.default_factory is not MISSING:
                continue
            raise ModelError(src, key, "required key missing")
        value = data[name]
        if (prefix, name) in _TABLE_FIELDS:
            kwargs[name] = _read_table(src, key, value, _TABLE_FIELDS[(prefix, name)], base)
        elif cls is MotorSpec and name == "grain":
            kwargs[name] = _build(src, key, GrainSpec, value, base)
        else:
            ann = str(f.type)
            if not _type_ok(value, ann):
                raise ModelError(src, key, f"expected {ann.replace(' | None', '')}, found {value!r}")
            kwargs[name] = float(value) if "float" in ann and not isinstance(value, bool) else value
    return cls(**kwargs)


def load_rocket(path: str | Path) -> RocketConfig:
    """Read and validate a rocket TOML file (or a shipped rocket by name, e.g. ``"roro1"``).

    Raises
    ------
    ModelError
        On any unknown, missing, mistyped or out-of-range key, naming the file and the key.
    """
    path = resolve_rocket(path)
    if not Path(path).is_file():
        try:
            names = ", ".join(r.name for r in shipped_rockets())
        except ModelError:
            names = "none installed"
        raise ModelError(str(path), "file", f"not found (neither a file nor a shipped rocket: {names})")
    return rocket_from_dict(read_toml(path), str(path))


def rocket_from_dict(data: dict, src: str = "<memory>") -> RocketConfig:
    """Build a validated :class:`RocketConfig` from the parsed TOML dictionary."""
    base = Path(src).resolve().parent if src != "<memory>" else Path.cwd()
    top = {"name", "description", *EXTRA_SECTIONS, *_SECTIONS}
    for k in data:
        if k not in top:
            raise ModelError(src, k, f"unknown key (known: {', '.join(sorted(top))})")
    for k in _REQUIRED_SECTIONS + ("name",):
        if k not in data:
            raise ModelError(src, k, "required section missing")
    if not isinstance(data["name"], str):
        raise ModelError(src, "name", "expected a string")
    kwargs = {k: _build(src, k, cls, data[k], base) for k, cls in _SECTIONS.items() if k in data}
    if "dispersion" in data:  # Monte Carlo spreads, validated strictly by their own module
        kwargs["dispersion"] = parse_dispersion(data["dispersion"], src)
    poly = kwargs["site"].range_polygon_m
    if isinstance(poly, list):   # frozen: vertices as tuples (parse_range checks them)
        kwargs["site"] = replace(kwargs["site"], range_polygon_m=tuple(tuple(v) if isinstance(v, list) else v for v in poly))
    if "recovery" in data:   # parachutes and streamers, the sections after separation, the checks' limits
        kwargs["recovery"] = parse_recovery(data["recovery"], src)
    if "section" in data:
        kwargs["sections"] = parse_sections(data["section"], src)
    if "recovery_limits" in data:
        kwargs["recovery_limits"] = tuple(parse_recovery_limits(data["recovery_limits"], src).items())
    cfg = RocketConfig(name=data["name"], description=str(data.get("description", "")), source=src, **kwargs)
    validate(cfg)
    for text in config_warnings(cfg):
        warnings.warn(text, ModelWarning, stacklevel=2)
    return cfg


def _positive(src, key, v, allow_zero=False):
    if v is None:
        return
    if not (v > 0 or (allow_zero and v == 0)) or not math.isfinite(v):
        raise ModelError(src, key, f"expected a {'non-negative' if allow_zero else 'positive'} number, found {v}")


def _cd_at(points, mach: float) -> float:
    """One level's Cd at ``mach``: linear between its Mach points, held at its ends (as the model reads it)."""
    ms, cs = zip(*sorted(points.items()))
    return float(np.interp(mach, ms, cs))


def brake_table_decreases(t: Table) -> list[tuple[float, float, float, float, float]]:
    """Where a (level, Mach) -> Cd table's drag falls as the brakes open: ``(Mach, lower level,
    its Cd, higher level, its Cd)`` for each Mach of the table and successive levels (each level
    read at every Mach of the table, linear in Mach and held at its ends)."""
    seen: dict[float, dict[float, float]] = {}
    for lv, m, cd in t.rows:
        seen.setdefault(lv, {})[m] = cd
    levels = sorted(seen)
    out = []
    for m in sorted({m for _, m, _ in t.rows}):
        cds = [_cd_at(seen[lv], m) for lv in levels]
        out += [(m, levels[k], cds[k], levels[k + 1], cds[k + 1]) for k in range(len(levels) - 1)
                if cds[k + 1] < cds[k] - 1e-12]
    return out


def check_brake_table(t: Table, decrease_reason: str = "") -> None:
    """A (deployment level, Mach) -> Cd grid the model can interpolate, else a one-line
    :class:`ModelError`. Rows may come in any order (RocketPy's tables list the Mach 0 row of
    every level first); per level the Mach numbers must be distinct (so that, sorted, they
    increase strictly), at least two of them, and a level 0 row set (brakes closed) must exist;
    levels in [0, 1] (1: the plates at their largest angle), Mach and Cd >= 0. The drag must not
    fall as the brakes open, at any Mach (unless ``decrease_reason`` says why), and full
    deployment must add drag at some Mach."""
    key = "aero.brake_drag_table"
    seen: dict[float, dict[float, int]] = {}
    for n, (lv, m, cd) in enumerate(t.rows):
        where = f"{key} row {n + 1} (level {lv:g}, Mach {m:g})"
        if not (math.isfinite(lv) and math.isfinite(m) and math.isfinite(cd)):
            raise ModelError(t.source, where, "expected finite numbers")
        if lv < 0 or m < 0 or cd < 0:
            raise ModelError(t.source, where, "expected a level, Mach and Cd >= 0")
        if lv > 1:
            raise ModelError(t.source, where, f"deployment level {lv:g}: expected a level in [0, 1] (1 is the plates "
                                              "at air_brakes.max_angle_deg; beyond it the brakes cannot open)")
        row = seen.setdefault(lv, {})
        if m in row:
            raise ModelError(t.source, where, f"Mach {m:g} given twice at level {lv:g} (row {row[m]} too): "
                                              "expected one Cd per (level, Mach)")
        row[m] = n + 1
    if 0.0 not in seen:
        raise ModelError(t.source, key, f"no level 0 rows (brakes closed); levels given: "
                                        f"{', '.join(f'{v:g}' for v in sorted(seen))}")
    for lv in sorted(seen):
        if len(seen[lv]) < 2:
            raise ModelError(t.source, key, f"level {lv:g} has {len(seen[lv])} Mach point: expected at least "
                                            "two per level (interpolation in Mach needs two)")
    falls = brake_table_decreases(t)
    if falls and not decrease_reason.strip():
        m, l0, c0, l1, c1 = falls[0]
        raise ModelError(t.source, key, f"at Mach {m:g} the Cd falls from {c0:g} at level {l0:g} to {c1:g} at "
                         f"level {l1:g} ({len(falls)} such place{'s' if len(falls) > 1 else ''}): expected the drag "
                         "to grow as the brakes open (aero.brake_drag_decrease_reason = \"...\" says why it may not)")
    cds: dict[float, dict[float, float]] = {}
    for lv, m, c in t.rows:
        cds.setdefault(lv, {})[m] = c
    top, machs = max(cds), {m for _, m, _ in t.rows}
    if not any(_cd_at(cds[top], m) > _cd_at(cds[0.0], m) for m in machs):
        raise ModelError(t.source, key, f"opening the brakes (level {top:g}) adds no drag at any Mach: expected "
                                        "levels above 0 with more drag than level 0")


def config_warnings(cfg: RocketConfig) -> list[str]:
    """What is read but deserves a look, one line each (the CLI prints them as warnings)."""
    out = []
    t = cfg.aero.brake_drag_table
    if t is not None and cfg.aero.brake_drag_mode == "increment":
        closed = [cd for lv, _, cd in t.rows if lv == 0.0]
        if max(closed) > 1e-6:
            out.append(f"{t.source}: aero.brake_drag_table: the closed-brake row (level 0) is not zero (Cd up to "
                       f"{max(closed):.3g}) but brake_drag_mode = \"increment\" adds it to the body's drag with "
                       "the brakes shut; a whole-rocket table (RocketPy's override_rocket_drag) is "
                       "brake_drag_mode = \"total\"")
    if t is not None and cfg.aero.brake_drag_decrease_reason.strip():
        falls = brake_table_decreases(t)
        if falls:
            m, l0, c0, l1, c1 = falls[0]
            out.append(f"{t.source}: aero.brake_drag_table: the Cd falls as the brakes open in {len(falls)} "
                       f"place(s) (first at Mach {m:g}, level {l0:g} -> {l1:g}: {c0:g} -> {c1:g}), accepted "
                       "because aero.brake_drag_decrease_reason is given")
    return out


#: no length of the airframe above this [m]: longer than any rocket built (Starship: 121 m); beyond
#: it the drag build-up's powers of the fineness overflow (1e300 m) long before physics objects
SIZE_MAX_M = 200.0
_SIZED = ("body", "nose", "boattail", "transition", "fins", "mass", "motor", "launch_lug", "air_brakes", "ailerons")


def _check_sizes(cfg: RocketConfig) -> None:
    """Every length of the airframe (keys ending ``_m``) finite and within :data:`SIZE_MAX_M`."""
    for sec in _SIZED:
        obj = getattr(cfg, sec)
        if obj is None:
            continue
        for f in fields(obj):
            v = getattr(obj, f.name)
            if f.name.endswith("_m") and isinstance(v, float) and math.isfinite(v) and abs(v) > SIZE_MAX_M:
                raise ModelError(cfg.source, f"{sec}.{f.name}", f"{v:g} m: expected at most {SIZE_MAX_M:g} m "
                                 "(longer than any rocket built; Starship: 121 m)")
    grain = getattr(cfg.motor, "grain", None)
    if grain is not None:
        for f in fields(grain):
            v = getattr(grain, f.name)
            if f.name.endswith("_m") and isinstance(v, float) and math.isfinite(v) and abs(v) > SIZE_MAX_M:
                raise ModelError(cfg.source, f"motor.grain.{f.name}", f"{v:g} m: expected at most {SIZE_MAX_M:g} m")


def validate(cfg: RocketConfig) -> None:
    """Check ranges and geometric consistency; raise :class:`ModelError` on the first problem."""
    s = cfg.source
    b, n, fi, m, mo, si = cfg.body, cfg.nose, cfg.fins, cfg.mass, cfg.motor, cfg.site
    for sec, obj in (("body", b), ("nose", n), ("fins", fi), ("mass", m), ("motor", mo), ("site", si)):
        for f in fields(obj):
            v = getattr(obj, f.name)
            if isinstance(v, float) and not math.isfinite(v):
                raise ModelError(s, f"{sec}.{f.name}", f"expected a finite number, found {v}")
    _check_sizes(cfg)
    _positive(s, "body.length_m", b.length_m)
    _positive(s, "body.diameter_m", b.diameter_m)
    if n.shape not in NOSE_SHAPES:
        raise ModelError(s, "nose.shape", f"expected one of {', '.join(NOSE_SHAPES)}, found {n.shape!r}")
    _positive(s, "nose.length_m", n.length_m)
    if n.length_m >= b.length_m:
        raise ModelError(s, "nose.length_m", "expected a nose shorter than body.length_m")
    if cfg.boattail:
        _positive(s, "boattail.length_m", cfg.boattail.length_m)
        _positive(s, "boattail.aft_diameter_m", cfg.boattail.aft_diameter_m)
        if cfg.boattail.aft_diameter_m >= b.diameter_m:
            raise ModelError(s, "boattail.aft_diameter_m", "expected less than body.diameter_m")
        if n.length_m + cfg.boattail.length_m >= b.length_m:
            raise ModelError(s, "boattail.length_m", "nose and boat-tail longer than the body")
    tr = cfg.transition
    if tr:
        for k in ("position_m", "length_m", "aft_diameter_m"):
            _positive(s, f"transition.{k}", getattr(tr, k))
        if tr.aft_diameter_m >= b.diameter_m:
            raise ModelError(s, "transition.aft_diameter_m", "expected less than body.diameter_m")
        aft_end = b.length_m - (cfg.boattail.length_m if cfg.boattail else 0.0)
        if not n.length_m <= tr.position_m < tr.position_m + tr.length_m < aft_end:
            raise ModelError(s, "transition.position_m", f"expected the transition between the nose and {aft_end:.4g} m")
        if cfg.boattail and cfg.boattail.aft_diameter_m >= tr.aft_diameter_m:
            raise ModelError(s, "boattail.aft_diameter_m", "expected less than transition.aft_diameter_m")
        if tr.position_m - fi.root_chord_m < fi.position_m < tr.position_m + tr.length_m:
            raise ModelError(s, "fins.position_m", "expected the fins ahead of or behind the transition, not over it")
    if fi.count < 3 or fi.count > 8:
        raise ModelError(s, "fins.count", f"expected 3 to 8 fins, found {fi.count}")
    for k in ("root_chord_m", "span_m", "thickness_m"):
        _positive(s, f"fins.{k}", getattr(fi, k))
    _positive(s, "fins.tip_chord_m", fi.tip_chord_m, allow_zero=True)
    if not -80 < fi.sweep_deg < 80:
        raise ModelError(s, "fins.sweep_deg", f"expected a sweep in (-80, 80) deg, found {fi.sweep_deg}")
    if not 0 < fi.position_m <= b.length_m - fi.root_chord_m + 1e-9:
        raise ModelError(s, "fins.position_m", f"expected the fin root within the body (0, {b.length_m - fi.root_chord_m:.4g}] m")
    if abs(fi.cant_deg) > 10:
        raise ModelError(s, "fins.cant_deg", "expected a cant within +-10 deg")
    _positive(s, "mass.mass_kg", m.mass_kg)
    _positive(s, "mass.ixx_kg_m2", m.ixx_kg_m2)
    _positive(s, "mass.iyy_kg_m2", m.iyy_kg_m2)
    if not 0 < m.cm_m < b.length_m:
        raise ModelError(s, "mass.cm_m", f"centre of mass {m.cm_m} m lies outside the body (0, {b.length_m}) m")
    if not 0 < mo.nozzle_position_m <= b.length_m + 0.2:
        raise ModelError(s, "motor.nozzle_position_m", f"expected the nozzle within (0, {b.length_m + 0.2:.4g}] m")
    for k in ("casing_mass_kg", "casing_ixx_kg_m2", "casing_iyy_kg_m2"):
        _positive(s, f"motor.{k}", getattr(mo, k), allow_zero=True)
    _positive(s, "motor.casing_cm_from_nozzle_m", mo.casing_cm_from_nozzle_m, allow_zero=True)
    csv_motor = Path(mo.file).suffix.lower() == ".csv"
    for k in ("propellant_mass_kg", "diameter_m", "length_m"):
        _positive(s, f"motor.{k}", getattr(mo, k))
        if csv_motor and getattr(mo, k) is None:
            raise ModelError(s, f"motor.{k}", f"required with a CSV thrust curve ({mo.file}): the CSV holds no masses or size")
        if not csv_motor and getattr(mo, k) is not None:
            raise ModelError(s, f"motor.{k}", f"the motor file {mo.file} gives it: leave it out")
    if csv_motor and mo.casing_mass_kg is None:
        raise ModelError(s, "motor.casing_mass_kg", f"required with a CSV thrust curve ({mo.file})")
    if mo.propellant_from_grain and mo.grain is None:
        raise ModelError(s, "motor.propellant_from_grain", "needs a [motor.grain] section")
    if mo.grain:
        g = mo.grain
        for k in ("outer_radius_m", "length_m", "density_kg_m3", "center_from_nozzle_m"):
            _positive(s, f"motor.grain.{k}", getattr(g, k))
        if not 0 <= g.inner_radius_m < g.outer_radius_m:
            raise ModelError(s, "motor.grain.inner_radius_m", "expected 0 <= inner radius < outer radius")
    if cfg.launch_lug:
        _positive(s, "launch_lug.height_m", cfg.launch_lug.height_m)
        _positive(s, "launch_lug.diameter_m", cfg.launch_lug.diameter_m)
        if cfg.launch_lug.count < 1:
            raise ModelError(s, "launch_lug.count", "expected at least 1")
    ab = cfg.air_brakes
    if ab:
        if ab.count < 1:
            raise ModelError(s, "air_brakes.count", "expected at least one plate")
        for k in ("width_m", "height_m", "cd0", "rate_deg_s"):
            _positive(s, f"air_brakes.{k}", getattr(ab, k))
        if not 0 < ab.max_angle_deg <= 90:
            raise ModelError(s, "air_brakes.max_angle_deg", f"expected (0, 90] deg, found {ab.max_angle_deg}")
        if not 0 < ab.position_m < b.length_m:
            raise ModelError(s, "air_brakes.position_m", "expected a position within the body")
    al = cfg.ailerons
    if al:
        if not 0 < al.chord_ratio < 1:
            raise ModelError(s, "ailerons.chord_ratio", "expected a ratio in (0, 1)")
        _positive(s, "ailerons.span_m", al.span_m)
        if al.span_m > fi.span_m:
            raise ModelError(s, "ailerons.span_m", "expected at most fins.span_m")
        if not 0 < al.max_deflection_deg <= 30:
            raise ModelError(s, "ailerons.max_deflection_deg", "expected (0, 30] deg")
        _positive(s, "ailerons.effectiveness_factor", al.effectiveness_factor)
    _positive(s, "aero.body_lift_k", cfg.aero.body_lift_k, allow_zero=True)
    if cfg.aero.drag_buildup not in DRAG_BUILDUPS:
        raise ModelError(s, "aero.drag_buildup", f"expected one of {', '.join(DRAG_BUILDUPS)}, found {cfg.aero.drag_buildup!r}")
    if cfg.aero.fin_profile not in FIN_PROFILES:
        raise ModelError(s, "aero.fin_profile", f"expected one of {', '.join(FIN_PROFILES)}, found {cfg.aero.fin_profile!r}")
    if not 0 <= cfg.aero.surface_roughness_m <= 2e-3:
        raise ModelError(s, "aero.surface_roughness_m", f"expected 0 to 0.002 m, found {cfg.aero.surface_roughness_m}")
    for key in ("drag_table_power_off", "drag_table_power_on"):
        t = getattr(cfg.aero, key)
        if t is not None:
            mach = t.column("mach")
            if any(b2 <= a2 for a2, b2 in zip(mach, mach[1:])):
                raise ModelError(t.source, f"aero.{key}", "expected Mach strictly increasing")
            if any(c < 0 for c in t.column("cd")):
                raise ModelError(t.source, f"aero.{key}", "expected non-negative Cd")
    if cfg.control.target_scale not in TARGET_SCALES:
        raise ModelError(s, "control.target_scale", f"expected one of {', '.join(TARGET_SCALES)}, "
                         f"got {cfg.control.target_scale!r}")
    if cfg.aero.brake_drag_mode not in BRAKE_DRAG_MODES:
        raise ModelError(s, "aero.brake_drag_mode", f"expected one of {', '.join(BRAKE_DRAG_MODES)}, "
                                                    f"found {cfg.aero.brake_drag_mode!r}")
    if cfg.aero.brake_drag_table is not None:
        if ab is None:
            raise ModelError(s, "aero.brake_drag_table", "given without an [air_brakes] section")
        check_brake_table(cfg.aero.brake_drag_table, cfg.aero.brake_drag_decrease_reason)
    if not -500 <= si.elevation_m <= 6000:
        raise ModelError(s, "site.elevation_m", "expected -500 to 6000 m")
    _positive(s, "site.rail_length_m", si.rail_length_m)
    if not 0 < si.rail_angle_deg <= 90:
        raise ModelError(s, "site.rail_angle_deg", f"expected an elevation in (0, 90] deg, found {si.rail_angle_deg}")
    if si.temperature_C is not None and not -90 < si.temperature_C < 60:
        raise ModelError(s, "site.temperature_C", "expected -90 to 60 C")
    if si.pressure_Pa is not None and not 30000 < si.pressure_Pa < 110000:
        raise ModelError(s, "site.pressure_Pa", "expected 30000 to 110000 Pa")
    if si.latitude_deg is not None and not -90 <= si.latitude_deg <= 90:
        raise ModelError(s, "site.latitude_deg", "expected -90 to 90 deg")
    if si.weather is not None:
        if si.temperature_C is not None or si.pressure_Pa is not None:
            raise ModelError(s, "site.weather", "give either a weather file or temperature_C/pressure_Pa")
        if cfg.wind.u_mps != 0.0 or cfg.wind.v_mps != 0.0:
            raise ModelError(s, "wind.u_mps", "a constant wind with site.weather: the weather gives the wind")
        if si.longitude_deg is not None and not -180 <= si.longitude_deg <= 360:
            raise ModelError(s, "site.longitude_deg", "expected -180 to 360 deg")
        if si.launch_time is not None:
            try:
                datetime.fromisoformat(si.launch_time)
            except ValueError:
                raise ModelError(s, "site.launch_time", f"expected an ISO 8601 time, found {si.launch_time!r}") from None
    for f in fields(Identify):
        v = getattr(cfg.identify, f.name)
        if v is not None and not (v > 0 and math.isfinite(v)):
            raise ModelError(s, f"identify.{f.name}", f"expected > 0, found {v}")
    ef = cfg.effects
    for key, ok, want in (("thrust_warp", -1 < ef.thrust_warp < 1, "a warp in (-1, 1) (the warped clock must run forward)"),
                          ("burn_time_scale", ef.burn_time_scale > 0, "a burn-time multiplier > 0"),
                          ("thrust_scale", ef.thrust_scale > 0, "a thrust multiplier > 0"),
                          ("drag_scale", ef.drag_scale >= 0, "a drag multiplier >= 0"),
                          ("brake_cd0_scale", ef.brake_cd0_scale >= 0, "a brake drag multiplier >= 0")):
        v = getattr(ef, key)
        if not (math.isfinite(v) and ok):
            raise ModelError(s, f"effects.{key}", f"expected {want}, found {v}")
    for key, col in (("drag_correction", "mach"), ("thrust_correction", "time_s"), ("brake_correction", "angle_deg")):
        dc = getattr(cfg.effects, key)
        if dc is None:
            continue
        mc, fc = dc.column(col), dc.column("factor")
        if len(mc) < 2 or any(b2 <= a2 for a2, b2 in zip(mc, mc[1:])) or min(fc) <= 0:
            raise ModelError(dc.source, f"effects.{key}",
                             f"expected 2 or more rows [{col}, factor], {col} strictly increasing, factor > 0")
    cfg.range   # the range's edge: one-line errors for a bad radius or polygon
    if cfg.sections and not cfg.recovery:
        raise ModelError(s, "section", "sections given without a [[recovery]] device: the descent is not flown")
    if cfg.wind.profile is not None:
        alt = cfg.wind.profile.column("altitude_m")
        if any(b2 <= a2 for a2, b2 in zip(alt, alt[1:])):
            raise ModelError(cfg.wind.profile.source, "wind.profile", "expected altitude strictly increasing")
