"""The command's smoothing measured in the C loop: ``python tests/bench_command_play.py [RUNS] [SEED]``.

Dispersed flights (seed 0 by default, 40) flown by the generated C flight computer in the C loop
(:func:`apogee_ctl.flight.study.fly_one`, ``fc="c"``: the study's flights, its draws of the
preset's sensor and servo errors), every setting on the same flights with the same noise: per
preset and setting, the mean and p95 |miss| of the reachable flights (the full brakes' apogee
below the target, the unbraked above) [m], command reversals per flight (mean, max; any change
of direction of ``brake_angle_cmd_rad``), servo travel per flight (the sum of the servo's moves)
[deg], and the paired difference of |miss| against the first setting (mean, its standard error
over the flights, and the p95's bootstrap spread) [m].

``--presets nominal,realistic`` (or ``realistic:ERROR`` for one error of the preset alone,
``realistic-ERROR`` for the preset without it), ``--settings NAME=FIELD:VALUE/FIELD:VALUE,...``
(:class:`~apogee_ctl.control.mpc.MpcSettings` fields; ``free`` is the default settings), ``--worst``
prints each setting's worst flights. Slow (a study library built per setting): not part of the tests.
"""
from __future__ import annotations

import argparse
import math
import sys

import numpy as np

from apogee_ctl import FlightModel, load_rocket
from apogee_ctl.control.mpc import MpcSettings
from apogee_ctl.flight.baselines import nominal_baselines
from apogee_ctl.flight.presets import load_preset
from apogee_ctl.flight.study import StudyOptions, dispersed_samples, fly_one
from pathlib import Path

ROCKET = Path(__file__).resolve().parents[1] / "models" / "roro1_airbrakes.toml"


def reversals(c) -> int:
    """Changes of direction of a command series [-]."""
    d = np.diff(np.asarray(c))
    s = np.sign(d[np.abs(d) > 1e-7])
    return int(np.sum(s[1:] != s[:-1]))


def preset_of(name: str):
    """``nominal``, ``realistic``, ``realistic:ERROR`` (that error alone), ``realistic-ERROR`` (without it)."""
    if ":" in name:
        base, err = name.split(":", 1)
        return load_preset(base).only(err)
    if "-" in name:
        base, err = name.split("-", 1)
        return load_preset(base).without(err)
    return load_preset(name)


def fly_setting(model, preset, settings: MpcSettings, runs: int, seed: int) -> np.ndarray:
    """``runs x 4``: signed miss [m], reversals [-], servo travel [deg], reachable (1/0)."""
    opts = StudyOptions(controllers=("mpc",), fc="c", preset=preset, mpc=settings, keep_logs=True)
    P = dispersed_samples(model, runs, seed, preset)
    draws = {g: preset.option_draws(g, runs, seed) for g in ("sensors", "servo")}
    base, _ = nominal_baselines(model, opts.target, opts.actuator, [])
    rows = []
    for i in range(runs):
        se, sv = ({k: float(v[i]) for k, v in draws[g].items()} for g in ("sensors", "servo"))
        out = fly_one(model, opts, base, seed, i, P[i], se, sv)
        m = out["mpc"]
        fl = m.get("flight")
        if fl is None:
            rows.append((math.nan, math.nan, math.nan, 0.0))
            continue
        reach = out["full_brakes"]["apogee_m"] < opts.target < out["unbraked_m"]
        rows.append((fl.error_m, reversals(fl.log["brake_angle_cmd_rad"]),
                     math.degrees(np.sum(np.abs(np.diff(fl.log["brake_angle_rad"])))), float(reach)))
    return np.array(rows)


def parse_settings(text: str) -> dict:
    out = {}
    for item in text.split(","):
        name, _, fields = item.partition("=")
        kw = {}
        for f in filter(None, fields.split("/")):
            k, v = f.split(":")
            kw[k] = type(getattr(MpcSettings(), k))(float(v)) if not isinstance(getattr(MpcSettings(), k), bool) else v == "1"
        out[name] = MpcSettings(**kw)
    return out


def summary(r, ref, rng) -> str:
    ok = r[:, 3] > 0
    a, b = np.abs(r[ok, 0]), np.abs(ref[ok, 0])
    d = a - b
    boot = [np.percentile(a[j], 95) - np.percentile(b[j], 95) for j in (rng.integers(0, len(a), len(a)) for _ in range(400))]
    return (f"|miss| {a.mean():.2f} / {np.percentile(a, 95):.2f} m ({ok.sum()} reachable), "
            f"reversals {r[:, 1].mean():.1f} (max {r[:, 1].max():.0f}), travel {r[:, 2].mean():.0f} deg; "
            f"paired d|miss| {d.mean():+.2f} +- {d.std(ddof=1) / math.sqrt(len(d)):.2f} m (se), "
            f"d p95 {np.percentile(a, 95) - np.percentile(b, 95):+.2f} (boot sd {np.std(boot):.2f}) m")


def main(argv=None):
    ap = argparse.ArgumentParser()
    ap.add_argument("runs", nargs="?", type=int, default=40)
    ap.add_argument("seed", nargs="?", type=int, default=0)
    ap.add_argument("--presets", default="nominal,realistic")
    ap.add_argument("--settings", default="free=,play10=command_play_m:10")
    ap.add_argument("--worst", action="store_true")
    a = ap.parse_args(argv)
    model = FlightModel.from_config(load_rocket(ROCKET))
    settings = parse_settings(a.settings)
    for pname in a.presets.split(","):
        preset = preset_of(pname)
        res = {n: fly_setting(model, preset, s, a.runs, a.seed) for n, s in settings.items()}
        ref = next(iter(res.values()))
        for n, r in res.items():
            print(f"{pname:>28} {n:>12}: {summary(r, ref, np.random.default_rng(0))}", flush=True)
            if a.worst:
                d = np.abs(r[:, 0]) - np.abs(ref[:, 0])
                w = np.argsort(-d)[:3]
                print("      worst paired:", ", ".join(f"#{i} {ref[i, 0]:+.1f} -> {r[i, 0]:+.1f} m" for i in w), flush=True)
    return 0


if __name__ == "__main__":
    sys.exit(main())
