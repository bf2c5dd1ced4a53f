"""Validation: RocketPy's Calisto on the same inputs, and two real flights with their ERA5 weather.

Independent references (not produced by this code):
- Calisto: RocketPy 1.13.0's own results (peers/rocketpy-calisto/README.md): apogee 3305.65 m
  AGL, max speed 285.95 m/s, rail exit 25.80 m/s, static margin 2.05 cal at lift-off.
  Tolerances: 2 %, 2 %, 3 %, 0.3 cal (the peer's published figures' precision and the model's stated accuracy).
- NDRT 2020: measured apogee 1316.7 m (flight card; RocketPy 1.13.0: 1293 m, -1.8 %).
- Bella Lui: measured apogee 458.97 m (RocketPy 1.13.0: 460.5 m, +0.34 %).
  Tolerance 3 % of the measured apogee.
"""
import json
from pathlib import Path

import pytest

from apogee_ctl.cli import main
from apogee_ctl.logs.compare import compare
from apogee_ctl.model.config import load_rocket
from apogee_ctl.model.dynamics import FlightModel
from apogee_ctl.logs.flightlog import read_log
from apogee_ctl.model.simulate import simulate

MODELS = Path(__file__).resolve().parents[1] / "models"


@pytest.fixture(scope="module")
def calisto_summary():
    return simulate(FlightModel.from_config(load_rocket(MODELS / "calisto.toml"))).summary()


@pytest.mark.parametrize("key, ref, tol", [
    ("apogee_agl_m", 3305.65, 0.02),
    ("v_max_mps", 285.95, 0.02),
    ("v_rail_exit_mps", 25.80, 0.03),
])
def test_calisto_against_rocketpy(calisto_summary, key, ref, tol):
    """Calisto, same inputs as RocketPy 1.13.0 (see models/calisto.toml for the conversions)."""
    got = calisto_summary[key]
    print(f"Calisto {key}: ours {got:.2f}, RocketPy {ref} ({100 * (got / ref - 1):+.2f} %)")
    assert got == pytest.approx(ref, rel=tol)


def test_calisto_static_margin(calisto_summary):
    """Static margin at lift-off within 0.3 cal of RocketPy's 2.05."""
    got = calisto_summary["static_margin_cal_liftoff"]
    print(f"Calisto static margin at lift-off: ours {got:.3f} cal, RocketPy 2.05")
    assert got == pytest.approx(2.05, abs=0.3)


def test_calisto_static_margin_mach0_liftoff_and_burnout():
    """RocketPy quotes its static margins at Mach 0: 2.05 cal at lift-off, 3.09 at burn-out.
    Our stability function at Mach 0 (small angle) agrees within 0.05 cal (the quoted rounding
    plus the different fin-body interference details)."""
    model = FlightModel.from_config(load_rocket(MODELS / "calisto.toml"))
    p = model.p_default
    lo = float(model.stability(0.0, 1e-4, 0.0, p)[0])
    bo = float(model.stability(model.motor.burn_time_s, 1e-4, 0.0, p)[0])
    print(f"Calisto static margin at Mach 0: lift-off {lo:.3f} cal (RocketPy 2.05), burn-out {bo:.3f} (3.09)")
    assert lo == pytest.approx(2.05, abs=0.05)
    assert bo == pytest.approx(3.09, abs=0.05)


FLIGHTS = [
    ("ndrt_2020.toml", "ndrt_2020_flight_data.csv", 1316.7, 1293.0),
    ("bella_lui.toml", "bella_lui_flight_data_filtered.csv", 458.97, 460.5),
]


@pytest.mark.parametrize("model_file, log_file, measured, rocketpy", FLIGHTS)
def test_real_flight_apogee(model_file, log_file, measured, rocketpy):
    """Real flight with its ERA5 profile: simulated apogee within 3 % of the measured one."""
    pytest.importorskip("xarray")
    model = FlightModel.from_config(load_rocket(MODELS / model_file))
    log = read_log(MODELS / "logs" / log_file, atmosphere=model.atmosphere)
    comp = compare(model, log)
    err = 100 * (comp.apogee_sim_m / measured - 1)
    print(f"{model.cfg.name}: ours {comp.apogee_sim_m:.1f} m ({err:+.2f} %), RocketPy {rocketpy} m "
          f"({100 * (rocketpy / measured - 1):+.2f} %), measured {measured} m; "
          f"t_apogee error {comp.t_apogee_error_s:+.2f} s; RMS {comp.to_dict()['rms_residual']}")
    assert comp.apogee_sim_m == pytest.approx(measured, rel=0.03)
    assert abs(comp.t_apogee_error_s) < 1.0     # time to apogee within 1 s (10 % of a 10 s climb)
    assert comp.residuals["altitude_agl"].rms < 0.03 * measured


def test_cli_compare_json_and_plot(tmp_path):
    """apogee-ctl compare writes its documented JSON keys and the overlay plot."""
    pytest.importorskip("xarray")
    out, plots = tmp_path / "c.json", tmp_path / "plots"
    rc = main(["compare", str(MODELS / "bella_lui.toml"),
               str(MODELS / "logs" / "bella_lui_flight_data_filtered.csv"),
               "--json", str(out), "--plot", str(plots)])
    assert rc == 0
    d = json.loads(out.read_text())
    for k in ("apogee_measured_m", "apogee_sim_m", "apogee_error_m", "apogee_error_pct",
              "t_apogee_error_s", "rms_residual"):
        assert k in d
    assert set(d["rms_residual"]) == {"altitude_agl", "vz"}
    assert d["apogee_error_m"] == pytest.approx(d["apogee_sim_m"] - d["apogee_measured_m"])
    assert (plots / "compare.png").stat().st_size > 10_000


def test_cli_compare_bad_log_exits_2(tmp_path, capsys):
    """A malformed log is one error line and exit code 2 (a repeated stamp under --duplicates error)."""
    bad = tmp_path / "bad.csv"
    bad.write_text("time [s],altitude_agl [m]\n0,0\n0,1\n")
    rc = main(["compare", str(MODELS / "calisto.toml"), str(bad), "--duplicates", "error"])
    assert rc == 2
    err = capsys.readouterr().err
    assert "bad.csv" in err and "repeated" in err and len(err.strip().splitlines()) == 1
    rc = main(["compare", str(MODELS / "calisto.toml"), str(bad)])   # the first kept: one stamp left
    assert rc == 2
    err = capsys.readouterr().err
    assert "bad.csv" in err and "fewer than two distinct time stamps" in err and len(err.strip().splitlines()) == 1
    rc = main(["compare", str(MODELS / "calisto.toml"), str(bad), "--columns", "time=t:s"])
    assert rc == 2
