"""RocketPy as a truth: the drawn rocket handed to it is the rocket the other codes fly.

References, each independent of apogee_ctl's model:

- the motor files themselves (RASP ``.eng``: thrust linear between the points from (0, 0)) and
  RocketPy's own reader of them (``SolidMotor`` given the file's path);
- tests/independent_sim.py flying the same drawn rocket and site (its own equations, atmosphere,
  gravity and spline drag through the same table RocketPy is given);
- for the instruments stage, a hidden accelerometer error of known size and kind.

The flights are slow (a RocketPy flight 5-20 s, a drawn rocket's compilation about a minute):
``python -m pytest -m slow tests/test_rocketpy_truth.py``; the motor's curve is checked in the
default run.
"""
from __future__ import annotations

import sys
from pathlib import Path

import numpy as np
import pytest

sys.path.insert(0, str(Path(__file__).resolve().parent))

ROOT = Path(__file__).resolve().parents[1]
pytest.importorskip("rocketpy")

from bench_identify_untunable import RANGES, _toml, _truth_rocket  # noqa: E402
from independent_sim import BRAKE, NOISE, Hidden, Rocket, fly, make_log, read_eng, to_flightlog  # noqa: E402

#: two rockets the untunable benchmark drew (seed 2026), both on the M2400T: a low, cool site and a
#: high, warm one (the shipped rocket's)
LOW_SITE = {"dry_mass_kg": 18.42, "motor": "AeroTech_M2400T.eng", "site_elevation_m": 268.4,
            "site_temperature_C": 17.23, "pad_pressure_Pa": 97714.9, "rail_angle_deg": 87.11}
HIGH_SITE = {"dry_mass_kg": 18.408, "motor": "AeroTech_M2400T.eng", "site_elevation_m": 1379.8,
             "site_temperature_C": 22.0, "pad_pressure_Pa": 86653.1, "rail_angle_deg": 84.04}
SHUT = ((0.0, 0.0), (100.0, 0.0))


def _impulse(t, f):
    return float(np.sum(0.5 * (f[1:] + f[:-1]) * np.diff(t)))


def _no_brakes(time, sampling_rate, state, state_history, observed_variables, air_brakes):
    return None


@pytest.mark.parametrize("motor", RANGES["motor"])
def test_rocketpy_burns_the_motor_files_curve(motor):
    # reference: the .eng file read as RASP defines it (linear between the points from (0, 0):
    # the trapezoid of independent_sim.read_eng's points) and RocketPy's own reader of the file
    # (SolidMotor given the path); RocketPy's motor as the benchmark builds it has the file's total
    # impulse within 0.1 % of both and burns from t = 0 (the translation that dropped the (0, 0)
    # point left the M2400T 1.3 % short and starting at 0.07 s)
    from rocketpy import SolidMotor
    from rocketpy_sim import build_rocket
    path = ROOT / "models" / "motors" / motor
    tf, ff, _ = read_eng(path)
    rk, _ = build_rocket(_no_brakes, 100, rocket=Rocket(motor_file=path))
    own = SolidMotor(thrust_source=str(path), dry_mass=1.0, dry_inertia=(0.3, 0.3, 0.005), nozzle_radius=0.035,
                     grain_number=1, grain_density=1800.0, grain_outer_radius=0.049, grain_initial_inner_radius=0.02,
                     grain_initial_height=0.5, grain_separation=0.0, grains_center_of_mass_position=0.3,
                     center_of_dry_mass_position=0.3, nozzle_position=0.0)
    file_impulse = _impulse(tf, ff)
    assert rk.motor.total_impulse == pytest.approx(file_impulse, rel=1e-3)
    assert rk.motor.total_impulse == pytest.approx(own.total_impulse, rel=1e-3)
    assert rk.motor.burn_start_time == pytest.approx(0.0, abs=1e-9)
    assert rk.motor.burn_out_time == pytest.approx(tf[-1], abs=1e-9)


@pytest.fixture(scope="module")
def flights():
    from rocketpy_sim import fly_rocketpy
    out = {name: (fly_rocketpy(Hidden(), SHUT, _truth_rocket(rk)), fly(Hidden(), SHUT, _truth_rocket(rk)))
           for name, rk in (("low", LOW_SITE), ("high", HIGH_SITE))}
    # the benchmark's brake command on the low site (its logs are flown with it)
    low = _truth_rocket(LOW_SITE)
    out["low braked"] = (fly_rocketpy(Hidden(), BRAKE, low), fly(Hidden(), BRAKE, low))
    return out


@pytest.mark.slow
@pytest.mark.parametrize("site", ["low", "high"])
def test_rocketpy_flies_a_drawn_rocket_as_the_independent_simulator(flights, site):
    # reference: tests/independent_sim.py on the same drawn rocket, site and brakes (shut): the
    # apogee within 0.25 % (7.6 m; measured 2.1 m low site, 4.7 m high site, the old translation
    # 24 m on both) and the lift-off within 10 ms of ignition alike (measured 0.006 s in both; the
    # old translation's burn began at 0.071 s)
    rp, ind = flights[site]
    assert abs(rp["apogee_m"] - ind["apogee_m"]) <= 2.5e-3 * ind["apogee_m"], (rp["apogee_m"], ind["apogee_m"])
    assert abs(rp["t_liftoff_s"] - ind["t_liftoff_s"]) <= 0.01, (rp["t_liftoff_s"], ind["t_liftoff_s"])
    # the boost: the speed's build-up is the same impulse over the same time (height at 3 s within 0.5 %)
    z3 = [float(np.interp(3.0, f["t"], f["z"])) for f in (rp, ind)]
    assert abs(z3[0] - z3[1]) <= 5e-3 * z3[1], z3


@pytest.mark.slow
def test_our_model_against_rocketpy_on_drawn_rockets(flights, tmp_path):
    # reference: RocketPy's apogee on two drawn rockets. At the high, warm site (Reynolds numbers
    # within 7 % of the shipped rocket's, for whose site the truths' drag table was made) within
    # 0.2 % (measured 0.7 m, 0.02 %); at the low, cool site within the altitude floor a drawn rocket
    # gets (0.8 %; measured 20.5 m, 0.67 %): the truths fly one drag table at every site while
    # our build-up's skin friction falls with the Reynolds number (23 % higher there: C_D 1.6-2.2 %
    # lower), and the independent simulator, flying the same table, shows the same gap (22.6 m)
    from apogee_ctl.model.config import load_rocket
    from apogee_ctl.model.dynamics import FlightModel
    from apogee_ctl.model.simulate import simulate
    ours = {}
    for name, rk in (("low", LOW_SITE), ("high", HIGH_SITE)):
        ours[name] = simulate(FlightModel.from_config(load_rocket(_toml(rk, tmp_path)))).apogee_agl_m
    rp_hi, rp_lo = flights["high"][0]["apogee_m"], flights["low"][0]["apogee_m"]
    assert abs(ours["high"] - rp_hi) <= 2e-3 * rp_hi, (ours["high"], rp_hi)
    assert abs(ours["low"] - rp_lo) <= 8e-3 * rp_lo, (ours["low"], rp_lo)
    ind_lo = flights["low"][1]["apogee_m"]
    assert abs((ours["low"] - rp_lo) - (ours["low"] - ind_lo)) <= 2.5e-3 * ind_lo


#: the benchmark's accelerometer-bias log (seed 2026, RocketPy log 3): bias -0.231 m/s^2, 20 Hz,
#: height and accelerometer, a 2 s pad segment
BIAS_LOG = {"hidden": {"accel_bias": -0.23127506398830827, "pad_s": 2.0, "clock_offset_s": 0.071},
            "channels": ("altitude_agl", "accel_axial"), "rate_hz": 20, "noise_factor": 0.982, "seed": 674683379}


@pytest.mark.slow
@pytest.mark.parametrize("truth", ["rocketpy", "independent"])
def test_a_hidden_accelerometer_bias_is_named_as_a_bias_not_a_clock_rate(flights, truth, tmp_path):
    # reference: the hidden error itself (an accelerometer bias of -0.231 m/s^2, the clock true):
    # on the benchmark's log and four more noise seeds, each flown by RocketPy and by the independent
    # simulator, the instruments stage names the accelerometer's error at 1 g (or its bias) within
    # 0.1 m/s^2 of -0.231 m/s^2 (the pad's reading: scale and bias apart need a true height gain), and
    # never a clock rate (the old RocketPy translation's log named clock_rate 0.0205 on the first seed)
    from apogee_ctl.identify.instruments import check_instruments
    from apogee_ctl.model.config import load_rocket
    from apogee_ctl.model.dynamics import FlightModel
    model = FlightModel.from_config(load_rocket(_toml(LOW_SITE, tmp_path)))
    tr = dict(flights["low braked"][0 if truth == "rocketpy" else 1])
    tr.setdefault("rail_elevation_deg", LOW_SITE["rail_angle_deg"])
    noise = {k: v * BIAS_LOG["noise_factor"] for k, v in NOISE.items()}
    answers = []
    for seed in (BIAS_LOG["seed"], 1, 2, 3, 4):
        cols, _ = make_log(Hidden(**BIAS_LOG["hidden"]), BRAKE, rate_hz=BIAS_LOG["rate_hz"], seed=seed, noise=noise,
                           truth=tr, channels=BIAS_LOG["channels"])
        ins = check_instruments(model, to_flightlog(cols, f"<{truth} bias {seed}>"))
        named = {e.name: e.value for e in ins.named}
        answers.append((seed, {k: round(v, 4) for k, v in named.items()}))
        assert "clock_rate" not in named, answers
        bias = named.get("accel_one_g_error", named.get("accel_bias"))
        assert bias is not None and abs(bias - BIAS_LOG["hidden"]["accel_bias"]) <= 0.1, answers


def test_a_clock_rate_is_read_from_the_height_gain_never_named(tmp_path):
    # reference: the analytic reading of a clock fast by r in one accelerometer and one height (on
    # the log's clock the height reads (1 + r)^-2 x the accelerometer's: the gain of a day's air or
    # an altimeter, or an accelerometer of scale 2r and bias -2 r g, no error at 1 g). The
    # independent simulator's log with a hidden 2 % clock (four times the benchmark's largest),
    # 100 Hz, a 2 s pad: the stage names nothing (the old decision called this clock negligible,
    # interval [-0.0006, +0.0018], and named a 2 % clock on a RocketPy log whose clock was true),
    # gives the clock as an undecided reading of the height's gain sized within 10 % on each of
    # noise seeds 1-4, their mean within 5 %, the truth inside the 95 % interval on at least three
    # of the four (seed 1 reads 0.0212 [0.0201, 0.0224]: 2.1 sigma), and the accelerometer's error
    # at 1 g stays within 0.05 m/s^2 of none
    from apogee_ctl.identify.instruments import check_instruments
    from apogee_ctl.model.config import load_rocket
    from apogee_ctl.model.dynamics import FlightModel
    rocket = _truth_rocket(LOW_SITE)
    tr = fly(Hidden(), BRAKE, rocket)
    tr["rail_elevation_deg"] = rocket.rail_elevation_deg
    model = FlightModel.from_config(load_rocket(_toml(LOW_SITE, tmp_path)))
    values, inside = [], 0
    for seed in (1, 2, 3, 4):
        cols, _ = make_log(Hidden(clock_rate=0.02, pad_s=2.0), BRAKE, rate_hz=100, seed=seed, truth=tr)
        ins = check_instruments(model, to_flightlog(cols))
        clock = ins.get("clock_rate")
        assert clock.verdict == "undecided", (seed, clock)
        assert clock.value == pytest.approx(0.02, rel=0.1), (seed, clock)
        assert "true clock" in clock.meaning and "air" in clock.meaning
        assert not ins.named, (seed, [(e.name, e.value) for e in ins.named])
        assert abs(ins.get("accel_one_g_error").value) <= 0.05, seed
        values.append(clock.value)
        inside += clock.ci95[0] <= 0.02 <= clock.ci95[1]
    assert sum(values) / len(values) == pytest.approx(0.02, rel=0.05), values
    assert inside >= 3, values
