"""Plausibility before physics, the logs' pre-checks, outputs and text inputs.

References: the real flights in models/logs (NDRT 2020 on its own rocket: no mismatch; on
RORO1-AB: the boost is 0.54 of the M2100G's, well outside 0.7-1.4); geometry cases whose
absurdity is arithmetic (a 10 m fin is 63 calibres of a 0.158 m body); the JSON standard
(RFC 8259 has no NaN/Infinity).
"""
from __future__ import annotations

import json
import math
from dataclasses import replace
from pathlib import Path

import numpy as np
import pytest

from apogee_ctl import FlightModel, load_rocket
from apogee_ctl.errors import ModelError, SolverError
from apogee_ctl.logs.flightlog import read_log
from apogee_ctl.logs.logcheck import consistency_warnings, measured_apogee
from apogee_ctl.output import check_file_target, check_folder_target, dumps_json
from apogee_ctl.model.plausibility import check_rocket, flight_warnings, worst_margin
from apogee_ctl.model.tables import read_text

MODELS = Path(__file__).resolve().parents[1] / "models"
NDRT_LOG = MODELS / "logs" / "ndrt_2020_flight_data.csv"


@pytest.fixture(scope="module")
def ab_cfg():
    return load_rocket(MODELS / "roro1_airbrakes.toml")


@pytest.mark.parametrize("section, change, field", [
    ("fins", {"span_m": 10.0}, "fins.span_m"),
    ("air_brakes", {"count": 2, "width_m": 1.0, "height_m": 1.0}, "air_brakes.width_m"),
    ("air_brakes", {"width_m": 0.15, "height_m": 0.2}, "air_brakes.height_m"),
    ("air_brakes", {"cd0": 1e300}, "air_brakes.cd0"),
    ("motor", {"nozzle_position_m": 0.097}, "motor.nozzle_position_m"),
    ("body", {"diameter_m": 1e6}, "body.diameter_m"),
    ("wind", {"u_mps": 500.0}, "wind.u_mps"),
    ("mass", {"mass_kg": 400.0}, "mass.mass_kg"),
    ("mass", {"cm_m": 2.55}, "mass.cm_m"),
])
def test_implausible_rockets_refused(ab_cfg, section, change, field):
    cfg = replace(ab_cfg, **{section: replace(getattr(ab_cfg, section), **change)})
    with pytest.raises(ModelError) as exc:
        check_rocket(FlightModel.from_config(cfg))
    assert exc.value.where == field and "\n" not in str(exc.value)


def test_every_model_in_the_repository_passes():
    for f in sorted(MODELS.glob("*.toml")):
        if "dispersion" not in f.name:
            assert check_rocket(FlightModel.from_config(load_rocket(f))) == [], f.name


def test_marginal_rocket_refused_unless_allowed(ab_cfg):
    """Margin -0.02 cal at lift-off (the dry C_G moved aft by the linear margin law)."""
    m0 = FlightModel.from_config(ab_cfg)
    sm0 = worst_margin(m0)[0]
    m1 = FlightModel.from_config(replace(ab_cfg, mass=replace(ab_cfg.mass, cm_m=ab_cfg.mass.cm_m + 0.1)))
    slope = (worst_margin(m1)[0] - sm0) / 0.1
    cfg = replace(ab_cfg, mass=replace(ab_cfg.mass, cm_m=ab_cfg.mass.cm_m + (-0.02 - sm0) / slope))
    model = FlightModel.from_config(cfg)
    assert worst_margin(model)[0] == pytest.approx(-0.02, abs=5e-3)
    with pytest.raises(ModelError, match="--allow-unstable"):
        check_rocket(model)
    (w,) = check_rocket(model, allow_unstable=True)
    assert "static margin -0.02 cal" in w


def test_supersonic_flight_warned(ab_cfg):
    from apogee_ctl.model.simulate import simulate
    model = FlightModel.from_config(ab_cfg)
    res = simulate(model, p=model.params(thrust_scale=4.0))
    (w,) = [w for w in flight_warnings(res) if "reaches Mach" in w]
    assert float(np.max(res.series("mach"))) > 1.0 and "subsonic" in w


def test_pad_failure_names_the_forces(ab_cfg):
    from apogee_ctl.model.simulate import simulate
    model = FlightModel.from_config(replace(ab_cfg, mass=replace(ab_cfg.mass, mass_kg=400.0)))
    with pytest.raises(SolverError, match=r"peak thrust \d+ N against a weight of \d+ N"):
        simulate(model)


# ------------------------------------------------------------------------------ logs
def _nominal(model):
    from apogee_ctl.logs.compare import sim_liftoff_time
    from apogee_ctl.model.simulate import simulate
    res = simulate(model)
    return res, sim_liftoff_time(res)


def test_real_log_of_its_rocket_is_consistent():
    model = FlightModel.from_config(load_rocket(MODELS / "ndrt_2020.toml"))
    log = read_log(NDRT_LOG, atmosphere=model.atmosphere)
    assert consistency_warnings(model, log, *_nominal(model)) == []
    ap, t_ap, note = measured_apogee(log)
    assert note == "" and ap == pytest.approx(1320.4, abs=0.5) and t_ap == pytest.approx(16.75, abs=0.05)


def test_other_rockets_log_is_named(ab_cfg):
    model = FlightModel.from_config(ab_cfg)
    w = consistency_warnings(model, read_log(NDRT_LOG, atmosphere=model.atmosphere), *_nominal(model))
    assert w and "impulse" in w[0] and "M2100G" in w[0]


def test_truncated_and_pad_logs(tmp_path):
    lines = NDRT_LOG.read_text().splitlines()
    cut = tmp_path / "cut.csv"
    cut.write_text("\n".join([lines[0]] + [r for r in lines[1:] if float(r.split(",")[3]) <= 10.0]) + "\n")
    ap, t_ap, note = measured_apogee(read_log(cut))
    assert ap is None and t_ap is None and "before apogee" in note
    pad = tmp_path / "pad.csv"
    pad.write_text("time [s],altitude_agl [m]\n" + "".join(f"{0.1 * i},{0.2 * (i % 2)}\n" for i in range(50)))
    with pytest.raises(ModelError, match="no lift-off"):
        measured_apogee(read_log(pad))


# ------------------------------------------------------------------------------ outputs and text
def test_json_is_strict():
    text = dumps_json({"a": math.nan, "b": [math.inf, 1.0], "c": np.float64(-np.inf), "d": np.array([1.0, np.nan])})
    assert json.loads(text, parse_constant=lambda c: pytest.fail(c)) == {"a": None, "b": [None, 1.0], "c": None,
                                                                            "d": [1.0, None]}


def test_output_targets(tmp_path):
    (tmp_path / "f").write_text("x")
    with pytest.raises(ModelError, match="does not exist"):
        check_file_target(tmp_path / "nope" / "a.json", "--json")
    with pytest.raises(ModelError, match="is a file, not a folder"):
        check_file_target(tmp_path / "f" / "a.json", "--json")
    with pytest.raises(ModelError, match="is a folder"):
        check_file_target(tmp_path, "--csv")
    with pytest.raises(ModelError, match="is a file"):
        check_folder_target(tmp_path / "f", "--plot")
    check_folder_target(tmp_path / "new" / "deep", "--plot")     # created later: fine
    check_file_target(tmp_path / "a.json", "--json")


@pytest.mark.parametrize("data, where", [(b"ok\xe9ok", "byte 2"), (b"\x00\x01binary", "byte 0"),
                                         (b"abc\xff", "byte 3")])
def test_non_utf8_names_the_byte(tmp_path, data, where):
    p = tmp_path / "x.csv"
    p.write_bytes(data)
    with pytest.raises(ModelError) as exc:
        read_text(p, "flight log CSV")
    assert exc.value.source == str(p) and exc.value.where == where


def test_names_are_plain_text():
    from apogee_ctl.model.rocketfile import toml_comment as _comment
    from apogee_ctl.plotting._save import plain
    assert plain("$\\frac{1}$\nAB") == "\\$\\frac{1}\\$ AB"
    assert "\n" not in _comment("RORO1\nAB = 1\n[evil]")
