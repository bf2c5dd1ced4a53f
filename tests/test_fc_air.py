"""The flight computer's barometer as static pressure, its estimate of the day's air, and the
target's scale.

References, each independent of apogee_ctl's own atmosphere where the test meets the world:

- the 1976 standard atmosphere as ``ambiance`` tabulates it (what a standard altimeter reads);
- the independent simulator's troposphere (tests/independent_sim.py: its own hydrostatic law from
  the pad's temperature and pressure, geometric heights, constant gravity) on a day 10 K warmer
  or colder than the rocket file;
- the independent simulator's flight (its own 3-DoF equations, drag spline, motor reading,
  DOP853) as the truth the flight computer is flown in, fed its pressure.

Python and C: the exported library, fed the same samples, commands the same angles (to 1e-5 rad)
and holds the same air estimate (to 1e-6 K): consistency by construction (one definition of the
air filter, generated as C), not a truth.
"""
from __future__ import annotations

import math
import shutil
import sys
from pathlib import Path
from types import SimpleNamespace

import numpy as np
import pytest

HERE = Path(__file__).resolve().parent
sys.path.insert(0, str(HERE))

import independent_sim as isim  # noqa: E402

from apogee_ctl.control.air import altimeter_reading, altimeter_target_ratio  # noqa: E402
from apogee_ctl.errors import ModelError  # noqa: E402
from apogee_ctl.model.atmosphere import site_air  # noqa: E402
from apogee_ctl.model.config import rocket_from_dict  # noqa: E402
from apogee_ctl.model.tables import read_toml  # noqa: E402

ROCKET = HERE.parent / "models" / "roro1_airbrakes.toml"
needs_cc = pytest.mark.skipif(shutil.which("make") is None or shutil.which("cc") is None, reason="needs make and cc")


@pytest.fixture(scope="module")
def site(roro1_ab):
    return site_air(roro1_ab.atmosphere)


def test_pressure_ratio_is_the_atmosphere_and_its_exact_inverse(site):
    """Reference: the model's own layered atmosphere (``pressure``, ``height_from_pressure``):
    the site-layer law used symbolically is the same law, to 1e-9 relative, and inverts it to 1e-6 m."""
    h = np.array([0.0, 250.0, 1000.0, 3048.0, 6000.0])
    ratio = site.pressure_ratio(h)
    assert np.allclose(ratio * float(site.pressure(0.0)), [float(site.pressure(x)) for x in h], rtol=1e-9)
    assert np.allclose(site.height_of_pressure_ratio(ratio), h, atol=1e-6)
    assert np.allclose(site.height_from_pressure(ratio * float(site.pressure(0.0))), h, atol=1e-6)


def test_standard_altimeter_reading_against_ambiance(roro1_ab, site):
    """Reference: ``ambiance`` (ICAO/1976 standard). A standard altimeter zeroed on the pad reads
    the standard height of the pressure less the standard height of the pad's pressure; at the
    pressure of 3048 m in the file's air (35 C, 1400 m) it reads 2762 m, to 0.1 m of ambiance's."""
    from ambiance import Atmosphere as Ambiance
    p_pad = float(site.pressure(0.0))
    for h in (500.0, 1500.0, 3048.0):
        p = float(site.pressure(h))
        want = float(Ambiance.from_pressure(p).h[0] - Ambiance.from_pressure(p_pad).h[0])
        assert abs(altimeter_reading(roro1_ab.atmosphere, h) - want) < 0.1
        ratio = altimeter_target_ratio(p_pad, want)
        assert abs(ratio - p / p_pad) < 1e-6
    assert abs(altimeter_reading(roro1_ab.atmosphere, 3048.0) - 2762.5) < 0.5


@pytest.mark.parametrize("dT", [-10.0, 10.0])
def test_the_day_scale_against_the_independent_troposphere(roro1_ab, site, dT):
    """Reference: the independent simulator's troposphere of a day ``dT`` warmer (its own law, in
    geometric height). The flight computer's conversion of a pressure ratio on a day ``dT``
    warmer (:func:`~apogee_ctl.model.dynamics.day_scale`) gives the height to 0.06 % (1.8 m at
    3 km: the geopotential of the model against the other's constant gravity); the file's air
    alone (dT = 0) is 3.2 % off."""
    from apogee_ctl.control.air import air_function_set, AirSettings
    height = air_function_set(roro1_ab, AirSettings(), 1.0, 0.05)["height"]
    atm = isim.Atmosphere(isim.Rocket(), dT)
    for h in (500.0, 1500.0, 3000.0):
        ratio = atm.state(h)[2] / atm.state(0.0)[2]
        assert abs(float(height(ratio, dT)) - h) < 6e-4 * h
        assert abs(float(height(ratio, 0.0)) - h) > 0.025 * h


def test_target_scale_in_the_rocket_file(tmp_path, capsys):
    """The rocket file's ``[control] target_scale``: geometric by default, standard_altimeter
    accepted, anything else one line naming the file and the field; the CLI exits 2."""
    data = read_toml(ROCKET)
    assert rocket_from_dict(dict(data), str(ROCKET)).control.target_scale == "geometric"
    data["control"] = {"target_scale": "standard_altimeter"}
    assert rocket_from_dict(dict(data), str(ROCKET)).control.target_scale == "standard_altimeter"
    data["control"] = {"target_scale": "baro"}
    with pytest.raises(ModelError, match=r"control\.target_scale: expected one of geometric, standard_altimeter"):
        rocket_from_dict(dict(data), str(ROCKET))
    bad = tmp_path / "bad.toml"
    bad.write_text(ROCKET.read_text().replace("[site]", '[control]\ntarget_scale = "baro"\n\n[site]')
                   .replace('"motors/', f'"{ROCKET.parent}/motors/'))
    from apogee_ctl.cli import main
    assert main(["export-fc", str(bad), "--out", str(tmp_path / "fc"), "--no-build"]) == 2
    err = capsys.readouterr().err.strip().splitlines()
    assert len(err) == 1 and "control.target_scale" in err[0]
    assert main(["export-fc", str(ROCKET), "--out", str(tmp_path / "fc2"), "--no-build", "--target-scale", "alt"]) == 2
    assert "--target-scale" in capsys.readouterr().err


def test_study_reports_the_apogee_on_both_scales(roro1_ab):
    """The closed-loop study's JSON holds every controller's apogees geometric and as a standard
    altimeter zeroed on the pad reads them in each run's air (reference: the altimeter reading
    checked against ambiance above); a run 10 K warmer reads lower than one 10 K colder."""
    from apogee_ctl.flight.results import study_from_rows
    i = roro1_ab.param_names.index("air_temp_delta")
    P = np.tile(roro1_ab.p_default, (2, 1))
    P[0, i], P[1, i] = 10.0, -10.0
    rec = {"step_ms": [], "seed_ms": [], "fallbacks": 0, "wall_s": 0.0, "error": "", "account": None}
    rows = [{"run": k, "mpc": {**rec, "apogee_m": 3048.0}, "full_brakes": {**rec, "apogee_m": 2500.0},
             "unbraked_m": 3300.0} for k in range(2)]
    opts = SimpleNamespace(controllers=("mpc",), target=3048.0, rate_hz=20.0, keep_logs=False)
    d = study_from_rows(rows, P, opts, 0, 0.0, model=roro1_ab).to_dict()
    scales = d["apogee_by_scale"]["mpc"]
    assert d["target_scale"] == "geometric" and scales["geometric_m"] == [3048.0, 3048.0]
    warm, cold = scales["standard_altimeter_m"]
    assert warm < altimeter_reading(roro1_ab.atmosphere, 3048.0) < cold
    assert abs(warm - altimeter_reading(roro1_ab.atmosphere, 3048.0, 10.0)) < 1e-9


def _bench():
    import bench_fc_air as b
    return b


@pytest.mark.parametrize("dT", [10.0, -10.0])
def test_the_air_is_learnt_in_the_independent_loop(dT):
    """Reference: the independent simulator's flight on a day ``dT`` warmer than the rocket file,
    the flight computer fed its pressure (10 Pa noise) and specific force (0.3 m/s^2). Read with
    the file's air the barometer is 3.2 % off (about 100 m at the target); the air filter learns
    the offset to 1.5 K (measured: 8.3-9.8 K for +10 K, seeds 0-1) and the flight ends within
    12 m of the target (one seed; the 20-seed p95 is the slow test below)."""
    from apogee_ctl.flight.computer import FlightComputer
    b = _bench()
    fc = FlightComputer(b.MODEL)
    miss = b.one(b.Hidden(air_temp_delta_K=dT), 1, fc=fc)[0]
    assert abs(fc.air.dT_K - dT) < 1.5
    assert abs(miss) < 12.0


@pytest.mark.slow
@pytest.mark.parametrize("case, p95_max", [("air +10 K", 21.0), ("air -10 K", 21.0), ("standard-atmosphere altimeter", 16.0),
                                           ("  the same, air +10 K", 6.0)])
def test_p95_miss_in_the_independent_loop(case, p95_max):
    """Reference: the independent simulator's flight (20 noise seeds), the flight computer fed
    pressure (or a standard altimeter's reading of it), the target geometric (the last: 2762 m on
    the altimeter's scale, scored on it). Tolerance: the p95 |miss| measured over these 20 seeds with
    about 3 m of margin (air +-10 K: 17.7 and 18.3 m, the held air estimate's scatter: the ignition
    dated to its sample gap, README; first set on 4 seeds to 16 m, which the 20 seeds exceeded
    before the air filter's fixes too, 18.5 and 20.0 m), the altimeter cases as first measured
    (13.2 m and 4.2 m on 4 seeds, with 3 m and 1.8 m of margin); before the air was estimated the first three
    missed by 103-268 m. A regression guard: the goal (5 m) is not met."""
    b = _bench()
    hidden, kw = b.CASES[case]
    e = np.abs([b.one(hidden, k, **kw)[0] for k in range(20)])
    assert np.percentile(e, 95) <= p95_max


@needs_cc
@pytest.mark.parametrize("baro, scale, target", [("pressure", "geometric", 3048.0),
                                                 ("standard", "standard_altimeter", 2762.0)])
@pytest.mark.slow
def test_c_flight_computer_with_pressure_equals_python(tmp_path, baro, scale, target):
    """The exported C flight computer fed the samples the Python one flew on (independent loop,
    a day 10 K warmer; pressure, or a standard altimeter's height with the target on its scale)
    commands the same angles to 1e-5 rad (measured 1.4e-6 rad: the compiled Python functions and
    the generated C round differently in the last bits, and one real-time iteration a step carries
    that on) and ends with the same air estimate to 1e-6 K and the same geometric target to 1e-6
    m. Consistency with our own Python flight computer."""
    from apogee_ctl.control.mpc import MpcSettings
    from apogee_ctl.fc_export.export import build, export_flight_computer
    from apogee_ctl.fc_export.sil import FlightComputerLibrary
    from apogee_ctl.flight.computer import FlightComputer
    b = _bench()
    S = MpcSettings(time_budget_s=10.0)
    bh = "standard_altimeter" if baro == "standard" else "geometric"
    export_flight_computer(b.MODEL, tmp_path, target, mpc_settings=S, target_scale=scale, baro_height=bh)
    lib = FlightComputerLibrary(build(tmp_path))
    fc = FlightComputer(b.MODEL, baro_height=bh, target_scale=scale, target_m=target)
    rec = []
    b.one(b.Hidden(air_temp_delta_K=10.0), 1, baro=baro, target=target, scale=scale, fc=fc, mpc_settings=S, record=rec)
    lib.init()
    cmd = [lib.step(s.t_s, s.baro_m, s.accel_mps2, s.elevation_rad, s.dt_s, math.nan, s.pressure_pa) for s, _ in rec]
    assert np.max(np.abs(np.array(cmd) - [c for _, c in rec])) < 1e-5
    assert max(cmd) > 0.1                                  # the brakes did move
    assert abs(lib.status.air_x[2] - fc.air.dT_K) < 1e-6
    if scale == "standard_altimeter":
        assert abs(lib.status.target_agl_m - fc.target_agl_m()) < 1e-6
        assert lib.status.target_agl_m > target * 1.05     # the altimeter reads low on a warm high site


def test_our_own_loop_on_a_pressure_barometer(roro1_ab):
    """Consistency in our own loop (the truth is our model, ``air_temp_delta`` 10 K): the sensors
    give the static pressure of the flight's own air (:func:`~apogee_ctl.model.dynamics.day_air`),
    and the flight computer reading it ends within 10 m of the target, where reading it in the
    file's air would put it about 100 m high (the 3.2 % scale of the air filter's docstring)."""
    from apogee_ctl.flight import SensorOptions, fly, make_controller
    from apogee_ctl.flight.sensors import Sensors
    p = np.array(roro1_ab.p_default, float)
    p[roro1_ab.param_names.index("air_temp_delta")] = 10.0
    so = SensorOptions(barometer="pressure")
    s = Sensors(roro1_ab, p, 20.0, so).make_step(0.0, roro1_ab.x0(p), 0.0)
    assert math.isnan(s.baro_m) and abs(s.pressure_pa - float(roro1_ab.atmosphere.pressure(0.0))) < 50.0
    fl = fly(roro1_ab, p, make_controller("mpc", roro1_ab, 3048.0), 3048.0, 20.0, sensors=so, seed=1)
    assert abs(fl.error_m) < 10.0
    with pytest.raises(ValueError, match="barometer"):
        Sensors(roro1_ab, p, 20.0, SensorOptions(barometer="pascal"))


def _unlock_air(seed: int):
    """The Python flight computer in the independent simulator's flight (2 s at rest on the rail,
    then lift-off; pressure with 10 Pa of noise, specific force with 0.3 m/s^2; the brakes kept
    shut, which changes nothing before the unlock): its air estimate at the unlock (dT [K], its
    sigma [K], the bias prior's sigma at launch [m/s^2])."""
    from apogee_ctl.flight.computer import FlightComputer
    from apogee_ctl.flight.sensors import Sample
    b = _bench()
    fc = FlightComputer(b.MODEL)
    rng = np.random.default_rng(seed)
    atm = isim.Atmosphere(isim.Rocket(), 0.0)
    out, truth = {}, []

    def computer(t, z, path, accel):
        s = Sample(t, 0.05, math.nan, accel + rng.normal(0.0, 0.3), path, np.zeros(3), atm.state(z)[2] + rng.normal(0.0, 10.0))
        phase = fc.phase
        fc.make_step(s)
        truth.append(z)
        if phase == "pad" and fc.phase == "boost":
            out["bias_sigma"] = math.sqrt(fc.air.P[3, 3])
        if "dT" not in out and fc.phase == "coast" and not fc.locked:
            out["dT"], out["sigma"] = fc.air.dT_K, fc.air.dT_sigma_K
            out["k"], out["ekf"] = len(truth) - 1, (float(fc.ekf.x[0]), float(fc.ekf.x[2]))
        return fc.send(t, 0.0, s.dt_s)

    isim.fly(controller=computer, rate_hz=20.0, pad_s=2.0)
    k = out["k"]
    out["ekf_dz"] = out["ekf"][0] - truth[k]
    out["ekf_dv"] = out["ekf"][1] - (truth[k + 1] - truth[k - 1]) / 0.1
    return out


def test_the_pad_calibration_tightens_the_air_filter():
    """Reference: the independent simulator's flight on the rocket file's day (dT = 0), 2 s at
    rest on the rail first. The pad's 40 rest samples (0.3 m/s^2 noise) measure the
    accelerometer's bias to 0.3 / sqrt(40) = 0.047 m/s^2: the air filter starts the boost with
    that spread and the drift's (0.02 m/s^2), sqrt(0.047^2 + 0.02^2) = 0.052 to 15 % (the pad's
    measured variance of 40 samples spreads by 22 %; measured 0.050, 0.045), not the
    uncalibrated 0.3 m/s^2 (which left dT uncertain by 1.24-1.27 K at the unlock, the launch's
    climb rate, dated within a 50 ms sample gap, the rest). Tolerance: the stated sigma at the
    unlock below 1.1 K (measured 1.00 K) and the truth's dT (0) within 3 sigma of the estimate."""
    for seed in (0, 1):
        a = _unlock_air(seed)
        assert abs(a["bias_sigma"] - 0.052) < 0.15 * 0.052
        assert a["sigma"] < 1.1
        assert abs(a["dT"]) < 3.0 * a["sigma"]


def test_the_coast_filter_starts_from_the_air_filter():
    """Reference: the independent simulator's flight (as above; its barometer has no lag, the
    rocket file's data sheet says 0.05 s). At the unlock the coast EKF's height and climb rate
    are within 5 m and 1.2 m/s of the truth's (measured, seeds 0-1: -2.0 / +1.5 m, -0.3 / +0.5
    m/s; the climb rate a central difference of the truth's heights). Started from the boost
    filter, which assumes the data sheet's lag (0.05 s at 250 m/s reads 12 m), they were +9.8 /
    +8.6 m and +2.0 / +1.8 m/s high."""
    for seed in (0, 1):
        a = _unlock_air(seed)
        assert abs(a["ekf_dz"]) < 5.0
        assert abs(a["ekf_dv"]) < 1.2


class _PythonBoard:
    """The Python flight computer behind the exported library's interface (init, step, status),
    the brakes kept shut: what tests/rocketpy_fc_loop.py's loops fly, for the air estimate alone."""

    def __init__(self):
        from apogee_ctl.flight.computer import FlightComputer
        self.make = lambda: FlightComputer(_bench().MODEL)
        self.fc, self.at_unlock = None, None

    def init(self):
        self.fc, self.at_unlock = self.make(), None

    def step(self, v, dt):
        from apogee_ctl.flight.sensors import Sample
        fc = self.fc
        fc.make_step(Sample(v["t_s"], dt, math.nan, v["accel_mps2"], v["elev_rad"], np.zeros(3), v["pressure_pa"]))
        if self.at_unlock is None and fc.phase == "coast" and not fc.locked:
            self.at_unlock = (fc.air.dT_K, fc.air.dT_sigma_K, float(fc.air.x[4]))
        return fc.send(v["t_s"], 0.0, dt), 0.0

    def status(self):
        return {}


@pytest.mark.parametrize("seed", [10])
def test_the_barometer_lag_does_not_run_away_early_in_the_boost(seed):
    """Reference: the independent simulator's flight with tests/rocketpy_fc_loop.py's instruments
    (2 s on the pad; 10 Pa, 0.3 m/s^2; no lag: the data sheet's 0.05 s is the prior) on its
    noise seed 10, the one of twenty where the air filter's lag ran to 0.48 s and the day's air
    to -68 K before the unlock (the lag's tau^2 a_z term applied from the first samples, where
    the climb is slow and the acceleration 100 m/s^2; the flight missed by 185-260 m in both
    loops; the Python flight computer the same: -68.2 K, 0.477 s). Tolerance: at the unlock dT
    within 3 sigma of the truth's 0 (measured +0.09 K, sigma 0.99 K) and the lag within 0.05 s of
    the truth's 0 (measured 0.004 s)."""
    import rocketpy_fc_loop as L
    board = _PythonBoard()
    L.fly_independent_fc(board, seed=seed)
    dT, sigma, tau = board.at_unlock
    assert abs(dT) < 3.0 * sigma
    assert abs(tau) < 0.05
