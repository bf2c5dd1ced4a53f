"""``apogee-ctl import DESIGN.ork -o ROCKET.toml``: an OpenRocket design as a rocket file.

Prints what was mapped, approximated and dropped, then our mass and centre of mass at lift-off,
centre of pressure and static margin at the instant OpenRocket first gives them (its time and
Mach number), beside OpenRocket's own figures stored in the file, and its stored apogee. The
design's motor is found in the motor library (shipped, ``$APOGEE_CTL_MOTORS``, ``--motor-folder``)
or given with ``--motor FILE`` (any motor; a note says when it differs from the design's).

The rocket file is written beside its destination, read back with the rocket-file loader (the
motor, every table), and only then moved into place: a file that cannot be read back is never
left on disk.
"""
from __future__ import annotations

import math
import os
import tempfile
import tomllib
from pathlib import Path

import numpy as np

from apogee_ctl.errors import ModelError
from apogee_ctl.model.config import load_rocket
from apogee_ctl.model.dynamics import FlightModel, mass_properties

__all__ = ["add_parser", "summary", "resolve", "readback", "write_checked", "run"]

ORDER = ["name", "description", "body", "nose", "transition", "boattail", "fins", "mass", "motor", "launch_lug", "aero",
         "site", "wind", "recovery"]


def add_parser(sub):
    """Register the sub-command."""
    p = sub.add_parser("import", help="read an OpenRocket design (.ork) into a rocket TOML file")
    p.add_argument("design", help="OpenRocket design (.ork: zipped, gzipped or plain XML)")
    p.add_argument("-o", "--out", required=True, metavar="ROCKET.toml", help="rocket file to write")
    p.add_argument("--motor", metavar="FILE",
                   help="fly this motor file (.eng/.rse; of a file of several motors, the design's designation); "
                        "default: the design's motor from the library")
    p.add_argument("--motor-folder", action="append", default=[], metavar="DIR",
                   help="a folder of motor files searched before the shipped ones (also $APOGEE_CTL_MOTORS)")
    p.add_argument("--stage", metavar="N|NAME",
                   help="the lowest stage of the stack imported (1 = the sustainer at the top); default: the first "
                        "stage from the top with a motor mount and fins")
    p.add_argument("--no-recovery", action="store_true",
                   help="leave the recovery devices out of the rocket file (they are written as [[recovery]] otherwise)")
    p.add_argument("--force", action="store_true", help="overwrite an existing output file")
    return p


def summary(cfg, imp) -> list[tuple[str, float, float | None, str]]:
    """(quantity, ours, OpenRocket's or None, unit): mass and CG at lift-off, CP and margin at
    OpenRocket's first instant with them (its time, Mach number and angle of attack; lift-off at
    Mach 0.1 without one),
    ours from the written file (``cfg``: a path or the RocketConfig :func:`write_checked` read back).
    OpenRocket's figures only where its stored flight is of the imported stack and motor."""
    model = FlightModel.from_config(cfg if not isinstance(cfg, (str, Path)) else load_rocket(cfg))
    st = imp.stored if imp.stored.get("comparable", True) and not imp.stored.get("motor_replaced") else {}
    mp = mass_properties(model.cfg, model.motor, 0.0)
    t = st.get("or_at_t_s", 0.0)
    mach = st.get("or_at_mach", 0.1)
    t = t if t is not None and math.isfinite(t) else 0.0
    mach = min(max(mach if mach is not None and math.isfinite(mach) else 0.1, 0.01), 0.8)
    alpha = st.get("or_at_alpha_rad", 1e-4)       # OpenRocket's angle of attack then (its body lift moves the CP)
    alpha = min(max(alpha if alpha is not None and math.isfinite(alpha) else 1e-4, 1e-4), 0.5)
    margin, _, _, xcp = (float(np.array(v).ravel()[0]) for v in model.stability(t, alpha, mach, model.p_default))
    return [("mass at lift-off", float(mp.mass), st.get("or_mass_kg"), "kg"),
            ("centre of mass", float(mp.xcm), st.get("or_cg_m"), "m"),
            ("centre of pressure", xcp, st.get("or_cp_m"), "m"),
            ("static margin", margin, st.get("or_margin_cal"), "cal")]


def resolve(imp, motor_file=None, folders=()):
    """The motor to fly: ``(path, designation or None, EngFile)``; ``designation`` is written to the
    rocket file when the motor's file holds several. A given file whose motor differs from the
    design's is flown with a note."""
    from apogee_ctl.model.motor import motor_key, read_eng_motors, read_motor_file
    from apogee_ctl.model.motorlib import find_motor, library
    want = imp.stored.get("motor_designation", "")
    if motor_file:
        p = Path(motor_file)
        if p.suffix.lower() == ".eng":
            skipped = []
            motors = read_eng_motors(p, skipped=skipped)
            for why in skipped:
                imp.note("motor file", "dropped", f"a motor of the file refused: {why}")
            mine = [m for m in motors if motor_key(m.name) == motor_key(want)]
            if len(motors) > 1 and not mine:
                raise ModelError(str(p), "motor", f"{len(motors)} motors, none the design's {want!r}: "
                                                  "give a file of the one to fly")
            eng = (mine or motors)[0]
        else:
            eng = read_motor_file(p)
        if motor_key(eng.name) != motor_key(want):
            imp.stored["motor_replaced"] = True
            imp.note("motor", "approximated", f"flown on {eng.name} ({p.name}), not the design's {want}: "
                                              "OpenRocket's stored figures are for its own motor and are not compared")
        several = p.suffix.lower() == ".eng" and len(motors) > 1
        return p, eng.name if several else None, eng
    notes = []
    lib = library(folders, notes=notes)
    try:
        m = find_motor(want, imp.stored.get("motor_manufacturer", ""), lib)
    except ModelError as err:
        raise ModelError(imp.source, "motor", f"the design's motor {want!r} ({imp.stored.get('motor_manufacturer')}): "
                                              f"{err.what}") from None
    several = m.path.suffix.lower() == ".eng" and sum(1 for x in lib if x.path == m.path) > 1
    imp.note("motor", "mapped", f"{m.eng.manufacturer} {m.eng.name} from {m.path.name}"
             + (" (shipped)" if m.shipped else ""))
    return m.path, m.eng.name if several else None, m.eng


def _known_sections() -> set:
    from apogee_ctl.model import config
    return set(getattr(config, "_SECTIONS", {})) | set(getattr(config, "EXTRA_SECTIONS", ()))


def readback(path):
    """Load a written rocket file as the rocket-file loader does (:class:`RocketConfig`, motor
    included). Where this build's loader does not know the ``[[recovery]]`` tables (the descent
    model's), they are checked as TOML against their schema and the rest is loaded without them
    (a copy beside the file, removed after).

    Parameters
    ----------
    path : str or Path
        The rocket file.

    Returns
    -------
    RocketConfig

    Raises
    ------
    ModelError
        The file does not parse, or the loader or the recovery schema refuses it.
    """
    path = Path(path)
    text = path.read_text(encoding="utf-8")
    try:
        data = tomllib.loads(text)
    except tomllib.TOMLDecodeError as err:
        raise ModelError(str(path), "TOML", str(err)) from None
    if "recovery" not in data or "recovery" in _known_sections():
        cfg = load_rocket(path)
        FlightModel.from_config(cfg)
        return cfg
    _check_recovery(path, data["recovery"])
    lines, skip = [], False
    for line in text.splitlines():
        if line.strip().startswith("["):
            skip = line.strip() == "[[recovery]]"
        if not skip:
            lines.append(line)
    fd, aside = tempfile.mkstemp(prefix=".import-check-", suffix=".toml", dir=path.resolve().parent)
    try:
        with os.fdopen(fd, "w", encoding="utf-8") as f:
            f.write("\n".join(lines) + "\n")
        cfg = load_rocket(aside)
        FlightModel.from_config(cfg)
        return cfg
    finally:
        Path(aside).unlink(missing_ok=True)


def write_checked(out: Path, text: str, source: str | None = None):
    """Write ``text`` to ``out`` only if it reads back (:func:`readback`): a temporary file beside
    ``out`` is read back, then renamed over ``out``; on any failure it is removed and the error
    raised (nothing is left on disk), naming ``source`` (the design) when given.

    Returns
    -------
    RocketConfig
        The rocket as read back.
    """
    out = Path(out)
    try:
        fd, tmp = tempfile.mkstemp(prefix=".import-", suffix=".toml", dir=out.resolve().parent)
    except OSError as err:
        raise ModelError(str(out), "file", f"cannot be written: {err.strerror}") from None
    tmp = Path(tmp)
    try:
        try:
            with os.fdopen(fd, "w", encoding="utf-8") as f:
                f.write(text)
        except OSError as err:
            raise ModelError(str(out), "file", f"cannot be written: {err.strerror}") from None
        try:
            cfg = readback(tmp)
        except ModelError as err:
            if source is None:
                raise ModelError(str(out), "written file", f"does not read back ({err.where}: {err.what}); nothing written") from None
            raise ModelError(source, "the rocket file it gives", f"does not read back ({err.where}: {err.what}); "
                                                                 f"nothing written to {out}") from None
        try:
            os.replace(tmp, out)
        except OSError as err:
            raise ModelError(str(out), "file", f"cannot be written: {err.strerror}") from None
        tmp = None
        return cfg
    finally:
        if tmp is not None:
            tmp.unlink(missing_ok=True)


_RECOVERY_KEYS = {"name": str, "kind": str, "cd": float, "diameter_m": float, "area_m2": float, "cd_area_m2": float,
                  "deploy": str, "delay_s": float, "altitude_m": float, "time_s": float, "opening_s": float}


def _check_recovery(out, tables):
    """The ``[[recovery]]`` schema (name, kind, cd with diameter_m or area_m2 or cd_area_m2 alone,
    deploy apogee/altitude/time with its altitude_m or time_s, delay_s, opening_s)."""
    for k, t in enumerate(tables):
        where = f"recovery[{k}]"
        for key, v in t.items():
            want = _RECOVERY_KEYS.get(key)
            if want is None or not isinstance(v, (int, float) if want is float else want) or isinstance(v, bool):
                raise ModelError(str(out), f"{where}.{key}", "written with an unknown key or type; nothing written")
            if want is float and not (math.isfinite(v) and v >= 0):
                raise ModelError(str(out), f"{where}.{key}", f"written as {v}; nothing written")
        if t.get("kind") not in ("parachute", "streamer") or t.get("deploy") not in ("apogee", "altitude", "time"):
            raise ModelError(str(out), where, "written without a kind or deployment event; nothing written")
        size = [key for key in ("diameter_m", "area_m2") if key in t]
        if not (("cd" in t and len(size) == 1) or ("cd_area_m2" in t and "cd" not in t and not size)):
            raise ModelError(str(out), where, "written without a C_D and one size; nothing written")
        need = {"altitude": "altitude_m", "time": "time_s"}.get(t["deploy"])
        if need and need not in t:
            raise ModelError(str(out), where, f"deploy {t['deploy']} written without {need}; nothing written")


def run(args) -> int:
    """Run the sub-command."""
    from apogee_ctl.logs.openrocket import read_ork, recovery_tables
    from apogee_ctl.model.rocketfile import dumps_toml, toml_comment
    from apogee_ctl.model.motor import Motor
    out = Path(args.out)
    if out.exists() and not args.force:
        raise ModelError(str(out), "file", "exists: give --force to overwrite")
    if out.exists() and not out.is_file():
        raise ModelError(str(out), "file", "is not a file")
    if not out.resolve().parent.is_dir():
        raise ModelError(str(out), "file", "its folder does not exist")
    imp = read_ork(args.design, stage=args.stage)
    motor, designation, eng = resolve(imp, args.motor, args.motor_folder)
    rel = os.path.relpath(motor.resolve(), out.resolve().parent)
    if rel.startswith(os.pardir + os.sep + os.pardir):     # far away: the absolute path reads better
        rel = str(motor.resolve())
    imp.sections["motor"] = {"file": rel, **({"designation": designation} if designation else {}), **imp.sections["motor"]}
    recovery = recovery_tables(imp, Motor.from_eng(eng).burn_time_s)
    if recovery and not getattr(args, "no_recovery", False):
        imp.sections["recovery"] = recovery
    elif recovery:
        imp.note("recovery", "dropped", f"{len(recovery)} device(s) left out (--no-recovery)")
    imp.note("air brakes", "dropped", "OpenRocket has no air-brake component: add an [air_brakes] section "
                                      "(models/README.md); a mass component for the mechanism is kept as mass")
    sections = {k: imp.sections[k] for k in ORDER if k in imp.sections}
    head = f"# imported by apogee-ctl import from {toml_comment(Path(args.design).name)}; positions from the nose tip [m]\n"
    cfg = write_checked(out, head + dumps_toml(sections), str(args.design))
    w = max(len(r[0]) for r in imp.rows)
    print(f"{'component':<{w}}  {'status':<12}  detail")
    for comp, status, detail in imp.rows:
        print(f"{comp:<{w}}  {status:<12}  {detail}")
    print()
    st = imp.stored
    at = []
    for key, fmt in (("or_at_t_s", "t = {:.2f} s"), ("or_at_mach", "Mach {:.2f}"), ("or_at_alpha_rad", "angle of attack {:.1f} deg")):
        v = st.get(key)
        if v is not None and math.isfinite(v):
            at.append(fmt.format(math.degrees(v) if key == "or_at_alpha_rad" else v))
    when = f" (CP and margin at {', '.join(at)})" if at else ""
    print(f"{'':<20} {'ours':>10} {'OpenRocket':>11}{when}")
    for name, ours, theirs, unit in summary(cfg, imp):
        t = f"{theirs:11.3f}" if theirs is not None and math.isfinite(theirs) else f"{'-':>11}"
        print(f"{name:<20} {ours:10.3f} {t}  {unit}")
    if not st.get("comparable", True):
        print("OpenRocket's stored flight is not of the imported stack and motors (a stage or a motor dropped): not compared")
    if "apogee_m" in st:
        print(f"OpenRocket's stored apogee {st['apogee_m']:.1f} m in {st.get('simulation', 'its simulation')!r} "
              f"(run 'apogee-ctl simulate {out}' for ours)")
    print(f"wrote {out}")
    return 0
