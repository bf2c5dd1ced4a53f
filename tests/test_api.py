"""The top-level API composes the way a newcomer tries it.

Reference: the README's "From Python" example, run as written; and the flight of
``FlightModel.from_config(load_rocket(name))``, which every other accepted form of the rocket
(shipped name, path, configuration) must reproduce to the millimetre.
"""
from __future__ import annotations

import re
from pathlib import Path

import pytest
from conftest import MODELS

import apogee_ctl
from apogee_ctl import FlightModel, load_rocket, simulate

README = Path(__file__).resolve().parents[1] / "README.md"


def test_readme_python_example_runs(tmp_path, monkeypatch):
    text = README.read_text()
    block = re.search(r"### From Python\n```python\n(.*?)```", text, re.S).group(1)
    assert 3 <= len(block.strip().splitlines()) <= 6           # a five-line example
    monkeypatch.chdir(tmp_path)
    import matplotlib
    matplotlib.use("Agg")
    scope: dict = {}
    exec(compile(block, "README.md", "exec"), scope)
    assert abs(scope["plan"].apogee_verified_m - 3048.0) < 1.0
    assert scope["flight"].apogee_agl_m > 3048.0
    assert list((tmp_path / "plots").glob("*.png"))


@pytest.mark.slow
def test_every_form_of_the_rocket_flies_the_same_flight():
    ref = simulate(FlightModel.from_config(load_rocket("roro1"))).apogee_agl_m
    for rocket in ("roro1", MODELS / "roro1.toml", str(MODELS / "roro1.toml"), load_rocket("roro1")):
        assert abs(simulate(rocket).apogee_agl_m - ref) < 1e-3, rocket


@pytest.mark.parametrize("bad", [42, None, [1, 2], {"name": "roro1"}])
def test_anything_else_is_a_type_error_saying_what_is_expected(bad):
    with pytest.raises(TypeError, match="shipped rocket's name, a rocket file's path, a RocketConfig or a FlightModel"):
        simulate(bad)
    with pytest.raises(TypeError, match="RocketConfig or a FlightModel"):
        apogee_ctl.run_montecarlo(bad, runs=2)


def test_public_names_unchanged():
    for name in ("load_rocket", "simulate", "optimize_schedule", "run_montecarlo", "run_study", "fly", "make_controller",
                 "FlightModel", "RocketConfig", "build_report", "write_report", "TARGET_APOGEE_AGL_M"):
        assert getattr(apogee_ctl, name) is not None
