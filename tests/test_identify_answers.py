"""Identification's answers on a drawn rocket flown by a simulator that is not ours.

Reference: tests/independent_sim.py (its own equations, atmosphere, gravity, drag spline and
filters) flying a rocket drawn from the untunable benchmark's ranges (tests/bench_identify_untunable.py:
the AeroTech M2400T, a site at 1380 m), each log with its hidden effects in the simulator's own
terms and the benchmark's noise. The rocket file states no floor of its own (the default: 0.8 % of
apogee), as for any rocket never compared with another code.
"""
from __future__ import annotations

import sys
from pathlib import Path

import pytest

sys.path.insert(0, str(Path(__file__).resolve().parent))
from independent_sim import BRAKE, NOISE, Hidden, fly, make_log, to_flightlog  # noqa: E402

#: the rocket and site (one of the benchmark's pool, seed 2026)
DRAWN = {"dry_mass_kg": 18.408, "motor": "AeroTech_M2400T.eng", "site_elevation_m": 1379.8,
         "site_temperature_C": 22.0, "pad_pressure_Pa": 86653.1, "rail_angle_deg": 84.04}


def _model_and_truth(rocket: dict, folder):
    from bench_identify_untunable import _toml, _truth_rocket
    from apogee_ctl.model.config import load_rocket
    from apogee_ctl.model.dynamics import FlightModel
    return FlightModel.from_config(load_rocket(_toml(rocket, folder))), _truth_rocket(rocket)


@pytest.fixture(scope="module")
def drawn(tmp_path_factory):
    return _model_and_truth(DRAWN, tmp_path_factory.mktemp("answers"))


def _identify(drawn, hidden, rate_hz, channels, seed, noise_factor):
    from apogee_ctl.identify import identify
    model, rocket = drawn
    flight = Hidden(**{k: v for k, v in hidden.__dict__.items() if k in ("burn_stretch", "thrust_scale")})
    truth = fly(flight, BRAKE, rocket)
    truth.setdefault("rail_elevation_deg", rocket.rail_elevation_deg)
    cols, _ = make_log(hidden, BRAKE, rate_hz=rate_hz, seed=seed, truth=truth, channels=channels,
                       noise={c: v * noise_factor for c, v in NOISE.items()})
    return identify(model, to_flightlog(cols))


@pytest.mark.slow
def test_a_longer_burn_is_named_though_the_coast_shows_nothing_of_it(drawn):
    # reference: the burn stretched by 9.4 % at the same impulse in the independent simulator
    # (pressure and accelerometer at 20 Hz); burn_time named, its scale within 0.02 of 1.094 (the two
    # codes' base drag over the longer burn differs). The coast after it is the nominal's: the held-out
    # part must not reject the effect for a model-form gap far inside the floor there
    res = _identify(drawn, Hidden(burn_stretch=1.094, pad_s=5.0, clock_offset_s=-0.038), 20,
                    ("pressure", "accel_axial"), 113394240, 1.362)
    assert "burn_time" in res.effects, res.answer
    assert res.params["burn_time_scale"] == pytest.approx(1.094, abs=0.02)
    assert res.verdict != "unexplained"


@pytest.mark.slow
def test_thrust_named_beside_an_accelerometer_gain_error_measured_at_one_g(drawn):
    # reference: thrust 1.6 % low and the accelerometer reading 2.5 % high in the independent simulator
    # (altitude and accelerometer at 10 Hz, a 5 s pad segment); the instruments stage measures the
    # error at 1 g (bias + scale x g), the airframe fit runs on the accelerometer corrected for it and
    # names thrust_scale within 0.01 of 0.984 (or an ambiguity set holding it), nothing else of the airframe
    res = _identify(drawn, Hidden(thrust_scale=0.9843, accel_scale=0.0247, pad_s=5.0, clock_offset_s=-0.036), 10,
                    ("altitude_agl", "accel_axial"), 629094076, 0.858)
    assert "accel_one_g_error" in res.instruments["named"], res.answer
    assert res.cause == "thrust_scale", res.answer
    assert res.params["thrust_scale"] == pytest.approx(0.9843, abs=0.01)


#: the pool's rocket at a low, cool site (the same motor)
DRAWN_LOW = {"dry_mass_kg": 18.42, "motor": "AeroTech_M2400T.eng", "site_elevation_m": 268.4,
             "site_temperature_C": 17.23, "pad_pressure_Pa": 97714.9, "rail_angle_deg": 87.11}


@pytest.fixture(scope="module")
def drawn_low(tmp_path_factory):
    return _model_and_truth(DRAWN_LOW, tmp_path_factory.mktemp("answers_low"))


@pytest.mark.slow
def test_the_apogee_interval_of_an_answer_is_a_flight_not_a_linear_blow_up(drawn_low):
    # reference: thrust 4.9 % low and a 0.14 s accelerometer lag hidden in the independent simulator
    # (pressure and accelerometer at 20 Hz, no pad; the benchmark's draw); the answer's 95 % interval
    # of the apogee change must lie within +-the nominal apogee (a change of apogee beyond the apogee
    # itself is no flight), and hold the answer's own change. The explanation chosen on this log
    # (wind, a crosswind component fitted near zero with a wide interval) once scaled the whole
    # change by that component's relative interval: -135 m [-90 180, +89 910]
    res = _identify(drawn_low, Hidden(thrust_scale=0.9512765613512261, accel_lag_s=0.13831391515414704,
                                      clock_offset_s=0.049), 20, ("pressure", "accel_axial"), 66525860, 1.246)
    rel = res.relevance
    assert rel, res.answer
    lo, hi = rel["apogee_change_ci95_m"]
    assert lo <= rel["apogee_change_m"] <= hi
    assert -res.apogee_before_m < lo and hi < res.apogee_before_m, rel["text"]
