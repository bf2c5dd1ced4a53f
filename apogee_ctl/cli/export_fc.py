"""``apogee-ctl export-fc MODEL.toml --out DIR``: the flight computer as a C library.

The rocket passes the same plausibility checks as ``simulate`` (an unstable rocket is refused
unless ``--allow-unstable``; the unbraked flight's validity warnings are printed), and the target
must lie in the rocket's envelope: between the apogee with full brakes from burnout and the
apogee with the brakes shut (``--allow-unreachable`` exports it anyway, with a warning). The
control rate must be one the flight computer's problem supports
(:func:`~apogee_ctl.fc_export.functions.rate_range_hz`): the export is built for that rate (its
period is what the pad checks each sample's ``dt`` against) or refused, exit 2. The
folder is the export's own (see :func:`apogee_ctl.fc_export.export.check_export_folder`).
``--target-scale`` says what the target is (the rocket file's ``[control] target_scale`` by
default): the geometric height above the pad or a standard-atmosphere altimeter's reading zeroed
on the pad (checked against the envelope as the geometric height it is in the file's air);
``--baro-height`` what a height input is when the board's barometer gives no pressure.
``--play`` is the command's play in apogee (:func:`~apogee_ctl.control.mpc.command_play`): a plan
whose first node moves the apogee less than it is not sent, so the servo does not chatter on the
estimate's noise (0, the default, sends every plan).
"""
from __future__ import annotations

import math
import shutil
from pathlib import Path

from apogee_ctl.bench.bench_fc import library_sizes
from apogee_ctl.constants import TARGET_APOGEE_AGL_M
from apogee_ctl.control.air import BARO_HEIGHTS, TARGET_SCALES, altimeter_target_ratio
from apogee_ctl.control.mpc import MpcSettings
from apogee_ctl.control.optimize import burnout_state
from apogee_ctl.model.atmosphere import site_air
from apogee_ctl.errors import ModelError
from apogee_ctl.fc_export.export import build, check_export_folder, export_flight_computer
from apogee_ctl.fc_export.functions import rate_range_hz
from apogee_ctl.model.plausibility import flight_warnings
from apogee_ctl.model.simulate import BrakeStep, simulate
from .simulate import add_unstable_option, checked_model, print_warnings

__all__ = ["add_parser", "apogee_span", "check_rate", "run"]


def add_parser(sub):
    """Register the sub-command."""
    p = sub.add_parser("export-fc", help="write the flight computer (EKF, NMPC, state machine) as a C library")
    p.add_argument("model", help="rocket TOML file (with [air_brakes])")
    p.add_argument("--target", type=float, default=TARGET_APOGEE_AGL_M,
                   help=f"target apogee AGL [m] (default {TARGET_APOGEE_AGL_M:g})")
    lo, hi = rate_range_hz()
    p.add_argument("--rate", type=float, default=20.0,
                   help=f"control rate [Hz] (default 20; the flight computer supports {lo:.1f} to {hi:.0f})")
    p.add_argument("--float32", action="store_true", help="single precision (a Cortex-M4F's FPU)")
    p.add_argument("--out", required=True, help="folder to write: new, empty, or an earlier export's (with --force)")
    p.add_argument("--force", action="store_true",
                   help="replace an earlier export in --out (only the files its export.json lists, unchanged)")
    p.add_argument("--allow-unreachable", action="store_true",
                   help="export a target outside the rocket's envelope (full brakes .. brakes shut) with a warning")
    p.add_argument("--target-scale", default=None,
                   help=f"the target's scale: {' or '.join(TARGET_SCALES)} (default: the rocket file's [control] target_scale)")
    p.add_argument("--baro-height", default="geometric",
                   help=f"what the sample's height input baro_m is when no pressure is given: {' or '.join(BARO_HEIGHTS)} "
                        "(default geometric)")
    p.add_argument("--play", type=float, default=0.0,
                   help="the command's play, half-width in apogee [m]: a plan that moves the apogee less is not sent "
                        "(default 0: every plan is sent)")
    add_unstable_option(p)
    p.add_argument("--no-build", action="store_true", help="only write the sources (default: also run make)")
    return p


def apogee_span(model):
    """The apogees [m AGL] the brakes can span, ``(full_brakes, shut)``, and the unbraked flight:
    full brakes from burnout (the lowest any schedule reaches; the flight computer's lockouts
    only raise it) and the brakes shut."""
    _, t_burnout, shut = burnout_state(model)
    full = simulate(model, brake=BrakeStep(math.degrees(model.brake_angle_max_rad), t_burnout))
    return full.apogee_agl_m, shut.apogee_agl_m, shut


def check_rate(rate_hz: float, where: str = "command line") -> None:
    """Refuse a control rate the flight computer's problem does not support
    (:func:`~apogee_ctl.fc_export.functions.rate_range_hz`): a :class:`ModelError` naming the range."""
    lo, hi = rate_range_hz()
    if not (math.isfinite(rate_hz) and lo <= rate_hz <= hi):
        raise ModelError(where, "--rate", f"expected a control rate in [{lo:.1f}, {hi:.0f}] Hz (below, the filter's "
                         f"barometer-lag step is unstable and the brakes would never open; above, two worst-case "
                         f"steps do not fit a period), got {rate_hz:g}")


def run(args) -> int:
    """Run the sub-command."""
    if not (math.isfinite(args.target) and args.target > 0):
        raise ModelError("command line", "--target", f"expected an apogee > 0 m, got {args.target}")
    check_rate(args.rate)
    if not (math.isfinite(args.play) and args.play >= 0.0):
        raise ModelError("command line", "--play", f"expected a half-width in apogee >= 0 m, got {args.play:g}")
    for opt, v, allowed in (("--target-scale", args.target_scale, TARGET_SCALES), ("--baro-height", args.baro_height, BARO_HEIGHTS)):
        if v is not None and v not in allowed:
            raise ModelError("command line", opt, f"expected one of {', '.join(allowed)}, got {v!r}")
    out = Path(args.out)
    check_export_folder(out, args.force)              # before the work: never after it
    model, warnings = checked_model(args)
    cfg = model.cfg
    if cfg.air_brakes is None:
        raise ModelError(args.model, "air_brakes", "the flight computer needs a rocket with [air_brakes]")
    scale = args.target_scale or cfg.control.target_scale
    low, high, unbraked = apogee_span(model)
    warnings = warnings + flight_warnings(unbraked)
    print_warnings(warnings)
    geometric = args.target
    if scale == "standard_altimeter":
        site = site_air(model.atmosphere)
        geometric = float(site.height_of_pressure_ratio(altimeter_target_ratio(float(site.pressure(0.0)), args.target)))
    if not low <= geometric <= high:
        on = "" if scale == "geometric" else f" ({geometric:.0f} m geometric in the file's air)"
        what = (f"target {args.target:g} m{on} is outside the rocket's envelope: {low:.0f} m with full brakes from "
                f"burnout to {high:.0f} m with the brakes shut")
        if not args.allow_unreachable:
            raise ModelError("command line", "--target", what + " (--allow-unreachable exports it anyway)")
        print_warnings([what + ": the flight computer cannot reach it"])
    info = export_flight_computer(model, out, args.target, args.rate, "float32" if args.float32 else "float64",
                                  mpc_settings=MpcSettings(command_play_m=args.play),
                                  force=args.force, target_scale=scale, baro_height=args.baro_height)
    print(f"target {args.target:g} m on the {scale.replace('_', ' ')} scale; height input {args.baro_height.replace('_', ' ')}"
          + (f"; command play +-{args.play:g} m" if args.play else ""))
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
