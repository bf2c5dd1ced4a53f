"""An airframe effect under the negligible band at its flight: ``none`` is the right answer.

Reference: tests/independent_sim.py flying one of the untunable benchmark's drawn rockets (seed
2026, its first log: the AeroTech M2400T at a 1358 m, 26.5 C site) with the brake plates' C_D0
9.5 % high (above the benchmark's size limit of 8 % in its own terms). On that flight the plates
open late and little: the effect moves the independent simulator's apogee by 16 m, inside the
airframe's negligible band (1.2 % of apogee, 38 m), so the identification's ``none`` on that log
is right, and the benchmark scores it so (``below_band``).
"""
from __future__ import annotations

import sys
from pathlib import Path

import pytest

sys.path.insert(0, str(Path(__file__).resolve().parent))

#: the drawn rocket and hidden effect of the benchmark's seed 2026, log 0 (its own noise draw here)
ROCKET = {"dry_mass_kg": 17.032, "motor": "AeroTech_M2400T.eng", "site_elevation_m": 1357.7, "site_temperature_C": 26.54,
          "pad_pressure_Pa": 85525.2, "rail_angle_deg": 88.7}
DRAW = {"class": "airframe", "effects": ["brake_cd0_scale"], "small": False, "channels": ["altitude_agl"], "rate_hz": 20,
        "noise_factor": 1.0, "seed": 11,
        "hidden": {"brake_cd0_scale": 1.0952666113686806, "pad_s": 0.0, "clock_offset_s": 0.033}}


@pytest.mark.slow
def test_a_brake_effect_under_the_band_is_answered_none(tmp_path):
    # reference: the independent simulator's apogee with and without the hidden C_D0 error on the
    # drawn rocket; its change within the band (relevance.apogee_band of the clean apogee), and the
    # identification names no airframe effect (verdict none or negligible)
    import bench_identify_untunable as bench
    from independent_sim import NOISE, Hidden, make_log, to_flightlog
    from apogee_ctl.identify import identify
    from apogee_ctl.model.config import load_rocket
    from apogee_ctl.model.dynamics import FlightModel
    cons = bench.apogee_consequence(DRAW, ROCKET)
    assert cons["below_band"], cons
    assert -25.0 < cons["apogee_effect_m"] < -5.0 and cons["band_m"] == pytest.approx(38.3, abs=1.0)
    hidden = Hidden(**DRAW["hidden"])
    truth = bench.fly_truth("independent", hidden, bench._truth_rocket(ROCKET))
    cols, _ = make_log(hidden, bench.BRAKE, rate_hz=DRAW["rate_hz"], seed=DRAW["seed"], noise=NOISE, truth=truth,
                       channels=tuple(DRAW["channels"]))
    model = FlightModel.from_config(load_rocket(bench._toml(ROCKET, tmp_path)))
    res = identify(model, to_flightlog(cols, "<independent>"))
    assert res.verdict in ("none", "negligible"), res.answer
    sc = bench.score(DRAW, res, cons["below_band"])
    assert sc["ok"] and not sc["ok_size_rule"], (res.answer, sc)   # right, though not by the size limit alone
