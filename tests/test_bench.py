"""The quick benchmark runs end to end and its figures are consistent (speed is not asserted).

Reference for the apogee: scipy ``solve_ivp`` (RK45, rtol = atol = 1e-8) on the same model
right-hand side; our fixed-step RK4 at 0.01 s must agree within 0.5 m.
"""
import importlib.util
import json
import math
import subprocess
import sys

import pytest

KEYS = ("flight_ms_median", "solve_ivp_ms_median", "rocketpy_ms_median", "controlled_flight_100hz_ms_median",
        "rocketpy_controlled_100hz_ms_median", "montecarlo_1000_s", "compile_s_total",
        "roro1_flight_ms_median", "roro1_solve_ivp_ms_median")


@pytest.mark.slow
def test_quick_bench_json_and_apogee_agreement(tmp_path):
    out = tmp_path / "bench.json"
    r = subprocess.run([sys.executable, "-m", "apogee_ctl.cli", "bench", "--quick", "--json", str(out)],
                       capture_output=True, text=True, timeout=300)
    assert r.returncode == 0, r.stderr
    assert "ratio" in r.stdout
    res = json.loads(out.read_text())
    for k in KEYS:
        assert k in res, k
    for fig in (res["roro1"], res["main"]):
        assert abs(fig["apogee_ours_m"] - fig["apogee_solve_ivp_m"]) < 0.5, fig
        assert abs(fig["t_apogee_ours_s"] - fig["t_apogee_solve_ivp_s"]) < 0.01, fig
        assert fig["flight_ms_median"] > 0 and fig["solve_ivp_ms_median"] > 0
    assert res["controlled_flight_100hz_ms_median"] > 0
    # the 100 Hz controller acted: about one call per 10 ms of flight, and it lowered the apogee
    assert res["controlled_calls_ours"] > 0.9 * 100 * res["main"]["t_apogee_ours_s"]
    assert res["controlled_apogee_ours_m"] < res["apogee_ours_m"] - 100
    assert res["montecarlo_1000_s"] is None and res["montecarlo_runs"] == 8   # quick: not the 1000 figure
    assert res["rocketpy_controlled_100hz_ms_median"] is None                 # quick: skipped
    # the batch flies the flights simulate flies one by one (the same apogees, exactly)
    assert res["batch"]["alone_equal_to_batch"] is True and res["batch"]["batch_all_cores_failed"] == 0
    assert res["batch"]["limit_ms_per_flight"] > 0 and res["batch"]["steps"] > 100
    # a 10,000-row resampling of the motor's curve flies the shipped curve's flight (1 mm)
    assert res["long_curve"]["rows"] >= 10_000 and abs(res["long_curve"]["apogee_diff_m"]) < 1e-3
    if importlib.util.find_spec("rocketpy") is None:
        assert res["rocketpy_ms_median"] is None
    elif res["rocket"] == "Calisto":
        assert res["rocketpy_ms_median"] > 0
        # the peer's own flight of the same rocket: same apogee within 2 % (the validation tolerance)
        assert math.isclose(res["apogee_rocketpy_m"], res["apogee_ours_m"], rel_tol=0.02)
