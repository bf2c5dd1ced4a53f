"""Write the flight computer as a self-contained C library (``apogee-ctl export-fc``).

The folder holds the CasADi-generated numerics (``apc_casadi.c/.h``: EKF predict and update,
the NMPC real-time iteration with its QP solver, the roll-out the apogee predictor uses, the
speed of sound), the hand-written state machine (``apc_fc.c/.h``, copied from this package), the
rocket's and the flight computer's constants (``apc_constants.h``, generated) and a Makefile that
needs only a C compiler. The constants are read from a Python :class:`~apogee_ctl.flight.FlightComputer`
built with the same options, so the C and the Python flight computers fly the same settings.

The folder is the export's own: :func:`check_export_folder` accepts a missing or empty folder, or
one holding an earlier export's manifest (``export.json``: every file written with its SHA-256,
the build's products once ``make`` ran) when asked to replace it; a file the manifest does not
list, or one changed since it was written, is never overwritten. Files are generated in a
temporary folder and moved in one by one (``os.replace``: a symbolic link in the way is replaced,
its target never written).
"""
from __future__ import annotations

import hashlib
import json
import math
import os
import shutil
import tempfile
from dataclasses import asdict, dataclass
from importlib import resources
from pathlib import Path

import casadi as ca

from apogee_ctl.constants import TARGET_APOGEE_AGL_M
from apogee_ctl.control.air import NA
from apogee_ctl.control.estimator import NX, TAU_RANGE_S
from apogee_ctl.flight.computer import BARO_GAP_S, DESCENT_VZ_MPS, LAUNCH_G, REST_G, FlightComputer
from apogee_ctl.flight.sensors import SensorOptions
from apogee_ctl.flight.servo import ActuatorOptions
from apogee_ctl.control.health import STILL_RAD
from apogee_ctl.control.mpc import (PLATE_DU_FLOOR, PLAY_BOUND_TOL_RAD, PLAY_NEWTON_ITERATIONS, SEED_APOGEE_TOL_M, SEED_ITERATIONS,
                                    SEED_MIN_ITERATIONS, SEED_VZ_TOL_MPS, T_BOUNDS_S, MpcSettings)
from apogee_ctl.numerics.compiled import run_compiler
from apogee_ctl.errors import ModelError
from .ctext import c_comment, c_int, c_real, c_string
from .functions import flight_computer_functions, rate_range_hz, work_sizes

__all__ = ["PRECISIONS", "TEMPLATE_FILES", "SOURCE_FILES", "BUILT_FILES", "MANIFEST", "ExportInfo",
           "check_export_folder", "read_manifest", "export_flight_computer", "build"]

PRECISIONS = ("float64", "float32")
TEMPLATE_FILES = ("apc_fc.c", "apc_fc.h")
#: every source an export writes (the manifest lists each with its SHA-256)
SOURCE_FILES = ("apc_casadi.c", "apc_casadi.h", "apc_constants.h") + TEMPLATE_FILES + ("Makefile",)
#: what the export's Makefile builds (recorded in the manifest after ``make``)
BUILT_FILES = ("apc_fc.o", "apc_casadi.o", "libapc_fc.a", "libapc_fc.so")
MANIFEST = "export.json"
_TOOL = "apogee-ctl export-fc"
#: float32 builds call the single-precision maths (C's sqrt() on a float is a double call)
_MATH32 = ("sqrt", "exp", "log", "pow", "sin", "cos", "tan", "atan2", "atan", "asin", "acos",
           "fabs", "fmin", "fmax", "floor", "ceil", "tanh", "sinh", "cosh", "fmod")


@dataclass(frozen=True)
class ExportInfo:
    """What :func:`export_flight_computer` wrote.

    Attributes
    ----------
    folder : Path
    precision : str
        ``float64`` or ``float32``.
    work : dict
        Sizes of the generated functions' shared work arrays (``arg``, ``res`` pointers,
        ``iw`` ints, ``w`` reals).
    digest : str
        Hash of every written source (a build of the same digest is the same library).
    """

    folder: Path
    precision: str
    work: dict
    digest: str


def _template(name: str) -> str:
    return resources.files(__package__).joinpath("c", name).read_text()


def _constants(fc, nmpc_settings: MpcSettings, target: float, rate_hz: float, precision: str, work: dict,
               model) -> str:
    """``apc_constants.h``: every number the state machine uses, with its unit."""
    es, ao, s = fc.ekf.s, fc.ao, nmpc_settings
    real = "double" if precision == "float64" else "float"
    rows = [
        ("APC_NX", NX, "EKF states [-]"),
        ("APC_NA", NA, "air filter states [-]"),
        ("APC_BARO_HEIGHT_ALTIMETER", int(fc.baro_height == "standard_altimeter"),
         "1: a height input baro_m is a standard altimeter's reading zeroed on the pad; 0: geometric [-]"),
        ("APC_TARGET_ALTIMETER", int(fc.target_scale == "standard_altimeter"),
         "1: APC_TARGET_AGL_M is a standard altimeter's reading zeroed on the pad; 0: geometric [-]"),
        ("APC_N_NODES", s.n_intervals, "brake-plan node angles [-]"),
        ("APC_SZ_ARG", work["arg"], "argument pointers of the generated functions [-]"),
        ("APC_SZ_RES", work["res"], "result pointers [-]"),
        ("APC_SZ_IW", work["iw"], "integer work [casadi_int]"),
        ("APC_SZ_W", work["w"], "real work [apc_real]"),
        ("APC_SEED_ITERATIONS", SEED_ITERATIONS, "the first plan's steps at most: its iterations and failed checks [-]"),
        ("APC_SEED_MIN_ITERATIONS", SEED_MIN_ITERATIONS,
         "from this iteration of the first plan on, each plan checked in the step after it [-]"),
        ("APC_SQP_ITERATIONS", s.sqp_iterations, "SQP iterations per step [-]"),
        ("APC_QP_STEP_CALLS", s.qp_step_calls(), "steps one QP may be spread over (MpcSettings.qp_step_iter iterations each) [-]"),
        ("APC_QP_SEED_STEP_CALLS", s.qp_step_calls(True),
         "steps one QP of the first plan may be spread over (MpcSettings.qp_seed_step_iter iterations each) [-]"),
        ("APC_PLAY_NEWTON_ITERATIONS", PLAY_NEWTON_ITERATIONS, "Newton steps to the play's edge [-]"),
        ("APC_PLAY_NODES", s.play_nodes(), "the play's offset counted over this many first nodes [-]"),
    ]
    reals = [
        ("APC_TARGET_AGL_M", target, "target apogee above the pad on the scale APC_TARGET_ALTIMETER says [m]"),
        ("APC_PAD_PRESSURE_PA", float(fc.site.pressure(0.0)), "the rocket file's pad pressure [Pa] (the zero before a pad sample)"),
        ("APC_AIR_BIAS0", fc.air.s.bias_mps2, "air filter: the accelerometer's bias from the pad calibration [m/s^2]"),
        ("APC_AIR_TAU0", fc.air.baro_lag_s, "air filter: the barometer's lag, prior [s]"),
        ("APC_AIR_VAR_T0", fc.air.s.temperature_sigma_K**2, "air filter: variance of the air's temperature offset, prior [K^2]"),
        ("APC_AIR_VAR_BIAS0", fc.air.s.bias_sigma_mps2**2, "air filter: variance of the bias, prior [m^2/s^4]"),
        ("APC_EKF_TAU_MIN", TAU_RANGE_S[0], "coast filter: the barometer lag's shortest [s]"),
        ("APC_EKF_TAU_MAX", TAU_RANGE_S[1], "coast filter: the barometer lag's longest [s]"),
        ("APC_AIR_VAR_DRIFT", fc.air.s.bias_drift_sigma_mps2**2,
         "air filter: variance of the bias's drift from the pad to the flight [m^2/s^4]"),
        ("APC_AIR_VAR_TAU0", fc.air.s.baro_lag_sigma_s**2, "air filter: variance of the lag, prior [s^2]"),
        ("APC_RATE_HZ", rate_hz, "control rate the plan was tuned for [Hz]"),
        ("APC_G0", fc.g0, "gravity at the pad [m/s^2]"),
        ("APC_BURN_S", fc.burn, "motor burn time [s]"),
        ("APC_RAIL_ELEV", math.radians(model.cfg.site.rail_angle_deg), "rail elevation [rad]"),
        ("APC_BARO_LAG_S", es.baro_lag_s, "barometer lag the filters assume [s]"),
        ("APC_BOOST_QA", fc.boost.qa, "boost filter vertical-acceleration variance [m^2/s^4]"),
        ("APC_GATE_SIGMA", fc.boost.gate, "boost filter innovation gate [sigma]"),
        ("APC_VAR_DRAG0", 0.15**2, "initial variance of drag_scale [-]"),
        ("APC_VAR_BRAKE0", 0.15**2, "initial variance of brake_cd0_scale [-]"),
        ("APC_VAR_BIAS0", 0.3**2, "initial variance of the accelerometer bias [m^2/s^4]"),
        ("APC_VAR_TAU0", es.baro_lag_uncertainty_s**2, "initial variance of the barometer lag [s^2]"),
        ("APC_VAR_PORT0", es.baro_port_cp_uncertainty**2, "initial variance of the static-port coefficient [-]"),
        ("APC_VAR_BARO_BRAKE0", es.baro_brake_uncertainty_m_per_rad**2, "initial variance of the baro error per brake angle [m^2/rad^2]"),
        ("APC_LAUNCH_G", LAUNCH_G, "launch: axial specific force above this many g [-]"),
        ("APC_REST_G", REST_G, "a pad sample below this many g is at rest [-]"),
        ("APC_BARO_GAP_S", BARO_GAP_S, "a barometer silent for less than this is in a short gap [s]"),
        ("APC_DESCENT_VZ", DESCENT_VZ_MPS, "past apogee below minus this climb rate: the brakes shut [m/s]"),
        ("APC_THETA_MAX", model.brake_angle_max_rad, "brake travel [rad]"),
        ("APC_THETA_GUESS_MIN", s.theta_guess_min_rad, "floor of the warm-start angle [rad]"),
        ("APC_SEED_VZ_TOL", SEED_VZ_TOL_MPS, "the first plan's climb rate at apogee within this [m/s]"),
        ("APC_SEED_APOGEE_TOL", SEED_APOGEE_TOL_M,
         "... and its apogee within this of the target, unless at the bound its miss asks for [m]"),
        ("APC_STOP_VZ", s.stop_vz_mps, "below this climb rate the plan is held [m/s]"),
        ("APC_COMMAND_PLAY_M", s.command_play_m, "half-width of the command's play, in apogee [m]"),
        ("APC_PLAY_T_REF_S", s.command_play_t_ref_s, "the play's full width this long or more before apogee [s]"),
        ("APC_PLAY_FLOOR", s.command_play_floor, "the play's smallest fraction of its width, near apogee [-]"),
        ("APC_PLATE_DU_FLOOR", PLATE_DU_FLOOR, "floor of the plate law's slope [1/rad]"),
        ("APC_PLAY_BOUND_TOL", PLAY_BOUND_TOL_RAD, "a plan's node this near the travel's end sits at it (the play) [rad]"),
        ("APC_T_MIN_S", T_BOUNDS_S[0], "shortest time to apogee of a plan [s]"),
        ("APC_T_MAX_S", T_BOUNDS_S[1], "longest time to apogee of a plan [s]"),
        ("APC_RATE_MAX", fc.servo.rate, "servo rate limit [rad/s]"),
        ("APC_SERVO_LAG_S", ao.lag_s, "servo first-order lag [s]"),
        ("APC_MACH_LIMIT", ao.mach_limit, "brakes locked above this Mach number [-]"),
        ("APC_SETTLE_S", ao.settle_s, "brakes locked this long after burnout [s]"),
    ]
    ps = fc.pad.s
    reals += [
        ("APC_PERIOD_S", 1.0 / rate_hz, "control period the export is built for [s]"),
        ("APC_PAD_WINDOW_S", ps.window_s, "time constant of the pad's means [s]"),
        ("APC_PAD_MIN_S", ps.min_s, "pad samples needed for the checks and the calibration [s]"),
        ("APC_PAD_ACCEL_TOL", ps.accel_tol_mps2, "largest accelerometer rest error accepted [m/s^2]"),
        ("APC_PAD_BARO_TOL_M", ps.baro_tol_m, "largest barometer rest height accepted [m]"),
        ("APC_PAD_ELEV_TOL", ps.elev_tol_rad, "largest elevation rest error from the rail's [rad]"),
        ("APC_PAD_BRAKE_TOL", ps.brake_tol_rad, "brake feedback accepted this far outside its travel [rad]"),
        ("APC_PAD_DT_LO", ps.dt_ratio[0], "lowest mean pad interval over the period [-]"),
        ("APC_PAD_DT_HI", ps.dt_ratio[1], "highest mean pad interval over the period [-]"),
        ("APC_PAD_BIAS_VAR0", ps.bias_sigma_mps2**2, "coast filter's variance of the calibrated bias [m^2/s^4]"),
        ("APC_PAD_PRESSURE_REL_TOL", ps.pressure_rel_tol, "largest relative pad pressure error accepted [-]"),
    ]
    hs = fc.health.s
    reals += [
        ("APC_DEAD_AFTER_S", hs.dead_after_s, "a sensor without usable samples this long is dead [s]"),
        ("APC_RECOVER_S", hs.recover_s, "a dead sensor with usable samples this long is back [s]"),
        ("APC_FROZEN_AFTER_S", hs.frozen_after_s, "a baro reading unchanged this long ... [s]"),
        ("APC_FROZEN_MIN_CLIMB", hs.frozen_min_climb_mps, "... while climbing faster than this is dead [m/s]"),
        ("APC_BARO_MIN_M", hs.baro_range_m[0], "lowest plausible baro height AGL [m]"),
        ("APC_BARO_MAX_M", hs.baro_range_m[1], "highest plausible baro height AGL [m]"),
        ("APC_ACCEL_MIN", hs.accel_range_mps2[0], "lowest plausible axial specific force [m/s^2]"),
        ("APC_ACCEL_MAX", hs.accel_range_mps2[1], "highest plausible axial specific force [m/s^2]"),
        ("APC_SIGMA_Z_MAX", hs.sigma_z_max_m, "estimate untrusted beyond this height sigma [m]"),
        ("APC_SIGMA_VZ_MAX", hs.sigma_vz_max_mps, "estimate untrusted beyond this climb-rate sigma [m/s]"),
        ("APC_STUCK_RAD", math.radians(hs.stuck_deg), "feedback this far from the servo model ... [rad]"),
        ("APC_STUCK_AFTER_S", hs.stuck_after_s, "... not moving this long is a stuck brake [s]"),
        ("APC_MOVING_RAD", STILL_RAD, "feedback moving more than this per step is not stuck [rad]"),
    ]
    lines = ["/* apc_constants.h: generated by apogee-ctl export-fc; do not edit. The rocket's name and file are",
             "   APC_ROCKET_NAME and APC_ROCKET_FILE (escaped string literals). */",
             "#ifndef APC_CONSTANTS_H", "#define APC_CONSTANTS_H", "#include <math.h>", "",
             f"#define APC_ROCKET_NAME {c_string(model.cfg.name)}",
             f"#define APC_ROCKET_FILE {c_string(Path(str(model.cfg.source)).name)}",
             f"#define APC_PRECISION {c_string(precision)}",
             f"#define casadi_real {real}", "#define casadi_int int", f"typedef {real} apc_real;", ""]
    for name, v, doc in rows:
        lines.append(f"#define {name} {c_int(v)}  /* {c_comment(doc, 200)} */")
    for name, v, doc in reals:
        lines.append(f"#define {name} (({real}) {c_real(v)})  /* {c_comment(doc, 200)} */")
    f = "f" if precision == "float32" else ""
    lines += ["", "#define APC_NAN (NAN)"]
    for m in ("exp", "sin", "tan", "sqrt", "fabs"):
        lines.append(f"#define APC_{m.upper()}(x) {m}{f}(x)")
    lines += ["", "#endif", ""]
    return "\n".join(lines)


def _makefile(precision: str) -> str:
    extra = "-fsingle-precision-constant " if precision == "float32" else ""
    return f"""# Makefile: the {precision} flight computer. Needs only a C compiler and make.
#   make                      host static library, shared library (for the simulator) and a smoke test
#   make lib CC=arm-none-eabi-gcc PIC= CFLAGS="-Os -mcpu=cortex-m4 -mfloat-abi=hard -mfpu=fpv4-sp-d16"
CC ?= gcc
AR ?= ar
CFLAGS ?= -O2
PIC ?= -fPIC
PRECISION_FLAGS = {extra}-ffp-contract=off
OBJS = apc_fc.o apc_casadi.o

all: libapc_fc.a libapc_fc.so

lib: libapc_fc.a

%.o: %.c apc_constants.h apc_casadi.h apc_fc.h
\t$(CC) $(CFLAGS) $(PRECISION_FLAGS) $(PIC) -c $< -o $@

libapc_fc.a: $(OBJS)
\t$(AR) rcs $@ $(OBJS)

libapc_fc.so: $(OBJS)
\t$(CC) -shared -o $@ $(OBJS) -lm

clean:
\trm -f $(OBJS) libapc_fc.a libapc_fc.so

.PHONY: all lib clean
"""


def _casadi_source(functions, precision: str, folder: Path) -> None:
    cg = ca.CodeGenerator("apc_casadi.c", {"with_header": True, "casadi_real": "double" if precision == "float64" else "float",
                                           "casadi_int": "int"})
    for f in functions:
        cg.add(f)
    cg.generate(str(folder) + "/")
    src = (folder / "apc_casadi.c").read_text()
    head = '#include "apc_constants.h"\n'
    if precision == "float32":
        head += "".join(f"#define {m} {m}f\n" for m in _MATH32)
    src = src.replace("#include <math.h>\n", "#include <math.h>\n" + head, 1)
    (folder / "apc_casadi.c").write_text(src)


def _sha256(path: Path) -> str:
    return hashlib.sha256(path.read_bytes()).hexdigest()


def read_manifest(folder) -> dict | None:
    """The manifest of an earlier export in ``folder`` (``None`` when there is none, or it is not
    one: unreadable, not JSON, or without its file list)."""
    path = Path(folder) / MANIFEST
    if not path.is_file() or path.is_symlink():
        return None
    try:
        data = json.loads(path.read_text(encoding="utf-8"))
    except (OSError, ValueError):
        return None
    files = data.get("files") if isinstance(data, dict) else None
    if data.get("tool") != _TOOL or not isinstance(files, dict) or not all(
            isinstance(k, str) and isinstance(v, str) for k, v in files.items()):
        return None
    built = data.get("built", {})
    return {**data, "built": built if isinstance(built, dict) else {}}


def _listing(names, n_max: int = 4) -> str:
    names = sorted(names)
    more = f" and {len(names) - n_max} more" if len(names) > n_max else ""
    return ", ".join(repr(n) for n in names[:n_max]) + more


def check_export_folder(folder, force: bool = False) -> dict:
    """Raise :class:`ModelError` unless an export may write into ``folder``: missing or empty, or
    (with ``force``) an earlier export whose files are all as its manifest recorded them.

    Parameters
    ----------
    folder : str or Path
        Where the export goes.
    force : bool
        Replace an earlier export's files (never a file its manifest does not list).

    Returns
    -------
    dict
        The earlier export's files, name -> SHA-256 (empty for a new folder).
    """
    folder = Path(folder)
    where = str(folder)
    if folder.is_symlink() or (folder.exists() and not folder.is_dir()):
        raise ModelError("--out", where, "exists and is not a folder")
    if not folder.exists():
        return {}
    present = {p.name for p in folder.iterdir()}
    if not present:
        return {}
    manifest = read_manifest(folder)
    if manifest is None:
        raise ModelError("--out", where, f"holds files export-fc did not write ({_listing(present)}): expected an "
                         "empty folder or an earlier export's (with its export.json)")
    if not force:
        raise ModelError("--out", where, f"holds an earlier export (rocket {manifest.get('rocket', '?')!s:.60}): "
                         "--force replaces its files")
    ours = {**manifest["files"], **manifest["built"]}
    ours.pop(MANIFEST, None)
    written = set(SOURCE_FILES) | set(BUILT_FILES)
    for name in sorted(present & written):
        p = folder / name
        if name not in ours:
            raise ModelError("--out", str(p), "is not in the earlier export's manifest: not export-fc's, never "
                             "overwritten (move it away)")
        if p.is_symlink() or not p.is_file() or _sha256(p) != ours[name]:
            raise ModelError("--out", str(p), "was changed since export-fc wrote it (its SHA-256 differs from the "
                             "manifest's): never overwritten (move it away)")
    return ours


def _install(staging: Path, folder: Path, names) -> dict:
    """Move ``names`` from ``staging`` into ``folder``; their SHA-256."""
    out = {}
    for name in names:
        src = staging / name
        out[name] = _sha256(src)
        tmp = folder / f".{name}.{os.getpid()}.tmp"
        shutil.copyfile(src, tmp)
        os.replace(tmp, folder / name)
    return out


def export_flight_computer(model, out, target: float = TARGET_APOGEE_AGL_M, rate_hz: float = 20.0, precision: str = "float64",
                           sensors=None, actuator=None, mpc_settings: MpcSettings = MpcSettings(),
                           force: bool = False, target_scale: str | None = None, baro_height: str = "geometric") -> ExportInfo:
    """Write the C flight computer of ``model`` into the folder ``out``.

    Parameters
    ----------
    model : FlightModel
    out : str or Path
        Folder: missing (created), empty, or an earlier export's (with ``force``; see
        :func:`check_export_folder`).
    target : float
        Target apogee above the pad [m].
    rate_hz : float
        Control rate [Hz], within :func:`~apogee_ctl.fc_export.functions.rate_range_hz` (its period
        is what the pad checks the samples' dt against; each step is given its own dt).
    precision : {"float64", "float32"}
    sensors, actuator : SensorOptions, ActuatorOptions, optional
        The options the flight computer's filters and servo model are set from (defaults of
        :mod:`apogee_ctl.flight` when omitted).
    mpc_settings : MpcSettings
    force : bool
        Replace an earlier export in ``out`` (its own files only).
    target_scale : str, optional
        The scale ``target`` is on (``geometric`` or ``standard_altimeter``); None: the rocket
        file's ``[control] target_scale``.
    baro_height : str
        What a sample's height input ``baro_m`` is when it carries no pressure (``geometric`` or
        ``standard_altimeter``).

    Returns
    -------
    ExportInfo

    Raises
    ------
    ModelError
        The folder holds files that are not this tool's, or an earlier export without ``force``,
        or a rate outside the supported range.
    """
    if precision not in PRECISIONS:
        raise ValueError(f"precision must be one of {PRECISIONS}, got {precision!r}")
    lo, hi = rate_range_hz()
    if not (math.isfinite(rate_hz) and lo <= rate_hz <= hi):
        raise ModelError("export", "rate_hz", f"expected a control rate in [{lo:.1f}, {hi:.0f}] Hz, got {rate_hz:g}")
    folder = Path(out)
    earlier = check_export_folder(folder, force)
    fc = FlightComputer(model, sensors or SensorOptions(), actuator or ActuatorOptions(), baro_height=baro_height,
                        target_scale=target_scale, target_m=target, rate_hz=rate_hz)
    fns = flight_computer_functions(model, fc.ekf.s, target, fc.servo.rate, mpc_settings, precision, fc.air.s)
    work = work_sizes(fns)
    with tempfile.TemporaryDirectory(prefix="apc_export_") as tmp:
        staging = Path(tmp)
        _casadi_source(fns, precision, staging)
        (staging / "apc_constants.h").write_text(_constants(fc, mpc_settings, target, rate_hz, precision, work, model))
        for name in TEMPLATE_FILES:
            (staging / name).write_text(_template(name))
        (staging / "Makefile").write_text(_makefile(precision))
        h = hashlib.sha256()
        for name in sorted(SOURCE_FILES):
            h.update(name.encode() + (staging / name).read_bytes())
        folder.mkdir(parents=True, exist_ok=True)
        # the earlier build's products are stale now; only our own names, checked above (a
        # manifest is a file like any other: a name it lists elsewhere is never removed)
        for name in set(earlier) & set(BUILT_FILES):
            (folder / name).unlink(missing_ok=True)
        files = _install(staging, folder, SOURCE_FILES)
    info = ExportInfo(folder, precision, work, h.hexdigest()[:20])
    _write_manifest(folder, {"tool": _TOOL, "rocket": model.cfg.name, "target_m": target, "target_scale": fc.target_scale,
                             "baro_height": fc.baro_height, "rate_hz": rate_hz,
                             "precision": precision, "work": work, "digest": info.digest,
                             "mpc": asdict(mpc_settings), "files": files, "built": {}})
    return info


def _write_manifest(folder: Path, data: dict) -> None:
    tmp = folder / f".{MANIFEST}.{os.getpid()}.tmp"
    tmp.write_text(json.dumps(data, indent=2))
    os.replace(tmp, folder / MANIFEST)


def build(folder, make: str = "make", jobs: int = 2, target: str | None = None) -> Path:
    """Run ``make`` (``target``, default ``all``) in ``folder``; the shared library's path. Raises
    RuntimeError with the compiler's message when the build fails."""
    if shutil.which(make) is None:
        raise RuntimeError(f"{make} not found: the flight computer needs make and a C compiler")
    code, err = run_compiler([make, f"-j{jobs}", "-C", str(folder)] + ([target] if target else []))
    if code != 0:
        raise RuntimeError(f"building the flight computer in {folder} failed: {err.strip()[-400:]}")
    manifest = read_manifest(folder)
    if manifest is not None:            # an export's folder: its products join its manifest
        built = {n: _sha256(Path(folder) / n) for n in BUILT_FILES if (Path(folder) / n).is_file()}
        _write_manifest(Path(folder), {**manifest, "built": {**manifest["built"], **built}})
    return Path(folder) / "libapc_fc.so"
