"""The closed-loop study: every controller flown on the same dispersed flights with the same
sensor noise, on :class:`~apogee_ctl.studies.runner.StudyRunner` (this process, local processes or Dask).

The open-loop baselines (the seed's timer and the offline optimal schedule, both of the nominal
flight) are computed once, before the flights, and handed to every task; they and the reachable
band's full-brake flight need no flight computer and fly their tables directly.

The flights are the rocket file's spreads (its ``[dispersion]``, else the packaged typical ones)
with the structural errors of a study preset (:mod:`apogee_ctl.flight.presets`: ``nominal`` has none,
``realistic`` draws the drag curve's shape, the brake law, gusts, the motor, the sensors' and the
servo's errors), all on the truth side: the flight computer and the controllers keep the nominal
model and the sensors' data sheet.
"""
from __future__ import annotations

import time
from dataclasses import dataclass, replace

import numpy as np

from apogee_ctl.model.accept import rocket_config
from apogee_ctl.constants import TARGET_APOGEE_AGL_M
from apogee_ctl.model.dispersion import Dispersion, draw_samples
from apogee_ctl.model.dynamics import FlightModel
from apogee_ctl.errors import ModelError, SolverError
from apogee_ctl.fc_export import FC_PRECISION
from apogee_ctl.control.mpc import MpcSettings
from .presets import Preset, load_preset
from apogee_ctl.studies.runner import StudyRunner, worker_model
from apogee_ctl.model.simulate import simulate
from apogee_ctl.model.descent import descend
from .baselines import Baselines, full_brake_ramp, full_brake_schedule, nominal_baselines
from .loop import CONTROLLERS, fly, make_controller
from .results import StudyResult, study_from_rows
from .sensors import Faults, SensorOptions, axial_accelerometer
from .servo import ActuatorOptions, ServoOptions

__all__ = ["StudyOptions", "dispersed_samples", "fly_one", "run_study"]

@dataclass(frozen=True)
class StudyOptions:
    """What :func:`run_study` flies (everything but the dispersed parameters).

    Attributes
    ----------
    target : float
        Target apogee AGL [m].
    rate_hz : float
        Control rate [Hz].
    controllers : tuple
        Names from :data:`~apogee_ctl.flight.loop.CONTROLLERS`.
    sensors, actuator, faults, mpc : SensorOptions, ActuatorOptions, Faults, MpcSettings
        ``sensors`` is the sensors' data sheet: what the flight computer assumes, and the truth
        unless the preset draws sensor errors.
    keep_logs : bool
        Keep every MPC flight's log (for plots).
    preset : Preset
        The structural errors flown (:func:`~apogee_ctl.flight.presets.load_preset`; ``nominal``: none).
    dispersion : Dispersion, optional
        The parameter spreads; the rocket file's ``[dispersion]`` (else the packaged typical
        spreads) when omitted.
    servo : ServoOptions
        The servo's imperfections (truth side; the preset may draw them per flight).
    fc : str
        The MPC's flight computer: ``python``, or the generated C library flown with the whole
        loop in C (``c``: float64, ``c-float32``; :mod:`apogee_ctl.fc_export`).
    """

    target: float = TARGET_APOGEE_AGL_M
    rate_hz: float = 20.0
    controllers: tuple = CONTROLLERS
    sensors: SensorOptions = SensorOptions()
    actuator: ActuatorOptions = ActuatorOptions()
    faults: Faults = Faults()
    mpc: MpcSettings = MpcSettings()
    keep_logs: bool = False
    preset: Preset = load_preset("nominal")
    dispersion: Dispersion | None = None
    servo: ServoOptions = ServoOptions()
    fc: str = "python"


def dispersed_samples(model: FlightModel, runs: int, seed: int, preset: Preset | str = "nominal",
                      dispersion: Dispersion | None = None) -> np.ndarray:
    """``runs x n_params`` dispersed parameters of a study: the rocket's spreads (``dispersion``,
    its file's, or the packaged typical ones) with ``preset``'s structural errors."""
    preset = load_preset(preset) if isinstance(preset, str) else preset
    return draw_samples(model.cfg, preset.spreads(model.cfg, dispersion), runs, seed)[1]


def _account(fl) -> dict | None:
    return None if fl is None or fl.account is None else fl.account


def _landing(truth, p, fl) -> list | None:
    """``[t_landing [s], east, north [m], landing rate [m/s]]`` of a closed-loop flight flown on to
    the ground from its true apogee (a rocket with recovery devices), else None."""
    if not truth.cfg.recovery or fl is None or not fl.apogee_state:
        return None
    try:
        d = descend(truth, p, fl.apogee_state[0], fl.apogee_state[1:])
    except (SolverError, ModelError):
        return [float("nan")] * 4
    return [d.t_landing_s, d.landing_east_m, d.landing_north_m, d.landing_rate_mps]


def _record(apogee, fl=None, error="", keep_logs=False, landing=None) -> dict:
    d = {"apogee_m": apogee, "landing": landing, "step_ms": [] if fl is None else fl.step_ms.tolist(),
         "seed_ms": [] if fl is None else fl.seed_ms.tolist(), "fallbacks": 0 if fl is None else fl.fallbacks,
         "wall_s": 0.0 if fl is None else fl.wall_s, "error": error, "account": _account(fl)}
    if keep_logs and fl is not None:
        d["flight"] = fl
    return d


_OPEN: dict = {}     #: the study library's open-loop flights of a truth, per process


def _open_flights(model: FlightModel, truth: FlightModel, opts: "StudyOptions"):
    """The open-loop flights of the band's edges and the baselines in C
    (:class:`~apogee_ctl.fc_export.loop.OpenFlight` on the study library the C loop has built: the
    apogees of :func:`~apogee_ctl.model.simulate.simulate`, to its rounding) when the study flies the
    MPC in C; None for a study in Python (``simulate`` flies them)."""
    if opts.fc == "python" or "mpc" not in opts.controllers:
        return None
    from apogee_ctl.fc_export.loop import OpenFlight, study_library_path     # the C flight computer imports this package
    path = study_library_path(model, opts.target, opts.rate_hz, FC_PRECISION[opts.fc], opts.sensors, opts.actuator,
                              opts.mpc, truth)
    key = (str(path), id(truth))
    if key not in _OPEN:
        _OPEN.clear()
        _OPEN[key] = (OpenFlight(truth, library=path), truth)    # the model held: its id stays its own
    return _OPEN[key][0]


def fly_one(rocket, opts: StudyOptions, baselines: Baselines, seed: int, run_index: int, p,
            sensor_errors: dict | None = None, servo_errors: dict | None = None) -> dict:
    """All controllers on one dispersed flight (same sensor noise for the closed loops): a
    picklable task. ``rocket`` is a :class:`~apogee_ctl.model.config.RocketConfig` (its models are
    built once per process) or a :class:`~apogee_ctl.model.dynamics.FlightModel`; ``baselines`` holds
    the nominal flight's timer and offline schedules for the controllers that fly them;
    ``sensor_errors``/``servo_errors`` are this flight's draws of the preset's sensor and servo
    errors (truth side)."""
    gusts = opts.preset.needs_gusts
    if isinstance(rocket, FlightModel):
        model = worker_model(rocket.cfg) if rocket.gusts else rocket
        truth = rocket if rocket.gusts or not gusts else worker_model(rocket.cfg, gusts=True)
    else:
        model, truth = worker_model(rocket), worker_model(rocket, gusts=gusts)
    true_sensors = replace(opts.sensors, **(sensor_errors or {}))
    true_servo = replace(opts.servo, **(servo_errors or {}))
    out = {"run": run_index}
    open_c = _open_flights(model, truth, opts)
    def table(brake):
        return simulate(truth, p=p, brake=brake).apogee_agl_m if open_c is None else open_c.schedule(p, brake)
    try:
        if open_c is None:
            full, unbraked = full_brake_schedule(truth, p, opts.actuator)
        else:
            unbraked, t_open = open_c.unbraked(p, opts.actuator)
            full = full_brake_ramp(truth, t_open, opts.actuator)
        out["full_brakes"] = _record(table(full))
    except (SolverError, ModelError) as exc:
        out["full_brakes"], unbraked = _record(float("nan"), error=str(exc)), float("nan")
    out["unbraked_m"] = unbraked          # the band's upper edge, on the truth (its gusts included)
    accelerometer = None
    for name in opts.controllers:
        try:
            if name == "no_brakes":
                out[name] = _record(unbraked)
            elif name in ("timer", "offline"):
                out[name] = _record(table(baselines.schedule(name)))
            elif name == "mpc" and opts.fc != "python":
                from apogee_ctl.fc_export.loop import fly_loop      # the C flight computer imports this package
                fl = fly_loop(model, p, opts.target, opts.rate_hz, opts.sensors, opts.actuator, opts.faults,
                              seed=[int(seed), int(run_index)], precision=FC_PRECISION[opts.fc], mpc_settings=opts.mpc,
                              true_sensors=true_sensors, servo=true_servo, truth=truth)
                out[name] = _record(fl.apogee_agl_m, fl, keep_logs=opts.keep_logs)
            else:
                accelerometer = accelerometer or axial_accelerometer(truth)
                ctrl = make_controller(name, model, opts.target, opts.rate_hz, opts.mpc, opts.actuator, baselines)
                fl = fly(model, p, ctrl, opts.target, opts.rate_hz, true_sensors, opts.actuator, opts.faults,
                         seed=[int(seed), int(run_index)], accelerometer=accelerometer, servo=true_servo,
                         truth=truth, computer_sensors=opts.sensors)
                out[name] = _record(fl.apogee_agl_m, fl, keep_logs=opts.keep_logs, landing=_landing(truth, p, fl))
        except (SolverError, ModelError) as exc:
            out[name] = _record(float("nan"), error=str(exc))
    return out


def run_study(rocket, runs: int, seed: int = 0, opts: StudyOptions = StudyOptions(), workers: int | None = None,
              scheduler=None, progress=None) -> StudyResult:
    """Fly every controller on ``runs`` dispersed flights.

    Parameters
    ----------
    rocket : str, Path, RocketConfig or FlightModel
        The rocket (a shipped name, its TOML file, its config or its model; each worker builds its model once).
    runs, seed : int
        Number of flights and the seed of dispersions and noise.
    opts : StudyOptions
    workers : int, optional
        Local processes (default: the CPU count; 1 = in this process).
    scheduler : str or distributed.Client, optional
        A Dask scheduler address ``tcp://HOST:PORT`` or a client.
    progress : callable, optional
        Called with the number of finished runs.

    Returns
    -------
    StudyResult
    """
    cfg = rocket_config(rocket)
    model = worker_model(cfg)
    P = dispersed_samples(model, runs, seed, opts.preset, opts.dispersion)
    draws = {g: opts.preset.option_draws(g, runs, seed) for g in ("sensors", "servo")}
    per_flight = [tuple({k: float(v[i]) for k, v in draws[g].items()} for g in ("sensors", "servo")) for i in range(runs)]
    wanted = [n for n in ("timer", "offline") if n in opts.controllers]
    baselines, errors = nominal_baselines(model, opts.target, opts.actuator, wanted)
    opts = replace(opts, controllers=tuple(n for n in opts.controllers if n not in errors))
    if opts.fc != "python" and "mpc" in opts.controllers:      # build the C library once, before the workers
        from apogee_ctl.fc_export.loop import study_library_path   # the C flight computer imports this package
        study_library_path(model, opts.target, opts.rate_hz, FC_PRECISION[opts.fc], opts.sensors, opts.actuator, opts.mpc,
                           worker_model(cfg, gusts=opts.preset.needs_gusts))
    t0 = time.perf_counter()
    rows = []
    with StudyRunner(1 if runs == 1 else workers, scheduler, "command line") as runner:
        for row in runner.map(fly_one, (cfg, opts, baselines, seed), [(i, P[i], *per_flight[i]) for i in range(runs)], cfg):
            rows.append(row)
            if progress:
                progress(len(rows))
    return study_from_rows(rows, P, opts, seed, time.perf_counter() - t0, errors, model)
