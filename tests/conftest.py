"""Shared fixtures: models built once per session (building is cheap; compiling is cached)."""
from pathlib import Path

import pytest

from apogee_ctl import FlightModel, load_rocket

ROOT = Path(__file__).resolve().parents[1]
MODELS = ROOT / "models"


@pytest.fixture(scope="session")
def roro1():
    """RORO1 of the seed's Figure 14."""
    return FlightModel.from_config(load_rocket(MODELS / "roro1.toml"))


@pytest.fixture(scope="session")
def roro1_ab():
    """The air-brake competition rocket."""
    return FlightModel.from_config(load_rocket(MODELS / "roro1_airbrakes.toml"))


@pytest.fixture(scope="session")
def roro1_flight(roro1):
    """Nominal RORO1 flight."""
    from apogee_ctl.model.simulate import simulate
    return simulate(roro1)
