"""The closed-loop study's bench figure runs and is consistent: the same flights in this process
and on two processes give the same apogees bit for bit (speed is measured, never asserted)."""
from __future__ import annotations

import shutil

import pytest

from apogee_ctl.bench.bench_study import format_study, study_figures


@pytest.mark.skipif(shutil.which("make") is None or shutil.which("cc") is None, reason="needs make and cc")
def test_study_figure_serial_and_two_processes_agree():
    r = study_figures(quick=True, pair_runs=4, log=lambda s: None)
    assert r["identical_bit_for_bit"] and r["max_apogee_difference_m"] == 0.0
    assert r["serial"]["runs"] == r["two_processes"]["runs"] == 4 and r["goal_runs"] == 0
    assert r["two_processes_over_serial"] > 0 and 0 < r["serial_c_loop_share"] <= 1
    assert all(k in r["serial"] for k in ("load_average_start", "flights_per_s"))
    assert "identical bit for bit" in format_study(r)[0]
