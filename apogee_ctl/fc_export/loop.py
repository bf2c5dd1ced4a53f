"""Closed-loop flights at C speed: the whole loop (truth, sensors, flight computer, servo) in C.

:func:`fly_loop` makes one call per flight into a library that holds the exported flight
computer (:mod:`apogee_ctl.fc_export.export`), the 6-DoF truth step generated from the same
model the Python simulator steps (``Stepper.step``, ``Stepper.partial``, the accelerometer's
output) and ``apc_loop.c``, the loop of :func:`apogee_ctl.model.simulate.simulate` with the sensors and
servo of :mod:`apogee_ctl.flight` (:class:`~apogee_ctl.flight.Sensors`, :class:`~apogee_ctl.flight.Servo`). The sensor noise is drawn here, from the
same generator and in the same order as the Python flight computer draws it, so a flight of one
seed sees the same noise in Python, in SIL and in the C loop.
"""
from __future__ import annotations

import ctypes
import math
import os
import time
from dataclasses import dataclass
from pathlib import Path

import casadi as ca
import numpy as np

from apogee_ctl.numerics.compiled import cached_build
from apogee_ctl.constants import TARGET_APOGEE_AGL_M
from apogee_ctl.model.dynamics import CEILING_AGL_M, FlightModel
from apogee_ctl.errors import ModelError, SolverError
from apogee_ctl.flight.baselines import deployment_time
from apogee_ctl.flight.loop import PAD_S, ClosedLoopFlight, pad_times
from apogee_ctl.flight.sensors import Faults, SensorOptions, axial_accelerometer
from apogee_ctl.flight.servo import LOAD_REF_PA, ActuatorOptions, ServoOptions
from apogee_ctl.control.mpc import MpcSettings
from apogee_ctl.model.plausibility import RATE_DIVERGED_RAD_S, SPEED_DIVERGED_MPS
from apogee_ctl.model.simulate import (DT_S, RAIL, BrakeStep, Stepper, boost_span, coast_substeps, open_loop_steps,
                                     simulate, stepper)
from .export import _template, build, export_flight_computer
from .functions import _symbolic
from .sources import source_key

__all__ = ["STATUS", "FlightOpts", "LoopOpts", "coast_step", "truth_functions", "TRUTH_MAKE", "study_library_path",
           "flight_opts", "draw_noise", "fly_loop", "truth_library_path", "OpenFlight", "OpenFlights"]

#: Status codes of ``apc_fly``.
STATUS = {0: "ok", 1: "noise exhausted", 2: "the state became non-finite", 3: "the flight leaves the model's atmosphere",
          4: "no apogee within t_max", 5: "the rocket does not leave the pad", 6: "the flight diverged numerically"}

class FlightOpts(ctypes.Structure):
    """``apc_flight_opts``: how the truth is stepped (apc_flight.h)."""

    _fields_ = [(n, ctypes.c_double) for n in ("dt_boost", "h_coast", "burn_s", "t_max_s", "ceiling_m", "period_s",
                                                 "speed_diverged", "rate_diverged")] + \
               [(n, ctypes.c_int) for n in ("n_boost", "per", "iz", "ivz", "nu", "stretched", "k_rail0", "k_rail1")] + \
               [("t_grid", ctypes.POINTER(ctypes.c_double))]


class LoopOpts(ctypes.Structure):
    """``apc_loop_opts``: the truth's stepping, the sensors, the faults and the true servo (apc_loop.c)."""

    _fields_ = [("f", FlightOpts)] + [(n, ctypes.c_double) for n in (
        "baro_sigma", "baro_quantum", "baro_lag", "baro_wake_cp_per_deg", "static_port_cp_mach2", "accel_sigma",
        "accel_bias", "accel_lag", "latency", "att_sigma", "att_drift", "g0", "dropout_prob", "spike_prob", "spike_m",
        "stuck_at_s", "baro_bias_per_deg", "baro_dead_at_s", "accel_dead_at_s", "rate_max", "servo_lag", "theta_max",
        "servo_latency", "dead_band", "backlash", "load_rate_loss", "load_ref_pa")] + [("n_pad", ctypes.c_int),
                                                                                     ("replays", ctypes.c_int)]


class _Out(ctypes.Structure):
    _fields_ = [("apogee_m", ctypes.c_double), ("t_apogee_s", ctypes.c_double), ("calls", ctypes.c_int),
                ("status", ctypes.c_int), ("fallbacks", ctypes.c_int), ("rejected", ctypes.c_int),
                ("step_s_max", ctypes.c_double), ("step_s_sum", ctypes.c_double)]


def coast_step(rate_hz: float, h: float = 0.04) -> tuple[float, int]:
    """The simulator's coast step with a flight computer at ``rate_hz`` and the calls' spacing in
    steps (:func:`apogee_ctl.model.simulate.simulate`: the step divides the control period)."""
    period = 1.0 / rate_hz
    dt_coast = period / max(1, math.ceil(period / h - 1e-9))
    return dt_coast, max(1, int(round(1.0 / (rate_hz * dt_coast))))


def truth_functions(model, h: float) -> list:
    """The truth's generated functions: boost and coast RK4 steps (their size an input: one boost
    step for the burn's grid and a stretched burn's), the boost step split where it leaves the
    rail, the partial step, the axial specific force, the air's density (the servo's load), the
    coast step with the brakes' angle linear across it (a brake schedule's flight); all
    from the same model the Python simulator compiles, with its gust field when ``model`` has one."""
    with _symbolic():
        sym = FlightModel.from_config(model.cfg, gusts=model.gusts)
        st = Stepper(sym, 0.01, False, h)
        z = ca.SX.sym("z")
        density = ca.Function("density", [z], [sym.atmosphere.density(ca.fmax(z, 0.0))])
        fns = [st.step(False), st.step(True), st.step(RAIL), st.partial(), axial_accelerometer(sym), density,
               st.step_ramp(True)]
    names = ("apc_truth_boost", "apc_truth_coast", "apc_truth_rail", "apc_truth_partial", "apc_truth_accel_axial",
             "apc_truth_density", "apc_truth_coast_ramp")
    return [_renamed(f, n) for n, f in zip(names, fns)]


def _renamed(f: ca.Function, name: str) -> ca.Function:
    ins = f.mx_in()
    return ca.Function(name, ins, f.call(ins))


def _write_truth(model, h, folder: Path) -> None:
    fns = truth_functions(model, h)
    cg = ca.CodeGenerator("apc_truth.c", {"with_header": False, "casadi_real": "double", "casadi_int": "int"})
    for f in fns:
        cg.add(f)
    cg.generate(str(folder) + "/")
    lines = ["/* apc_truth.h: the 6-DoF truth's generated functions (double precision). */", "#ifndef APC_TRUTH_H",
             "#define APC_TRUTH_H"]
    for f in fns:
        lines.append(f"int {f.name()}(const double** arg, double** res, int* iw, double* w, int mem);")
    for k, v in (("ARG", max(f.sz_arg() for f in fns)), ("RES", max(f.sz_res() for f in fns)),
                 ("IW", max(f.sz_iw() for f in fns)), ("W", max(f.sz_w() for f in fns))):
        lines.append(f"#define APC_TRUTH_SZ_{k} {v}")
    (folder / "apc_truth.h").write_text("\n".join(lines + ["#endif", ""]))
    for name in ("apc_flight.c", "apc_flight.h", "apc_loop.c"):
        (folder / name).write_text(_template(name))
    mk = folder / "Makefile"
    head = mk.read_text() if mk.exists() else "CC ?= gcc\nCFLAGS ?= -O2\nPIC ?= -fPIC\n"
    mk.write_text(head + TRUTH_MAKE)


#: Makefile rules of the truth (double precision whatever the flight computer's precision)
TRUTH_MAKE = """
TRUTH_OBJS = apc_truth.o apc_flight.o

apc_truth.o: apc_truth.c
\t$(CC) $(CFLAGS) -ffp-contract=off $(PIC) -c $< -o $@

apc_flight.o: apc_flight.c apc_flight.h apc_truth.h
\t$(CC) $(CFLAGS) -ffp-contract=off $(PIC) -c $< -o $@

apc_loop.o: apc_loop.c apc_flight.h apc_fc.h apc_constants.h
\t$(CC) $(CFLAGS) -ffp-contract=off $(PIC) -c $< -o $@

libapc_truth.so: $(TRUTH_OBJS)
\t$(CC) -shared -o $@ $(TRUTH_OBJS) -lm

libapc_study.so: $(OBJS) $(TRUTH_OBJS) apc_loop.o
\t$(CC) -shared -o $@ $(OBJS) $(TRUTH_OBJS) apc_loop.o -lm

study: libapc_study.so libapc_fc.a

truth: libapc_truth.so
"""


def study_library_path(model, target=TARGET_APOGEE_AGL_M, rate_hz=20.0, precision="float64", sensors=None, actuator=None,
                       mpc_settings: MpcSettings = MpcSettings(), truth: FlightModel | None = None) -> Path:
    """The built study library (flight computer + truth + loop), cached like the SIL library; the
    flight computer is ``model``'s, the truth ``truth``'s (``model`` when omitted; a model with the
    gust field flies the flight's gusts)."""
    sensors, actuator = sensors or SensorOptions(), actuator or ActuatorOptions()
    truth = model if truth is None else truth
    key = source_key(model, target, rate_hz, precision, sensors, actuator, mpc_settings)
    gusts = "_gusts" if truth.gusts else ""

    def write(folder):
        export_flight_computer(model, folder, target, rate_hz, precision, sensors, actuator, mpc_settings)
        _write_truth(truth, coast_step(rate_hz)[0], folder)
    return _cached_build(f"fcloop_{precision}{gusts}_{key}", "study", write) / "libapc_study.so"


def _cached_build(name: str, target: str, write) -> Path:
    """The verified cache folder of ``name`` (:func:`apogee_ctl.numerics.compiled.cached_build`,
    keyed by ``name``, the inputs that determine the generated sources, and the compiler command):
    on a miss or a library that does not match its stored hash, ``write(folder)`` then
    ``make target`` there."""
    def write_and_build(folder):
        write(folder)
        build(folder, target=target)
    # make keeps its built-in CC (cc) over the Makefile's `CC ?= gcc`: the key names the compiler make runs
    return cached_build(name, name.encode(), write_and_build, (f"libapc_{target}.so",), cc="cc", flags=("-O2",))


_LIBS: dict = {}
_CALLS: dict = {}          #: (rocket, rate) -> most calls a flight needed so far (sizes the noise drawn)


def _load(path):
    if str(path) not in _LIBS:
        lib = ctypes.CDLL(str(path))
        dp = ctypes.POINTER(ctypes.c_double)
        lib.apc_fly.argtypes = [ctypes.POINTER(LoopOpts), dp, dp, dp, dp, ctypes.c_int, ctypes.POINTER(_Out), dp, ctypes.c_int]
        lib.apc_fly.restype = ctypes.c_int
        _LIBS[str(path)] = lib
    return _LIBS[str(path)]


def flight_opts(model, h: float, t_max: float = 300.0, period_s: float = 0.0, per: int = 0, p=None,
                dt: float = DT_S) -> FlightOpts:
    """How the truth is stepped: the boost on the grid of :func:`~apogee_ctl.model.simulate.stepper`
    at ``dt`` (its boundaries, held by the cached stepper, are what ``t_grid`` points to), coast
    steps of ``h`` [s]; the full model's span is the burn time, or for parameters ``p`` whose burn
    is stretched the span the simulator gives them (:func:`~apogee_ctl.model.simulate.boost_span`:
    the motor still burns after its nominal burnout; the step size is an input of the boost's
    step, so one generated step serves both grids)."""
    span = None if p is None else boost_span(model, p)
    g = stepper(model, dt, True, h, boost_s=span).grid
    o = FlightOpts(dt_boost=float(g.boost_steps.max()), h_coast=h, burn_s=g.t_boost, t_max_s=t_max,
                   ceiling_m=CEILING_AGL_M, period_s=period_s, speed_diverged=SPEED_DIVERGED_MPS,
                   rate_diverged=RATE_DIVERGED_RAD_S, n_boost=g.n_boost, per=per, iz=model.index("z"),
                   ivz=model.index("vz"), nu=model.nu, stretched=int(span is not None), k_rail0=g.rail_steps[0],
                   k_rail1=g.rail_steps[1], t_grid=g.boost.ctypes.data_as(ctypes.POINTER(ctypes.c_double)))
    o._grid = g.boost    # keep the boundaries alive with the options
    return o


def draw_noise(seed, calls: int) -> tuple[np.ndarray, np.ndarray]:
    """``calls`` x 5 normals and ``calls`` x 6 uniforms, drawn as the Python flight computer draws
    them (one ``standard_normal(5)`` and one ``uniform(size=6)`` per call, from ``default_rng(seed)``)."""
    rng = np.random.default_rng(seed)
    nrm, uni = np.empty((calls, 5)), np.empty((calls, 6))
    normal, uniform = rng.standard_normal, rng.random     # uniform(size=6) on [0, 1) is random(6), bit for bit
    for i in range(calls):
        normal(out=nrm[i])
        uniform(out=uni[i])
    return nrm, uni


def fly_loop(model, p_true, target, rate_hz=20.0, sensors=None, actuator=None, faults=None, seed=0,
             precision="float64", mpc_settings: MpcSettings = MpcSettings(), t_max=300.0, true_sensors=None,
             servo: ServoOptions | None = None, truth: FlightModel | None = None, pad_s: float = PAD_S,
             replays: int = 1):
    """One closed-loop flight, the whole loop in C (one call); a
    :class:`~apogee_ctl.flight.ClosedLoopFlight` whose ``step_ms`` are the C flight
    computer's unlocked steps and whose log holds ``t``, ``brake_angle_cmd_rad``, ``brake_angle_rad``, ``locked``,
    ``step_s`` (each call's thread CPU time [s]) and ``has_plan`` (1 from the step the first plan is made).
    ``sensors`` are the flight computer's (data sheet), ``true_sensors`` the flight's (``sensors`` when omitted);
    ``servo`` the true servo's imperfections; ``truth`` the model flown as the truth (``model`` when
    omitted; with the gust field for a flight with turbulence), as :func:`apogee_ctl.flight.fly` takes them.
    The flight starts ``pad_s`` [s] at rest on the rail before the ignition (not in the log), as
    :func:`apogee_ctl.flight.fly`. ``replays`` > 1 runs each call of ``apc_step`` that many times from
    the same state (``apc_state_save``/``apc_state_load``) and logs the least of their times: the
    step's own cost, without the preemptions of a shared host."""
    ao, fa, sv = actuator or ActuatorOptions(), faults or Faults(), servo or ServoOptions()
    truth = model if truth is None else truth
    lib = _load(study_library_path(model, target, rate_hz, precision, sensors or SensorOptions(), ao, mpc_settings, truth))
    so = true_sensors or sensors or SensorOptions()
    if so.barometer != "height":
        raise ModelError("closed loop in C", "sensors.barometer", "the C loop's barometer gives a height; "
                         "fly a pressure barometer with the Python sensors (flight.fly, fc_export.sil.fly_c)")
    h, per = coast_step(rate_hz)
    rate = ao.rate_rad_s(model)
    def never(v):
        return float("nan") if v is None else v
    p = np.ascontiguousarray(p_true, dtype=float)
    o = LoopOpts(f=flight_opts(truth, h, t_max, 1.0 / rate_hz, per, p), baro_sigma=so.baro_sigma_m,
                 baro_quantum=so.baro_quantum_m, baro_lag=so.baro_lag_s, baro_wake_cp_per_deg=so.baro_wake_cp_per_deg,
                 static_port_cp_mach2=so.static_port_cp_mach2, accel_sigma=so.accel_sigma_mps2,
                 accel_bias=so.accel_bias_mps2, accel_lag=so.accel_lag_s, latency=so.latency_s,
                 att_sigma=so.attitude_sigma_rad, att_drift=so.attitude_drift_rad_s,
                 g0=float(model.atmosphere.gravity(0.0)), dropout_prob=fa.dropout_prob, spike_prob=fa.spike_prob,
                 spike_m=fa.spike_m, stuck_at_s=never(fa.stuck_at_s), baro_bias_per_deg=fa.baro_brake_bias_m_per_deg,
                 baro_dead_at_s=never(fa.baro_dead_at_s), accel_dead_at_s=never(fa.accel_dead_at_s), rate_max=rate,
                 servo_lag=ao.lag_s, theta_max=model.brake_angle_max_rad, servo_latency=sv.latency_s,
                 dead_band=math.radians(sv.dead_band_deg), backlash=math.radians(sv.backlash_deg),
                 load_rate_loss=sv.load_rate_loss, load_ref_pa=LOAD_REF_PA, n_pad=len(pad_times(pad_s, rate_hz)),
                 replays=int(replays))
    x0 = np.ascontiguousarray(truth.x0(p), dtype=float)
    key = (model.cfg.name, rate_hz)
    calls = (int(1.25 * _CALLS[key]) + 20 if key in _CALLS else int(rate_hz * 40) + 200) + o.n_pad
    dp = ctypes.POINTER(ctypes.c_double)
    t0 = time.perf_counter()
    while True:
        nrm, uni = draw_noise(seed, calls)
        log = np.zeros((calls, 6))
        out = _Out()
        rc = lib.apc_fly(ctypes.byref(o), p.ctypes.data_as(dp), x0.ctypes.data_as(dp), nrm.ctypes.data_as(dp),
                         uni.ctypes.data_as(dp), calls, ctypes.byref(out), log.ctypes.data_as(dp), calls)
        if rc != 1 or calls * (1.0 / rate_hz) > t_max + 1.0:
            break
        calls *= 2
    wall = time.perf_counter() - t0
    if rc == 0:
        _CALLS[key] = max(_CALLS.get(key, 0), out.calls)
    if rc != 0:
        raise SolverError(f"closed-loop flight in C failed: {STATUS.get(rc, rc)} (rocket {model.cfg.name})")
    log = log[:out.calls]
    unlocked = log[:, 4] == 0
    L = {"t": log[:, 0], "brake_angle_cmd_rad": log[:, 1], "brake_angle_rad": log[:, 2], "locked": log[:, 4],
         "step_s": log[:, 3], "has_plan": log[:, 5]}
    return ClosedLoopFlight("mpc", out.apogee_m, out.apogee_m - target, 1e3 * log[unlocked, 3], np.zeros(0),
                            int(out.fallbacks), wall, L)


# ------------------------------------------------------------------------------ open loop
def truth_library_path(model, h: float = 0.04) -> Path:
    """The built truth-only library (``apc_fly_open``: pad to apogee in one call) of ``model``,
    cached (its gust field when ``model`` has one); one for every coast step ``h`` [s] (the steps
    are inputs of its functions)."""
    key = source_key(model, 0.0, 0.0, "truth", None, None, MpcSettings())   # the steps are inputs: one library for every h
    return _cached_build(f"truth{'_gusts' if model.gusts else ''}_{key}", "truth", lambda folder: _write_truth(model, h, folder)) / "libapc_truth.so"


@dataclass(frozen=True)
class OpenFlights:
    """Open-loop flights flown together (:meth:`OpenFlight.many`).

    Attributes
    ----------
    apogee_agl_m : ndarray
        Apogee of each flight [m above the pad]; NaN where it failed.
    t_apogee_s : ndarray
        Its time [s after ignition]; NaN where it failed.
    status : ndarray
        0, or the C truth's failure (:data:`STATUS`) of each flight [-].
    """

    apogee_agl_m: np.ndarray
    t_apogee_s: np.ndarray
    status: np.ndarray

    def failures(self) -> dict:
        """Flight index -> what failed (:data:`STATUS`), for the flights that did not reach apogee."""
        return {int(i): STATUS.get(int(c), int(c)) for i, c in enumerate(self.status) if c}


class OpenFlight:
    """``OpenFlight(model)(p, brake_rad) -> (apogee [m], t_apogee [s])``: the flight from the pad
    to apogee in one compiled call (brakes held at ``brake_rad`` after burnout), on the steps an
    open-loop :func:`~apogee_ctl.model.simulate.simulate` flies (the rocket's own, chosen from its
    error) or, given ``h``, with boost steps of at most 0.01 s and coast steps of ``h`` [s] (a
    closed loop's). The C truth steps the coast without substeps. ``library``: a built library
    holding ``apc_fly_open`` (the study library does)."""

    def __init__(self, model, h: float | None = None, t_max: float = 300.0, library=None):
        dt, h = open_loop_steps(model) if h is None else (DT_S, h)
        path = library or truth_library_path(model, h)
        self.lib = ctypes.CDLL(str(path))
        dp = ctypes.POINTER(ctypes.c_double)
        self.lib.apc_fly_open.argtypes = [ctypes.POINTER(FlightOpts), dp, dp, ctypes.c_double, dp, dp]
        self.lib.apc_fly_open.restype = ctypes.c_int
        self.model, self.h, self.t_max, self.dt = model, h, t_max, dt
        self._opts = {None: flight_opts(model, h, t_max, dt=dt)}     # per boost span (a stretched burn's grid)
        self.steps = (self._opts[None].n_boost, h)
        self._out = (ctypes.c_double * 2)()

    def __call__(self, p=None, brake_rad: float = 0.0):
        p = np.ascontiguousarray(self.model.p_default if p is None else p, dtype=float)
        x0 = np.ascontiguousarray(self.model.x0(p), dtype=float)
        dp = ctypes.POINTER(ctypes.c_double)
        a, t = ctypes.c_double(), ctypes.c_double()
        span = boost_span(self.model, p)
        if span not in self._opts:
            self._opts[span] = flight_opts(self.model, self.h, self.t_max, p=p, dt=self.dt)
        opts = self._opts[span]
        rc = self.lib.apc_fly_open(ctypes.byref(opts), p.ctypes.data_as(dp), x0.ctypes.data_as(dp), brake_rad,
                                   ctypes.byref(a), ctypes.byref(t))
        if rc != 0:
            raise SolverError(f"open-loop flight in C failed: {STATUS.get(rc, rc)} (rocket {self.model.cfg.name})")
        return a.value, t.value

    def schedule(self, p, brake) -> float:
        """The apogee [m above the pad] of the flight on a brake table (``BrakeSchedule`` or
        ``BrakeStep``), the number :func:`~apogee_ctl.model.simulate.simulate` gives it: on its
        steps (:func:`~apogee_ctl.model.simulate.open_loop_steps` of a schedule), the table's angles at the steps'
        ends (to the table's last point, held after it) and linear across each coast step, in one
        call of ``apc_fly_ramp``. A table that moves the brakes in the boost, a coast step that
        needs substeps at burnout (:func:`~apogee_ctl.model.simulate.coast_substeps`) or a flight
        the C truth does not bring to apogee is flown by ``simulate`` itself (its error raised as
        it raises it).

        Parameters
        ----------
        p : array_like
            The flight's parameters [SI units of the model's ``param_names``].
        brake : BrakeSchedule or BrakeStep
            The table.

        Returns
        -------
        float
            Apogee [m above the pad].
        """
        out = self._ramp(p, brake, open_loop_steps(self.model, schedule=True))
        return simulate(self.model, p=p, brake=brake).apogee_agl_m if out is None else out[0]

    def unbraked(self, p, actuator: ActuatorOptions = ActuatorOptions()) -> tuple[float, float]:
        """The flight with the brakes shut on the rocket's own steps, as :func:`~apogee_ctl.model.simulate.simulate`
        flies it, and the first instant it lets the brakes open
        (:func:`apogee_ctl.flight.baselines.deployment_time`: the first sample past burnout and the
        settle time whose Mach number is within the lockout's), in one call; flown by ``simulate``
        where :meth:`schedule` would be.

        Parameters
        ----------
        p : array_like
            The flight's parameters [SI units of the model's ``param_names``].
        actuator : ActuatorOptions
            The lockout (settle time, Mach limit).

        Returns
        -------
        tuple
            ``(apogee [m above the pad], the instant [s after ignition]; the apogee's when none)``.
        """
        t_from = self.model.motor.burn_time_s + actuator.settle_s
        out = self._ramp(p, None, (self.dt, self.h), t_from, actuator.mach_limit)
        if out is not None:
            return float(out[0]), float(out[2])
        r = simulate(self.model, p=p)
        return r.apogee_agl_m, deployment_time(self.model, r, actuator)

    def _ramp(self, p, brake, steps, t_from: float = math.inf, mach_limit: float = 0.0):
        """``apc_fly_ramp`` on ``steps`` (``(dt, h)``) with ``brake``'s angles (None: shut); None
        where :meth:`schedule` says ``simulate`` flies it."""
        p = np.ascontiguousarray(p, dtype=float)
        dt, h = steps
        key = (dt, h, boost_span(self.model, p))
        if key not in self._opts:
            self._opts[key] = flight_opts(self.model, h, self.t_max, p=p, dt=dt)
        o = self._opts[key]
        nb = o.n_boost
        if brake is None:
            angle = np.zeros(1)
        else:
            t_last = float(brake.t_on_s if isinstance(brake, BrakeStep) else brake.t_s[-1])   # held from there on
            k_last = max(int(math.ceil((t_last - o.burn_s) / h)), 0) + 2
            angle = np.ascontiguousarray(brake.angles(np.concatenate([o._grid, o.burn_s + np.arange(1, k_last) * h])))
            if np.any(angle[:nb + 1] != 0.0):
                return None
        dp = ctypes.POINTER(ctypes.c_double)
        fly = self.lib.apc_fly_ramp
        fly.argtypes = [ctypes.POINTER(FlightOpts), dp, dp, ctypes.c_int, ctypes.c_int, dp, ctypes.c_int, dp, dp, dp]
        fly.restype = ctypes.c_int
        x0 = np.ascontiguousarray(self.model.x0(p), dtype=float)
        limits = np.array([t_from, mach_limit])
        out, xb = np.array([np.nan, np.nan, np.nan]), np.zeros(len(x0))
        args = (angle.ctypes.data_as(dp), len(angle), limits.ctypes.data_as(dp), out.ctypes.data_as(dp), xb.ctypes.data_as(dp))
        if fly(ctypes.byref(o), p.ctypes.data_as(dp), x0.ctypes.data_as(dp), 0, 0, *args) != 8:
            return None             # the boost failed: simulate says how
        # the coast kept stable on its fastest mode at burnout, as simulate keeps it
        subs = coast_substeps(self.model, xb, o.burn_s, np.r_[angle[min(nb, len(angle) - 1)], np.zeros(self.model.nu - 1)], p, h)
        x1 = xb.copy()
        if fly(ctypes.byref(o), p.ctypes.data_as(dp), x1.ctypes.data_as(dp), nb, subs, *args) != 0:
            return None
        return out

    def many(self, P, brake_rad: float = 0.0, threads: int | None = None) -> OpenFlights:
        """Every row of ``P`` flown from the pad to apogee, each group of flights of one boost span
        (a stretched burn's grid) in one call of the C loop ``apc_fly_open_many``, split over
        ``threads`` threads (the C truth's work arrays are per thread; the call releases the
        interpreter's lock). The apogees are those of :meth:`__call__` on each row, bit for bit,
        whatever the threads.

        Parameters
        ----------
        P : array_like
            Parameters of each flight, ``(n, n_params)`` [SI units of the model's ``param_names``].
        brake_rad : float
            Brake angle held after burnout [rad].
        threads : int, optional
            Threads [-]; default the machine's cores.

        Returns
        -------
        OpenFlights
            Apogees, their times and each flight's status (a failed flight's apogee is NaN).
        """
        from concurrent.futures import ThreadPoolExecutor
        P = np.ascontiguousarray(np.atleast_2d(np.asarray(P, dtype=float)))
        n, npar = P.shape
        if npar != len(self.model.p_default):
            raise ModelError("flights", "P", f"expected {len(self.model.p_default)} parameters a row, got {npar}")
        X0 = np.ascontiguousarray(np.array(self.model.x0_fn.map(n)(P.T)).T.reshape(n, -1))
        spans = [boost_span(self.model, P[i]) for i in range(n)] if n else []
        apogee, t_ap = np.full(n, np.nan), np.full(n, np.nan)
        status = np.zeros(n, dtype=np.intc)
        threads = max(1, min(threads or os.cpu_count() or 1, max(n, 1)))
        dp, ip = ctypes.POINTER(ctypes.c_double), ctypes.POINTER(ctypes.c_int)
        fly = self.lib.apc_fly_open_many
        fly.argtypes = [ctypes.POINTER(FlightOpts), ctypes.c_int, ctypes.c_int, dp, dp, ctypes.c_double, dp, dp, ip]
        fly.restype = ctypes.c_int
        jobs = []
        for span in dict.fromkeys(spans):
            rows = np.array([i for i in range(n) if spans[i] == span])
            if span not in self._opts:
                self._opts[span] = flight_opts(self.model, self.h, self.t_max, p=P[rows[0]], dt=self.dt)
            for part in np.array_split(rows, min(threads, len(rows))):
                jobs.append((self._opts[span], part))

        def run(job):
            opts, rows = job
            Pi, Xi = np.ascontiguousarray(P[rows]), np.ascontiguousarray(X0[rows])
            a, t, st = np.empty(len(rows)), np.empty(len(rows)), np.empty(len(rows), dtype=np.intc)
            fly(ctypes.byref(opts), len(rows), npar, Pi.ctypes.data_as(dp), Xi.ctypes.data_as(dp), float(brake_rad),
                a.ctypes.data_as(dp), t.ctypes.data_as(dp), st.ctypes.data_as(ip))
            apogee[rows], t_ap[rows], status[rows] = a, t, st

        with ThreadPoolExecutor(threads) as pool:
            list(pool.map(run, jobs))
        return OpenFlights(apogee, t_ap, status)
