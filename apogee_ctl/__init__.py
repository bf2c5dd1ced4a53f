"""apogee_ctl: hit a target apogee with air brakes.

One CasADi flight model (:mod:`apogee_ctl.dynamics`) serves the simulator, the brake-schedule
optimiser, the MPC, the linear stability analysis and the identification.
"""
from .config import RocketConfig, load_rocket
from .dynamics import FlightModel
from .errors import ModelError, SolverError

__all__ = ["FlightModel", "ModelError", "RocketConfig", "SolverError", "load_rocket"]
__version__ = "0.1.0"
