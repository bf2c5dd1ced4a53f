"""The exported C flight computer flown in loops that are not ours: RocketPy's and the independent simulator's.

The flight computer is what a user gets: ``apogee-ctl export-fc`` run on the rocket file (a
subprocess of the command line), built with ``make``, ``libapc_fc.so`` loaded with ctypes, its
sample and status structs read from the exported ``apc_fc.h`` (so a field added to the sample
is found, and one the instruments do not fill is an error naming it).

Two truths fly it:

- **RocketPy** (:func:`fly_rocketpy_fc`): its own 6-DoF, LSODA integrator, atmosphere
  interpolation, gravity and drag; the rocket of :mod:`rocketpy_sim` (models/roro1_airbrakes.toml's
  geometry, the designer's drag table, the brake plates as a (deployment level, Mach) -> C_D table
  handed to ``Rocket.add_air_brakes``); the flight computer is the air brakes' controller function,
  called by RocketPy at the control rate. The instruments read RocketPy's own sensors
  (``rocketpy.sensors.Accelerometer`` and ``Barometer``, ideal) and its state (attitude, the
  brakes' deployment level).
- **the independent simulator** (:func:`fly_independent_fc`, :func:`independent_sim.fly`): its
  own 3-DoF equations, troposphere, gravity, drag spline and DOP853 integrator.

The board's instruments (:class:`Instruments`, :class:`Board`) turn the truth's
:class:`Reading` into the sample the flight computer gets, with noise, lag and bias, in ONE
function (:meth:`Board.sample`); before ignition the loop flies a pad segment at rest
(``Instruments.pad_s``) from the truth's own pad reading, since both truths start at ignition.
"""
from __future__ import annotations

import ctypes
import hashlib
import math
import os
import re
import subprocess
import sys
import time
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np

HERE = Path(__file__).resolve().parent
ROOT = HERE.parent
if str(HERE) not in sys.path:
    sys.path.insert(0, str(HERE))

import independent_sim as isim  # noqa: E402
from independent_sim import Hidden  # noqa: E402

from apogee_ctl import load_rocket  # noqa: E402
from apogee_ctl.model.atmosphere import Atmosphere  # noqa: E402

__all__ = ["ROCKET_FILE", "RATE_HZ", "truth_rocket", "brake_table", "export_library", "FlightComputerC", "Instruments", "Reading", "Board",
           "FcFlight", "fly_rocketpy_fc", "fly_independent_fc", "reversals", "servo_travel_deg"]

ROCKET_FILE = ROOT / "models" / "roro1_airbrakes.toml"
RATE_HZ = 20.0


def truth_rocket(rocket_file=ROCKET_FILE) -> isim.Rocket:
    """The rocket file in the truths' terms (:class:`independent_sim.Rocket`: mass with the empty
    casing, diameter, pad, rail, plates, motor file)."""
    cfg = load_rocket(rocket_file)
    ab, site = cfg.air_brakes, cfg.site
    if ab is None or not cfg.mass.includes_motor_casing:
        raise ValueError(f"{rocket_file}: the truths fly a rocket with [air_brakes] and its mass with the casing")
    motor = Path(cfg.motor.file)
    return isim.Rocket(dry_mass_kg=cfg.mass.mass_kg, diameter_m=cfg.body.diameter_m, rail_length_m=site.rail_length_m,
                       rail_elevation_deg=site.rail_angle_deg, pad_elevation_m=site.elevation_m,
                       pad_temperature_K=site.temperature_C + 273.15, pad_pressure_Pa=site.pressure_Pa,
                       brake_count=ab.count, brake_area_m2=ab.width_m * ab.height_m, brake_cd0=ab.cd0,
                       brake_max_deg=ab.max_angle_deg,
                       motor_file=motor if motor.is_absolute() else Path(rocket_file).parent / motor)


def brake_table(hidden: Hidden = Hidden(), rocket_file=ROCKET_FILE) -> list:
    """The plates as the data RocketPy's air brakes read, rows ``[level, Mach, C_D]`` (C_D on the
    body's cross-section): the rocket file's ``[aero] brake_drag_table`` (the drag the brakes add)
    when it has one, its C_D scaled by ``hidden.brake_cd0_scale``; else the file's plate law
    tabulated (:func:`rocketpy_sim.brake_curve`)."""
    import rocketpy_sim as rs
    cfg = load_rocket(rocket_file)
    table = cfg.aero.brake_drag_table
    if table is None:
        return rs.brake_curve(hidden, truth_rocket(rocket_file))
    if cfg.aero.brake_drag_mode != "increment":
        raise ValueError(f"{rocket_file}: [aero] brake_drag_mode {cfg.aero.brake_drag_mode!r}: the RocketPy loop "
                         "flies a table of the drag the brakes add ('increment')")
    cols = [table.columns.index(c) for c in ("deployment_level", "mach", "cd")]
    return [[row[cols[0]], row[cols[1]], row[cols[2]] * hidden.brake_cd0_scale] for row in table.rows]


ROCKET = truth_rocket()   #: the air-brake rocket in the truths' terms (pad, rail, plates)


# --------------------------------------------------------------------------- the library, as a user builds it
def export_library(folder, target: float = 3048.0, rate_hz: float = RATE_HZ, rocket_file=ROCKET_FILE,
                   float32: bool = False, play_m: float = 0.0) -> Path:
    """``apogee-ctl export-fc ROCKET --out FOLDER --target T --rate R [--play M]`` (a subprocess, with
    ``--allow-unreachable``: the unreachable targets are flown too), built with make; the
    ``libapc_fc.so`` it wrote. An existing export in ``folder`` is kept."""
    folder = Path(folder)
    so = folder / "libapc_fc.so"
    if so.exists():
        return so
    cmd = [sys.executable, "-c", "import sys; from apogee_ctl.cli import main; sys.exit(main(sys.argv[1:]))",
           "export-fc", str(rocket_file), "--out", str(folder), "--target", repr(float(target)),
           "--rate", repr(float(rate_hz)), "--allow-unreachable"] + (["--float32"] if float32 else []) + (
           ["--play", repr(float(play_m))] if play_m else [])
    env = dict(os.environ, PYTHONPATH=os.pathsep.join([str(ROOT)] + [p for p in os.environ.get("PYTHONPATH", "").split(
        os.pathsep) if p]))
    res = subprocess.run(cmd, capture_output=True, text=True, env=env)
    if res.returncode != 0 or not so.exists():
        raise RuntimeError(f"export-fc failed ({res.returncode}): {res.stderr.strip() or res.stdout.strip()}")
    return so


_DECL = re.compile(r"^\s*(?:const\s+)?((?:unsigned\s+)?\w+)\s+(.+?)\s*;\s*$")
_C_TYPES = {"int": ctypes.c_int, "unsigned": ctypes.c_uint, "unsigned int": ctypes.c_uint, "double": ctypes.c_double,
            "float": ctypes.c_float, "int8_t": ctypes.c_int8, "uint8_t": ctypes.c_uint8, "int16_t": ctypes.c_int16,
            "uint16_t": ctypes.c_uint16, "int32_t": ctypes.c_int32, "uint32_t": ctypes.c_uint32}


def _c_structs(header: str, constants: str) -> tuple[dict, type]:
    """The ``typedef struct {...} NAME;`` of ``header`` as ``{NAME: [(field, ctype), ...]}`` and the
    real type (``typedef double|float apc_real`` of ``constants``); array sizes may be macros of
    ``constants``."""
    real = {"double": ctypes.c_double, "float": ctypes.c_float}[re.search(r"typedef\s+(double|float)\s+apc_real", constants)[1]]
    macros = {m[1]: int(m[2]) for m in re.finditer(r"#define\s+(\w+)\s+(\d+)\b", constants)}
    types = dict(_C_TYPES, apc_real=real)
    text = re.sub(r"/\*.*?\*/", "", header, flags=re.S)
    out = {}
    for m in re.finditer(r"typedef\s+struct\s*\{(.*?)\}\s*(\w+)\s*;", text, flags=re.S):
        body, name = m[1], m[2]
        flds = []
        for stmt in body.split(";"):
            if not stmt.strip():
                continue
            d = _DECL.match(stmt.replace("\n", " ") + ";")
            if d is None or d[1] not in types:
                raise ValueError(f"apc_fc.h: struct {name}: cannot read the declaration {stmt.strip()!r}")
            for part in d[2].split(","):
                a = re.fullmatch(r"\s*(\w+)\s*(?:\[\s*(\w+)\s*\])?\s*", part)
                if a is None:
                    raise ValueError(f"apc_fc.h: struct {name}: cannot read the field {part.strip()!r}")
                n = a[2]
                size = None if n is None else int(n) if n.isdigit() else macros[n]
                flds.append((a[1], types[d[1]] if size is None else types[d[1]] * size))
        out[name] = flds
    return out, real


class FlightComputerC:
    """One exported, built flight computer loaded with ctypes: ``apc_init``, ``apc_step``,
    ``apc_status`` with the structs of its own header. The command of :meth:`step` and the thread
    CPU time of each ``apc_step`` call [ms]."""

    def __init__(self, so_path):
        self.path = Path(so_path)
        folder = self.path.parent
        structs, real = _c_structs((folder / "apc_fc.h").read_text(), (folder / "apc_constants.h").read_text())
        self.real = real
        self.Sample = type("apc_sample", (ctypes.Structure,), {"_fields_": structs["apc_sample"]})
        self.Status = type("apc_status_t", (ctypes.Structure,), {"_fields_": structs["apc_status_t"]})
        self.sample_fields = tuple(n for n, _ in structs["apc_sample"])
        lib = ctypes.CDLL(str(self.path))
        lib.apc_init.restype = None
        lib.apc_step.restype = real
        lib.apc_step.argtypes = [ctypes.POINTER(self.Sample), real]
        lib.apc_status.restype = ctypes.POINTER(self.Status)
        self.lib = lib
        self._sample = self.Sample()
        self.sha256 = hashlib.sha256(self.path.read_bytes()).hexdigest()
        consts = (folder / "apc_constants.h").read_text()
        self.theta_max_rad = float(re.search(r"#define\s+APC_THETA_MAX\s+\(\(double\)\s*([-+0-9.eE]+)\)", consts)[1])

    def init(self) -> None:
        """``apc_init()``: a fresh flight computer on the pad."""
        self.lib.apc_init()

    def step(self, values: dict, dt_s: float) -> tuple[float, float]:
        """``apc_step(&sample, dt_s)`` with the sample's fields from ``values`` (by the header's
        names; a field without a value is an error): ``(command [rad], thread CPU time [ms])``."""
        s = self._sample
        for name in self.sample_fields:
            if name not in values:
                raise KeyError(f"the flight computer's sample has a field {name!r} the instruments do not fill "
                               f"(Board.sample gives {', '.join(sorted(values))})")
            setattr(s, name, values[name])
        t0 = time.thread_time_ns()
        cmd = self.lib.apc_step(ctypes.byref(s), dt_s)
        return float(cmd), 1e-6 * (time.thread_time_ns() - t0)

    def status(self) -> dict:
        """``apc_status()`` as ``{field: value}`` (arrays as lists)."""
        st = self.lib.apc_status().contents
        return {n: (list(getattr(st, n)) if hasattr(getattr(st, n), "__len__") else getattr(st, n))
                for n, _ in self.Status._fields_}


# --------------------------------------------------------------------------- the board's instruments
@dataclass(frozen=True)
class Instruments:
    """The board's sensors: what the flight computer's sample is made of.

    ``baro``: what ``baro_m`` holds, ``"geometric"`` (the true height above the pad, noise
    ``baro_sigma_m`` [m]), ``"file"`` (the static pressure turned into height with the rocket
    file's air, zeroed on the pad) or ``"standard"`` (a standard-atmosphere altimeter zeroed on
    the pad); the pressure carries noise ``baro_sigma_Pa`` [Pa] and ``baro_bias_Pa`` [Pa];
    ``baro_lag_s``: a first-order lag on the barometer [s]. The accelerometer reads the axial
    specific force with ``accel_sigma`` [m/s^2] noise, ``accel_bias`` [m/s^2], ``accel_lag_s``
    [s]; the attitude reference the body's elevation with ``elev_sigma_rad`` [rad] noise,
    ``elev_bias_rad`` [rad], ``elev_lag_s`` [s]; the brake feedback (``brake_feedback``) the
    brakes' position with ``brake_fb_sigma_rad`` [rad] noise, ``brake_fb_bias_rad`` [rad],
    ``brake_fb_lag_s`` [s] (NaN without feedback). ``pad_s``: seconds of samples at rest on the
    pad before ignition [s]. Lags are first order, sampled at the control rate.
    """

    baro: str = "geometric"
    baro_sigma_m: float = 1.0
    baro_sigma_Pa: float = 10.0
    baro_bias_Pa: float = 0.0
    baro_lag_s: float = 0.0
    accel_sigma: float = 0.3
    accel_bias: float = 0.0
    accel_lag_s: float = 0.0
    elev_sigma_rad: float = 0.0
    elev_bias_rad: float = 0.0
    elev_lag_s: float = 0.0
    brake_feedback: bool = True
    brake_fb_sigma_rad: float = 0.0
    brake_fb_bias_rad: float = 0.0
    brake_fb_lag_s: float = 0.0
    pad_s: float = 2.0

    def __post_init__(self):
        if self.baro not in ("geometric", "file", "standard"):
            raise ValueError(f"Instruments.baro: expected 'geometric', 'file' or 'standard', got {self.baro!r}")


@dataclass(frozen=True)
class Reading:
    """The truth at one sample: time since ignition [s], height above the pad [m], static pressure
    [Pa], axial specific force [m/s^2], body elevation [rad], brake position [rad]."""

    t_s: float
    z_m: float
    pressure_Pa: float
    accel_mps2: float
    elev_rad: float
    brake_rad: float


def _standard():
    return Atmosphere.standard(load_rocket(ROCKET_FILE).site.elevation_m)


class Board:
    """The board's instruments over one flight (:class:`Instruments`, noise from ``seed``)."""

    def __init__(self, instruments: Instruments, seed: int, rate_hz: float, pad_pressure_Pa: float):
        self.ins, self.rate_hz, self.p_pad = instruments, rate_hz, pad_pressure_Pa
        self.rng = np.random.default_rng(seed)
        self._lagged: dict = {}
        if instruments.baro == "file":
            self._air = load_rocket(ROCKET_FILE)
            from apogee_ctl import FlightModel
            self._atm = FlightModel.from_config(self._air).atmosphere
        elif instruments.baro == "standard":
            self._atm = _standard()

    def _lag(self, key: str, value: float, tau: float) -> float:
        """A first-order lag of time constant ``tau`` [s] sampled at the control rate."""
        if tau <= 0:
            return value
        prev = self._lagged.get(key, value)
        self._lagged[key] = prev + (value - prev) * (1 - math.exp(-1.0 / (self.rate_hz * tau)))
        return self._lagged[key]

    def _height(self, p: float) -> float:
        """``baro_m`` [m] of a static pressure ``p`` [Pa], zeroed on the pad."""
        if self.ins.baro == "file":
            p0 = float(self._atm.pressure(0.0))
            return float(self._atm.height_from_pressure(p * p0 / self.p_pad))
        return float(self._atm.height_from_pressure(p)) - float(self._atm.height_from_pressure(self.p_pad))

    def sample(self, r: Reading, t_fc: float) -> dict:
        """The flight computer's sample of the truth's reading ``r`` at ``t_fc`` [s] on its clock:
        ``{field of apc_sample: value}``. The one place a sample is made (a new field of the
        sample struct gets its value here)."""
        ins = self.ins
        n = self.rng.standard_normal(4)     # baro, accel, elevation, brake feedback: one draw order in every loop
        p = self._lag("p", r.pressure_Pa, ins.baro_lag_s) + ins.baro_bias_Pa + ins.baro_sigma_Pa * n[0]
        if ins.baro == "geometric":
            baro_m = self._lag("z", r.z_m, ins.baro_lag_s) + ins.baro_sigma_m * n[0]
        else:
            baro_m = self._height(p)
        accel = self._lag("a", r.accel_mps2, ins.accel_lag_s) + ins.accel_bias + ins.accel_sigma * n[1]
        elev = self._lag("e", r.elev_rad, ins.elev_lag_s) + ins.elev_bias_rad + ins.elev_sigma_rad * n[2]
        fb = self._lag("b", r.brake_rad, ins.brake_fb_lag_s) + ins.brake_fb_bias_rad + ins.brake_fb_sigma_rad * n[3]
        return {"t_s": t_fc, "baro_m": baro_m, "pressure_pa": p, "accel_mps2": accel, "elev_rad": elev,
                "brake_fb_rad": fb if ins.brake_feedback else float("nan")}


# --------------------------------------------------------------------------- one flight
@dataclass(frozen=True)
class FcFlight:
    """One flight of the C flight computer in a foreign loop."""

    loop: str                     #: "rocketpy" or "independent"
    apogee_m: float               #: true apogee above the pad [m]
    apogee_altimeter_m: float     #: its reading on a standard-atmosphere altimeter zeroed on the pad [m]
    miss_m: float                 #: apogee - target on the target's scale [m]
    commands_rad: np.ndarray = field(repr=False)   #: the command of each flight step [rad]
    step_ms: np.ndarray = field(repr=False)        #: thread CPU time of every apc_step call, pad included [ms]
    step_t_s: np.ndarray = field(repr=False)       #: the flight computer's clock at each call (0: power-up) [s]
    status: dict = field(repr=False)               #: apc_status() after the flight

    @property
    def reversals(self) -> int:
        """Command reversals over the flight [-]."""
        return reversals(self.commands_rad)

    @property
    def travel_deg(self) -> float:
        """Servo travel commanded over the flight [deg]."""
        return servo_travel_deg(self.commands_rad)

    def summary(self) -> dict:
        """The flight's figures as plain numbers (JSON)."""
        return {"apogee_m": self.apogee_m, "apogee_altimeter_m": self.apogee_altimeter_m, "miss_m": self.miss_m,
                "reversals": self.reversals, "travel_deg": self.travel_deg,
                "step_ms_max": float(self.step_ms.max()), "step_ms_median": float(np.median(self.step_ms)),
                "step_max_at_s": float(self.step_t_s[np.argmax(self.step_ms)]),
                "max_command_deg": math.degrees(float(self.commands_rad.max(initial=0.0))),
                "status": {k: v for k, v in self.status.items() if not isinstance(v, list)}}


def reversals(commands) -> int:
    """Changes of direction of a command sequence [-] (steps below 1e-7 rad are no move)."""
    d = np.diff(np.asarray(commands, float))
    sign = np.sign(d[np.abs(d) > 1e-7])
    return int(np.sum(sign[1:] != sign[:-1]))


def servo_travel_deg(commands) -> float:
    """Total commanded travel [deg]."""
    return float(np.degrees(np.sum(np.abs(np.diff(np.asarray(commands, float))))))


class _Loop:
    """The flight computer's side of one flight: the pad segment, then one call per sample."""

    def __init__(self, fc: FlightComputerC, board: Board, rate_hz: float):
        self.fc, self.board, self.dt = fc, board, 1.0 / rate_hz
        self.n_pad = int(round(board.ins.pad_s * rate_hz))
        self.offset = None
        self.commands, self.step_ms, self.step_t = [], [], []
        fc.init()

    def step(self, r: Reading, rest: Reading | None = None) -> float:
        """The command [rad] for the truth's reading ``r``; the first call flies the pad first, at
        rest with the reading ``rest`` (default ``r``: the truth at ignition, still on the pad),
        ending one period before ``r``."""
        if self.offset is None:
            self.offset = self.n_pad * self.dt - r.t_s   # the flight computer's clock: 0 at power-up on the pad
            for k in range(self.n_pad):
                _, ms = self.fc.step(self.board.sample(rest or r, k * self.dt), self.dt)
                self.step_ms.append(ms)
                self.step_t.append(k * self.dt)
        cmd, ms = self.fc.step(self.board.sample(r, r.t_s + self.offset), self.dt)
        self.step_ms.append(ms)
        self.step_t.append(r.t_s + self.offset)
        self.commands.append(cmd)
        return cmd

    def result(self, loop, apogee_m, p_apogee, p_pad, target, target_scale) -> FcFlight:
        std = _standard()
        alt = float(std.height_from_pressure(p_apogee)) - float(std.height_from_pressure(p_pad))
        miss = (apogee_m if target_scale == "geometric" else alt) - target
        return FcFlight(loop, apogee_m, alt, miss, np.array(self.commands), np.array(self.step_ms), np.array(self.step_t),
                        self.fc.status())


_NOT_FLOWN = ("brake_lag_s", "accel_bias", "altimeter_offset_m", "altimeter_scale", "altitude_lag_s",
                         "accel_lag_s", "altitude_ma_s", "altitude_lag2_s", "clock_offset_s", "accel_scale",
                         "shared_lag_s", "clock_rate", "pad_s")


def _check_hidden(hidden: Hidden, loop: str) -> None:
    """The truth's departures a loop flies; the sensors' belong to :class:`Instruments`."""
    bad = [k for k in _NOT_FLOWN if getattr(hidden, k) != getattr(Hidden(), k)]
    if bad:
        raise ValueError(f"the {loop} loop does not fly Hidden.{', Hidden.'.join(bad)} "
                         "(the brakes move as commanded; sensor effects are Instruments options)")


def _check_scale(target_scale: str) -> None:
    if target_scale not in ("geometric", "altimeter"):
        raise ValueError(f"target_scale: expected 'geometric' or 'altimeter', got {target_scale!r}")


def fly_rocketpy_fc(fc: FlightComputerC, hidden: Hidden = Hidden(), instruments: Instruments = Instruments(),
                    seed: int = 0, target: float = 3048.0, rate_hz: float = RATE_HZ,
                    target_scale: str = "geometric", trace: list | None = None) -> FcFlight:
    """One flight of the C flight computer as RocketPy's air-brake controller.

    RocketPy calls the controller at ``rate_hz`` from ignition; the accelerometer is RocketPy's
    (the specific force ``a - g`` along the body axis, what a real accelerometer reads: RocketPy
    1.13's ``consider_gravity`` adds gravity with the sign of an acceleration and reads -g on the
    pad, fixed upstream in RocketPy-Team/RocketPy#1175; so the gravity term, its reading with
    gravity minus the one without, is oriented to read +g at rest on the rail at ignition, which
    holds for either sign convention), the barometer RocketPy's
    (the pressure of its atmosphere at the sensor), the elevation the body axis of RocketPy's
    attitude quaternion, the brake feedback the deployment level RocketPy flies. ``trace``, when
    given, collects each :class:`Reading`.
    """
    from rocketpy.sensors import Accelerometer, Barometer
    import rocketpy_sim as rs
    import warnings
    _check_hidden(hidden, "RocketPy")
    _check_scale(target_scale)
    env = rs.environment(ROCKET, hidden.air_temp_delta_K)
    with warnings.catch_warnings():   # RocketPy's sensors announce themselves as experimental
        warnings.simplefilter("ignore", UserWarning)
        acc_free = Accelerometer(sampling_rate=rate_hz, consider_gravity=False, name="accelerometer")
        acc_grav = Accelerometer(sampling_rate=rate_hz, consider_gravity=True, name="accelerometer with gravity")
        baro = Barometer(sampling_rate=rate_hz, name="barometer")
    p_pad = float(env.pressure(ROCKET.pad_elevation_m))
    loop = _Loop(fc, Board(instruments, seed, rate_hz, p_pad), rate_hz)
    th_max = math.radians(ROCKET.brake_max_deg)
    z0 = ROCKET.pad_elevation_m

    gravity_sign = []

    def controller(time_s, sampling_rate, state, state_history, observed_variables, air_brakes, sensors):
        a_free, a_grav, p = sensors[0].measurement, sensors[1].measurement, sensors[2].measurement
        if not gravity_sign:   # at rest on the rail: the gravity term must read +g sin(elevation)
            gravity_sign.append(math.copysign(1.0, a_grav[2] - a_free[2]))
        e1, e2 = state[7], state[8]
        f = a_free[2] + gravity_sign[0] * (a_grav[2] - a_free[2])
        r = Reading(float(time_s), float(state[2] - z0), float(p), float(f),
                    math.asin(max(-1.0, min(1.0, 1 - 2 * (e1 * e1 + e2 * e2)))), air_brakes.deployment_level * th_max)
        if trace is not None:
            trace.append(r)
        air_brakes.deployment_level = min(max(loop.step(r) / th_max, 0.0), 1.0)

    # the sensors at the centre of mass of the loaded rocket (no lever arm)
    rk, _ = rs.build_rocket(controller, rate_hz, hidden, ROCKET, sensors=[(acc_free, 1.55), (acc_grav, 1.55), (baro, 1.55)],
                            brake_table=brake_table(hidden))
    with warnings.catch_warnings():
        warnings.simplefilter("ignore", UserWarning)
        fl = rs.launch(rk, env, ROCKET)
    return loop.result("rocketpy", float(fl.apogee - z0), float(env.pressure(fl.apogee)), p_pad, target, target_scale)


def fly_independent_fc(fc: FlightComputerC, hidden: Hidden = Hidden(), instruments: Instruments = Instruments(),
                       seed: int = 0, target: float = 3048.0, rate_hz: float = RATE_HZ,
                       target_scale: str = "geometric") -> FcFlight:
    """One flight of the C flight computer in :func:`independent_sim.fly`'s loop (called from
    lift-off at ``rate_hz``; the pad segment ends one period before, so the samples stay evenly
    spaced). The barometer reads its atmosphere's pressure, the accelerometer its axial specific
    force, the elevation its flight path, the brake feedback the last command (its brakes move
    as commanded; its plates are its own sin^3 law of the file's plates, whatever table the file
    may give)."""
    _check_hidden(hidden, "independent")
    _check_scale(target_scale)
    atm = isim.Atmosphere(ROCKET, hidden.air_temp_delta_K)
    p_pad = atm.state(0.0)[2]
    loop = _Loop(fc, Board(instruments, seed, rate_hz, p_pad), rate_hz)
    th_max = math.radians(ROCKET.brake_max_deg)
    last = [0.0]
    g_rail = atm.gravity(0.0) * math.sin(math.radians(ROCKET.rail_elevation_deg))

    def computer(t, z, path, accel):
        rest = Reading(t, 0.0, p_pad, g_rail, math.radians(ROCKET.rail_elevation_deg), 0.0)  # on the rail at rest
        last[0] = min(max(loop.step(Reading(t, z, atm.state(z)[2], accel, path, last[0]), rest), 0.0), th_max)
        return last[0]

    r = isim.fly(hidden, rocket=ROCKET, controller=computer, rate_hz=rate_hz)
    return loop.result("independent", float(r["apogee_m"]), atm.state(r["apogee_m"])[2], p_pad, target, target_scale)
