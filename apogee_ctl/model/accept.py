"""What the public functions accept as "the rocket": a shipped rocket's name, a rocket file's path,
a :class:`~apogee_ctl.model.config.RocketConfig` or a :class:`~apogee_ctl.model.dynamics.FlightModel`.

``simulate(load_rocket("roro1_airbrakes"))`` and ``simulate("roro1_airbrakes")`` fly the same
flight as ``simulate(FlightModel.from_config(load_rocket("roro1_airbrakes")))``; anything else is a
``TypeError`` that says what is expected.
"""
from __future__ import annotations

import os

from .config import RocketConfig, load_rocket
from .dynamics import FlightModel

__all__ = ["EXPECTED", "rocket_config", "flight_model"]

EXPECTED = "a shipped rocket's name, a rocket file's path, a RocketConfig or a FlightModel"


def rocket_config(rocket) -> RocketConfig:
    """The rocket's configuration.

    Parameters
    ----------
    rocket : str, os.PathLike, RocketConfig or FlightModel
        A shipped rocket's name (``"roro1"``), a rocket TOML file, a loaded configuration, or a
        flight model (its configuration).

    Returns
    -------
    RocketConfig

    Raises
    ------
    TypeError
        For anything else.
    ModelError
        For a file or name that cannot be read.
    """
    if isinstance(rocket, RocketConfig):
        return rocket
    if isinstance(rocket, FlightModel):
        return rocket.cfg
    if isinstance(rocket, (str, os.PathLike)):
        return load_rocket(rocket)
    raise TypeError(f"expected {EXPECTED}, got {type(rocket).__name__}")


def flight_model(rocket) -> FlightModel:
    """The rocket's flight model.

    Parameters
    ----------
    rocket : str, os.PathLike, RocketConfig or FlightModel
        As :func:`rocket_config`; a flight model is returned as it is.

    Returns
    -------
    FlightModel

    Raises
    ------
    TypeError
        For anything else.
    """
    if isinstance(rocket, FlightModel):
        return rocket
    return FlightModel.from_config(rocket_config(rocket))
