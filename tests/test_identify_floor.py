"""The floor and the negligible band quote the model's measured accuracy on other rockets.

Reference: tests/data/calibrate_floor.json, written by tests/calibrate_floor.py (ten rockets, motors
and sites against the independent simulator, tests/independent_sim.py); tolerance: the constants
are the largest measured gap rounded up by at most 0.05 % of apogee (worst-phase altitude RMS for
the floor, apogee for the band).
"""
from __future__ import annotations

import json
from pathlib import Path

DATA = Path(__file__).resolve().parent / "data" / "calibrate_floor.json"


def test_floor_and_band_are_the_measured_accuracy():
    from apogee_ctl.identify.localise import FLOOR_ALTITUDE_SHARE
    from apogee_ctl.identify.relevance import APOGEE_BAND_SHARE
    d = json.loads(DATA.read_text())
    assert d["truth"] == "independent" and len(d["rows"]) >= 10
    worst = max(r["phase_rms_max_share"] for r in d["rows"])
    apogee = max(abs(r["apogee_share"]) for r in d["rows"])
    assert worst <= FLOOR_ALTITUDE_SHARE <= worst + 5e-4
    assert apogee <= APOGEE_BAND_SHARE <= apogee + 5e-4
