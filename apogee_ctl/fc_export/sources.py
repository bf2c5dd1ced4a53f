"""What a generated flight-computer library depends on, as one key: the package's sources and C
templates, the rocket and the options (libraries are cached under it)."""
from __future__ import annotations

import hashlib
from dataclasses import replace

import casadi as ca

from apogee_ctl.numerics.compiled import model_digest, sources_digest

__all__ = ["source_key", "sources_digest"]


def source_key(model, target, rate_hz, precision, sensors, actuator, mpc_settings) -> str:
    """Hash of everything the generated library depends on (package sources, rocket and motor
    (:func:`~apogee_ctl.numerics.compiled.model_digest`), options)."""
    mpc_settings = replace(mpc_settings, time_budget_s=0.0)     # the C flight computer has no time budget
    h = hashlib.sha256(sources_digest() + model_digest(model))
    h.update(repr((target, rate_hz, precision, sensors, actuator, mpc_settings, ca.__version__)).encode())
    return h.hexdigest()[:20]
