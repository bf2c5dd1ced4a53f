"""``apogee-ctl export-fc MODEL.toml --out DIR``: the flight computer as a C library."""
from __future__ import annotations

import math
import shutil
from pathlib import Path

from apogee_ctl.bench.bench_fc import library_sizes
from apogee_ctl.model.config import load_rocket
from apogee_ctl.constants import TARGET_APOGEE_AGL_M
from apogee_ctl.model.dynamics import FlightModel
from apogee_ctl.errors import ModelError
from apogee_ctl.fc_export.export import build, export_flight_computer

__all__ = ["add_parser", "run"]


def add_parser(sub):
    """Register the sub-command."""
    p = sub.add_parser("export-fc", help="write the flight computer (EKF, NMPC, state machine) as a C library")
    p.add_argument("model", help="rocket TOML file (with [air_brakes])")
    p.add_argument("--target", type=float, default=TARGET_APOGEE_AGL_M,
                   help=f"target apogee AGL [m] (default {TARGET_APOGEE_AGL_M:g})")
    p.add_argument("--rate", type=float, default=20.0, help="control rate [Hz] (default 20)")
    p.add_argument("--float32", action="store_true", help="single precision (a Cortex-M4F's FPU)")
    p.add_argument("--out", required=True, help="folder to write (created)")
    p.add_argument("--no-build", action="store_true", help="only write the sources (default: also run make)")
    return p


def run(args) -> int:
    """Run the sub-command."""
    if not (math.isfinite(args.target) and args.target > 0):
        raise ModelError("command line", "--target", f"expected an apogee > 0 m, got {args.target}")
    if not (math.isfinite(args.rate) and 1.0 <= args.rate <= 1000.0):
        raise ModelError("command line", "--rate", f"expected a control rate in [1, 1000] Hz, got {args.rate:g}")
    out = Path(args.out)
    if out.exists() and not out.is_dir():
        raise ModelError("command line", "--out", f"{out} exists and is not a folder")
    cfg = load_rocket(args.model)
    if cfg.air_brakes is None:
        raise ModelError(args.model, "air_brakes", "the flight computer needs a rocket with [air_brakes]")
    model = FlightModel.from_config(cfg)
    info = export_flight_computer(model, out, args.target, args.rate, "float32" if args.float32 else "float64")
    print(f"wrote {info.precision} flight computer for {cfg.name} into {out} "
          f"(work arrays: {info.work['w']} reals, {info.work['iw']} ints)")
    if not args.no_build and shutil.which("make") and shutil.which("cc"):
        try:
            build(out)
        except RuntimeError as exc:
            raise ModelError(str(out), "make", str(exc)) from None
        s = library_sizes(out / "libapc_fc.a")
        print(f"built {out / 'libapc_fc.a'}: .text {s['text_B']} B, static RAM (.data+.bss) {s['static_ram_B']} B")
    return 0
