"""The descent under the recovery devices: the rocket file's schema, the numerics, the physics
against closed forms, two real flights' descents and RocketPy's Calisto example.

References, each test names its own and its tolerance:
- closed form: the terminal descent rate sqrt(2 m g / (rho C_D S)) with rho and g from the
  ``ambiance`` package's ICAO standard atmosphere (not our atmosphere code);
- NDRT 2020 (Raven altimeter, models/logs) and Bella Lui (EPFL, filtered altitude): the measured
  descent rates between altitude bands and the time from apogee to landing;
- RocketPy 1.13.0 flying the documented Calisto example's parachutes (docs/user/first_simulation.rst)
  to the ground in the same wind.
"""
import csv
import dataclasses
import json
import math
from pathlib import Path

import numpy as np
import pytest

from apogee_ctl.cli import main
from apogee_ctl.errors import ModelError
from apogee_ctl.model.config import load_rocket, rocket_from_dict
from apogee_ctl.model.descent import descend, fly_descent
from apogee_ctl.model.dynamics import FlightModel
from apogee_ctl.model.landing import edge_distance, landing_dispersion, landing_ellipse
from apogee_ctl.model.recovery import Range
from apogee_ctl.model.simulate import simulate
from apogee_ctl.model.tables import read_toml

MODELS = Path(__file__).resolve().parents[1] / "models"


def _calisto_dict():
    return read_toml(MODELS / "calisto.toml")


def _load(data, tmp_path):
    return rocket_from_dict(data, str(MODELS / "calisto.toml"))


# ------------------------------------------------------------------------------ schema
def test_shipped_rockets_read_their_parachutes():
    """The shipped files' devices (RocketPy's examples, cited in each file): C_D S from cd and the
    diameter, pi/4 d^2 C_D (NDRT's 24 in drogue at C_D 1.5: 0.4378 m^2, exact to 1e-4)."""
    ndrt = load_rocket(MODELS / "ndrt_2020.toml")
    assert [d.name for d in ndrt.recovery] == ["drogue", "main"]
    assert ndrt.recovery[0].cd_area_m2 == pytest.approx(1.5 * math.pi * 0.6096**2 / 4, abs=1e-4)
    assert ndrt.recovery[1].deploy == "altitude" and ndrt.recovery[1].altitude_m == 167.64
    cal = load_rocket(MODELS / "calisto.toml")
    assert [(d.cd_area_m2, d.delay_s) for d in cal.recovery] == [(1.0, 1.5), (10.0, 1.5)]
    assert len(load_rocket(MODELS / "bella_lui.toml").recovery) == 1


@pytest.mark.parametrize("change, key, text", [
    ({"kind": "balloon"}, "recovery[0] (drogue).kind", "expected one of parachute, streamer"),
    ({"cd": 1.5}, "recovery[0] (drogue).cd_area_m2", "give cd_area_m2 alone"),
    ({"colour": "red"}, "recovery[0].colour", "unknown key"),
    ({"cd_area_m2": -1.0}, "recovery[0] (drogue).cd_area_m2", "expected a positive number"),
    ({"deploy": "altitude"}, "recovery[0] (drogue).altitude_m", "required with deploy = \"altitude\""),
    ({"altitude_m": 300.0}, "recovery[0] (drogue).altitude_m", "only with deploy = \"altitude\""),
    ({"delay_s": "soon"}, "recovery[0] (drogue).delay_s", "expected a finite number"),
    ({"name": "main"}, "recovery[1].name", "already the name of recovery[0]"),
])
def test_bad_recovery_device_is_one_line_error(change, key, text, tmp_path):
    """Each bad device key is a one-line ModelError naming the file, the device and the key."""
    data = _calisto_dict()
    data["recovery"][0].update(change)
    with pytest.raises(ModelError) as e:
        _load(data, tmp_path)
    msg = str(e.value)
    assert key in msg and text in msg and "\n" not in msg


def test_sizes_sections_limits_and_range_are_read_strictly(tmp_path):
    """A device with cd and neither size, a section without mass, an unknown limit, a range given
    twice or a polygon without the pad: each a one-line error; a streamer's area_m2 is C_D S / C_D."""
    data = _calisto_dict()
    data["recovery"][0] = {"name": "s", "kind": "streamer", "cd": 0.4, "area_m2": 0.5, "deploy": "apogee"}
    cfg = _load(data, tmp_path)
    assert cfg.recovery[0].cd_area_m2 == pytest.approx(0.2)
    for bad, key in (({"recovery": [{"name": "a", "kind": "parachute", "cd": 1.0, "deploy": "apogee"}]}, "recovery[0] (a)"),
                     ({"section": [{"name": "nose"}]}, "section[0].mass_kg"),
                     ({"recovery_limits": {"drogue_rate_mps": 30.0}}, "recovery_limits.drogue_rate_mps"),
                     ({"site": {**data["site"], "range_radius_m": 500.0, "range_polygon_m": [[0, 1], [1, 0], [0, 0]]}},
                      "site.range_radius_m"),
                     ({"site": {**data["site"], "range_polygon_m": [[10, 10], [20, 10], [20, 20]]}}, "site.range_polygon_m")):
        d2 = {**_calisto_dict(), **bad}
        with pytest.raises(ModelError, match=key.replace("[", r"\[").replace("]", r"\]").replace("(", r"\(").replace(")", r"\)")):
            _load(d2, tmp_path)


def test_error_names_stay_on_one_line(tmp_path):
    """A device named across lines is named on one line in its errors."""
    data = _calisto_dict()
    data["recovery"][0].update({"name": "dro\ngue", "kind": "balloon"})
    with pytest.raises(ModelError) as e:
        _load(data, tmp_path)
    assert "recovery[0] (dro gue).kind" in str(e.value) and "\n" not in str(e.value)


@pytest.mark.slow
def test_gusts_move_the_landing_point():
    """The descent flies the model's Dryden gusts (a truth model built with them): light turbulence
    moves Calisto's landing point by metres to tens of metres (not 0, not kilometres), and the same
    gust seed lands at the same point (to 1e-9 m)."""
    m = FlightModel.from_config(load_rocket(MODELS / "calisto.toml"), gusts=True)
    f = simulate(m)
    calm = fly_descent(f)
    p = m.params(turbulence=1.0, turbulence_seed=3.0)
    s0 = f.x[-1, 0:6]
    a, b = descend(m, p, f.t_apogee_s, s0), descend(m, p, f.t_apogee_s, s0)
    moved = math.hypot(a.landing_east_m - calm.landing_east_m, a.landing_north_m - calm.landing_north_m)
    print(f"gusts move the landing point {moved:.1f} m")
    assert 1.0 < moved < 500.0
    assert a.landing_east_m == pytest.approx(b.landing_east_m, abs=1e-9)


def test_sections_must_weigh_the_rocket():
    """The sections' masses sum to the burnt-out rocket within 5 %, else a one-line error naming both."""
    data = _calisto_dict()
    data["section"] = [{"name": "nose", "mass_kg": 5.0}, {"name": "booster", "mass_kg": 6.0}]
    m = FlightModel.from_config(rocket_from_dict(data, str(MODELS / "calisto.toml")))
    with pytest.raises(ModelError, match=r"sum to 11\.000 kg.*16\.241 kg"):
        fly_descent(simulate(m))


# ------------------------------------------------------------------------------ numerics and physics
@pytest.fixture(scope="module")
def calisto():
    m = FlightModel.from_config(load_rocket(MODELS / "calisto.toml"))
    f = simulate(m)
    return m, f, fly_descent(f)


def test_step_follows_the_drag_time_constant(calisto):
    """The adaptive step (h |lambda| = 2, at most 2 s and 20 m) against a fixed 0.005 s step (56 000
    steps): landing time within 0.05 s, point within 0.5 m (measured 23 ms, 29 cm of a 653 m drift;
    422 steps)."""
    m, f, d = calisto
    ref = fly_descent(f, dt=0.005)
    assert d.t_landing_s == pytest.approx(ref.t_landing_s, abs=0.05)
    assert math.hypot(d.landing_east_m - ref.landing_east_m, d.landing_north_m - ref.landing_north_m) < 0.5
    assert len(d.t) < 2000


def test_terminal_rate_against_the_closed_form(calisto):
    """Under the main near the ground the rate is the terminal one, sqrt(2 m g / (rho C_D S)), with
    C_D S the main's, the drogue's and the body's (ours: C_A A_ref at zero incidence), rho and g at the
    landing site's 1400 m from ``ambiance`` (ICAO standard atmosphere): within 0.5 %."""
    ambiance = pytest.importorskip("ambiance")
    m, f, d = calisto
    atm = ambiance.Atmosphere(1400.0)
    cda = 11.0 + 0.00518
    v_t = math.sqrt(2 * d.mass_kg * float(atm.grav_accel[0]) / (float(atm.density[0]) * cda))
    print(f"landing rate {d.landing_rate_mps:.4f} m/s, closed form {v_t:.4f} m/s")
    assert d.landing_rate_mps == pytest.approx(v_t, rel=0.005)


def test_events_follow_the_file(calisto):
    """The drogue opens 1.5 s after apogee; the main 1.5 s after the fall through 800 m (within the
    crossing finder's 1e-6 s), below 800 m by about 1.5 s of the drogue's rate."""
    m, f, d = calisto
    dro, mai = d.deployments
    assert dro.t_s == pytest.approx(f.t_apogee_s + 1.5, abs=1e-9)
    t800 = float(np.interp(-800.0, -d.s[:, 2], d.t))
    assert mai.t_s == pytest.approx(t800 + 1.5, abs=0.02)
    assert 800 - 1.6 * 19.5 < mai.altitude_m < 800 - 1.4 * 17.0


def test_time_trigger_before_apogee_and_altitude_above_apogee_are_said():
    """A time trigger before apogee and an altitude trigger above it deploy at apogee, with a note."""
    data = _calisto_dict()
    data["recovery"] = [{"name": "a", "kind": "streamer", "cd_area_m2": 0.5, "deploy": "time", "time_s": 5.0},
                        {"name": "b", "kind": "parachute", "cd_area_m2": 4.0, "deploy": "altitude", "altitude_m": 5000.0}]
    m = FlightModel.from_config(rocket_from_dict(data, str(MODELS / "calisto.toml")))
    f = simulate(m)
    d = fly_descent(f)
    assert all(e.t_s == pytest.approx(f.t_apogee_s) for e in d.deployments)
    assert "before apogee" in d.deployments[0].note and "below its 5000 m trigger" in d.deployments[1].note


def test_opening_time_spreads_the_deceleration():
    """A filling time lowers the peak deceleration at the main's opening (a step opening reaches it
    in one step) and leaves the terminal rate unchanged (within 0.1 %)."""
    data = _calisto_dict()
    runs = []
    for opening in (0.0, 3.0):
        data["recovery"][1]["opening_s"] = opening
        m = FlightModel.from_config(rocket_from_dict(data, str(MODELS / "calisto.toml")))
        d = fly_descent(simulate(m))
        acc = np.diff(d.s[:, 5]) / np.diff(d.t)
        runs.append((float(acc.max()), d.landing_rate_mps))
    assert runs[1][0] < 0.6 * runs[0][0]
    assert runs[1][1] == pytest.approx(runs[0][1], rel=1e-3)


# ------------------------------------------------------------------------------ real flights
def _ndrt_log():
    t, z = [], []
    with open(MODELS / "logs" / "ndrt_2020_flight_data.csv") as fh:
        for r in list(csv.reader(fh))[1:]:
            try:
                t.append(float(r[3]))
                z.append(float(r[4]) * 0.3048)
            except (ValueError, IndexError):
                pass
    return np.array(t), np.array(z)


def _bella_log():
    with open(MODELS / "logs" / "bella_lui_flight_data_filtered.csv") as fh:
        d = np.array([[float(c) for c in r[2:4]] for r in list(csv.reader(fh))[1:]])
    return d[:, 0], d[:, 1]


def _down_through(t, z, level):
    i = int(np.argmax(z))
    k = i + int(np.argmax(z[i:] <= level))
    return float(np.interp(level, [z[k], z[k - 1]], [t[k], t[k - 1]]))


def _band_rate(t, z, hi, lo):
    return (hi - lo) / (_down_through(t, z, lo) - _down_through(t, z, hi))


def _descent_time(t, z):
    rest = float(np.median(z[-20:]))   # the altimeter's reading on the ground
    return _down_through(t, z, rest + 1.0) - float(t[int(np.argmax(z))])


@pytest.fixture(scope="module")
def flown():
    out = {}
    for name in ("ndrt_2020", "bella_lui"):
        m = FlightModel.from_config(load_rocket(MODELS / f"{name}.toml"))
        f = simulate(m)
        d = fly_descent(f)
        out[name] = (np.r_[f.t, d.t[1:]], np.r_[f.x[:, 2], d.s[1:, 2]], f, d)
    return out


@pytest.mark.parametrize("name, log, what, band, tol", [
    ("bella_lui", _bella_log, "drogue rate", (400.0, 60.0), 0.10),
    ("bella_lui", _bella_log, "apogee to landing", None, 0.10),
    ("ndrt_2020", _ndrt_log, "main rate", (60.0, 10.0), 0.10),
    ("ndrt_2020", _ndrt_log, "apogee to landing", None, 0.10),
    ("ndrt_2020", _ndrt_log, "drogue rate", (1100.0, 300.0), 0.15),
])
def test_descent_against_the_real_flight(flown, name, log, what, band, tol):
    """The descent flown with the parachutes RocketPy's examples give these rockets, against the
    flight's own altimeter: the mean rate between two heights (the same estimator on both), and
    the time from apogee to the altimeter's ground reading + 1 m. Measured: Bella Lui drogue
    19.60 against 19.99 m/s (-2.0 %), 24.8 against 24.4 s (+1.8 %); NDRT main 4.47 against 4.55 m/s
    (-1.6 %), 74.2 against 69.1 s (+7.4 %). Tolerance 10 %, but NDRT's drogue: 28.2 against 25.3 m/s
    (+11.4 %), 15 %. Its published size (24 in at C_D 1.5, 0.438 m^2) gives that rate by the closed
    form sqrt(2 m g / (rho C_D S)) at the band's density, so the gap is the drogue's data, not the
    descent: the log's rate asks for C_D S of about 0.55 m^2."""
    tm, zm, f, d = flown[name]
    t, z = log()
    if band is None:
        got, ref = d.t_landing_s - f.t_apogee_s, _descent_time(t, z)
    else:
        got, ref = _band_rate(tm, zm, *band), _band_rate(t, z, *band)
    print(f"{name} {what}: ours {got:.3f}, log {ref:.3f} ({100 * (got / ref - 1):+.1f} %)")
    assert got == pytest.approx(ref, rel=tol)


# ------------------------------------------------------------------------------ RocketPy
WIND = (4.0, -3.0)   #: east, north [m/s], uniform with height, on both sides


@pytest.fixture(scope="module")
def rocketpy_calisto_descent():
    pytest.importorskip("rocketpy")
    from rocketpy import Flight

    from apogee_ctl.bench.bench import rocketpy_calisto
    cfg = load_rocket(MODELS / "calisto.toml")
    env, rk = rocketpy_calisto(latitude_deg=cfg.site.latitude_deg, longitude_deg=cfg.site.longitude_deg)
    env.set_atmospheric_model(type="custom_atmosphere", wind_u=WIND[0], wind_v=WIND[1])
    kw = dict(sampling_rate=105, lag=1.5, noise=(0, 0, 0), radius=1.5, height=1.5, porosity=0.0432)
    # RocketPy flies the latest parachute alone; ours keeps the drogue on: its main carries both areas
    rk.add_parachute("main", cd_s=10.0 + 1.0, trigger=800.0, **kw)
    rk.add_parachute("drogue", cd_s=1.0, trigger="apogee", **kw)
    fl = Flight(rocket=rk, environment=env, rail_length=5.2, inclination=85, heading=0, terminate_on_apogee=False)
    cfg = cfg.with_changes(wind=dataclasses.replace(cfg.wind, u_mps=WIND[0], v_mps=WIND[1]))
    m = FlightModel.from_config(cfg)
    return fl, m


def _rp_rate(fl, hi, lo):
    ts = np.linspace(fl.apogee_time, fl.t_final, 20001)
    return _band_rate(ts, np.array([fl.z(t) for t in ts]) - 1400.0, hi, lo)


def test_descent_against_rocketpy_from_its_apogee(rocketpy_calisto_descent):
    """RocketPy's Calisto example with its parachutes (drogue 1 m^2 at apogee + 1.5 s, main 10 m^2
    at 800 m + 1.5 s; pressure noise off) in a 5 m/s wind, to the ground; ours descends from
    RocketPy's apogee state. Landing point within 5 % of RocketPy's drift from apogee (measured
    24 m of 1265 m, 1.9 %: RocketPy's parachutes carry an added mass, ours none), descent time
    (277.1 against 276.7 s) and the rates under drogue and main within 10 % (measured -0.3 %, 0.0 %)."""
    fl, m = rocketpy_calisto_descent
    t_ap = fl.apogee_time
    s0 = [fl.x(t_ap), fl.y(t_ap), fl.z(t_ap) - 1400.0, fl.vx(t_ap), fl.vy(t_ap), fl.vz(t_ap)]
    d = descend(m, m.p_default, t_ap, s0)
    drift = math.hypot(fl.x_impact - s0[0], fl.y_impact - s0[1])
    miss = math.hypot(d.landing_east_m - fl.x_impact, d.landing_north_m - fl.y_impact)
    tm = np.r_[d.t]
    print(f"landing ours ({d.landing_east_m:.1f}, {d.landing_north_m:.1f}) RocketPy ({fl.x_impact:.1f}, "
          f"{fl.y_impact:.1f}): {miss:.1f} m of a {drift:.1f} m drift ({100 * miss / drift:.2f} %); descent "
          f"{d.t_landing_s - t_ap:.2f} s against {fl.t_final - t_ap:.2f} s")
    assert miss < 0.05 * drift
    assert d.t_landing_s - t_ap == pytest.approx(fl.t_final - t_ap, rel=0.10)
    for hi, lo in ((3000.0, 1000.0), (500.0, 50.0)):
        ours, theirs = _band_rate(tm, d.s[:, 2], hi, lo), _rp_rate(fl, hi, lo)
        print(f"rate {hi:.0f}-{lo:.0f} m: ours {ours:.3f}, RocketPy {theirs:.3f} m/s")
        assert ours == pytest.approx(theirs, rel=0.10)


def test_whole_flight_against_rocketpy(rocketpy_calisto_descent):
    """The same flight from the pad: our apogee lies about 110 m from RocketPy's in this wind (the
    ascent's weathercocking: the apogee state, not the descent), so the landing points differ by
    about 20 % of the drift from the pad (measured 143 m of 726 m); within 25 %."""
    fl, m = rocketpy_calisto_descent
    d = fly_descent(simulate(m))
    drift = math.hypot(fl.x_impact, fl.y_impact)
    miss = math.hypot(d.landing_east_m - fl.x_impact, d.landing_north_m - fl.y_impact)
    print(f"whole flight: {miss:.1f} m of {drift:.1f} m ({100 * miss / drift:.1f} %)")
    assert miss < 0.25 * drift


# ------------------------------------------------------------------------------ dispersion
def test_landing_ellipse_holds_its_share():
    """On 20 000 draws of a known bivariate normal (sigmas 300 and 100 m, major axis at 30 deg from
    north) the ellipses' axes are k sigma (k = 1.515, 2.448, 3.441; 2 %) at 30 deg (1 deg) and hold
    68 / 95 / 99.7 % of the points (1 point of percent)."""
    rng = np.random.default_rng(1)
    a = math.radians(30.0)
    major, minor = np.array([math.sin(a), math.cos(a)]), np.array([math.cos(a), -math.sin(a)])
    pts = np.outer(rng.normal(0, 300, 20000), major) + np.outer(rng.normal(0, 100, 20000), minor) + [200.0, -50.0]
    out = landing_dispersion(pts[:, 0], pts[:, 1], Range(radius_m=3000.0))
    for el, k, share in zip(out["ellipses"], (1.5152, 2.4477, 3.4086), (0.68, 0.95, 0.997)):
        assert el["semi_major_m"] == pytest.approx(k * 300, rel=0.02)
        assert el["semi_minor_m"] == pytest.approx(k * 100, rel=0.02)
        assert el["major_azimuth_deg"] == pytest.approx(30.0, abs=1.0)
        assert el["inside_share"] == pytest.approx(share, abs=0.01)
    # the 99.7 % ellipse's farthest point from the pad: its centre's distance and the semi-major along it, at most
    e3 = out["ellipses"][2]
    assert 3000 - math.hypot(200, -50) - e3["semi_major_m"] <= e3["edge_distance_m"] <= 3000 - e3["semi_major_m"] + 1


def test_edge_distance_of_a_polygon():
    """A square range of half-side 1000 m about the pad: a point 300 m east is 700 m inside, one
    1200 m north 200 m outside (exact)."""
    sq = Range(polygon_m=((-1000, -1000), (1000, -1000), (1000, 1000), (-1000, 1000)))
    assert edge_distance([[300.0, 0.0], [0.0, 1200.0]], sq) == pytest.approx([700.0, -200.0])
    assert landing_ellipse([0, 1, 2, 3], [0, 1, 0, 1], 0.95)["semi_major_m"] > 0


# ------------------------------------------------------------------------------ command line
def test_cli_simulate_reports_the_descent(tmp_path, capsys):
    """``apogee-ctl simulate`` of a rocket with parachutes prints each deployment, the rate under each
    device, the landing and the energy, and writes them in the JSON."""
    out = tmp_path / "s.json"
    assert main(["simulate", str(MODELS / "calisto.toml"), "--json", str(out), "--plot", str(tmp_path)]) == 0
    text = capsys.readouterr().out
    for words in ("drogue (parachute, apogee) deployed at", "descent rate under main", "landing at",
                  "kinetic energy at landing"):
        assert words in text
    js = json.loads(out.read_text())["descent"]
    assert js["landing_rate_mps"] == pytest.approx(5.2, abs=0.2) and len(js["deployments"]) == 2
    assert (tmp_path / "descent.png").is_file()


# ------------------------------------------------------------------------------ studies and the report
def _calisto_with(**top):
    data = _calisto_dict()
    data["site"] = {**data["site"], "range_radius_m": 2000.0}
    data["dispersion"] = {"C_A": "1 +- 0.05", "mass": "1 +- 0.01",
                          "wind_speed_mps": {"distribution": "uniform", "low": 0.0, "high": 5.0},
                          "wind_direction_deg": {"distribution": "uniform", "low": 0.0, "high": 360.0}}
    data.update(top)
    return rocket_from_dict(data, str(MODELS / "calisto.toml"))


def test_montecarlo_flies_to_the_ground():
    """Each dispersed flight lands: its landing point is the single descent's (the same parameters
    flown alone, to 1e-9 m), the ellipses and the range's distance are in the summary, and the
    rate under each device is a column; ``descent=False`` keeps the apogee study as it was."""
    from apogee_ctl.studies.montecarlo import OUTPUT_COLUMNS, run_montecarlo
    cfg = _calisto_with()
    mc = run_montecarlo(cfg, runs=6, seed=3, workers=1, progress=False)
    assert mc.landed.all()
    m = FlightModel.from_config(cfg)
    d = fly_descent(simulate(m, mc.P[2]))
    assert mc.column("landing_east_m")[2] == pytest.approx(d.landing_east_m, abs=1e-9)
    assert mc.column("rate_main_mps")[2] == pytest.approx(d.rate_under("main"), abs=1e-9)
    L = mc.summary()["landing"]
    assert [e["probability"] for e in L["ellipses"]] == [0.68, 0.95, 0.997] and "edge_distance_m" in L["ellipses"][0]
    assert L["range"] == {"radius_m": 2000.0}
    plain = run_montecarlo(cfg, runs=2, seed=3, workers=1, progress=False, descent=False)
    assert plain.columns == OUTPUT_COLUMNS and "landing" not in plain.summary()


def test_recovery_section_and_its_checks(tmp_path):
    """The report's recovery section on Calisto (RocketPy's parachutes): its figures are the nominal
    descent's; the checks fire where the figures break the default limits (the main at 773 m, above
    457.2 m = 1500 ft; 220 J above 101.7 J = 75 ft lbf) and not where a rocket file's
    [recovery_limits] allows them."""
    from apogee_ctl.report.recovery import recovery_section
    from apogee_ctl.report.rules import LIMITS, RULES
    cfg = _calisto_with()
    m = FlightModel.from_config(cfg)
    f = simulate(m)
    sec, F = recovery_section(m, f, 5, 0, tmp_path)
    assert sec.available and {p.name for p in sec.plots} == {"descent", "recovery_landing"}
    d = fly_descent(f)
    assert F["rec_main_altitude_m"] == pytest.approx(d.deployments[1].altitude_m)
    G = {**LIMITS, **F}
    fired = {r.code for r in RULES if r.when == "recovery" and r.fires(G)}
    assert {"main_altitude_high", "landing_energy_high"} <= fired and "main_rate_high" not in fired
    assert F["rec_check_main_altitude_high"].startswith("OUTSIDE") and F["rec_check_main_rate_high"] == "inside the limit"
    assert sum(n.startswith("Check:") for n in sec.notes) == sum(r.when == "recovery" for r in RULES)   # each, the range too
    loose = _calisto_with(recovery_limits={"main_altitude_max_m": 900.0, "landing_energy_max_J": 300.0})
    m2 = FlightModel.from_config(loose)
    _, F2 = recovery_section(m2, simulate(m2), 0, 0, tmp_path)
    G2 = {**LIMITS, **F2}
    assert not {r.code for r in RULES if r.when == "recovery" and r.fires(G2)} & {"main_altitude_high",
                                                                                  "landing_energy_high"}


@pytest.mark.slow   # (the open-loop Monte Carlo to the ground: test_montecarlo_flies_to_the_ground)
def test_closed_loop_study_lands_its_flights():
    """The closed-loop study descends each closed-loop flight from its true apogee: every PID flight
    lands (finite time, point and rate) 100-400 s after apogee, and the study's JSON holds its
    landing figures; the unbraked edge, flown without a flight computer, has none."""
    from apogee_ctl.flight.study import StudyOptions, run_study
    data = read_toml(MODELS / "roro1_airbrakes.toml")
    data["recovery"] = [{"name": "drogue", "kind": "parachute", "cd_area_m2": 0.8, "deploy": "apogee"},
                        {"name": "main", "kind": "parachute", "cd_area_m2": 8.0, "deploy": "altitude", "altitude_m": 450.0}]
    cfg = rocket_from_dict(data, str(MODELS / "roro1_airbrakes.toml"))
    st = run_study(cfg, 3, 0, StudyOptions(controllers=("no_brakes", "pid")), workers=1)
    a = st.landing["pid"]
    assert np.isfinite(a).all() and a.shape == (3, 4)
    assert 100 < a[0, 0] - 20 < 400 and st.to_dict()["landing"]["pid"]["landed"] == 3
    assert "no_brakes" not in st.landing


def test_cli_montecarlo_prints_and_writes_the_landing(tmp_path, capsys):
    """``apogee-ctl montecarlo`` of a rocket with parachutes, a range and a dispersion prints the
    landing ellipses with their distance to the range's edge and writes them under ``landing``; the
    CSV has the landing columns and the landing map is drawn."""
    text = (MODELS / "calisto.toml").read_text()
    text = text.replace('"motors/', f'"{MODELS}/motors/').replace('"data/', f'"{MODELS}/data/')
    text = text.replace("heading_deg = 0.0", "heading_deg = 0.0\nrange_radius_m = 2500.0")
    text += ('\n[dispersion]\nC_A = "1 +- 0.05"\nwind_speed_mps = { distribution = "uniform", low = 0, high = 5 }\n'
             'wind_direction_deg = { distribution = "uniform", low = 0, high = 360 }\n')
    rocket = tmp_path / "calisto_range.toml"
    rocket.write_text(text)
    out, table = tmp_path / "mc.json", tmp_path / "mc.csv"
    assert main(["montecarlo", str(rocket), "--runs", "8", "--workers", "1", "--no-progress", "--json", str(out),
                 "--csv", str(table), "--plot", str(tmp_path)]) == 0
    printed = capsys.readouterr().out
    assert "99.7 % ellipse" in printed
    assert "inside the range's edge" in printed or "beyond the range's edge" in printed
    L = json.loads(out.read_text())["landing"]
    assert L["landed"] == 8 and L["range"] == {"radius_m": 2500.0} and len(L["ellipses"]) == 3
    head = table.read_text().splitlines()[0]
    assert "landing_east_m" in head and "rate_drogue_mps" in head
    assert (tmp_path / "montecarlo_landing.png").is_file()


def test_cli_bad_recovery_exits_2(tmp_path, capsys):
    """A rocket file whose main has no trigger height: exit 2, one line naming the file, the device
    and the key, no traceback."""
    text = (MODELS / "calisto.toml").read_text().replace("altitude_m = 800.0\n", "")
    text = text.replace('"motors/', f'"{MODELS}/motors/').replace('"data/', f'"{MODELS}/data/')
    rocket = tmp_path / "bad.toml"
    rocket.write_text(text)
    assert main(["simulate", str(rocket)]) == 2
    err = capsys.readouterr().err.strip()
    assert "bad.toml" in err and "recovery[1] (main).altitude_m" in err and "Traceback" not in err
    assert len(err.splitlines()) == 1
