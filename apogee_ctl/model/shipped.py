"""The rockets, motors, tables and logs shipped with the package, found wherever it is installed.

The data live in the repository's top-level ``models/`` folder; an installed package carries the
same files as the ``apogee_ctl.data`` package data (``pyproject.toml`` maps ``models/`` onto it),
so a clone, an editable install and a plain ``pip install .`` find them alike. A shipped rocket is
named by its file's stem (``roro1_airbrakes``) wherever a rocket file is expected.
"""
from __future__ import annotations

from dataclasses import dataclass
from pathlib import Path

from apogee_ctl.errors import ModelError
from .tables import read_toml

__all__ = ["models_dir", "ShippedRocket", "shipped_rockets", "shipped_files", "resolve_rocket", "shipped"]


def models_dir() -> Path:
    """The folder of the shipped data: ``models/`` beside the package in a source tree, else the
    installed ``apogee_ctl.data`` package data.

    Raises
    ------
    ModelError
        Neither is present (a broken installation).
    """
    tree = Path(__file__).resolve().parents[2] / "models"
    if (tree / "roro1.toml").is_file():
        return tree
    installed = Path(__file__).resolve().parents[1] / "data"
    if (installed / "roro1.toml").is_file():
        return installed
    raise ModelError("apogee_ctl", "package data", f"no shipped models found (looked in {tree} and "
                                                   "the apogee_ctl.data package): reinstall the package")


@dataclass(frozen=True)
class ShippedRocket:
    """One shipped rocket file: its ``name`` (the file stem), path, rocket name and description."""

    name: str
    path: Path
    title: str
    description: str


def shipped_rockets(rockets: bool = True) -> list[ShippedRocket]:
    """The shipped rocket files (those with a ``[body]``), sorted by name; ``rockets=False``: the
    other TOML files (dispersion presets)."""
    out = []
    for p in sorted(models_dir().glob("*.toml")):
        try:
            data = read_toml(p)
        except ModelError:          # a broken shipped file is not listed (loading it by path says why)
            continue
        if ("body" in data) != rockets:
            continue
        out.append(ShippedRocket(p.stem, p, str(data.get("name", p.stem)), str(data.get("description", ""))))
    return out


def shipped_files(folder: str) -> list[Path]:
    """The shipped files of a sub-folder (``motors``, ``logs``, ``data``, ``weather``), data only."""
    d = models_dir() / folder
    return sorted(p for p in d.iterdir() if p.is_file() and p.suffix.lower() not in (".md", ".txt")) \
        if d.is_dir() else []


def resolve_rocket(path) -> Path:
    """``path`` when it is a file, else the shipped rocket of that name (``roro1`` or
    ``roro1.toml``); otherwise ``path`` unchanged (the reader then says it is not found)."""
    p = Path(path)
    if p.is_file() or p.parent != Path("."):
        return p
    stem = p.stem if p.suffix == ".toml" else p.name
    try:
        cand = models_dir() / f"{stem}.toml"
    except ModelError:
        return p
    return cand if cand.is_file() else p


def shipped(name: str) -> Path:
    """The shipped file ``models/<name>`` (e.g. ``"motors/AeroTech_M2100G.eng"``)."""
    return models_dir() / name
