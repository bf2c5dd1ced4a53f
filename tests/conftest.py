"""Shared fixtures: models built once per session (building is cheap; compiling is cached)."""
import os
from pathlib import Path

import pytest

from apogee_ctl import FlightModel, load_rocket

# The tests check what the compiled flight functions compute, not how fast they run: built at -O0
# they compile in about a third of -O3's time (a clean clone compiles every rocket the tests fly)
# and compute the same to the last bits but for the fused multiply-adds -march=native allows.
# The benchmarks (``apogee-ctl bench``) run at the package's default flags.
os.environ.setdefault("APOGEE_CTL_CFLAGS", "-O0")
# The same for the C flight computer and the closed loop's libraries (make reads $CFLAGS over the
# Makefiles' -O2; the cache keys name the flags): a study library builds in 12 s instead of 30 s,
# and a C-loop flight lands on the same apogee to the last digit (0.30 s of CPU instead of 0.08 s)
os.environ.setdefault("CFLAGS", "-O0")
# Under pytest-xdist each worker has a core of its own: the identification's mapped roll-outs run on
# one thread there (two threads a worker on two cores took 17 % more CPU and 17 % more time on
# tests/test_identify_clock.py: 57.8 s against 68.6 s of CPU). The thread map's own tests pass
# their threads explicitly (tests/test_identify_batched.py).
if os.environ.get("PYTEST_XDIST_WORKER"):
    import apogee_ctl.identify.rollout as _rollout
    _rollout.THREADS = 1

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
