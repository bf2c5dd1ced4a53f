"""``apogee-ctl import DESIGN.ork -o ROCKET.toml``: an OpenRocket design as a rocket file.

Prints what was mapped, approximated and dropped, then our mass, centre of mass, centre of
pressure and static margin at lift-off beside OpenRocket's own (when the file stores a simulation
with its data), and its stored apogee.
"""
from __future__ import annotations

import math
import os
from pathlib import Path

import numpy as np

from apogee_ctl.model.config import load_rocket
from apogee_ctl.model.dynamics import FlightModel, mass_properties
from apogee_ctl.errors import ModelError
from apogee_ctl.model.shipped import shipped_files

__all__ = ["add_parser", "summary", "run"]


def add_parser(sub):
    """Register the sub-command."""
    p = sub.add_parser("import", help="read an OpenRocket design (.ork) into a rocket TOML file")
    p.add_argument("design", help="OpenRocket design (.ork: zipped, gzipped or plain XML)")
    p.add_argument("-o", "--out", required=True, metavar="ROCKET.toml", help="rocket file to write")
    p.add_argument("--motor", action="append", metavar="FILE",
                   help="motor file(s) (.eng/.rse) to resolve the design's motor against (default: the shipped motors)")
    p.add_argument("--force", action="store_true", help="overwrite an existing output file")
    return p


def summary(cfg_path, imp) -> list[tuple[str, float, float | None, str]]:
    """(quantity, ours, OpenRocket's or None, unit) at lift-off, ours from the written file."""
    model = FlightModel.from_config(load_rocket(cfg_path))
    mp = mass_properties(model.cfg, model.motor, 0.0)
    margin, _, _, xcp = (float(np.array(v).ravel()[0]) for v in model.stability(0.0, 1e-4, 0.1, model.p_default))
    st = imp.stored
    return [("mass at lift-off", float(mp.mass), st.get("or_mass_kg"), "kg"),
            ("centre of mass", float(mp.xcm), st.get("or_cg_m"), "m"),
            ("centre of pressure", xcp, st.get("or_cp_m"), "m"),
            ("static margin", margin, st.get("or_margin_cal"), "cal")]


def run(args) -> int:
    """Run the sub-command."""
    from apogee_ctl.logs.openrocket import read_ork, resolve_motor, to_toml
    out = Path(args.out)
    if out.exists() and not args.force:
        raise ModelError(str(out), "file", "exists: give --force to overwrite")
    imp = read_ork(args.design)
    candidates = [Path(m) for m in args.motor] if args.motor else \
        [p for p in shipped_files("motors") if p.suffix.lower() in (".eng", ".rse")]
    motor = resolve_motor(imp, candidates)
    rel = os.path.relpath(motor.resolve(), out.resolve().parent)
    if rel.startswith(os.pardir + os.sep + os.pardir):     # far away: the absolute path reads better
        rel = str(motor.resolve())
    imp.sections["motor"] = {"file": rel, **imp.sections["motor"]}
    imp.note("air brakes", "dropped", "OpenRocket has no air-brake component: add an [air_brakes] section "
                                      "(models/README.md); a mass component for the mechanism is kept as mass")
    order = ["name", "description", "body", "nose", "boattail", "fins", "mass", "motor", "launch_lug", "site", "wind"]
    sections = {k: imp.sections[k] for k in order if k in imp.sections}
    out.write_text(f"# imported by apogee-ctl import from {Path(args.design).name}; positions from the nose tip [m]\n"
                   + to_toml(sections))
    w = max(len(r[0]) for r in imp.rows)
    print(f"{'component':<{w}}  {'status':<12}  detail")
    for comp, status, detail in imp.rows:
        print(f"{comp:<{w}}  {status:<12}  {detail}")
    print()
    print(f"{'at lift-off':<20} {'ours':>10} {'OpenRocket':>11}")
    for name, ours, theirs, unit in summary(out, imp):
        t = f"{theirs:11.3f}" if theirs is not None and math.isfinite(theirs) else f"{'-':>11}"
        print(f"{name:<20} {ours:10.3f} {t}  {unit}")
    if "apogee_m" in imp.stored:
        print(f"OpenRocket's stored apogee {imp.stored['apogee_m']:.1f} m (run 'apogee-ctl simulate {out}' for ours)")
    print(f"wrote {out}")
    return 0
