"""Dispersions of named model parameters for Monte Carlo (seed section 4.5), read strictly.

A ``[dispersion]`` table (in the rocket TOML or a file of its own) names the quantities a team
knows in its own terms and how each is spread::

    [dispersion]
    C_N = "1 +- 0.05"                    # normal: mean +- sigma (relative multiplier)
    C_A = { distribution = "normal", sigma = 0.05 }     # mean defaults to nominal (1)
    Xcp = { distribution = "uniform", low = 0.98, high = 1.02 }
    thrust = "1 +- 0.02"
    mass = "1 +- 0.01"                   # dry mass and inertia multiplier
    brake_cd0 = "1 +- 0.1"
    rail_angle_deg = "84 +- 1"           # absolute elevation [deg]
    heading_deg = "0 +- 2"               # absolute launch azimuth [deg]
    wind_speed_mps = { distribution = "uniform", low = 0, high = 6 }
    wind_direction_deg = { distribution = "uniform", low = 0, high = 360 }  # wind FROM, cw from north

Each name maps onto the flight model's parameter vector (:data:`QUANTITIES`); any model parameter
name (``model.param_names``) may be given as well, in its own unit. Every draw composes with the
rocket's nominal parameters, its ``[effects]`` included (:func:`compose`, one rule): a multiplier
(``C_A``, ``*_scale``; nominal 1) multiplies the file's value, any other quantity is added to it
(nominal 0; the rail angle and heading are absolute, their difference from the site's is added). The wind is drawn as a speed
and a direction and added to the file's wind as ``wind_u = -s sin(dir)``, ``wind_v = -s cos(dir)``.
Draws are reproducible from one seed: each quantity has its own stream
``default_rng([seed, crc32(name)])``, so adding a quantity leaves the others' draws unchanged.
"""
from __future__ import annotations

import math
import re
import zlib
from dataclasses import dataclass
from pathlib import Path

import numpy as np

from apogee_ctl.errors import ModelError
from .signals import PARAMS, param_defaults
from .tables import read_toml

__all__ = ["DISTRIBUTIONS", "COMPETITION_DISPERSION", "TYPICAL_DISPERSION", "Quantity", "QUANTITIES", "Spread",
           "Dispersion", "parse_dispersion", "load_dispersion", "nominal_value", "draw_samples"]

DISTRIBUTIONS = ("normal", "uniform")

#: Dispersion presets, in the names of :data:`QUANTITIES` (parse with :func:`parse_dispersion`).
#: A competition rocket's uncertainties, the spreads the closed-loop study is judged on: axial and
#: normal force +-10 %, centre of pressure +-5 %, thrust +-3 %, mass +-1 %, rail elevation +-1 deg,
#: brake drag +-10 %, wind 0-8 m/s from anywhere.
COMPETITION_DISPERSION = {
    "C_A": "1 +- 0.1", "C_N": "1 +- 0.1", "Xcp": "1 +- 0.05", "thrust": "1 +- 0.03", "mass": "1 +- 0.01",
    "rail_angle_deg": "84 +- 1", "brake_cd0": "1 +- 0.1",
    "wind_speed_mps": {"distribution": "uniform", "low": 0.0, "high": 8.0},
    "wind_direction_deg": {"distribution": "uniform", "low": 0.0, "high": 360.0},
}
#: A typical team's uncertainties (``models/dispersion_typical.toml``, the Monte Carlo benchmark's).
TYPICAL_DISPERSION = {
    "C_N": "1 +- 0.05", "C_A": "1 +- 0.05", "Xcp": "1 +- 0.02", "thrust": "1 +- 0.02", "mass": "1 +- 0.01",
    "rail_angle_deg": "85 +- 1",
    "wind_speed_mps": {"distribution": "uniform", "low": 0.0, "high": 5.0},
    "wind_direction_deg": {"distribution": "uniform", "low": 0.0, "high": 360.0},
}


@dataclass(frozen=True)
class Quantity:
    """A user-facing dispersed quantity: the model parameter it drives and its nominal value."""

    name: str
    param: str | None
    unit: str
    doc: str
    nominal: float | None = 1.0  # None: taken from the rocket file (rail angle, heading)


#: The named quantities (model parameter names are accepted too, see :func:`parse_dispersion`).
QUANTITIES = {q.name: q for q in (
    Quantity("C_N", "cn_scale", "-", "multiplier on the normal-force coefficient"),
    Quantity("C_A", "drag_scale", "-", "multiplier on the body axial-force (drag) coefficient"),
    Quantity("Xcp", "xcp_scale", "-", "multiplier on the centre-of-pressure distance from the tip"),
    Quantity("thrust", "thrust_scale", "-", "multiplier on thrust"),
    Quantity("mass", "dry_mass_scale", "-", "multiplier on dry mass and inertia"),
    Quantity("brake_cd0", "brake_cd0_scale", "-", "multiplier on the brake plates' C_D0"),
    Quantity("rail_angle_deg", "rail_angle_delta", "deg", "rail elevation above the horizon", None),
    Quantity("heading_deg", "heading_delta", "deg", "launch azimuth, clockwise from north", None),
    Quantity("wind_speed_mps", None, "m/s", "added wind speed", 0.0),
    Quantity("wind_direction_deg", None, "deg", "direction the added wind blows from, cw from north", 0.0),
)}


@dataclass(frozen=True)
class Spread:
    """One dispersed quantity.

    ``distribution`` normal: ``a`` = mean (None = nominal), ``b`` = sigma [quantity's unit];
    uniform: ``a`` = low, ``b`` = high.
    """

    name: str
    distribution: str
    a: float | None
    b: float

    def draw(self, seed: int, n: int, nominal: float) -> np.ndarray:
        """``n`` samples from this quantity's own stream of ``seed``."""
        rng = np.random.default_rng([int(seed), zlib.crc32(self.name.encode())])
        if self.distribution == "normal":
            mean = nominal if self.a is None else self.a
            return mean + self.b * rng.standard_normal(n)
        return rng.uniform(self.a, self.b, n)

    def mean(self, nominal: float) -> float:
        """Mean of the distribution [quantity's unit]."""
        if self.distribution == "normal":
            return nominal if self.a is None else self.a
        return 0.5 * (self.a + self.b)

    def std(self) -> float:
        """Standard deviation of the distribution [quantity's unit]."""
        return self.b if self.distribution == "normal" else (self.b - self.a) / math.sqrt(12.0)


@dataclass(frozen=True)
class Dispersion:
    """The dispersed quantities of a Monte Carlo study, in file order."""

    spreads: tuple
    source: str = "<memory>"

    @property
    def names(self) -> tuple:
        """Names of the dispersed quantities."""
        return tuple(s.name for s in self.spreads)

    def spread(self, name: str) -> Spread:
        """The :class:`Spread` of ``name``."""
        for s in self.spreads:
            if s.name == name:
                return s
        raise KeyError(name)


_PM = re.compile(r"^\s*([-+0-9.eE]+)\s*(?:\+-|\+/-|±)\s*([-+0-9.eE]+)\s*$")


def _number(src, key, v):
    if isinstance(v, bool) or not isinstance(v, (int, float)) or not math.isfinite(v):
        raise ModelError(src, key, f"expected a finite number, found {v!r}")
    return float(v)


def _parse_one(src: str, key: str, name: str, value) -> Spread:
    if isinstance(value, str):
        m = _PM.match(value)
        if not m:
            raise ModelError(src, key, f"expected \"MEAN +- SIGMA\" or a table, found {value!r}")
        try:
            mean, sigma = float(m.group(1)), float(m.group(2))
        except ValueError:
            raise ModelError(src, key, f"expected \"MEAN +- SIGMA\" with numbers, found {value!r}") from None
        value = {"distribution": "normal", "mean": mean, "sigma": sigma}
    if not isinstance(value, dict):
        raise ModelError(src, key, f"expected \"MEAN +- SIGMA\" or a table {{distribution, ...}}, found {value!r}")
    dist = value.get("distribution", "normal")
    if dist not in DISTRIBUTIONS:
        raise ModelError(src, f"{key}.distribution", f"expected one of {', '.join(DISTRIBUTIONS)}, found {dist!r}")
    allowed = {"distribution", "mean", "sigma"} if dist == "normal" else {"distribution", "low", "high"}
    for k in value:
        if k not in allowed:
            raise ModelError(src, f"{key}.{k}", f"unknown key for a {dist} distribution (known: {', '.join(sorted(allowed))})")
    if dist == "normal":
        if "sigma" not in value:
            raise ModelError(src, f"{key}.sigma", "required key missing")
        mean = _number(src, f"{key}.mean", value["mean"]) if "mean" in value else None
        sigma = _number(src, f"{key}.sigma", value["sigma"])
        if sigma < 0:
            raise ModelError(src, f"{key}.sigma", f"expected sigma >= 0, found {sigma}")
        return Spread(name, dist, mean, sigma)
    for k in ("low", "high"):
        if k not in value:
            raise ModelError(src, f"{key}.{k}", "required key missing")
    low, high = _number(src, f"{key}.low", value["low"]), _number(src, f"{key}.high", value["high"])
    if not low < high:
        raise ModelError(src, f"{key}.high", f"expected low < high, found low {low}, high {high}")
    return Spread(name, dist, low, high)


def parse_dispersion(data, src: str = "<memory>", prefix: str = "dispersion") -> Dispersion:
    """A validated :class:`Dispersion` from the parsed ``[dispersion]`` table.

    Raises
    ------
    ModelError
        On an unknown quantity, a quantity given twice (by its name and its parameter name),
        a bad distribution or value, or only one of the two wind keys.
    """

    if not isinstance(data, dict):
        raise ModelError(src, prefix, "expected a table of dispersed quantities")
    param_names = [s.name for s in PARAMS]
    driven = {}
    spreads = []
    for name, value in data.items():
        key = f"{prefix}.{name}"
        if name in QUANTITIES:
            par = QUANTITIES[name].param
        elif name in param_names:
            par = name
        else:
            known = ", ".join(list(QUANTITIES) + param_names)
            raise ModelError(src, key, f"unknown quantity (known: {known})")
        if par is not None:
            if par in driven:
                raise ModelError(src, key, f"sets model parameter {par} already set by {driven[par]}")
            driven[par] = name
        if name in ("wind_speed_mps", "wind_direction_deg") and any(n in data for n in ("wind_u", "wind_v")):
            raise ModelError(src, key, "give the wind as speed/direction or as wind_u/wind_v, not both")
        spreads.append(_parse_one(src, key, name, value))
    has = [n in data for n in ("wind_speed_mps", "wind_direction_deg")]
    if any(has) and not all(has):
        missing = "wind_direction_deg" if has[0] else "wind_speed_mps"
        raise ModelError(src, f"{prefix}.{missing}", "required with the other wind key")
    if not spreads:
        raise ModelError(src, prefix, "no dispersed quantities")
    return Dispersion(tuple(spreads), src)


def load_dispersion(path) -> Dispersion:
    """Read a dispersion file: a TOML file holding one ``[dispersion]`` table."""
    src = str(path)
    data = read_toml(path)
    for k in data:
        if k != "dispersion":
            raise ModelError(src, k, "unknown key (a dispersion file holds one [dispersion] table)")
    if "dispersion" not in data:
        raise ModelError(src, "dispersion", "required section missing")
    return parse_dispersion(data["dispersion"], src)


def nominal_value(cfg, name: str) -> float:
    """Value of quantity ``name`` that means "as the rocket file says" [quantity's unit]: the
    site's rail angle and heading, 1 for a multiplier, 0 for an added quantity (a model
    parameter's spread composes with the file's nominal, see :func:`compose`)."""
    if name == "rail_angle_deg":
        return cfg.site.rail_angle_deg
    if name == "heading_deg":
        return cfg.site.heading_deg
    if name in QUANTITIES:
        return QUANTITIES[name].nominal
    return 1.0 if is_scale(name) else 0.0


def is_scale(param: str) -> bool:
    """Whether model parameter ``param`` is a multiplier (named ``*_scale``, nominal 1) rather
    than an added quantity (nominal 0 or the file's value)."""
    return param.endswith("_scale")


def compose(param: str, nominal, draw):
    """The one rule for a dispersed model parameter: a multiplier's draw multiplies the rocket's
    nominal value (its ``[effects]`` included), any other draw is added to it."""
    return nominal * draw if is_scale(param) else nominal + draw


def default_dispersion_file() -> Path:
    """The packaged typical spreads, ``dispersion_typical.toml`` of the shipped models."""
    from .shipped import models_dir
    return models_dir() / "dispersion_typical.toml"


def study_dispersion(cfg, dispersion: Dispersion | None = None) -> Dispersion:
    """The spreads a study of rocket ``cfg`` flies: ``dispersion`` when given, else the rocket
    file's ``[dispersion]`` table, else the packaged typical spreads (:func:`default_dispersion_file`)."""
    if dispersion is not None:
        return dispersion
    if getattr(cfg, "dispersion", None) is not None:
        return cfg.dispersion
    return load_dispersion(default_dispersion_file())


def draw_samples(cfg, dispersion: Dispersion, runs: int, seed: int) -> tuple[dict, np.ndarray]:
    """All draws up front: ``(values, P)``.

    ``values[name]`` holds the ``runs`` draws of each quantity in its own unit; ``P`` the
    ``runs x n_params`` model parameter matrix they give: the rocket's nominal parameters
    (:func:`apogee_ctl.model.dynamics.param_defaults`, its ``[effects]`` included) composed with the
    draws by :func:`compose` (the rail angle and heading as their difference from the site's).

    Raises
    ------
    ModelError
        When a multiplier draws a non-positive value or the rail elevation leaves (0, 90] deg
        (the spread is too wide for the quantity).
    """
    names = [s.name for s in PARAMS]
    nominal = param_defaults(cfg)
    P = np.tile(nominal, (runs, 1))
    values = {}
    for sp in dispersion.spreads:
        nom = nominal_value(cfg, sp.name)
        v = sp.draw(seed, runs, nom)
        values[sp.name] = v
        q = QUANTITIES.get(sp.name)
        par = sp.name if q is None else q.param
        where = f"dispersion.{sp.name}"
        if par is not None and is_scale(par) and np.any(v <= 0):
            raise ModelError(dispersion.source, where, f"draws a non-positive multiplier ({v.min():.4g}): spread too wide")
        if sp.name == "rail_angle_deg":
            if np.any((v <= 0) | (v > 90)):
                raise ModelError(dispersion.source, where, "draws a rail elevation outside (0, 90] deg: spread too wide")
            v = np.radians(v - nom)
        elif sp.name == "heading_deg":
            v = np.radians(v - nom)
        if par is not None:
            j = names.index(par)
            P[:, j] = compose(par, nominal[j], v)
    if "wind_speed_mps" in values:
        s, d = values["wind_speed_mps"], np.radians(values["wind_direction_deg"])
        for par, w in (("wind_u", -s * np.sin(d)), ("wind_v", -s * np.cos(d))):
            j = names.index(par)
            P[:, j] = compose(par, nominal[j], w)
    return values, P
