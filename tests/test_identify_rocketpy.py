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

import pytest

sys.path.insert(0, str(Path(__file__).resolve().parent))

ROOT = Path(__file__).resolve().parents[1]
pytest.importorskip("rocketpy")

from bench_identify_foreign import CASES, run_case  # noqa: E402

#: the library effects RocketPy can fly (every one but the day's air, which needs a barometer)
LIBRARY = [c for c, v in CASES.items() if v[1] and not (len(v) > 2 and "channels" in v[2])]


@pytest.fixture(scope="module")
def model():
    from apogee_ctl.config import load_rocket
    from apogee_ctl.dynamics import FlightModel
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
    # reference: an effect no library entry describes (a transonic drag bump, a grain's thrust hump)
    # flown by RocketPy: the extension's correction halves the held-out apogee error of the answer it
    # replaces in at least 2 of 3 seeds, or the answer is already within the floor at apogee
    rows = [run_case(model, case, s, truth="rocketpy") for s in range(3)]
    ok = 0
    for r in rows:
        ref = r["extension_reference_abs_m"] if r["extension_reference_abs_m"] is not None else abs(r["heldout_after_m"])
        ext = r["extension_heldout_m"]
        ok += bool(r["extension_accepted"] and ext is not None and abs(ext) <= 0.5 * ref)
    assert ok >= 2, [(r["seed"], r["named"], r["extension"]) for r in rows]
