"""Bad input: every case gives one line naming the file and field, a non-zero exit and no
traceback from the CLI (the brief's standard)."""
import re
import subprocess
import sys

import pytest

from apogee_ctl import load_rocket
from apogee_ctl.cli import main

from conftest import MODELS

BASE = (MODELS / "roro1.toml").read_text()
BASE_AB = (MODELS / "roro1_airbrakes.toml").read_text()


def _write(tmp_path, text, name="bad.toml"):
    (tmp_path / "motors").mkdir(exist_ok=True)
    for f in (MODELS / "motors").glob("*.eng"):
        (tmp_path / "motors" / f.name).write_text(f.read_text())
    p = tmp_path / name
    p.write_text(text)
    return p


CASES = [
    ("thrust warp past the clock's reversal", BASE + "\n[effects]\nthrust_warp = 1.2\n",
     r"effects\.thrust_warp: expected a warp in \(-1, 1\).*found 1\.2"),
    ("burn time not positive", BASE + "\n[effects]\nburn_time_scale = 0.0\n", r"effects\.burn_time_scale: expected a burn-time multiplier > 0"),
    ("negative drag multiplier", BASE + "\n[effects]\ndrag_scale = -0.1\n", r"effects\.drag_scale: expected a drag multiplier >= 0"),
    ("unknown key", BASE.replace("[body]\n", "[body]\ncolour = 'red'\n"), r"body\.colour: unknown key"),
    ("unknown section", BASE + "\n[parachute]\nsize = 1\n", r"parachute: unknown key"),
    ("missing key", BASE.replace("diameter_m = 0.158\n", ""), r"body\.diameter_m: required key missing"),
    ("missing section", BASE.replace("[site]", "[sitex]"), r"sitex: unknown key"),
    ("non-positive mass", BASE.replace("mass_kg = 21.9", "mass_kg = -1.0"), r"mass\.mass_kg: expected a positive"),
    ("non-positive length", BASE.replace("length_m = 2.626", "length_m = 0.0"), r"body\.length_m: expected a positive"),
    ("cm outside body", BASE.replace("cm_m = 1.574", "cm_m = 3.5"), r"mass\.cm_m: centre of mass 3\.5 m lies outside"),
    ("rail angle zero", BASE.replace("rail_angle_deg = 84.0", "rail_angle_deg = 0.0"), r"site\.rail_angle_deg: expected an elevation in \(0, 90\]"),
    ("rail angle above 90", BASE.replace("rail_angle_deg = 84.0", "rail_angle_deg = 95.0"), r"site\.rail_angle_deg"),
    ("wrong type", BASE.replace("count = 3", "count = 'three'"), r"fins\.count: expected int"),
    ("bad nose shape", BASE.replace('shape = "ogive"', 'shape = "round"'), r"nose\.shape: expected one of"),
    ("brake max angle", BASE_AB.replace("max_angle_deg = 60.0", "max_angle_deg = 120.0"), r"air_brakes\.max_angle_deg"),
    ("TOML syntax", BASE.replace("[body]", "[body"), r"bad\.toml: TOML"),
    ("missing motor file", BASE.replace("AeroTech_M2400T.eng", "nothere.eng"), r"nothere\.eng"),
]


@pytest.mark.parametrize("label,text,pattern", CASES, ids=[c[0] for c in CASES])
def test_bad_model_file_one_line_error(tmp_path, capsys, label, text, pattern):
    """Each bad file: exit code 2, one line on stderr naming the file and the field."""
    p = _write(tmp_path, text)
    rc = main(["simulate", str(p)])
    err = capsys.readouterr().err.strip()
    assert rc == 2
    assert len(err.splitlines()) == 1, err
    assert "Traceback" not in err
    assert re.search(pattern, err), err
    if label != "missing motor file":
        assert "bad.toml" in err


def test_malformed_eng_through_the_cli(tmp_path, capsys):
    """A malformed motor file named by the model: the error names the .eng file and its line."""
    p = _write(tmp_path, BASE.replace("AeroTech_M2400T.eng", "broken.eng"))
    (tmp_path / "motors" / "broken.eng").write_text("; x\nM1 98 597 0 3.6 6.4 AT\n0.1 100\n0.05 200\n0.2 0\n")
    rc = main(["simulate", str(p)])
    err = capsys.readouterr().err.strip()
    assert rc == 2 and len(err.splitlines()) == 1
    assert "broken.eng" in err and "line" in err


@pytest.mark.parametrize("args,pattern", [
    (["--brake-angle", "70", "--brake-at", "4"], r"70\.000 deg outside \[0, 60\.000\] deg"),
    (["--brake-angle", "-5", "--brake-at", "4"], r"outside"),
    (["--brake-angle", "30"], r"--brake-angle/--brake-at: give both"),
    (["--brake-angle", "30", "--brake-at", "-1"], r"--brake-at: expected a time >= 0"),
])
def test_bad_brake_command(capsys, args, pattern):
    """Brake angle outside its range (or incomplete options): one-line error, exit 2."""
    rc = main(["simulate", str(MODELS / "roro1_airbrakes.toml"), *args])
    err = capsys.readouterr().err.strip()
    assert rc == 2 and len(err.splitlines()) == 1 and re.search(pattern, err), err


def test_console_script_no_traceback(tmp_path):
    """The installed console script itself: exit 2, no traceback, for a missing file."""
    r = subprocess.run([sys.executable, "-m", "apogee_ctl.cli", "simulate", str(tmp_path / "none.toml")],
                       capture_output=True, text=True)
    assert r.returncode == 2 and "Traceback" not in r.stderr and "none.toml: file: not found" in r.stderr


def test_shipped_models_load_and_fly_within_target():
    """The shipped air-brake rocket's unbraked apogee is 5-10 % above 3048 m (the brakes' working margin)."""
    from apogee_ctl import FlightModel
    from apogee_ctl.model.simulate import simulate
    m = FlightModel.from_config(load_rocket(MODELS / "roro1_airbrakes.toml"))
    apo = simulate(m).apogee_agl_m
    assert 1.05 * 3048 <= apo <= 1.10 * 3048
    assert m.cfg.air_brakes.cd0 == 0.936 and m.cfg.air_brakes.count == 3


def test_simulate_cli_json(tmp_path):
    """`simulate --json` holds its documented keys; a schedule CSV is accepted."""
    import json
    out = tmp_path / "s.json"
    sched = tmp_path / "b.csv"
    sched.write_text("t_s,angle_deg\n0,0\n3.7,0\n3.8,40\n30,40\n")
    assert main(["simulate", str(MODELS / "roro1_airbrakes.toml"), "--brake-schedule", str(sched),
                 "--json", str(out), "--csv", str(tmp_path / "f.csv"), "--plot", str(tmp_path / "pl")]) == 0
    d = json.loads(out.read_text())
    for k in ("apogee_agl_m", "t_apogee_s", "v_max_mps", "mach_max", "v_rail_exit_mps", "static_margin_cal_liftoff"):
        assert k in d
    assert d["apogee_agl_m"] < 3100
    assert (tmp_path / "pl" / "flight.png").stat().st_size > 10000


# ------------------------------------------------------------------ brake drag tables and their convention
def _ab_with_table(rows, mode=None):
    keys = "brake_drag_table = " + repr([list(r) for r in rows]) + "\n"
    keys += f'brake_drag_mode = "{mode}"\n' if mode else ""
    assert BASE_AB.count("\n[aero]\n") == 1
    return BASE_AB.replace("\n[aero]\n", "\n[aero]\n" + keys)


GOOD = [(0.0, 0.0, 0.0), (0.0, 1.0, 0.0), (1.0, 0.0, 0.3), (1.0, 1.0, 0.4)]


@pytest.mark.parametrize("rows, match", [
    ([(0.0, 0.0, 0.0), (0.0, 1.0, 0.0), (1.0, 0.5, 0.3)], r"level 1 has 1 Mach point: expected at least two"),
    ([(0.5, 0.0, 0.1), (0.5, 1.0, 0.1), (1.0, 0.0, 0.3), (1.0, 1.0, 0.4)], r"no level 0 rows"),
    ([(0.0, 0.0, 0.0), (0.0, 1.0, 0.0), (1.0, 0.5, 0.3), (1.0, 0.5, 0.4)], r"row 4 .*Mach 0.5 given twice at level 1"),
    ([(0.0, 0.0, 0.0), (0.0, 1.0, -0.1)], r"row 2 .*expected a level, Mach and Cd >= 0"),
])
def test_brake_table_grid_is_validated(tmp_path, rows, match):
    """A grid the bilinear lookup cannot use is a one-line error naming the row (no CasADi
    'pw_lin: N>=2' traceback), also from the CLI with exit 2."""
    p = _write(tmp_path, _ab_with_table(rows))
    with pytest.raises(Exception, match=match) as exc:
        load_rocket(p)
    assert type(exc.value).__name__ == "ModelError"
    assert main(["simulate", str(p)]) == 2


def test_rocketpy_example_table_top_level_is_a_one_line_error(tmp_path):
    """RocketPy's example air-brake table (models/data/calisto_air_brakes_cd.csv, rows in
    RocketPy's order) ends with a level 1.1 holding one Mach row: the error names it, a level
    beyond full deployment (no CasADi 'pw_lin: N>=2'); without that row the same table, in
    RocketPy's row order, is accepted."""
    from apogee_ctl.model.config import Table, check_brake_table
    table = MODELS / "data" / "calisto_air_brakes_cd.csv"
    p = _write(tmp_path, _ab_with_table(GOOD).split("brake_drag_table")[0] + f"brake_drag_table = {str(table)!r}\n")
    with pytest.raises(Exception, match=r"calisto_air_brakes_cd.csv: aero.brake_drag_table row 23 \(level 1.1, Mach 0\): "
                       r"deployment level 1.1: expected a level in \[0, 1\]"):
        load_rocket(p)
    rows = [tuple(float(c) for c in line.split(",")) for line in table.read_text().splitlines()[1:] if line.strip()]
    check_brake_table(Table(("deployment_level", "mach", "cd"), tuple(r for r in rows if r[0] <= 1.0), "rocketpy"))


def test_brake_drag_mode_values_and_closed_row_warning(tmp_path):
    """Mode other than increment/total: an error. An increment table whose closed row is not zero
    (a whole-rocket table read as an increment) warns, naming both modes; a zero row does not."""
    import warnings
    from apogee_ctl.errors import ModelWarning
    with pytest.raises(Exception, match=r"aero\.brake_drag_mode: expected one of increment, total"):
        load_rocket(_write(tmp_path, _ab_with_table(GOOD, "override")))
    total_like = [(0.0, 0.0, 0.25), (0.0, 1.0, 0.3)] + GOOD[2:]
    with pytest.warns(ModelWarning, match=r"closed-brake row \(level 0\) is not zero.*brake_drag_mode = \"total\""):
        load_rocket(_write(tmp_path, _ab_with_table(total_like), "w.toml"))
    with warnings.catch_warnings():
        warnings.simplefilter("error", ModelWarning)
        load_rocket(_write(tmp_path, _ab_with_table(total_like, "total"), "t.toml"))
        load_rocket(_write(tmp_path, _ab_with_table(GOOD), "g.toml"))


def test_total_brake_table_is_the_whole_rocket_drag():
    """A RocketPy-style total table (override_rocket_drag: the whole rocket's Cd while the brakes
    are out) built on Calisto's own power-off curve (RocketPy's, models/data), its level 0 the
    body's drag: brakes shut, the apogee equals the flight without brakes (exact, the table is
    not used); read as an increment it would double the body drag (hundreds of metres low).
    Braked at full deployment, the axial force is q A Cd_table(1, M) (RocketPy's R3 = its
    air-brake force) to 1e-9 relative."""
    import warnings
    from dataclasses import replace
    import numpy as np
    from apogee_ctl import FlightModel
    from apogee_ctl.model.config import AirBrakes, Table
    from apogee_ctl.model.simulate import simulate
    cfg = load_rocket(MODELS / "calisto.toml")
    rows = tuple((lv, m, cd * (1 + 1.5 * lv)) for lv in (0.0, 0.5, 1.0) for m, cd in cfg.aero.drag_table_power_off.rows)
    tab = Table(("deployment_level", "mach", "cd"), rows, "total.csv")
    ab = AirBrakes(count=3, width_m=0.05, height_m=0.03, position_m=1.8, cd0=0.9, max_angle_deg=50.0, rate_deg_s=100.0)
    base = simulate(FlightModel.from_config(cfg), compile=False).apogee_agl_m
    with warnings.catch_warnings():
        warnings.simplefilter("ignore")
        out = {mode: FlightModel.from_config(cfg.with_changes(
            air_brakes=ab, aero=replace(cfg.aero, brake_drag_table=tab, brake_drag_mode=mode)))
            for mode in ("total", "increment")}
    assert simulate(out["total"], compile=False).apogee_agl_m == pytest.approx(base, abs=1e-6)
    assert simulate(out["increment"], compile=False).apogee_agl_m < base - 300.0
    m = out["total"]
    x = m.x0()
    x[5] = 200.0                                       # 200 m/s straight up, after burnout
    t, u = m.motor.burn_time_s + 1.0, np.array([m.brake_angle_max_rad, 0.0])
    y = np.array(m.y(t, x, u, m.p_default)).ravel()
    q, mach, drag = (y[m.out_index(k)] for k in ("dynamic_pressure", "mach", "drag_force"))
    cd1 = np.interp(mach, [r[1] for r in rows if r[0] == 1.0], [r[2] for r in rows if r[0] == 1.0])
    assert drag == pytest.approx(q * m.geo.aref * cd1, rel=1e-9)
