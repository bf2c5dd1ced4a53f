"""Performance figures, each measured side by side with its baseline in this one process.

- one 6-DoF flight to apogee: ours (:func:`~apogee_ctl.model.simulate.simulate`, compiled RK4) against
  scipy ``solve_ivp`` (RK45, rtol = atol = 1e-8, split at burnout, terminal apogee event vz = 0)
  calling ``model.f`` at every right-hand-side evaluation, and against RocketPy on the same
  Calisto when ``rocketpy`` is installed (ours timed both right after each RocketPy flight, with
  the caches it emptied, and in blocks of back-to-back flights as a Monte Carlo loop runs them);
  for RORO1 (the seed's rocket) and Calisto (the RocketPy peer);
- a flight with a brake controller called at 100 Hz: ours against RocketPy's air brakes
  (``time_overshoot=False``) with the same control law on the same drag table;
- one open-loop flight in one compiled call against ``simulate`` and RocketPy, its physical limit,
  and every shipped rocket's chosen steps and their apogee error (:mod:`apogee_ctl.bench.bench_steps`);
- 10,000 dispersed open-loop flights batched on one thread and on every core, against the same
  flights one by one, with the physical limit (:mod:`apogee_ctl.bench.bench_batch`);
- a thrust curve of 100,000 rows against the shipped one (:mod:`apogee_ctl.bench.bench_curve`);
- 1000 dispersed flights (Monte Carlo on local processes);
- the design search of the shipped RORO1 with air brakes, plates and ballast and the joint search,
  500 flights on two processes against the 60 s goal (:mod:`apogee_ctl.bench.bench_design`).

Compile time (:data:`apogee_ctl.numerics.compiled.COMPILE_LOG`) and the first call are reported apart from
the medians. Speed is reported, never asserted; the apogees of ours and ``solve_ivp`` must agree.
"""
from __future__ import annotations

import inspect
import os
import statistics
import time
from dataclasses import replace
from importlib.metadata import version
from pathlib import Path

import numpy as np
from scipy.integrate import solve_ivp

from apogee_ctl.numerics import compiled
from .bench_batch import batch_figures, format_batch
from .bench_steps import format_steps, one_flight_figures, step_table
from .bench_curve import LONG_CURVE_ROWS, format_curve, long_curve_figures
from .bench_fc import fc_figures, format_fc
from .bench_study import format_study, study_figures
from .bench_design import design_figures, format_design
from .bench_descent import descent_figures
from apogee_ctl.model.config import AirBrakes, load_rocket
from apogee_ctl.model.dispersion import TYPICAL_DISPERSION, parse_dispersion
from apogee_ctl.model.dynamics import FlightModel
from apogee_ctl.errors import SolverError
from apogee_ctl.identify.bench import bench_sweep
from apogee_ctl.studies.montecarlo import run_montecarlo
from apogee_ctl.model.shipped import models_dir
from apogee_ctl.model.simulate import simulate
from apogee_ctl.model.tables import Table

__all__ = ["MODELS", "PEER_FILES", "peer_file", "CALISTO_ELEVATION_M", "COARSE_COAST_S", "TARGET_APOGEE_M", "BAND_M",
           "BLOCK", "pair", "solve_ivp_flight", "rocketpy_calisto", "rocketpy_flight", "PredictedApogeeBrake",
           "rocketpy_controller", "calisto_with_brakes", "flight_figures", "run_bench", "format_report"]

MODELS = models_dir()
PEER_FILES = {  # RocketPy's Calisto inputs: name in RocketPy's peer folder -> the shipped copy (models/data)
    "powerOffDragCurve.csv": "calisto_power_off_drag.csv",
    "powerOnDragCurve.csv": "calisto_power_on_drag.csv",
    "air_brakes_cd.csv": "calisto_air_brakes_cd.csv",
}


def peer_file(name: str, peer_dir=None) -> Path:
    """A RocketPy Calisto input: from ``peer_dir`` (or ``$APOGEE_CTL_PEER_DIR``) under RocketPy's
    file name when given, else the copy shipped in ``models/data`` (unchanged, MIT)."""
    d = peer_dir or os.environ.get("APOGEE_CTL_PEER_DIR")
    return Path(d) / name if d else MODELS / "data" / PEER_FILES[name]
CALISTO_ELEVATION_M = 1400.0  #: the peer's launch site [m]
COARSE_COAST_S = 0.04  #: coast step of the extra figure, when simulate offers ``dt_coast`` [s]
TARGET_APOGEE_M = 3000.0  #: the controllers' target [m AGL]
BAND_M = 200.0            #: predicted-apogee error giving full brakes [m]


BLOCK = 10  #: our flights timed back to back between two RocketPy flights


def pair(fa, na: int, fb, nb: int) -> tuple:
    """Time ``fa`` ``na`` times and ``fb`` ``nb`` times, interleaved evenly so that both see the
    same machine load. Returns ``(wall_a, cpu_a, out_a, wall_b, cpu_b, out_b)``, times in [s]."""
    slots = sorted([((i + 0.5) / na, 0) for i in range(na)] + [((j + 0.5) / nb, 1) for j in range(nb)])
    wall, cpu, outs = ([], []), ([], []), [None, None]
    for _, w in slots:
        t0, c0 = time.perf_counter(), time.process_time()
        outs[w] = (fa, fb)[w]()
        wall[w].append(time.perf_counter() - t0)
        cpu[w].append(time.process_time() - c0)
    return wall[0], cpu[0], outs[0], wall[1], cpu[1], outs[1]


def _ms(ts) -> float:
    return 1e3 * statistics.median(ts)


# ------------------------------------------------------------------------------ baselines
def solve_ivp_flight(model: FlightModel, p=None, rtol: float = 1e-8, atol: float = 1e-8, method: str = "RK45") -> dict:
    """The same flight with scipy ``solve_ivp`` on ``model.f`` (one CasADi call per evaluation).

    Integrated in two legs, pad to burnout and burnout to the terminal event vz = 0 (falling),
    so the thrust cut-off is a leg boundary; the pad's zero vertical speed never fires the event.

    Returns
    -------
    dict
        ``apogee_agl_m`` [m], ``t_apogee_s`` [s], ``nfev``.
    """

    p = model.p_default if p is None else np.asarray(p, float)
    u = np.zeros(model.nu)
    f, ivz, iz = model.f, model.index("vz"), model.index("z")

    def rhs(t, x):
        return np.array(f(t, x, u, p)).ravel()

    def apogee(t, x):
        return x[ivz]

    apogee.terminal, apogee.direction = True, -1
    tb = model.motor.burn_time_s
    s1 = solve_ivp(rhs, (0.0, tb), model.x0(p), method=method, rtol=rtol, atol=atol)
    if not s1.success:
        raise SolverError(f"solve_ivp {method} (boost) failed: {s1.message}")
    s2 = solve_ivp(rhs, (tb, 300.0), s1.y[:, -1], method=method, rtol=rtol, atol=atol, events=apogee)
    if s2.status != 1 or not len(s2.t_events[0]):
        raise SolverError(f"solve_ivp {method} (coast) reached no apogee: {s2.message}")
    return {"apogee_agl_m": float(s2.y_events[0][0][iz]), "t_apogee_s": float(s2.t_events[0][0]),
            "nfev": int(s1.nfev + s2.nfev)}


def rocketpy_calisto(controller=None, rate_hz: float = 100.0, peer_dir=None, latitude_deg=None, longitude_deg=None):
    """RocketPy's Calisto as described in its peer README (inputs: :func:`peer_file`), built with RocketPy's own API.

    ``controller``: a RocketPy air-brakes controller function (6 arguments); the air brakes use
    the peer's ``air_brakes_cd.csv`` (deployment level, Mach, Cd on the body cross-section).
    Returns ``(environment, rocket)``. Nozzle and throat radii (33 mm, 11 mm) and the rail
    buttons (+0.0818 m, -0.6182 m) are those of RocketPy's Calisto example (not in the README).
    The environment sits at ``latitude_deg``, ``longitude_deg`` (the rocket file's site; RocketPy's
    gravity depends on latitude: at 0 deg Calisto reaches 3309.5 m, at the site's 32.99 deg the
    published 3305.65 m).
    """
    from rocketpy import Environment, Rocket, SolidMotor

    env = Environment(elevation=CALISTO_ELEVATION_M, latitude=latitude_deg or 0.0, longitude=longitude_deg or 0.0)
    env.set_atmospheric_model(type="standard_atmosphere")
    motor = SolidMotor(
        thrust_source=str(MODELS / "motors" / "Cesaroni_M1670.eng"), dry_mass=1.815,
        dry_inertia=(0.125, 0.125, 0.002), nozzle_radius=33 / 1000, grain_number=5, grain_density=1815,
        grain_outer_radius=33 / 1000, grain_initial_inner_radius=15 / 1000, grain_initial_height=120 / 1000,
        grain_separation=5 / 1000, grains_center_of_mass_position=0.397, center_of_dry_mass_position=0.317,
        nozzle_position=0, burn_time=3.9, throat_radius=11 / 1000,
        coordinate_system_orientation="nozzle_to_combustion_chamber")
    rocket = Rocket(radius=0.0635, mass=14.426, inertia=(6.321, 6.321, 0.034),
                    power_off_drag=str(peer_file("powerOffDragCurve.csv", peer_dir)),
                    power_on_drag=str(peer_file("powerOnDragCurve.csv", peer_dir)),
                    center_of_mass_without_motor=0, coordinate_system_orientation="tail_to_nose")
    rocket.add_motor(motor, position=-1.373)
    rocket.set_rail_buttons(upper_button_position=0.0818, lower_button_position=-0.6182, angular_position=45)
    rocket.add_nose(length=0.55829, kind="von karman", position=1.160)
    rocket.add_trapezoidal_fins(n=4, root_chord=0.120, tip_chord=0.040, span=0.100, position=-1.168)
    rocket.add_tail(top_radius=0.0635, bottom_radius=0.0435, length=0.060, position=-1.313)
    if controller is not None:
        rocket.add_air_brakes(drag_coefficient_curve=str(peer_file("air_brakes_cd.csv", peer_dir)),
                              controller_function=controller, sampling_rate=rate_hz, clamp=True,
                              reference_area=None, override_rocket_drag=False)
    return env, rocket


def rocketpy_flight(env, rocket, time_overshoot: bool = True):
    """One RocketPy flight of ``rocket`` to apogee (rail 5.2 m, 85 deg, heading 0)."""
    from rocketpy import Flight
    return Flight(rocket=rocket, environment=env, rail_length=5.2, inclination=85, heading=0,
                  terminate_on_apogee=True, time_overshoot=time_overshoot)


def _level(t, z_agl, vz, t_burnout, g=9.80665):
    """The shared control law: deployment level from the drag-free predicted apogee."""
    if t < t_burnout:
        return 0.0
    return min(1.0, max(0.0, (z_agl + vz * abs(vz) / (2 * g) - TARGET_APOGEE_M) / BAND_M))


class PredictedApogeeBrake:
    """Our brake controller ``brake(t, x) -> angle [rad]`` with the shared control law."""

    def __init__(self, model: FlightModel):
        self.tb, self.theta_max = model.motor.burn_time_s, model.brake_angle_max_rad
        self.iz, self.ivz = model.index("z"), model.index("vz")
        self.calls = 0

    def __call__(self, t, x):
        self.calls += 1
        return _level(t, x[self.iz], x[self.ivz], self.tb) * self.theta_max


def rocketpy_controller(elevation_m: float, t_burnout: float, calls: list):
    """RocketPy's air-brakes controller function with the shared control law."""
    def controller(time, sampling_rate, state, state_history, observed_variables, air_brakes):
        calls[0] += 1
        air_brakes.deployment_level = _level(time, state[2] - elevation_m, state[5], t_burnout)
    return controller


def calisto_with_brakes(cfg):
    """Calisto with RocketPy's example air brakes: the peer's Cd(deployment level, Mach) table on
    the body cross-section, deployment level = brake angle / 60 deg (plates' geometry unused;
    the file's single row at level 1.1 is dropped: our table needs a grid, RocketPy clamps to 1)."""
    rows = np.loadtxt(peer_file("air_brakes_cd.csv"), delimiter=",", skiprows=1)
    rows = rows[rows[:, 0] <= 1.0]  # the file's one row at level 1.1 (Mach 0, Cd 0) is off the 0-1 range
    table = Table(("deployment_level", "mach", "cd"), tuple(tuple(map(float, r)) for r in rows),
                  str(peer_file("air_brakes_cd.csv")))
    ab = AirBrakes(count=3, width_m=0.05, height_m=0.03, position_m=1.8, cd0=1.0, max_angle_deg=60.0,
                   rate_deg_s=1e3)
    return cfg.with_changes(air_brakes=ab, aero=replace(cfg.aero, brake_drag_table=table))


def _have_rocketpy() -> bool:
    try:
        import rocketpy  # noqa: F401
    except ImportError:
        return False
    return True


# ------------------------------------------------------------------------------ the bench
def flight_figures(model: FlightModel, reps: int, ivp_reps: int) -> dict:
    """Ours against ``solve_ivp`` on one rocket: medians [ms], ratio and both apogees [m]."""
    t0 = time.perf_counter()
    simulate(model)
    first = time.perf_counter() - t0
    ts, cs, res, tsi, csi, ivp = pair(lambda: simulate(model), reps, lambda: solve_ivp_flight(model), ivp_reps)
    extra = {}
    if "dt_coast" in inspect.signature(simulate).parameters:  # the simulator's coarser coast option
        simulate(model, dt_coast=COARSE_COAST_S)
        tc, cc, rc, *_ = pair(lambda: simulate(model, dt_coast=COARSE_COAST_S), reps, lambda: None, 0)
        extra = {"coarse_coast_dt_s": COARSE_COAST_S, "flight_ms_median_coarse_coast": _ms(tc),
                 "apogee_coarse_coast_m": rc.apogee_agl_m}
    return {**extra,
        "rocket": model.cfg.name, "first_flight_ms": 1e3 * first,
        "flight_ms_median": _ms(ts), "solve_ivp_ms_median": _ms(tsi),
        "solve_ivp_over_ours": _ms(tsi) / _ms(ts),
        "flight_cpu_ms_median": _ms(cs), "solve_ivp_cpu_ms_median": _ms(csi),
        "apogee_ours_m": res.apogee_agl_m, "apogee_solve_ivp_m": ivp["apogee_agl_m"],
        "apogee_diff_m": res.apogee_agl_m - ivp["apogee_agl_m"],
        "t_apogee_ours_s": res.t_apogee_s, "t_apogee_solve_ivp_s": ivp["t_apogee_s"],
        "solve_ivp_nfev": ivp["nfev"], "reps": reps, "solve_ivp_reps": ivp_reps,
    }


def run_bench(quick: bool = False, rocket=None, log=print) -> dict:
    """Measure every figure; returns the JSON-ready dict (see the module docstring).

    Parameters
    ----------
    quick : bool
        Few repetitions, 8 Monte Carlo flights and no RocketPy controlled flight (whose key is then
        null with a note): a check that everything runs, not a measurement.
    rocket : path, optional
        Main rocket (default ``models/calisto.toml``, or RORO1 when that file is absent).
    log : callable
        Progress lines.
    """
    n0 = len(compiled.COMPILE_LOG)
    reps, ivp_reps = (3, 1) if quick else (30, 5)
    main_path = Path(rocket) if rocket else (MODELS / "calisto.toml" if (MODELS / "calisto.toml").is_file()
                                            else MODELS / "roro1.toml")
    out = {"quick": quick, "cpu_count": os.cpu_count(), "load_average_start": os.getloadavg()[0], "notes": []}

    log("RORO1: ours vs solve_ivp ...")
    roro1 = FlightModel.from_config(load_rocket(MODELS / "roro1.toml"))
    r1 = flight_figures(roro1, reps, ivp_reps)
    out["roro1"] = r1
    out["roro1_flight_ms_median"] = r1["flight_ms_median"]
    out["roro1_solve_ivp_ms_median"] = r1["solve_ivp_ms_median"]

    cfg = load_rocket(main_path)
    log(f"{cfg.name}: ours vs solve_ivp ...")
    main = FlightModel.from_config(cfg) if main_path.name != "roro1.toml" else roro1
    fm = r1 if main is roro1 else flight_figures(main, reps, ivp_reps)
    out["rocket"] = cfg.name
    out["main"] = fm
    for k in ("flight_ms_median", "solve_ivp_ms_median", "solve_ivp_over_ours", "apogee_ours_m",
              "apogee_solve_ivp_m", "apogee_diff_m"):
        out[k] = fm[k]

    have_rp = _have_rocketpy() and cfg.name == "Calisto"
    out["rocketpy_installed"] = _have_rocketpy()
    out["rocketpy_ms_median"] = out["apogee_rocketpy_m"] = out["rocketpy_over_ours"] = None
    out["flight_ms_median_blocks_beside_rocketpy"] = out["rocketpy_over_ours_back_to_back"] = None
    if have_rp:
        out["rocketpy_version"] = version("rocketpy")
        log("RocketPy Calisto flight ...")
        env, rk = rocketpy_calisto(latitude_deg=cfg.site.latitude_deg, longitude_deg=cfg.site.longitude_deg)
        rp_reps = 1 if quick else 5
        to, co, _, ts, cs, fl = pair(lambda: simulate(main), 3 * rp_reps, lambda: rocketpy_flight(env, rk), rp_reps)
        out["rocketpy_ms_median"] = _ms(ts)
        out["rocketpy_over_ours"] = _ms(ts) / _ms(to)  # against our flights timed alongside
        out["rocketpy_cpu_ms_median"] = _ms(cs)
        out["flight_ms_median_beside_rocketpy"] = _ms(to)
        out["apogee_rocketpy_m"] = float(fl.apogee - env.elevation)
        out["rocketpy_reps"] = rp_reps
        # the same, ours in blocks of back-to-back flights (as a Monte Carlo loop runs them):
        # one flight right after a RocketPy flight starts with the caches RocketPy emptied
        tb, *_ = pair(lambda: [simulate(main) for _ in range(BLOCK)], 3 * rp_reps, lambda: rocketpy_flight(env, rk), rp_reps)
        out["flight_ms_median_blocks_beside_rocketpy"] = _ms(tb) / BLOCK
        out["rocketpy_over_ours_back_to_back"] = _ms(ts) / out["flight_ms_median_blocks_beside_rocketpy"]
    elif not _have_rocketpy():
        out["notes"].append("rocketpy not installed: RocketPy figures null (pip install 'apogee-ctl[rocketpy]')")

    log(f"{cfg.name}: one open-loop flight in one compiled call, its steps and their error per rocket ...")
    rp_one = None
    if have_rp:
        env1, rk1 = rocketpy_calisto(latitude_deg=cfg.site.latitude_deg, longitude_deg=cfg.site.longitude_deg)

        def rp_one():
            return rocketpy_flight(env1, rk1)
    out["one_flight"] = one_flight_figures(main, pair, 10 if quick else 100, rp_one, 1 if quick else 5)
    out["steps"] = step_table(None if not quick else (main_path.stem,))

    n_batch = 200 if quick else 10_000
    log(f"{cfg.name}: {n_batch} dispersed open-loop flights batched ...")
    out["batch"] = batch_figures(main, n_batch, 20 if quick else 100)

    rows = 10_000 if quick else LONG_CURVE_ROWS
    log(f"{cfg.name}: a {rows}-row thrust curve against the shipped one ...")
    out["long_curve"] = long_curve_figures(cfg, rows, 3 if quick else 20, pair)

    # a brake controller at 100 Hz: ours on the braked variant of the main rocket
    log("controlled flights at 100 Hz ...")
    bcfg = calisto_with_brakes(cfg) if cfg.name == "Calisto" else (
        cfg if cfg.air_brakes else load_rocket(MODELS / "roro1_airbrakes.toml"))
    bmodel = FlightModel.from_config(bcfg)
    simulate(bmodel, brake=PredictedApogeeBrake(bmodel))
    ctrl = []

    def ours_controlled():
        ctrl.append(PredictedApogeeBrake(bmodel))
        return simulate(bmodel, brake=ctrl[-1], control_rate_hz=100.0)

    n_ours = 3 if quick else reps
    run_rp = have_rp and not quick
    n_rp = 3
    if run_rp:
        calls = [0]
        env, rk = rocketpy_calisto(rocketpy_controller(CALISTO_ELEVATION_M, main.motor.burn_time_s, calls), 100.0,
                                   latitude_deg=cfg.site.latitude_deg, longitude_deg=cfg.site.longitude_deg)
        log(f"RocketPy controlled flight at 100 Hz (x{n_rp}, slow) ...")
        ts, cs, res, tr, cr, fl = pair(ours_controlled, n_ours, lambda: rocketpy_flight(env, rk, time_overshoot=False), n_rp)
    else:
        ts, cs, res, *_ = pair(ours_controlled, n_ours, lambda: None, 0)
    out["controlled_rocket"] = bcfg.name + (" + RocketPy air brakes" if cfg.name == "Calisto" else "")
    out["controlled_flight_100hz_ms_median"] = _ms(ts)
    out["controlled_flight_100hz_cpu_ms_median"] = _ms(cs)
    out["controlled_apogee_ours_m"] = res.apogee_agl_m
    out["controlled_calls_ours"] = ctrl[-1].calls
    out["rocketpy_controlled_100hz_ms_median"] = out["controlled_apogee_rocketpy_m"] = None
    out["rocketpy_controlled_over_ours"] = None
    if run_rp:
        out["rocketpy_controlled_100hz_ms_median"] = _ms(tr)
        out["rocketpy_controlled_100hz_cpu_ms_median"] = _ms(cr)
        out["rocketpy_controlled_over_ours"] = _ms(tr) / out["controlled_flight_100hz_ms_median"]
        out["controlled_apogee_rocketpy_m"] = float(fl.apogee - env.elevation)
        out["controlled_calls_rocketpy"] = calls[0] // n_rp
        out["rocketpy_controlled_reps"] = n_rp
    elif have_rp:
        out["notes"].append("--quick: RocketPy's controlled flight (seconds each) skipped, its figure null")

    mc_runs = 8 if quick else 1000
    log(f"Monte Carlo, {mc_runs} flights on {os.cpu_count()} local processes ...")
    mc = run_montecarlo(cfg, parse_dispersion(TYPICAL_DISPERSION, "bench"), runs=mc_runs, seed=2026,
                        progress=False, descent=False)
    out["montecarlo_runs"] = mc_runs
    out["montecarlo_s"] = mc.wall_s
    out["montecarlo_1000_s"] = mc.wall_s if mc_runs == 1000 else None
    out["montecarlo_failed"] = mc.stats()["failed"]
    out["montecarlo_apogee_mean_m"] = mc.stats().get("apogee_mean_m")
    out["montecarlo_apogee_std_m"] = mc.stats().get("apogee_std_m")
    out["montecarlo_where"] = mc.where
    if cfg.recovery:   # the same flights on to the ground under the parachutes, against to apogee
        out["montecarlo_descent"] = descent_figures(cfg, 16 if quick else 1000, 1, log)

    rp_open = None
    if have_rp and not quick:
        env0, rk0 = rocketpy_calisto(latitude_deg=cfg.site.latitude_deg, longitude_deg=cfg.site.longitude_deg)

        def rp_open():
            return rocketpy_flight(env0, rk0)
    if quick:
        out["flight_computer"] = None
        out["notes"].append("--quick: the C flight computer's figures (library builds, a 500-flight study) skipped")
    else:
        out["flight_computer"] = fc_figures(quick, main, rp_open, pair, log)
    out["closed_loop_study"] = study_figures(quick, log=log)
    out["design"] = design_figures(quick, log=log)

    if quick:
        out["identify"] = None
        out["notes"].append("--quick: the identification sweep (seconds) skipped, its figure null")
    else:
        log("identification sweep of a 30 s, 100 Hz air-brake log ...")
        out["identify"] = bench_sweep(progress=False, say=lambda *a, **k: None)

    out["load_average_end"] = os.getloadavg()[0]
    log_new = compiled.COMPILE_LOG[n0:]
    out["compile"] = [{"function": n, "s": s, "cache_hit": h} for n, s, h in log_new]
    out["compile_s_total"] = float(sum(s for _, s, _ in log_new))
    return out


def format_report(r: dict) -> str:
    """The figures as a few printed lines: medians and ratios."""
    def f(v, unit="ms", nd=2):
        return "n/a" if v is None else f"{v:.{nd}f} {unit}"
    lines = [f"apogee-ctl bench{' (quick)' if r['quick'] else ''}: {r['cpu_count']} CPUs (load average "
             f"{r['load_average_start']:.1f} -> {r['load_average_end']:.1f}), medians",
             f"RORO1   one flight      ours {f(r['roro1']['flight_ms_median'])}   solve_ivp {f(r['roro1']['solve_ivp_ms_median'], nd=1)}"
             f"   ratio {r['roro1']['solve_ivp_over_ours']:.1f}x   apogee {r['roro1']['apogee_ours_m']:.3f} vs "
             f"{r['roro1']['apogee_solve_ivp_m']:.3f} m"]
    for key in ("roro1", "main"):
        m = r[key]
        if "flight_ms_median_coarse_coast" in m and (key == "roro1" or r["rocket"] != "RORO1"):
            lines.append(f"{m['rocket']:<8}with dt_coast = {m['coarse_coast_dt_s']} s: ours {f(m['flight_ms_median_coarse_coast'])}"
                         f"   apogee {m['apogee_coarse_coast_m']:.3f} m")
    if r["rocket"] != "RORO1":
        m = r["main"]
        lines.append(f"{r['rocket']:<8}one flight      ours {f(m['flight_ms_median'])}   solve_ivp {f(m['solve_ivp_ms_median'], nd=1)}"
                     f"   ratio {m['solve_ivp_over_ours']:.1f}x   apogee {m['apogee_ours_m']:.3f} vs {m['apogee_solve_ivp_m']:.3f} m")
    rp = r["rocketpy_ms_median"]
    lines.append(f"{r['rocket']:<8}RocketPy        {f(rp, nd=1)}" + (
        f"   ratio {r['rocketpy_over_ours']:.1f}x against ours right after it ({f(r['flight_ms_median_beside_rocketpy'])}), "
        f"{r['rocketpy_over_ours_back_to_back']:.1f}x against ours {BLOCK} back to back "
        f"({f(r['flight_ms_median_blocks_beside_rocketpy'])} each)   apogee {r['apogee_rocketpy_m']:.2f} m"
        if rp is not None else ""))
    rc = r["rocketpy_controlled_100hz_ms_median"]
    lines.append(f"100 Hz controller ({r['controlled_rocket']}): ours {f(r['controlled_flight_100hz_ms_median'])}"
                 f" (apogee {r['controlled_apogee_ours_m']:.1f} m)   RocketPy {f(rc, nd=0)}" + (
                     f"   ratio {r['rocketpy_controlled_over_ours']:.0f}x (apogee {r['controlled_apogee_rocketpy_m']:.1f} m)"
                     if rc is not None else ""))
    m = r["main"]
    lines.append(f"CPU time of this process (medians): {r['rocket']} ours {f(m['flight_cpu_ms_median'])}, solve_ivp "
                 f"{f(m['solve_ivp_cpu_ms_median'], nd=1)}, RocketPy {f(r.get('rocketpy_cpu_ms_median'), nd=1)}; "
                 f"100 Hz ours {f(r['controlled_flight_100hz_cpu_ms_median'], nd=1)}, RocketPy "
                 f"{f(r.get('rocketpy_controlled_100hz_cpu_ms_median'), nd=0)}")
    lines.append(f"Monte Carlo {r['montecarlo_runs']} flights: {r['montecarlo_s']:.2f} s on {r['montecarlo_where']}"
                 f" ({r['montecarlo_failed']} failed)")
    if r.get("montecarlo_descent"):
        d = r["montecarlo_descent"]
        lines.append(f"Monte Carlo {d['runs']} flights in this process: to apogee {d['to_apogee_s']:.2f} s, to the "
                     f"ground {d['to_ground_s']:.2f} s (x{d['ratio']:.2f})")
    i = r.get("identify")
    if i:
        lines.append(f"identify sweep: {i['candidates']} candidate fits on a {i['log_duration_s']:.1f} s 100 Hz log "
                     f"({i['samples']} samples) {i['sweep_s']:.1f} s ({i['sweep_cpu_s']:.1f} s CPU) = "
                     f"{i['ratio']:.0f}x one simulation ({i['simulate_s'] * 1e3:.1f} ms); "
                     f"{i['per_log_second_s']:.2f} s per log second (goal: a 30 s log in < {i['goal_s']:.0f} s); cause {i['cause']}")
    lines += format_steps(r.get("one_flight"), r.get("steps"))
    lines += format_batch(r.get("batch"))
    lines += format_curve(r.get("long_curve"))
    lines += format_fc(r.get("flight_computer") or {})
    lines += format_study(r.get("closed_loop_study"))
    lines += format_design(r.get("design"))
    hits = sum(c["cache_hit"] for c in r["compile"])
    lines.append(f"compile: {r['compile_s_total']:.2f} s for {len(r['compile'])} functions ({hits} from cache), apart from the medians")
    lines += [f"note: {n}" for n in r["notes"]]
    return "\n".join(lines)
