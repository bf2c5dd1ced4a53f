"""A benchmark the identification cannot be tuned to: ``python tests/bench_identify_untunable.py``.

A generator draws, from the stated ranges below and a seed, a rocket (dry mass, motor, site:
elevation, air temperature, pad pressure, rail angle), a log (rate, channel set, pad segment,
noise level, clock offset) and zero, one or two hidden effects with their sizes (small ones near the
negligible bands included), and flies it on one of three truths that are not our model:

- ``independent``: tests/independent_sim.py (its own equations, atmosphere, gravity, spline drag);
- ``rocketpy``: tests/rocketpy_sim.py (RocketPy's 6-DoF; no barometer: pressure logs become altitude);
- ``third``: tests/third_sim.py (3-DoF with pitch dynamics and weathercocking, linear drag, ISA via
  ambiance, constant gravity, RK4), written for this benchmark and never used to set anything.

The independent simulator and RocketPy fly the same drag table (tests/data/roro1_ab_cd_mach.csv,
made along the shipped rocket's flight at its 1400 m, 35 C site) at every drawn site, while our
build-up's skin friction falls with the Reynolds number: at a low, cool site (268 m, 17 C: Reynolds
numbers 23 % higher) our C_D is 1.6-2.2 % below the table, 20-23 m of apogee (0.7 %) that a clean log
there shows as a negligible ``drag_scale`` of about 1.02 (tests/test_rocketpy_truth.py measures it).

The thresholds of the identification (the floor, the negligible bands, the instruments' closure
test) were set on the independent simulator's logs before this benchmark was written; the other two
truths are only scored. Each log is identified by :func:`apogee_ctl.identify.identify` and scored
per class:

- ``clean``: no hidden effect; right when nothing is named (``none`` or ``negligible``, no
  instrument named);
- ``airframe``: library effects of the flight; right when the named set is the hidden one, or an
  ambiguity set holds it (a small effect may instead be ``negligible`` or ``undecided``);
- ``instrument``: accelerometer bias or scale, a channel's lag, a lag shared by every channel, the
  clock's rate; right when the instruments stage (or the airframe fit's own sensor effect) names it
  and no airframe effect is named;
- ``mixed``: one of each;
- ``unexplained``: every log whose residual is above twice the floor with nothing accepted must say
  ``unexplained`` (counted over all logs).

Each new rocket costs about a minute of CasADi compilation on this machine, so the rockets are
drawn from a pool of :data:`N_ROCKETS` variants per run (each drawn from the ranges); everything else
is drawn per log. The rows are written as JSON after every log (``--json``), and a run resumes from
its file. Slow (about 10 s a log after the pool is built): not part of the test run.
"""
from __future__ import annotations

import argparse
import json
import sys
import tempfile
import time
from pathlib import Path

import numpy as np

HERE = Path(__file__).resolve().parent
sys.path.insert(0, str(HERE))
sys.path.insert(0, str(HERE.parent))

from independent_sim import BRAKE, NOISE, Hidden, Rocket, fly, make_log, to_flightlog  # noqa: E402

ROOT = HERE.parent
TRUTHS = ("independent", "rocketpy", "third")
N_ROCKETS = 3
#: the ranges the generator draws from
RANGES = {
    "dry_mass_kg": (16.5, 19.5),
    "motor": ("AeroTech_M2100G.eng", "AeroTech_M2400T.eng", "Cesaroni_M1670.eng"),
    "site_elevation_m": (0.0, 1500.0),
    "site_temperature_C": (5.0, 38.0),
    "pad_pressure_share": (0.985, 1.015),      # of the ISA pressure at the elevation
    "rail_angle_deg": (80.0, 89.0),
    "rate_hz": (10, 20, 50, 100),
    "channels": (("altitude_agl", "accel_axial"), ("pressure", "accel_axial"), ("altitude_agl",), ("pressure",)),
    "pad_s": (0.0, 0.0, 2.0, 5.0),
    "noise_factor": (0.5, 2.0),
    "clock_offset_s": (-0.1, 0.1),
    "classes": {"clean": 0.25, "airframe": 0.35, "instrument": 0.3, "mixed": 0.1},
}
#: hidden effect -> (field of Hidden, size range of the departure, sign: +1, -1 or 0 for both, small below)
AIRFRAME = {"drag_scale": ("drag_scale", (0.01, 0.12), 0, 0.02), "drag_mach": ("drag_mach_k", (0.1, 0.6), 1, 0.15),
            "thrust_scale": ("thrust_scale", (0.01, 0.06), 0, 0.015), "mass": ("mass_scale", (0.02, 0.08), 0, 0.03),
            "burn_time": ("burn_stretch", (0.03, 0.15), 1, 0.05),
            "brake_cd0_scale": ("brake_cd0_scale", (0.05, 0.25), 0, 0.08),
            "brake_lag": ("brake_lag_s", (0.1, 0.4), 1, 0.15)}
INSTRUMENT = {"accel_bias": ("accel_bias", (0.05, 0.5), 0, 0.15), "accel_scale": ("accel_scale", (0.01, 0.05), 0, 0.02),
              "altitude_lag": ("altitude_lag_s", (0.05, 0.4), 1, 0.12), "accel_lag": ("accel_lag_s", (0.05, 0.3), 1, 0.12),
              "shared_lag": ("shared_lag_s", (0.1, 0.5), 1, 0.15), "clock_rate": ("clock_rate", (0.001, 0.006), 0, 0.002)}
NEUTRAL_ONE = {"drag_scale", "thrust_scale", "mass_scale", "burn_stretch", "brake_cd0_scale"}
#: what the identification may call each hidden instrument error (instruments stage, airframe sensor effect)
INSTRUMENT_NAMES = {"accel_bias": {"accel_bias", "accel_one_g_error"}, "accel_scale": {"accel_scale", "accel_one_g_error"},
                    "altitude_lag": {"height_lag_s", "altitude_lag", "altitude_average"},
                    "accel_lag": {"accel_lag_s", "accel_lag", "accel_average"}, "shared_lag": {"shared_lag_s"},
                    "clock_rate": {"clock_rate"}}
#: what the identification may leave undecided and still have found, and which hidden errors it finds:
#: the clock's rate, which the kinematics read only as the height channel's gain (the day's air, an
#: altimeter's gain, the accelerometer's scale with its bias, or the clock: a true clock decides), is
#: found when it is one of the readings said; a one-channel log moved in time reads a lag of its one
#: channel or its zero off lift-off (an accelerometer's channel or the lift-off's time decides), and
#: on one channel a lag shared by every channel is that channel's. The same reading on a log without
#: those errors hidden is a false alarm, unless the hidden error is one of the clock's other readings
#: (:data:`ON_THE_GAIN_LINE`)
UNDECIDED_FOUND = {"clock_rate": {"clock_rate"}, "height_lag_s": {"altitude_lag", "shared_lag"}}
ON_THE_GAIN_LINE = {"accel_scale"}
SENSOR_SIDE = {"accel_bias", "altimeter_offset", "altimeter_scale", "altitude_lag", "accel_lag", "altitude_average",
               "accel_average", "vz_scale"}


def draw_rocket(rng) -> dict:
    """One rocket and site from :data:`RANGES`."""
    from ambiance import Atmosphere as ISA
    r = RANGES
    elev = float(rng.uniform(*r["site_elevation_m"]))
    return {"dry_mass_kg": round(float(rng.uniform(*r["dry_mass_kg"])), 3), "motor": str(rng.choice(r["motor"])),
            "site_elevation_m": round(elev, 1), "site_temperature_C": round(float(rng.uniform(*r["site_temperature_C"])), 2),
            "pad_pressure_Pa": round(float(ISA(elev).pressure[0]) * float(rng.uniform(*r["pad_pressure_share"])), 1),
            "rail_angle_deg": round(float(rng.uniform(*r["rail_angle_deg"])), 2)}


def _hidden_value(rng, spec):
    field, (lo, hi), sign, small = spec
    size = float(rng.uniform(lo, hi))
    s = sign if sign else float(rng.choice((-1.0, 1.0)))
    val = (1.0 + s * size) if field in NEUTRAL_ONE else s * size
    return field, val, size < small


def draw_log(rng, truth: str) -> dict:
    """One log's draw: its class, hidden effects and artefacts."""
    r = RANGES
    cls = str(rng.choice(list(r["classes"]), p=list(r["classes"].values())))
    effects = []
    if cls in ("airframe", "mixed"):
        effects.append(str(rng.choice(list(AIRFRAME))))
    if cls in ("instrument", "mixed"):
        effects.append(str(rng.choice(list(INSTRUMENT))))
    if cls == "airframe" and rng.uniform() < 0.2:
        effects.append(str(rng.choice([e for e in AIRFRAME if e != effects[0]])))
    hidden, small = {}, False
    for e in effects:
        f, v, sm = _hidden_value(rng, AIRFRAME.get(e) or INSTRUMENT[e])
        hidden[f] = v
        small |= sm
    chans = r["channels"][int(rng.integers(len(r["channels"])))]
    if any(e in INSTRUMENT for e in effects) and rng.uniform() < 0.8:
        chans = r["channels"][int(rng.integers(2))]    # instrument errors mostly on two-channel logs
    if truth == "rocketpy" or "altitude_lag" in effects:
        # the simulators lag the altitude channel, not the pressure: an altitude lag hidden in a
        # pressure log would be no departure at all (the log is moved to the altitude channel; no draw)
        chans = tuple("altitude_agl" if c == "pressure" else c for c in chans)
    hidden["pad_s"] = float(rng.choice(r["pad_s"]))
    hidden["clock_offset_s"] = round(float(rng.uniform(*r["clock_offset_s"])), 3)
    return {"class": cls, "effects": effects, "hidden": hidden, "small": bool(small), "channels": list(chans),
            "rate_hz": int(rng.choice(r["rate_hz"])), "noise_factor": round(float(rng.uniform(*r["noise_factor"])), 3),
            "seed": int(rng.integers(1 << 30))}


def _toml(rocket: dict, folder: Path) -> Path:
    text = (ROOT / "models" / "roro1_airbrakes.toml").read_text()
    rep = {"mass_kg = 17.8": f"mass_kg = {rocket['dry_mass_kg']}",
           'file = "motors/AeroTech_M2100G.eng"': f'file = "{ROOT / "models" / "motors" / rocket["motor"]}"',
           "elevation_m = 1400.0": f"elevation_m = {rocket['site_elevation_m']}",
           "temperature_C = 35.0": f"temperature_C = {rocket['site_temperature_C']}",
           "pressure_Pa = 86000.0": f"pressure_Pa = {rocket['pad_pressure_Pa']}",
           "rail_angle_deg = 84.0": f"rail_angle_deg = {rocket['rail_angle_deg']}"}
    for a, b in rep.items():
        assert a in text, a
        text = text.replace(a, b)
    # a drawn rocket was never compared with another code: the shipped file's validated floor is not its own
    text = text.split("\n# The model's accuracy identification allows")[0].split("\n[identify]")[0] + "\n"
    key = "_".join(str(v) for v in rocket.values()).replace("/", "_").replace(" ", "")
    path = folder / f"rocket_{abs(hash(key)) % 10**8}.toml"
    path.write_text(text)
    return path


def _truth_rocket(rocket: dict) -> Rocket:
    return Rocket(dry_mass_kg=rocket["dry_mass_kg"], rail_elevation_deg=rocket["rail_angle_deg"],
                  pad_elevation_m=rocket["site_elevation_m"], pad_temperature_K=rocket["site_temperature_C"] + 273.15,
                  pad_pressure_Pa=rocket["pad_pressure_Pa"], motor_file=ROOT / "models" / "motors" / rocket["motor"])


def fly_truth(truth: str, hidden: Hidden, rocket: Rocket) -> dict:
    """The truth's flight with the benchmark's brake command."""
    sensor = {k: v for k, v in hidden.__dict__.items()}
    flight = Hidden(**{k: v for k, v in sensor.items() if k not in (
        "accel_bias", "altimeter_offset_m", "altimeter_scale", "altitude_lag_s", "accel_lag_s", "altitude_ma_s",
        "altitude_lag2_s", "clock_offset_s", "accel_scale", "shared_lag_s", "clock_rate", "pad_s")})
    if truth == "independent":
        tr = fly(flight, BRAKE, rocket)
    elif truth == "rocketpy":
        from rocketpy_sim import fly_rocketpy
        tr = fly_rocketpy(flight, BRAKE, rocket)
    else:
        from third_sim import fly_third
        tr = fly_third(flight, BRAKE, rocket)
    tr.setdefault("rail_elevation_deg", rocket.rail_elevation_deg)
    return tr


def apogee_consequence(draw: dict, rocket: dict, clean_apogees: dict | None = None) -> dict:
    """The hidden airframe effects' change of this flight's apogee, flown on the independent
    simulator (the same rocket and brake command, clean and with them), and the airframe's
    negligible band there (:func:`apogee_ctl.identify.relevance.apogee_band` of the clean apogee).
    ``below_band``: the effects move the apogee less than the band, so ``none`` or ``negligible``
    is a right answer whatever their size in their own terms. Empty for a draw without one."""
    from apogee_ctl.identify.relevance import apogee_band
    if not any(e in AIRFRAME for e in draw["effects"]):
        return {}
    rk = _truth_rocket(rocket)
    key = json.dumps(rocket, sort_keys=True)
    cache = {} if clean_apogees is None else clean_apogees
    if key not in cache:
        cache[key] = float(fly_truth("independent", Hidden(), rk)["apogee_m"])
    with_effects = float(fly_truth("independent", Hidden(**draw["hidden"]), rk)["apogee_m"])
    band = float(apogee_band(cache[key]))
    d = with_effects - cache[key]
    return {"apogee_effect_m": d, "band_m": band, "below_band": bool(abs(d) < band)}


#: the channel each instrument error is made in (an error hidden in a channel the log lacks is unseen)
INSTRUMENT_CHANNEL = {"accel_bias": "accel_axial", "accel_scale": "accel_axial", "accel_lag": "accel_axial"}


def _unseen(effect: str, channels) -> bool:
    """Whether the hidden instrument ``effect`` lies in a channel the log does not have."""
    ch = INSTRUMENT_CHANNEL.get(effect)
    return ch is not None and ch not in channels


def found_names(effect: str, channels) -> set:
    """What finds the hidden instrument ``effect`` on a log of ``channels``: its
    :data:`INSTRUMENT_NAMES`, and on one channel, for a lag shared by every channel, that channel's lag."""
    names = INSTRUMENT_NAMES[effect]
    if effect == "shared_lag" and len(channels) == 1:
        names = names | INSTRUMENT_NAMES["altitude_lag"]
    return names


def score(draw: dict, res, below_band: bool = False) -> dict:
    """Whether the answer is right for the draw's class (see the module)."""
    ins = res.instruments or {}
    return score_answer(draw, res.verdict, list(res.effects), [list(a["effects"]) for a in res.ambiguity],
                        ins.get("named", []), res.floor.get("left_excess"), bool(res.significant),
                        bool(res.extension.get("accepted")), below_band, undecided_of(ins))


def undecided_of(ins: dict) -> list:
    """The instruments section's undecided readings that :data:`UNDECIDED_FOUND` scores."""
    return sorted(e["name"] for e in ins.get("estimates", []) if e["verdict"] == "undecided" and e["name"] in UNDECIDED_FOUND)


def score_answer(draw: dict, verdict: str, effects, ambiguity, instruments_named, left_excess=None,
                 significant=False, extended=False, below_band: bool = False, instruments_undecided=()) -> dict:
    """:func:`score` from an answer's plain fields (a row's ``verdict``, ``effects_named``,
    ``ambiguity``, ``instruments_named``, ``instruments_undecided``): ``ok`` by the rule with
    ``below_band`` (an airframe effect under the band at its flight may be answered ``none``),
    ``ok_size_rule`` by the size limits alone."""
    und = set(instruments_undecided) & set(UNDECIDED_FOUND)
    hidden = set(draw["effects"])
    # an undecided reading is its error found where one is hidden, a false alarm elsewhere (but the
    # clock's where the hidden error is another reading of the same gain)
    found_und = {n for n in und if UNDECIDED_FOUND[n] & hidden}
    ins_named = set(instruments_named) | found_und
    false_und = und - found_und - ({"clock_rate"} if ON_THE_GAIN_LINE & hidden else set())
    false_undecided = bool(false_und)
    air = [e for e in effects if e not in SENSOR_SIDE]
    sensor = [e for e in effects if e in SENSOR_SIDE]
    amb = [set(a) for a in ambiguity]
    exp_air = [e for e in draw["effects"] if e in AIRFRAME]
    # an accelerometer's error on a log without the accelerometer is no departure in the log at all
    exp_ins = [e for e in draw["effects"] if e in INSTRUMENT and not _unseen(e, draw["channels"])]
    soft = verdict in ("negligible", "undecided")
    # a negligible answer names nothing of the airframe ("none: <largest effect> ... (negligible)")
    air_silent = not air or verdict == "negligible"

    def air_ok(small):
        if not exp_air:
            return air_silent or (soft and small)
        named = set(effects) - SENSOR_SIDE
        if named == set(exp_air) or any(set(exp_air) <= s and named <= s for s in amb):
            return True
        return small and (soft or not named)

    def ins_ok():
        if not exp_ins:
            return not ins_named and not sensor
        found = bool(found_names(exp_ins[0], draw["channels"]) & (ins_named | set(sensor)))
        return found or (draw["small"] and not ins_named)
    ok_size = air_ok(draw["small"]) and ins_ok() and not false_undecided
    ok = air_ok(draw["small"] or below_band) and ins_ok() and not false_undecided
    if draw["class"] == "clean":
        ok = ok_size = verdict in ("none", "negligible") and not ins_named and not false_undecided and \
            (not effects or verdict == "negligible")
    left = left_excess
    return {"ok": bool(ok), "ok_size_rule": bool(ok_size), "air_named": air, "sensor_named": sensor,
            "instruments_named": sorted(set(instruments_named)), "instruments_undecided": sorted(und),
            "unexplained_required": left is not None and left > 2 and not significant and not extended,
            "left_excess": left}


def run_one(truth: str, i: int, draw: dict, rocket: dict, model, say=print, clean_apogees: dict | None = None) -> dict:
    from apogee_ctl.identify import identify
    hidden = Hidden(**draw["hidden"])
    tr = fly_truth(truth, hidden, _truth_rocket(rocket))
    noise = {k: v * draw["noise_factor"] for k, v in NOISE.items()}
    cols, _ = make_log(hidden, BRAKE, rate_hz=draw["rate_hz"], seed=draw["seed"], noise=noise, truth=tr,
                       channels=tuple(draw["channels"]))
    log = to_flightlog(cols, f"<{truth} {i}>")
    t0 = time.perf_counter()
    res = identify(model, log)
    sec = time.perf_counter() - t0
    cons = apogee_consequence(draw, rocket, clean_apogees)
    row = {"truth": truth, "i": i, **draw, "rocket": rocket, "answer": res.answer, "verdict": res.verdict,
           "effects_named": list(res.effects), "params": res.params, "seconds": sec,
           "ambiguity": [list(a["effects"]) for a in res.ambiguity],
           "instruments_summary": (res.instruments or {}).get("summary"), **cons,
           **score(draw, res, cons.get("below_band", False))}
    say(f"{truth[:5]} {i:4d} {draw['class']:<10} {','.join(draw['effects']) or '-':<26} "
        f"{'+'.join(draw['channels']):<22} {draw['rate_hz']:3d} Hz -> {res.verdict:<11} {res.answer[:70]:<70} "
        f"{sec:5.1f} s {'OK' if row['ok'] else 'MISS'}", flush=True)
    return row


def rescore(rows) -> list:
    """The rows of a run scored again by :func:`score_answer` from their answers' fields, the
    hidden airframe effects' apogee consequence flown where a row has none (rows of an older run)."""
    clean, out = {}, []
    for r in rows:
        if r.get("ok") is None:
            out.append(r)
            continue
        missing = [k for k in ("verdict", "effects_named", "ambiguity", "instruments_named", "rocket") if k not in r]
        if missing:
            raise ValueError(f"row {r.get('truth')} {r.get('i')}: no {', '.join(missing)} (a run that did not record "
                             "them): it cannot be scored again")
        cons = {k: r[k] for k in ("apogee_effect_m", "band_m", "below_band") if k in r} or \
            apogee_consequence(r, r["rocket"], clean)
        sc = score_answer(r, r["verdict"], r["effects_named"], r["ambiguity"], r["instruments_named"],
                          r.get("left_excess"), False, False, cons.get("below_band", False),
                          r.get("instruments_undecided", ()))
        sc["unexplained_required"] = r.get("unexplained_required", sc["unexplained_required"])
        out.append({**r, **cons, **sc})
    return out


def summarise(rows, say=print):
    """The table: per truth and class, right / logs (and the goals' figures)."""
    classes = list(RANGES["classes"])
    say(f"{'truth':<12}" + "".join(f"{c:>14}" for c in classes) + f"{'all':>14}")
    for truth in TRUTHS:
        rs = [r for r in rows if r["truth"] == truth]
        if not rs:
            continue
        cells = []
        for c in classes + ["all"]:
            sub = [r for r in rs if c == "all" or r["class"] == c]
            cells.append(f"{sum(r['ok'] for r in sub)}/{len(sub)}" + (f" {100 * sum(r['ok'] for r in sub) / len(sub):.0f}%"
                                                                        if sub else ""))
        say(f"{truth:<12}" + "".join(f"{c:>14}" for c in cells))
    for truth in TRUTHS:
        rs = [r for r in rows if r["truth"] == truth and "ok_size_rule" in r]
        below = [r for r in rs if r.get("below_band")]
        if rs:
            say(f"{truth}: by the size limits alone {sum(r['ok_size_rule'] for r in rs)}/{len(rs)}; hidden airframe "
                f"effects below the band at their flight: {len(below)} ("
                + ", ".join(f"{'+'.join(r['effects'])} {r['apogee_effect_m']:+.1f} m of +-{r['band_m']:.1f}" for r in below) + ")")
    for truth in TRUTHS:
        rs = [r for r in rows if r["truth"] == truth]
        per = {}
        for r in rs:
            for e in r["effects"] or ["clean"]:
                per.setdefault(e, []).append(r["ok"])
        if per:
            say(f"{truth}: " + ", ".join(f"{e} {sum(v)}/{len(v)}" for e, v in sorted(per.items())))
    # the instruments stage alone: each hidden instrument error named by it (or by the airframe fit's
    # own sensor effect), whatever the airframe fit then says
    say("instruments stage (hidden instrument error named, any airframe answer):")
    for truth in TRUTHS:
        cells = []
        for e in INSTRUMENT:
            sub = [r for r in rows if r["truth"] == truth and e in r["effects"]]
            big = [r for r in sub if not r["small"] and not _unseen(e, r["channels"])]
            hit = [r for r in big if found_names(e, r["channels"]) & set(r["instruments_named"] + r["sensor_named"]
                                                                          + r.get("instruments_undecided", []))]
            unseen = sum(_unseen(e, r["channels"]) for r in sub)
            if big:
                cells.append(f"{e} {len(hit)}/{len(big)}" + (f" ({unseen} on logs without its channel)" if unseen else ""))
        if cells:
            say(f"  {truth}: " + ", ".join(cells) + " (sizes above the small limits)")
    false = [r for r in rows if not any(e in INSTRUMENT for e in r["effects"])]
    for truth in TRUTHS:
        sub = [r for r in false if r["truth"] == truth]
        if sub:
            say(f"  {truth}: an instrument error named on a log without one: "
                f"{sum(bool(r['instruments_named']) for r in sub)}/{len(sub)}; a reading undecided (the clock's, a one-"
                f"channel lag) on a log without one: {sum(bool(r.get('instruments_undecided')) for r in sub)}/{len(sub)}")
    need = [r for r in rows if r.get("unexplained_required")]
    say(f"unexplained where required (residual > 2 x floor, nothing accepted): "
        f"{sum(r['verdict'] == 'unexplained' for r in need)}/{len(need)}")


#: the instruments stage alone (``--instruments N``): the classes it scores, each hidden alone on a
#: clean flight
INSTRUMENT_CLASSES = ("clean",) + tuple(INSTRUMENT)
#: what the stage may name beside the hidden error without being wrong (bias and scale are one reading at 1 g)
INSTRUMENT_ALSO = {"accel_bias": {"accel_scale"}, "accel_scale": {"accel_bias", "clock_rate"}}


def draw_instrument_log(rng, truth: str, cls: str) -> dict:
    """One log's draw for the instruments stage alone: one hidden instrument error of class ``cls``
    (or none) from :data:`INSTRUMENT`'s ranges, a two-channel log (height or pressure with the
    accelerometer; RocketPy's logs have no pressure, and an altitude lag is on the altitude channel), rate, pad segment, noise and clock offset from
    :data:`RANGES`."""
    r = RANGES
    hidden, small = {}, False
    if cls != "clean":
        f, v, small = _hidden_value(rng, INSTRUMENT[cls])
        hidden[f] = v
    chans = r["channels"][int(rng.integers(2))]
    if truth == "rocketpy" or cls == "altitude_lag":   # the simulators lag the altitude channel, not the pressure
        chans = tuple("altitude_agl" if c == "pressure" else c for c in chans)
    hidden["pad_s"] = float(rng.choice(r["pad_s"]))
    hidden["clock_offset_s"] = round(float(rng.uniform(*r["clock_offset_s"])), 3)
    return {"class": cls, "effects": [] if cls == "clean" else [cls], "hidden": hidden, "small": bool(small),
            "channels": list(chans), "rate_hz": int(rng.choice(r["rate_hz"])),
            "noise_factor": round(float(rng.uniform(*r["noise_factor"])), 3), "seed": int(rng.integers(1 << 30))}


def score_instruments(draw: dict, named: set, undecided=()) -> dict:
    """The instruments stage's answer for the draw: ``found`` (the hidden error named, or for the
    clock left undecided among its readings: :data:`UNDECIDED_FOUND`), ``alone`` (found and nothing
    else named or undecided of those but its equivalents), ``ok`` (alone, or nothing named for an
    error below its small limit, or nothing named or undecided on a clean log)."""
    cls = draw["class"]
    named = set(named) | (set(undecided) & set(UNDECIDED_FOUND))
    if cls == "clean":
        return {"found": False, "alone": False, "ok": not named}
    names = INSTRUMENT_NAMES[cls]
    found = bool(names & named)
    alone = found and named <= names | INSTRUMENT_ALSO.get(cls, set())
    return {"found": found, "alone": alone, "ok": alone or (draw["small"] and not named)}


def instruments_only(n_per_class: int, truths, seed: int = 2026, n_rockets: int = 6, say=print) -> list:
    """The instruments stage alone (:func:`apogee_ctl.identify.instruments.check_instruments`, no
    airframe fit) on ``n_per_class`` logs per class of :data:`INSTRUMENT_CLASSES` per truth: each
    truth flies each of ``n_rockets`` rockets once, clean (instrument errors do not change the
    flight), and each log draws its rocket, error, rate, channels and noise. Returns the rows."""
    from apogee_ctl.identify.instruments import check_instruments
    from apogee_ctl.model.config import load_rocket
    from apogee_ctl.model.dynamics import FlightModel
    rng = np.random.default_rng(seed)
    pool = [draw_rocket(rng) for _ in range(n_rockets)]
    folder = Path(tempfile.mkdtemp(prefix="bench_instruments_"))
    models = [FlightModel.from_config(load_rocket(_toml(rk, folder))) for rk in pool]
    rows = []
    for truth in truths:
        flights = [fly_truth(truth, Hidden(), _truth_rocket(rk)) for rk in pool]
        for cls in INSTRUMENT_CLASSES:
            for i in range(n_per_class):
                draw = draw_instrument_log(rng, truth, cls)
                k = int(rng.integers(n_rockets))
                noise = {c: v * draw["noise_factor"] for c, v in NOISE.items()}
                cols, _ = make_log(Hidden(**draw["hidden"]), BRAKE, rate_hz=draw["rate_hz"], seed=draw["seed"],
                                   noise=noise, truth=flights[k], channels=tuple(draw["channels"]))
                ins = check_instruments(models[k], to_flightlog(cols, f"<{truth} {cls} {i}>"))
                named = {e.name for e in ins.named}
                und = {e.name for e in ins.estimates if e.verdict == "undecided" and e.name in UNDECIDED_FOUND}
                vals = {e.name: [round(e.value, 4), round(e.ci95[0], 4), round(e.ci95[1], 4)] for e in ins.estimates
                        if e.name.endswith("_s") or e.name.startswith("accel") or e.name == "clock_rate"}
                rows.append({"truth": truth, "rocket": k, **draw, "named": sorted(named), "undecided": sorted(und),
                             "values": vals, **score_instruments(draw, named, und)})
    summarise_instruments(rows, say)
    return rows


def summarise_instruments(rows, say=print):
    """Per truth and class: the hidden error named / logs above its small limit (named alone in
    brackets), all logs right, and clean logs with an instrument named."""
    for truth in TRUTHS:
        rs = [r for r in rows if r["truth"] == truth]
        if not rs:
            continue
        cells = []
        for cls in INSTRUMENT_CLASSES:
            sub = [r for r in rs if r["class"] == cls]
            if cls == "clean":
                cells.append(f"clean: named on {sum(not r['ok'] for r in sub)}/{len(sub)}")
                continue
            big = [r for r in sub if not r["small"]]
            cells.append(f"{cls} {sum(r['found'] for r in big)}/{len(big)} ({sum(r['alone'] for r in big)} alone; "
                         f"all sizes ok {sum(r['ok'] for r in sub)}/{len(sub)})")
        say(f"{truth}: " + "; ".join(cells))


def main(argv=None):
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--logs", type=int, default=200, help="logs per truth")
    ap.add_argument("--truths", default=",".join(TRUTHS))
    ap.add_argument("--seed", type=int, default=2026)
    ap.add_argument("--json", default=str(HERE.parent / "bench_identify_untunable.json"))
    ap.add_argument("--summary", action="store_true", help="only the table of the rows in --json")
    ap.add_argument("--rescore", action="store_true",
                    help="score the rows in --json again (the apogee consequence flown where missing) and print the table")
    ap.add_argument("--instruments", type=int, default=0, metavar="N",
                    help="the instruments stage alone: N logs per instrument class per truth (no airframe fit)")
    a = ap.parse_args(argv)
    if a.instruments:
        rows = instruments_only(a.instruments, [t for t in a.truths.split(",") if t], a.seed)
        Path(a.json).write_text(json.dumps(rows, indent=1, default=float))
        return rows
    if a.rescore:
        try:
            rows = rescore(json.loads(Path(a.json).read_text()))
        except ValueError as exc:
            ap.error(f"--rescore {a.json}: {exc}")
        Path(a.json).write_text(json.dumps(rows, indent=1, default=float))
        summarise([r for r in rows if r.get("ok") is not None])
        return rows
    if a.summary:
        rows = json.loads(Path(a.json).read_text())
        summarise([r for r in rows if r.get("ok") is not None])
        return rows
    from apogee_ctl.model.config import load_rocket
    from apogee_ctl.model.dynamics import FlightModel
    rng = np.random.default_rng(a.seed)
    pool = [draw_rocket(rng) for _ in range(N_ROCKETS)]
    truths = [t for t in a.truths.split(",") if t]
    unknown = sorted(set(truths) - set(TRUTHS))
    if unknown:
        ap.error(f"--truths: unknown {', '.join(unknown)} (expected some of {', '.join(TRUTHS)})")
    # the draws are made for every truth whichever are flown, so that a log is the same draw
    # (seed, index, truth) in a run of one truth as in a run of all three
    plan = []
    for i in range(a.logs):
        for t in TRUTHS:
            draw, k = draw_log(rng, t), int(rng.integers(N_ROCKETS))
            if t in truths:
                plan.append((t, i, draw, k))
    path = Path(a.json)
    rows = json.loads(path.read_text()) if path.exists() else []
    done = {(r["truth"], r["i"]) for r in rows}
    folder = path.parent / "bench_identify_untunable_rockets"
    folder.mkdir(exist_ok=True)
    models, clean = {}, {}
    for truth, i, draw, k in plan:
        if (truth, i) in done:
            continue
        if k not in models:
            models[k] = FlightModel.from_config(load_rocket(_toml(pool[k], folder)))
        try:
            row = run_one(truth, i, draw, pool[k], models[k], clean_apogees=clean)
        except Exception as exc:   # a truth that cannot fly a draw is recorded, not hidden
            row = {"truth": truth, "i": i, **draw, "rocket": pool[k], "ok": None, "error": f"{type(exc).__name__}: {exc}"}
            print(f"{truth} {i}: {row['error']}", flush=True)
        rows.append(row)
        path.write_text(json.dumps(rows, indent=1, default=float))
    summarise([r for r in rows if r.get("ok") is not None])
    return rows


if __name__ == "__main__":
    main()
