"""What a generated flight-computer library depends on, as one key: the package's sources and C
templates, the rocket and the options (libraries are cached under it)."""
from __future__ import annotations

import hashlib
from dataclasses import replace
from pathlib import Path

import casadi as ca
import numpy as np

__all__ = ["source_key", "sources_digest"]

_SOURCES: list = []


def sources_digest() -> bytes:
    """Hash of the package's sources and C templates, once per process (the generated library
    depends on the model code as much as on the templates)."""
    if not _SOURCES:
        h = hashlib.sha256()
        pkg = Path(__file__).resolve().parent.parent
        for f in sorted(pkg.rglob("*.py")) + sorted((pkg / "fc_export" / "c").rglob("*.[ch]")):
            if "plotting" not in f.parts:
                h.update(f.read_bytes())
        _SOURCES.append(h.digest())
    return _SOURCES[0]


def source_key(model, target, rate_hz, precision, sensors, actuator, mpc_settings) -> str:
    """Hash of everything the generated library depends on (package sources, rocket, options, and
    the motor's thrust curve and masses: the rocket file names the motor file, not its content)."""
    mpc_settings = replace(mpc_settings, time_budget_s=0.0)     # the C flight computer has no time budget
    h = hashlib.sha256(sources_digest())
    eng = model.motor.eng
    h.update(np.asarray(eng.time_s, dtype=float).tobytes() + np.asarray(eng.thrust_N, dtype=float).tobytes())
    h.update(repr((eng.propellant_mass_kg, eng.total_mass_kg, model.motor.grain, model.motor.thrust_scale)).encode())
    h.update(repr((model.cfg, target, rate_hz, precision, sensors, actuator, mpc_settings, ca.__version__)).encode())
    return h.hexdigest()[:20]
