"""Tests of apogee_ctl.model.motor against the motor files in models/motors and hand calculations."""
import math
from pathlib import Path

import casadi as ca
import numpy as np
import pytest
from scipy.integrate import quad

from apogee_ctl.errors import ModelError
from apogee_ctl.model.motor import BURNOUT_STEP_S, EngFile, Grain, Motor, read_eng

MOTOR_DIR = Path(__file__).resolve().parents[1] / "models" / "motors"
MOTOR_FILES = sorted(p for p in MOTOR_DIR.glob("*.eng") if p.name != "RASAero_Motors.eng")   # one motor each
M2400T = Motor.from_eng(read_eng(MOTOR_DIR / "AeroTech_M2400T.eng"))


def raw_points(path):
    """Time and thrust columns as written in the file (no normalisation), parsed independently."""
    rows = [line.split() for line in Path(path).read_text().splitlines()
            if line.strip() and not line.strip().startswith(";")]
    return np.array(rows[1:], dtype=float).T


@pytest.fixture(params=MOTOR_FILES, ids=lambda p: p.stem)
def motor(request):
    return Motor.from_eng(read_eng(request.param))


def test_every_motor_file_is_listed_in_the_readme():
    """Reference: models/motors/README.md names every shipped motor file with its source and licence."""
    readme = (MOTOR_DIR / "README.md").read_text()
    files = sorted(MOTOR_DIR.glob("*.eng"))
    assert len(files) >= 60
    assert [p.name for p in files if f"`{p.name}`" not in readme] == []


@pytest.mark.parametrize("path", MOTOR_FILES, ids=lambda p: p.stem)
def test_total_impulse_matches_the_file(path):
    """Reference: numpy trapezoid of the raw file points, with the RASP ignition point (0, 0)
    added when the file starts later; relative tolerance 0.1 %."""
    t, f = raw_points(path)
    if t[0] > 0.0:
        t, f = np.r_[0.0, t], np.r_[0.0, f]
    expected = np.sum(0.5 * (f[1:] + f[:-1]) * np.diff(t))
    assert Motor.from_eng(read_eng(path)).total_impulse_Ns == pytest.approx(expected, rel=1e-3)


def test_m2400t_is_an_m_motor_near_its_advertised_impulse():
    """Reference: NAR/TRA class M is 5120-10240 N s; AeroTech advertises ~7400 N s (5 %)."""
    assert 5120.0 < M2400T.total_impulse_Ns < 10240.0
    assert M2400T.total_impulse_Ns == pytest.approx(7400.0, rel=0.05)
    assert M2400T.propellant_mass_kg == 3.65254
    assert M2400T.casing_mass_kg == pytest.approx(6.4512 - 3.65254, rel=1e-12)
    assert M2400T.burn_time_s == 3.616


def test_header_is_read_in_si_units():
    """Reference: the M2400T header line 'M2400T 98 597 0 3.65254 6.4512 AT' and its comments."""
    eng = M2400T.eng
    assert (eng.name, eng.delays, eng.manufacturer) == ("M2400T", "0", "AT")
    assert (eng.diameter_m, eng.length_m) == pytest.approx((0.098, 0.597), rel=1e-12)
    assert eng.comments[0] == "AeroTech M2400T"
    assert eng.time_s[:2] == (0.0, 0.070) and eng.thrust_N[:2] == (0.0, 2441.945)


def test_impulse_at_burnout_is_total(motor):
    """Reference: total_impulse_Ns; impulse_burnt at and after burnout, rel 1e-12; 0 before 0."""
    assert motor.impulse_burnt(motor.burn_time_s) == pytest.approx(motor.total_impulse_Ns,
                                                                   rel=1e-12)
    assert motor.impulse_burnt(motor.burn_time_s + 5.0) == pytest.approx(motor.total_impulse_Ns,
                                                                         rel=1e-12)
    assert motor.impulse_burnt(-1.0) == 0.0


def test_impulse_is_exact_inside_a_segment():
    """Reference: hand integral of one linear segment, F_i tau + (F_i+1 - F_i) tau^2 / (2 dt);
    relative tolerance 1e-12."""
    t, f = M2400T.eng.time_s, M2400T.eng.thrust_N
    i, tau = 3, 0.3 * (t[4] - t[3])
    before = np.sum(0.5 * (np.array(f[1:4]) + f[:3]) * np.diff(t[:4]))
    expected = before + f[i] * tau + (f[i + 1] - f[i]) * tau ** 2 / (2 * (t[i + 1] - t[i]))
    assert M2400T.impulse_burnt(t[i] + tau) == pytest.approx(expected, rel=1e-12)


def test_propellant_mass_falls_monotonically_to_zero(motor):
    """Reference: eq. 49 gives m_p at ignition and 0 at burnout (abs 1e-12 kg), never rising."""
    t = np.linspace(-0.5, motor.burn_time_s + 0.5, 2001)
    m = motor.propellant_mass(t)
    assert m[0] == motor.propellant_mass_kg
    assert m[-1] == pytest.approx(0.0, abs=1e-12)
    assert np.all(np.diff(m) <= 1e-12)
    assert m[1000] < 0.9 * motor.propellant_mass_kg


def test_mass_flow_integrates_to_propellant_mass(motor):
    """Reference: m_p from the file; scipy quad of mass_flow over the burn, rel 0.1 %."""
    burnt, _ = quad(motor.mass_flow, 0.0, motor.burn_time_s, points=motor.eng.time_s[1:-1],
                    limit=500)
    assert burnt == pytest.approx(motor.propellant_mass_kg, rel=1e-3)
    assert motor.mass_flow(0.5 * motor.burn_time_s) > 0.0
    assert motor.mass_flow(-0.1) == 0.0 and motor.mass_flow(motor.burn_time_s + 0.1) == 0.0


def test_impulse_derivative_is_thrust(motor):
    """Reference: thrust(t); CasADi jacobian of impulse_burnt at mid-segment points and at an
    interior node; relative tolerance 1e-9."""
    t = ca.SX.sym("t")
    rate = ca.Function("rate", [t], [ca.jacobian(motor.impulse_burnt(t), t)])
    nodes = motor.eng.time_s
    for value in [0.37 * nodes[1], 0.5 * (nodes[2] + nodes[3]), nodes[4],
                  0.8 * motor.burn_time_s, 0.999 * motor.burn_time_s]:
        assert float(rate(value)) == pytest.approx(motor.thrust(value), rel=1e-9)


def test_inertia_at_ignition_matches_solid_cylinder_difference():
    """Reference: hollow cylinder as a solid cylinder of radius Ro minus one of radius Ri,
    I_axial = m_s R^2/2 and I_transverse = m_s (3 R^2 + L^2)/12 each; relative tolerance 1e-9."""
    g = M2400T.grain
    solid = [(g.density_kg_m3 * math.pi * r ** 2 * g.length_m, r)
             for r in (g.outer_radius_m, g.inner_radius_m)]
    axial = [m * r ** 2 / 2 for m, r in solid]
    transverse = [m * (3 * r ** 2 + g.length_m ** 2) / 12 for m, r in solid]
    got = M2400T.propellant_inertia(0.0)
    assert got[0] == pytest.approx(axial[0] - axial[1], rel=1e-9)
    assert got[1] == pytest.approx(transverse[0] - transverse[1], rel=1e-9)
    assert M2400T.grain_inner_radius(0.0) == pytest.approx(g.inner_radius_m, rel=1e-9)
    assert M2400T.grain_inner_radius(M2400T.burn_time_s) == pytest.approx(g.outer_radius_m,
                                                                          rel=1e-12)
    assert M2400T.propellant_inertia(M2400T.burn_time_s) == pytest.approx((0.0, 0.0), abs=1e-15)


def test_default_grain_weighs_the_propellant(motor):
    """Reference: the file's propellant mass; default grain mass, rel 1e-12, at 1750 kg/m^3."""
    g = motor.grain
    assert g.mass_kg == pytest.approx(motor.propellant_mass_kg, rel=1e-12)
    assert g.outer_radius_m == pytest.approx(0.45 * motor.eng.diameter_m)
    solid = 1750.0 * math.pi * g.outer_radius_m ** 2 * g.length_m     # the solid grain at 1750 kg/m^3
    if motor.propellant_mass_kg <= solid:
        assert g.density_kg_m3 == 1750.0 and 0.0 <= g.inner_radius_m < g.outer_radius_m
    else:                                 # a dense short motor (Pro54 1281K360): solid, denser
        assert g.inner_radius_m == 0.0 and g.density_kg_m3 > 1750.0


def _eng(**changes):
    base = dict(name="X1", diameter_m=0.05, length_m=0.3, delays="0", propellant_mass_kg=1.0,
                total_mass_kg=1.5, manufacturer="T", time_s=(0.0, 1.0, 2.0),
                thrust_N=(0.0, 100.0, 0.0), comments=(), path="x.eng")
    return EngFile(**{**base, **changes})


def test_default_grain_falls_back_to_a_solid_denser_cylinder():
    """Reference: solid cylinder R = 0.45 D, L = 0.85 length holding 1 kg: rho = m/(pi R^2 L)."""
    g = Grain.default_for(_eng())
    assert g.inner_radius_m == 0.0
    assert g.density_kg_m3 == pytest.approx(1.0 / (math.pi * 0.0225 ** 2 * 0.255), rel=1e-12)


@pytest.mark.parametrize("name", ["thrust", "impulse_burnt", "propellant_mass", "mass_flow",
                                  "grain_inner_radius", "mass"])
def test_symbolic_equals_float(name):
    """Reference: the float evaluation; CasADi SX function of the same method, rel 1e-12 of the
    value mid-burn (pw_lin and np.interp round differently near zero thrust)."""
    t = ca.SX.sym("t")
    f = ca.Function("f", [t], [getattr(M2400T, name)(t)])
    scale = abs(getattr(M2400T, name)(1.234))
    for value in [-0.5, 0.0, 0.03, 1.234, M2400T.eng.time_s[7], 3.6, 3.616, 5.0]:
        assert float(f(value)) == pytest.approx(getattr(M2400T, name)(value), abs=1e-12 * scale)


def test_symbolic_inertia_equals_float_and_has_finite_jacobian():
    """Reference: float evaluation (rel 1e-12); jacobians finite at ignition and burnout, also for
    a solid grain whose core radius starts at 0."""
    t = ca.SX.sym("t")
    solid = Motor.from_eng(_eng())
    for motor in (M2400T, solid):
        expr = ca.vertcat(*motor.propellant_inertia(t), motor.grain_inner_radius(t))
        f = ca.Function("f", [t], [expr, ca.jacobian(expr, t)])
        for value in [0.0, 0.5, motor.burn_time_s, motor.burn_time_s + 1.0]:
            got, jac = f(value)
            floats = [*motor.propellant_inertia(value), motor.grain_inner_radius(value)]
            np.testing.assert_allclose(got.full().ravel(), floats, rtol=1e-12, atol=1e-15)
            assert np.all(np.isfinite(jac.full()))


def test_thrust_scale_scales_impulse_not_propellant():
    """Reference: the unscaled M2400T; impulse and thrust doubled, mass curve unchanged (1e-12)."""
    doubled = Motor.from_eng(M2400T.eng, thrust_scale=2.0)
    assert doubled.total_impulse_Ns == pytest.approx(2 * M2400T.total_impulse_Ns, rel=1e-12)
    assert doubled.thrust(1.0) == pytest.approx(2 * M2400T.thrust(1.0), rel=1e-12)
    assert doubled.propellant_mass(1.0) == pytest.approx(M2400T.propellant_mass(1.0), rel=1e-12)


def test_grain_that_does_not_weigh_the_propellant_is_rejected():
    """Reference: a grain 10 % heavier than the file's propellant mass (limit 1 %)."""
    g = M2400T.grain
    heavy = Grain(g.outer_radius_m, g.inner_radius_m, g.length_m, 1.1 * g.density_kg_m3,
                  g.center_from_nozzle_m)
    with pytest.raises(ModelError, match="^grain: density_kg_m3: .*differs"):
        Motor.from_eng(M2400T.eng, heavy)
    with pytest.raises(ModelError, match="^grain: inner_radius_m: "):
        Grain(0.04, 0.05, 0.5, 1750.0, 0.3)


def test_curve_is_completed_at_ignition_and_burnout(tmp_path):
    """Reference: RASP convention: (0, 0) prepended; a zero point BURNOUT_STEP_S after a file that
    stops at non-zero thrust."""
    path = tmp_path / "open.eng"
    path.write_text("Y2 29 100 P 0.02 0.05 T\n0.1 50\n0.5 40\n")
    eng = read_eng(path)
    assert eng.time_s == pytest.approx((0.0, 0.1, 0.5, 0.5 + BURNOUT_STEP_S))
    assert eng.thrust_N == (0.0, 50.0, 40.0, 0.0)


HEADER = "M9 98 597 0 3.6 6.4 AT"


@pytest.mark.parametrize("text, line, what", [
    ("; only a comment\n", 1, "no header"),
    ("; c\nM9 98 597 0 3.6\n0.1 10\n1 0\n", 2, "7 fields"),
    ("; c\nM9 9x8 597 0 3.6 6.4 AT\n0.1 10\n1 0\n", 2, "diameter"),
    ("; c\nM9 98 597 0 0 6.4 AT\n0.1 10\n1 0\n", 2, "propellant mass: expected > 0"),
    ("; c\nM9 98 -1 0 3.6 6.4 AT\n0.1 10\n1 0\n", 2, "length: expected > 0"),
    ("; c\nM9 98 597 0 7.0 6.4 AT\n0.1 10\n1 0\n", 2, "exceeds total mass"),
    (f"; c\n{HEADER}\n0.1 10\n0.1 20\n1 0\n", 4, "strictly increasing"),
    (f"; c\n{HEADER}\n0.1 10\n0.5 20\n0.3 5\n", 5, "strictly increasing"),
    (f"; c\n{HEADER}\n-0.1 10\n1 0\n", 3, ">= 0"),
    (f"; c\n{HEADER}\n0.1 10\n0.5 -20\n1 0\n", 4, "thrust -20 N"),
    (f"; c\n{HEADER}\n0.1 10\n0.5 abc\n1 0\n", 4, "thrust: expected a number"),
    (f"; c\n{HEADER}\n0.1 10 3\n1 0\n", 3, "time thrust"),
    (f"; c\n{HEADER}\n1 0\n", 2, "1 thrust points"),
])
def test_malformed_file_names_file_and_line(tmp_path, text, line, what):
    """Reference: ModelError '<path>: line N: <what>' for each defect."""
    path = tmp_path / "bad.eng"
    path.write_text(text)
    with pytest.raises(ModelError) as err:
        read_eng(path)
    assert str(err.value).startswith(f"{path}: line {line}: ")
    assert what in str(err.value)


def test_two_motor_file_is_rejected(tmp_path):
    """Reference: two RASP motors concatenated; ModelError naming both and the second header."""
    path = tmp_path / "two.eng"
    path.write_text(f"{HEADER}\n0.1 10\n1 0\n; next\nK7 54 300 6 1.0 1.5 AT\n0.1 5\n1 0\n")
    with pytest.raises(ModelError, match=r"two\.eng: line 5: the file holds more than one motor"
                                         r": a second motor 'K7' follows 'M9'"):
        read_eng(path)


def test_missing_file_is_a_model_error(tmp_path):
    """Reference: ModelError naming the file for a path that does not exist."""
    with pytest.raises(ModelError, match="nothere.eng: file: cannot read"):
        read_eng(tmp_path / "nothere.eng")


# ------------------------------------------------------------------ CSV and RockSim .rse thrust curves
def _roro1_with_motor(tmp_path, motor_lines, name="r.toml"):
    from conftest import MODELS
    text = (MODELS / "roro1.toml").read_text()
    start = text.index("[motor]")
    end = text.index("\n[", start + 1)
    text = text[:start] + "[motor]\n" + motor_lines + "nozzle_position_m = 2.626\n" + text[end:]
    p = tmp_path / name
    p.write_text(text)
    return p


@pytest.mark.slow
def test_csv_motor_equals_the_eng_it_was_made_from(tmp_path):
    """The M2400T written as a CSV (t, F) with its masses and size in the rocket file flies the
    same flight as the .eng: apogee within 0.1 m (the curve and masses are the same numbers)."""
    from apogee_ctl import FlightModel, load_rocket
    from apogee_ctl.model.simulate import simulate
    eng = read_eng(MOTOR_DIR / "AeroTech_M2400T.eng")
    t, f = raw_points(MOTOR_DIR / "AeroTech_M2400T.eng")
    (tmp_path / "m2400t.csv").write_text("time_s,thrust_N\n" + "".join(f"{float(a)!r},{float(b)!r}\n" for a, b in zip(t, f)))
    (tmp_path / "motors").mkdir()
    (tmp_path / "motors" / "AeroTech_M2400T.eng").write_text((MOTOR_DIR / "AeroTech_M2400T.eng").read_text())
    csv_toml = _roro1_with_motor(tmp_path, f'file = "m2400t.csv"\ndesignation = "M2400T"\n'
                                           f"propellant_mass_kg = {eng.propellant_mass_kg!r}\n"
                                           f"casing_mass_kg = {eng.total_mass_kg - eng.propellant_mass_kg!r}\n"
                                           f"diameter_m = {eng.diameter_m!r}\nlength_m = {eng.length_m!r}\n")
    eng_toml = _roro1_with_motor(tmp_path, 'file = "motors/AeroTech_M2400T.eng"\n', "e.toml")
    a = simulate(FlightModel.from_config(load_rocket(csv_toml)), compile=False).apogee_agl_m
    b = simulate(FlightModel.from_config(load_rocket(eng_toml)), compile=False).apogee_agl_m
    assert a == pytest.approx(b, abs=0.1)
    with pytest.raises(ModelError, match=r"motor\.propellant_mass_kg: required with a CSV thrust curve"):
        load_rocket(_roro1_with_motor(tmp_path, 'file = "m2400t.csv"\ncasing_mass_kg = 2.8\n', "x.toml"))


@pytest.mark.parametrize("body, match", [
    ("0,0\n0.5,100\n0.4,50\n", r"bad.csv: line 3: time 0.4 s: expected strictly increasing"),
    ("t,F\n0,0\n0.5,-3\n", r"bad.csv: line 3: thrust -3 N: expected >= 0"),
    ("0,0\n0.5,abc\n", r"bad.csv: line 2: thrust: expected a number, found 3 characters that are not one"),
    ("0,0\n0.5,1,2\n", r"bad.csv: line 2: expected 'time_s, thrust_N'"),
    ("0,100\n", r"bad.csv: line 1: motor 'bad' has 1 thrust points"),
    ("0,0\n1,0\n", r"bad.csv: .*no impulse"),
])
def test_csv_motor_errors_name_the_line(tmp_path, body, match):
    from apogee_ctl.model.motor import read_thrust_csv
    p = tmp_path / "bad.csv"
    p.write_text(body)
    with pytest.raises(ModelError, match=match):
        read_thrust_csv(p, 1.0, 1.0, 0.054, 0.4)


RSE = """<engine-database>
 <engine-list>
  <engine code="K500T" mfg="Test" Type="reloadable" dia="54." len="403." initWt="1500." propWt="800." delays="6,10">
   <comments>written by hand for the test</comments>
   <data>
    <eng-data t="0." f="0." m="800." cg="200."/>
    <eng-data t="0.1" f="600." m="780." cg="200."/>
    <eng-data t="2.0" f="500." m="20." cg="200."/>
    <eng-data t="2.2" f="0." m="0." cg="200."/>
   </data>
  </engine>
 </engine-list>
</engine-database>
"""


def test_rse_read_by_hand(tmp_path):
    """A RockSim .rse written by hand: mm, g converted; impulse by hand 0.05*600 + 1.9*550 + 0.1*500
    = 1125 N s (trapezoids); masses 0.8 kg propellant of 1.5 kg."""
    from apogee_ctl.model.motor import read_motor_file
    p = tmp_path / "k500.rse"
    p.write_text(RSE)
    eng = read_motor_file(p)
    assert (eng.name, eng.manufacturer, eng.delays) == ("K500T", "Test", "6-10")
    assert (eng.diameter_m, eng.length_m) == pytest.approx((0.054, 0.403))
    assert (eng.propellant_mass_kg, eng.total_mass_kg) == pytest.approx((0.8, 1.5))
    assert Motor.from_eng(eng).total_impulse_Ns == pytest.approx(1125.0, rel=1e-12)
    assert eng.comments == ("written by hand for the test",)


@pytest.mark.parametrize("edit, match", [
    (lambda s: s.replace('t="2.0"', 't="0.05"'), r"k.rse: line 8: time 0.05 s: expected strictly increasing"),
    (lambda s: s.replace('f="500."', 'f="-5"'), r"k.rse: line 8: thrust -5 N"),
    (lambda s: s.replace(' propWt="800."', ""), r"k.rse: line 3: <engine> has no propWt= attribute"),
    (lambda s: s.replace('propWt="800."', 'propWt="1800."'), r"propellant mass 1.8 kg exceeds total mass 1.5 kg"),
    (lambda s: s.replace("</engine-list>", "").replace("</data>\n  </engine>", "</data>\n  <engine>"), r"k.rse: line \d+: not a RockSim XML"),
    (lambda s: s.replace(' f="600."', ""), r"k.rse: line 7: <eng-data> has no f= attribute"),
])
def test_rse_errors_name_the_line(tmp_path, edit, match):
    from apogee_ctl.model.motor import read_rse
    p = tmp_path / "k.rse"
    p.write_text(edit(RSE))
    with pytest.raises(ModelError, match=match) as exc:
        read_rse(p)
    assert "\n" not in str(exc.value)


# ------------------------------------------------------------------------------ files of many motors, the library
RASAERO = MOTOR_DIR / "RASAero_Motors.eng"


def test_multi_motor_file_read_by_designation():
    """Reference: OpenRocket's RASAero_Motors.eng as written: the H669N header 'H669N 38 152 0 0.096
    0.252 AT' (38 mm, 152 mm, 96 g propellant, 252 g loaded); 889 headers in the file, of which
    4 repeat a time and are refused (listed), 885 read."""
    from apogee_ctl.model.motor import read_eng_motors
    eng = read_eng(RASAERO, "AeroTech_H669N-14A")
    assert (eng.name, eng.manufacturer, eng.diameter_m, eng.length_m) == ("H669N", "AT", 0.038, 0.152)
    assert (eng.propellant_mass_kg, eng.total_mass_kg) == (0.096, 0.252)
    headers = sum(1 for line in RASAERO.read_text().splitlines()
                  if line.strip() and not line.startswith(";") and len(line.split()) >= 7)
    skipped = []
    motors = read_eng_motors(RASAERO, skipped=skipped)
    assert headers == 889 and len(motors) == 885 and len(skipped) == 4
    assert all("expected strictly increasing times" in s for s in skipped)
    with pytest.raises(ModelError, match=r"no motor 'Z99' among its 885 readable motors.*4 refused"):
        read_eng(RASAERO, "Z99")


@pytest.mark.parametrize("spelling, key", [("H669N", "H669N"), ("AeroTech_H669N", "H669N"), ("H669N-14A", "H669N"),
                                           ("aerotech h669n", "H669N"), ("Cesaroni_4895L1395-P", "L1395"),
                                           ("L1395-BS", "L1395"), ("2245-K1075-SK-P", "K1075"), ("CTI-L1395", "L1395"),
                                           ("K1000T-P", "K1000T"), ("A8-3", "A8")])
def test_designations_match_across_spellings(spelling, key):
    """Reference: manufacturers' spellings of one motor (ThrustCurve.org's common names)."""
    from apogee_ctl.model.motor import motor_key
    assert motor_key(spelling) == key


def test_library_picks_the_designs_manufacturer():
    """C6 is made by Estes, Quest and Apogee (three curves in the RASAero file): the design's maker
    picks (Estes C6: 8.8 N s; Quest: 8.5 N s); no maker is refused naming them."""
    from apogee_ctl.model.motorlib import find_motor, library, maker_key
    lib = library()
    assert maker_key(find_motor("C6", "Estes", lib).eng.manufacturer) == "ESTES"
    assert maker_key(find_motor("C6", "Quest", lib).eng.manufacturer) == "QUEST"
    with pytest.raises(ModelError, match="made by APOGEE, ESTES, QUEST"):
        find_motor("C6", "", lib)


def test_user_folder_comes_first(tmp_path, monkeypatch):
    """A motor in $APOGEE_CTL_MOTORS wins over the shipped one of the same designation."""
    from apogee_ctl.model.motorlib import find_motor, library
    (tmp_path / "mine.eng").write_text("M2100G 98 597 4 4.0 7.0 AT\n0.1 2000\n3.5 0\n")
    monkeypatch.setenv("APOGEE_CTL_MOTORS", str(tmp_path))
    m = find_motor("M2100G", "AeroTech", library())
    assert m.path == tmp_path / "mine.eng" and not m.shipped
    monkeypatch.setenv("APOGEE_CTL_MOTORS", str(tmp_path / "absent"))
    with pytest.raises(ModelError, match="APOGEE_CTL_MOTORS: not a folder"):
        library()


def test_impulse_classes():
    """Reference: NAR/TRA classes: A up to 2.5 N s, each letter doubles (H: 160-320 N s)."""
    from apogee_ctl.model.motorlib import impulse_class
    assert [impulse_class(v) for v in (0.5, 1.0, 2.5, 2.6, 219.7, 7655.8, 40960.0, 1e6)] == \
        ["1/4A", "1/2A", "A", "B", "H", "M", "O", "beyond O"]


def test_models_motors_lists_class_impulse_burn_and_mass(capsys):
    """'apogee-ctl models --motors': the H669N as the RASAero file gives it (class H, 219.7 N s
    by trapezoids of its points, 0.252 kg), and the count."""
    from apogee_ctl.cli import main
    assert main(["models", "--motors"]) == 0
    out = capsys.readouterr().out
    line = next(x for x in out.splitlines() if x.startswith("H669N "))
    assert " H " in line and "219.7Ns" in line and "0.252kg" in line and "RASAero_Motors.eng" in line
    assert "947 motors (947 shipped)" in out


def test_rocket_file_motor_from_a_multi_motor_file_or_a_folder(tmp_path):
    """[motor] file naming the RASAero file with a designation, or a folder with a designation:
    the same curve as read directly."""
    from apogee_ctl import load_rocket
    from apogee_ctl.model.dynamics import FlightModel
    base = (MOTOR_DIR.parent / "roro1.toml").read_text()
    import re
    folder = tmp_path / "motors"
    folder.mkdir()
    (folder / "a.eng").write_text((MOTOR_DIR / "AeroTech_M2400T.eng").read_text())
    for spec in (f'file = "{RASAERO}"\ndesignation = "M2100G"', f'file = "{folder}"\ndesignation = "AeroTech_M2400T"'):
        text = re.sub(r'file = "[^"]*"', spec, base, count=1)
        p = tmp_path / "r.toml"
        p.write_text(text)
        eng = FlightModel.from_config(load_rocket(p)).motor.eng
        want = read_eng(RASAERO, "M2100G") if "RASAero" in spec else read_eng(MOTOR_DIR / "AeroTech_M2400T.eng")
        assert (eng.name, eng.time_s, eng.thrust_N) == (want.name, want.time_s, want.thrust_N)
