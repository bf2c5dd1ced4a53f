"""Identification on logs flown by RocketPy (a truth that is not ours; optional dependency).

References: RocketPy 1.x flying the air-brake rocket (tests/rocketpy_sim.py: its own 6-DoF
equations, LSODA integrator, gravity, atmosphere interpolation, drag-curve interpolation and
air-brake model), one hidden effect a log (tests/bench_identify_foreign.py's cases), over noise
seeds; the exact cause, or an ambiguity set that holds it, in at least 4 of 5 seeds, ``none`` on
every clean seed. RocketPy logs no pressure: the barometer cases are the independent simulator's
only. Slow (a RocketPy flight is 20-40 s): ``python -m pytest -m slow tests/test_identify_rocketpy.py``.
"""
from __future__ import annotations

import sys
from pathlib import Path

import numpy as np
import pytest

sys.path.insert(0, str(Path(__file__).resolve().parent))

ROOT = Path(__file__).resolve().parents[1]
pytest.importorskip("rocketpy")

from bench_identify_foreign import CASES, run_case  # noqa: E402

#: the library effects RocketPy can fly (every one but the day's air, which needs a barometer)
LIBRARY = [c for c, v in CASES.items() if v[1] and not (len(v) > 2 and "channels" in v[2])]


@pytest.fixture(scope="module")
def model():
    from apogee_ctl.model.config import load_rocket
    from apogee_ctl.model.dynamics import FlightModel
    return FlightModel.from_config(load_rocket(ROOT / "models" / "roro1_airbrakes.toml"))


def test_rocketpy_truth_cannot_fly_a_barometer_effect():
    # reference: RocketPy logs no pressure: a hidden effect only a barometer shows is refused, not ignored
    from independent_sim import Hidden
    from rocketpy_sim import fly_rocketpy
    with pytest.raises(ValueError, match="air_temp_delta_K"):
        fly_rocketpy(Hidden(air_temp_delta_K=10.0))


@pytest.mark.slow
@pytest.mark.parametrize("case", LIBRARY + ["clean"])
def test_rocketpy_hidden_effect_over_seeds(model, case):
    rows = [run_case(model, case, s, truth="rocketpy") for s in range(5)]
    need = 5 if case == "clean" else 4
    assert sum(bool(r["ok"]) for r in rows) >= need, [(r["seed"], r["named"]) for r in rows]


@pytest.mark.slow
@pytest.mark.parametrize("case", ["drag_bump", "thrust_hump"])
def test_rocketpy_outside_the_library(model, case):
    # reference: an effect no library entry describes, flown by RocketPy: a +30 % drag bump at Mach
    # 0.8 (truth x1.30 at the Mach 0.8 knot, 1.00 at the others) and a +25 % thrust hump at 40 % of
    # the burn (truth x1.21 at the 35 % knot, 1.00-1.02 at the others). In every one of 3 seeds the
    # correction has the truth's shape (largest at the feature's knot, x1.15-1.45 there, within 0.1
    # of 1 at the others), and either it is accepted and halves the held-out apogee error of the
    # answer it replaces, or that answer is already within the altitude floor at apogee (then there
    # is nothing to halve, and keeping the library's answer is right)
    rows = [run_case(model, case, s, truth="rocketpy") for s in range(3)]
    peak = {"drag_bump": 0.8, "thrust_hump": 0.35}[case]
    for r in rows:
        knots = np.asarray(r["extension_knots"], float)
        if case == "thrust_hump":   # the thrust knots are times: as a share of the burn (knots at 10/35/60/85 %)
            knots = 0.1 + 0.25 * np.arange(len(knots))
        f = np.asarray(r["extension_factor_at_knots"], float)
        k = int(np.argmin(np.abs(knots - peak)))
        others = [i for i in range(len(f)) if i != k]
        assert int(np.argmax(f)) == k and 1.15 <= f[k] <= 1.45 and np.all(np.abs(f[others] - 1) < 0.1), (r["seed"], knots, f)
        ref = r["extension_reference_abs_m"]
        halved = bool(r["extension_accepted"]) and abs(r["extension_heldout_m"]) <= 0.5 * ref
        assert halved or ref <= r["floor_altitude_m"], (r["seed"], r["named"], ref, r["floor_altitude_m"], r["extension"])
