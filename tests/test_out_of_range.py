"""An absurd input is answered with the quantity out of range, not with a consequence of it.

Reference: physical bounds independent of our model: the most violent hobby motors lift off at
about 100 g (the limit is 300 lift-off weights; the shipped M2100G gives ~10), a brake plate's
Cd is about 1.2 (Hoerner; the limit on a brake table referred to the body cross-section is 19:
3 cross-sections of plates at Cd 3 plus a body's Cd 10). A 1e9 N thrust on a 22 kg rocket and a
brake Cd of 1e6 are beyond them by orders of magnitude; both used to end as "the rocket tumbles"
at 0 deg angle of attack.
"""
from __future__ import annotations

import sys
from pathlib import Path

import pytest

from apogee_ctl.cli import main
from apogee_ctl.errors import ModelError, SolverError
from apogee_ctl.model.config import load_rocket
from apogee_ctl.model.dynamics import FlightModel
from apogee_ctl.model.plausibility import check_rocket
from apogee_ctl.model.simulate import BrakeStep, simulate
from apogee_ctl.model.shipped import shipped_rockets

sys.path.insert(0, str(Path(__file__).resolve().parent))
import hostile  # noqa: E402


@pytest.fixture(scope="module")
def absurd(tmp_path_factory):
    d = tmp_path_factory.mktemp("absurd")
    eng = d / "giga.eng"
    eng.write_text(hostile._eng_scaled(1e9 / 2100.0))
    (d / "thrust.toml").write_text(hostile._toml_dump(hostile._rocket(motor__file=str(eng))))
    table = d / "brake.csv"
    table.write_text("deployment_level,mach,cd\n0,0,0\n0,1,0\n1,0,1e6\n1,1,1e6\n")
    (d / "brake.toml").write_text(hostile._toml_dump(hostile._rocket(aero__brake_drag_table=str(table))))
    return d


@pytest.mark.parametrize("rocket, field, words", [
    ("thrust.toml", "thrust", "times the lift-off weight"),
    ("brake.toml", "aero.brake_drag_table", "brake Cd up to 1e+06")])
def test_cli_names_the_quantity(absurd, capsys, rocket, field, words):
    """``simulate``: exit 2, one line naming the field and its value, no tumble."""
    assert main(["simulate", str(absurd / rocket)]) == 2
    err = capsys.readouterr().err
    assert field in err and words in err and "tumble" not in err, err


@pytest.mark.parametrize("rocket, brake, quantity", [
    ("thrust.toml", None, "thrust"),
    pytest.param("brake.toml", BrakeStep(40.0, 5.0), "drag", marks=pytest.mark.slow)])   # (slow: one more rocket to compile)
def test_diverged_flight_names_the_force(absurd, rocket, brake, quantity):
    """Flown past the checks (the Python API does not run them), the divergence names the force
    and its multiple of the weight, and says it is not a tumble."""
    model = FlightModel.from_config(load_rocket(absurd / rocket))
    with pytest.raises(SolverError) as e:
        simulate(model, brake=brake)
    msg = str(e.value)
    assert f"the {quantity} reached" in msg and "times the weight" in msg and "not a tumble" in msg, msg
    assert "tumbles" not in msg


def test_shipped_rockets_pass_the_new_bounds():
    """Every shipped rocket is inside both bounds (the control: nothing real is refused)."""
    for r in shipped_rockets():
        try:
            check_rocket(FlightModel.from_config(load_rocket(r.path)), allow_unstable=True)
        except ModelError as exc:
            assert "thrust" not in str(exc) and "brake Cd" not in str(exc), str(exc)
