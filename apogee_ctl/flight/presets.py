"""Study presets: what the flown rockets get wrong about the model, as named, sourced errors.

A preset file (``models/presets/<name>.toml``; ``apogee-ctl mpc --preset NAME`` or a path) lists
structural errors, each a table of its own::

    name = "realistic"
    description = "..."

    [errors.drag_shape]
    about = "the drag curve's shape: a smooth multiplier in Mach, stronger towards transonic"
    source = "reasoning or reference for the size"
    dispersion = { drag_shape_3 = "0 +- 0.08" }    # model parameters (apogee_ctl.model.dispersion schema)
    sensors = { baro_wake_cp_per_deg = { distribution = "uniform", low = 0.0, high = 2e-4 } }
    servo = { backlash_deg = "0 +- 0.5" }

``dispersion`` entries are spreads of model parameters (truth side: the flight computer plans
with the nominal model); ``sensors`` and ``servo`` entries are fields of the truth-side sensor
and servo options, each a fixed number or a spread drawn per flight. The errors of a preset are
added to the rocket file's own spreads (or the packaged typical ones); a name given twice is an
error. The preset ``nominal`` has no errors: the model family is the truth.
"""
from __future__ import annotations

import math
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np

from apogee_ctl.model.config import read_toml
from apogee_ctl.model.dispersion import Dispersion, Spread, _parse_one, parse_dispersion, study_dispersion
from apogee_ctl.errors import ModelError

def preset_dir() -> Path:
    """The shipped presets' folder (``presets/`` of the shipped models)."""
    from apogee_ctl.model.shipped import models_dir
    return models_dir() / "presets"
__all__ = ["OPTION_GROUPS", "StructuralError", "Preset", "preset_dir", "parse_preset", "load_preset"]

OPTION_GROUPS = ("sensors", "servo")


@dataclass(frozen=True)
class StructuralError:
    """One named error of a preset: its spreads and where its size comes from."""

    name: str
    about: str
    source: str
    dispersion: tuple = ()          #: :class:`~apogee_ctl.model.dispersion.Spread` of model parameters
    options: dict = field(default_factory=dict)   #: group -> {field: (Spread or float, default)}


@dataclass(frozen=True)
class Preset:
    """A study preset: named structural errors (see the module docstring)."""

    name: str
    description: str
    errors: tuple = ()
    source: str = "<memory>"

    @property
    def error_names(self) -> tuple:
        """Names of the structural errors, in file order."""
        return tuple(e.name for e in self.errors)

    def only(self, name: str) -> "Preset":
        """This preset with one of its errors alone (the sensitivity table's rows)."""
        keep = tuple(e for e in self.errors if e.name == name)
        if not keep:
            raise ModelError(self.source, "errors", f"no error {name!r} (known: {', '.join(self.error_names)})")
        return Preset(f"{self.name}: {name} alone", self.description, keep, self.source)

    def without(self, *names: str) -> "Preset":
        """This preset without the named errors."""
        unknown = [n for n in names if n not in self.error_names]
        if unknown:
            raise ModelError(self.source, "errors", f"no error {unknown[0]!r} (known: {', '.join(self.error_names)})")
        return Preset(f"{self.name} without {', '.join(names)}", self.description,
                      tuple(e for e in self.errors if e.name not in names), self.source)

    def spreads(self, cfg, dispersion: Dispersion | None = None) -> Dispersion:
        """The rocket's spreads (``dispersion``, its file's, or the packaged typical ones) with
        this preset's model-parameter errors added."""
        base = study_dispersion(cfg, dispersion)
        extra = [s for e in self.errors for s in e.dispersion]
        if not extra:
            return base
        table = {s.name: s for s in base.spreads}
        for s in extra:
            if s.name in table:
                raise ModelError(self.source, f"errors.*.dispersion.{s.name}",
                                 f"already dispersed by {base.source}: give each quantity once")
            table[s.name] = s
        return Dispersion(tuple(table.values()), f"{base.source} + preset {self.name}")

    @property
    def needs_gusts(self) -> bool:
        """Whether the truth model must carry the gust field (turbulence is drawn)."""
        return any(s.name == "turbulence" for e in self.errors for s in e.dispersion)

    def option_draws(self, group: str, runs: int, seed: int) -> dict:
        """``{field: (runs,) values}`` of a sensor or servo option group, each field drawn from
        its own stream of ``seed`` (fixed numbers repeated)."""
        out = {}
        for e in self.errors:
            for k, (v, default) in e.options.get(group, {}).items():
                out[k] = v.draw(seed, runs, default) if isinstance(v, Spread) else np.full(runs, v)
        return out


def _option_fields(group: str) -> dict:
    """The truth-side option fields a preset may set, by group (name -> default)."""
    import dataclasses
    if group == "sensors":
        from .sensors import SensorOptions as cls
    else:
        from .servo import ServoOptions as cls
    return {f.name: f.default for f in dataclasses.fields(cls)}


def parse_preset(data: dict, src: str = "<memory>", option_fields=_option_fields) -> Preset:
    """A validated :class:`Preset` from a parsed preset file (one-line errors naming the key)."""
    for k in data:
        if k not in ("name", "description", "errors"):
            raise ModelError(src, k, "unknown key (known: description, errors, name)")
    name = data.get("name", Path(src).stem)
    if not isinstance(name, str):
        raise ModelError(src, "name", "expected a string")
    errs = data.get("errors", {})
    if not isinstance(errs, dict):
        raise ModelError(src, "errors", "expected tables [errors.NAME]")
    out = []
    for en, body in errs.items():
        where = f"errors.{en}"
        if not isinstance(body, dict):
            raise ModelError(src, where, "expected a table")
        for k in body:
            if k not in ("about", "source", "dispersion", *OPTION_GROUPS):
                raise ModelError(src, f"{where}.{k}", f"unknown key (known: about, dispersion, source, {', '.join(OPTION_GROUPS)})")
        for k in ("about", "source"):
            if not isinstance(body.get(k), str) or not body[k].strip():
                raise ModelError(src, f"{where}.{k}", "required: say what the error is and where its size comes from")
        disp = parse_dispersion(body["dispersion"], src, f"{where}.dispersion").spreads if "dispersion" in body else ()
        options = {}
        for g in OPTION_GROUPS:
            if g not in body:
                continue
            known = option_fields(g)
            if not isinstance(body[g], dict):
                raise ModelError(src, f"{where}.{g}", "expected a table of option values or spreads")
            vals = {}
            for k, v in body[g].items():
                if k not in known:
                    raise ModelError(src, f"{where}.{g}.{k}", f"unknown {g} option (known: {', '.join(sorted(known))})")
                if isinstance(v, (int, float)) and not isinstance(v, bool):
                    if not math.isfinite(v):
                        raise ModelError(src, f"{where}.{g}.{k}", f"expected a finite number, found {v!r}")
                    vals[k] = (float(v), known[k])
                else:        # its own stream: named by group and field
                    vals[k] = (_parse_one(src, f"{where}.{g}.{k}", f"{g}.{k}", v), known[k])
            options[g] = vals
        if not disp and not options:
            raise ModelError(src, where, "no spreads: give dispersion, sensors or servo entries")
        out.append(StructuralError(en, body["about"].strip(), body["source"].strip(), disp, options))
    return Preset(name, str(data.get("description", "")), tuple(out), src)


def load_preset(name_or_path) -> Preset:
    """A preset by name (``nominal``, or a file ``models/presets/NAME.toml``) or by path."""
    s = str(name_or_path)
    if s == "nominal":
        return Preset("nominal", "the model family is the truth: parameter spreads only", (), "nominal")
    path = Path(s)
    if not path.suffix and (preset_dir() / f"{s}.toml").is_file():
        path = preset_dir() / f"{s}.toml"
    if not path.is_file():
        known = ["nominal"] + sorted(p.stem for p in preset_dir().glob("*.toml"))
        raise ModelError(s, "preset", f"no such preset file or name (known names: {', '.join(known)})")
    return parse_preset(read_toml(path), str(path))
