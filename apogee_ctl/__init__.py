"""apogee_ctl: hit a target apogee with air brakes.

One CasADi flight model (:mod:`apogee_ctl.model.dynamics`) serves the simulator, the brake-schedule
optimiser, the MPC, the linear stability analysis and the identification.

The top-level API, from a rocket file to its figures::

    cfg = load_rocket("models/roro1_airbrakes.toml")
    model = FlightModel.from_config(cfg)
    flight = simulate(model)                                   # pad to apogee
    plan = optimize_schedule(model, TARGET_APOGEE_AGL_M)      # the offline brake schedule
    mc = run_montecarlo(cfg, parse_dispersion(TYPICAL_DISPERSION), runs=100)
    study = run_study(cfg, runs=20)                            # MPC and baselines, closed loop
    report = build_report("models/roro1_airbrakes.toml")       # the flight-readiness report

:func:`build_report` and :func:`write_report` load the report (and matplotlib) on first use, so
that importing the package stays light; the identification is :func:`apogee_ctl.identify.identify`.

Every name is imported on first use, so that ``apogee-ctl`` starts (and answers Ctrl-C) before
CasADi is loaded.
"""
from .constants import TARGET_APOGEE_AGL_M   # a leaf module: imports nothing
from .errors import ModelError, ModelWarning, SolverError

__all__ = ["ActuatorOptions", "BrakeSchedule", "BrakeStep", "COMPETITION_DISPERSION", "Dispersion", "Estimate",
           "Faults", "FlightModel", "FlightResult", "ModelError", "ModelWarning", "MonteCarloResult",
           "RocketConfig", "SensorOptions", "SolverError", "StudyOptions", "StudyResult", "TARGET_APOGEE_AGL_M",
           "TYPICAL_DISPERSION",
           "build_report", "fly", "load_dispersion", "load_rocket", "make_controller",
           "optimize_schedule", "parse_dispersion", "run_montecarlo", "run_study", "simulate", "write_report"]
__version__ = "0.1.0"

_LAZY = {
    **dict.fromkeys(("RocketConfig", "load_rocket"), "model.config"),
    **dict.fromkeys(("COMPETITION_DISPERSION", "TYPICAL_DISPERSION", "Dispersion", "load_dispersion",
                     "parse_dispersion"), "model.dispersion"),
    "FlightModel": "model.dynamics",
    **dict.fromkeys(("ActuatorOptions", "Estimate", "Faults", "SensorOptions", "StudyOptions", "StudyResult", "fly",
                     "make_controller", "run_study"), "flight"),
    **dict.fromkeys(("MonteCarloResult", "run_montecarlo"), "studies.montecarlo"),
    "optimize_schedule": "control.optimize",
    **dict.fromkeys(("BrakeSchedule", "BrakeStep", "FlightResult", "simulate"), "model.simulate"),
    **dict.fromkeys(("build_report", "write_report"), "report"),
}


def __getattr__(name):
    if name in _LAZY:
        import importlib
        value = getattr(importlib.import_module(f".{_LAZY[name]}", __name__), name)
        globals()[name] = value
        return value
    raise AttributeError(f"module {__name__!r} has no attribute {name!r}")


def __dir__():
    return sorted(set(globals()) | set(__all__))
