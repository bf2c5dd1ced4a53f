"""The readiness report carries ``simulate``'s validity warnings: Mach beyond the aerodynamic
model's range and the angle of attack, on the page and in ``report.json``.

Reference: the model's stated range (subsonic aerodynamics to Mach 0.9, small-angle normal force
to about 10 deg: :mod:`apogee_ctl.model.plausibility`) and, for the flight really being
supersonic, the speed of sound of the 1976 Standard Atmosphere from ``ambiance`` (not our
atmosphere) at the altitude of the peak speed: peak speed over it above 0.9, i.e. beyond the
range by far more than any tolerance. The shipped rocket (Mach ~0.6) is the control: no such warning.
"""
from __future__ import annotations

import json
import sys
from pathlib import Path

import numpy as np
import pytest
from ambiance import Atmosphere

from apogee_ctl.model.config import load_rocket
from apogee_ctl.model.dynamics import FlightModel
from apogee_ctl.model.plausibility import flight_warnings
from apogee_ctl.model.simulate import simulate
from apogee_ctl.report import build_report, write_report

sys.path.insert(0, str(Path(__file__).resolve().parent))
import hostile  # noqa: E402

CODES = {"mach_beyond_model", "alpha_beyond_model"}


@pytest.fixture(scope="module")
def hot_rocket(tmp_path_factory):
    d = tmp_path_factory.mktemp("hot")
    (d / "hot.eng").write_text(hostile._eng_scaled(6.0))
    p = d / "hot.toml"
    p.write_text(hostile._toml_dump(hostile._rocket(motor__file=str(d / "hot.eng"))))
    return p


@pytest.mark.slow     # 75 s with a cold cache: a new rocket's compiled functions and its report
def test_supersonic_flight_is_warned_in_the_report(hot_rocket, tmp_path):
    """A motor six times the shipped one: the page and report.json say the flight leaves the
    model's Mach range, as simulate does."""
    model = FlightModel.from_config(load_rocket(hot_rocket))
    res = simulate(model)
    i = int(np.argmax(res.series("speed")))
    h_asl = float(res.series("altitude_agl")[i]) + model.cfg.site.elevation_m
    a = float(Atmosphere(max(h_asl, 0.0)).speed_of_sound[0])
    assert res.series("speed")[i] / a > 0.9                         # independent: it is supersonic
    assert any("Mach" in w for w in flight_warnings(res))          # simulate warns
    rep = build_report(hot_rocket, runs=0, out_dir=tmp_path, design=False)   # the Mach warning, not the design
    html, js = write_report(rep, tmp_path)
    data = json.loads(Path(js).read_text())
    mach = [w for w in data["warnings"] if w["code"] == "mach_beyond_model"]
    assert len(mach) == 1 and "valid to Mach 0.9" in mach[0]["text"]
    assert 'data-warning="mach_beyond_model"' in Path(html).read_text()
    assert not rep.headline.startswith("READY")


def test_shipped_rocket_has_no_validity_warning(tmp_path):
    """The shipped rocket flies inside the model's range: neither warning."""
    rep = build_report("roro1_airbrakes", runs=0, out_dir=tmp_path)
    assert not CODES & {w.code for w in rep.warnings}
    assert rep.figures["mach_max"] < 0.9 and rep.figures["alpha_max_flow_deg"] < 10.0
