"""Tests of apogee_ctl.model.dispersion and apogee_ctl.studies.montecarlo.

References: the requested distributions themselves (sample moments of the draws against the
stated mean/sigma or uniform bounds, tolerance 4 standard errors), the serial run (the parallel
and Dask runs must give bit-identical numbers: each flight is deterministic), and the nominal
simulation (zero spreads must reproduce it exactly).
"""
import math
from pathlib import Path

import numpy as np
import pytest

from apogee_ctl import load_rocket
from apogee_ctl.model.dispersion import Dispersion, draw_samples, load_dispersion, parse_dispersion
from apogee_ctl.model.dynamics import FlightModel
from apogee_ctl.errors import ModelError
from apogee_ctl.studies.montecarlo import OUTPUT_COLUMNS, run_montecarlo
from apogee_ctl.model.simulate import BrakeStep, simulate

ROOT = Path(__file__).resolve().parents[1]
RORO1 = ROOT / "models" / "roro1.toml"
RORO1_AB = ROOT / "models" / "roro1_airbrakes.toml"

SPREADS = {
    "C_N": "1 +- 0.05",
    "C_A": {"distribution": "normal", "sigma": 0.05},
    "Xcp": {"distribution": "uniform", "low": 0.98, "high": 1.02},
    "thrust": "1 +- 0.02",
    "mass": "1 +- 0.01",
    "rail_angle_deg": "84 +- 1",
    "wind_speed_mps": {"distribution": "uniform", "low": 0.0, "high": 4.0},
    "wind_direction_deg": {"distribution": "normal", "mean": 90.0, "sigma": 10.0},
}
DISP = parse_dispersion(SPREADS, "<test>")


def _same(a, b):
    np.testing.assert_array_equal(a.out, b.out)
    np.testing.assert_array_equal(a.P, b.P)
    assert a.errors == b.errors


@pytest.fixture(scope="module")
def serial():
    return run_montecarlo(RORO1, DISP, runs=6, seed=11, workers=1, progress=False)


def test_same_seed_same_flights_on_one_and_two_workers(serial):
    """Reference: the serial run; two local processes must give identical numbers (exact)."""
    par = run_montecarlo(RORO1, DISP, runs=6, seed=11, workers=2, progress=False, chunk_size=2)
    _same(serial, par)
    assert serial.ok.all()
    other = run_montecarlo(RORO1, DISP, runs=6, seed=12, workers=1, progress=False)
    assert not np.array_equal(other.out, serial.out)  # the seed matters


def test_dask_local_cluster_gives_the_serial_numbers(serial):
    """Reference: the serial run; a Dask LocalCluster (2 thread workers), reached through a client
    and through its tcp:// address, gives identical numbers."""
    distributed = pytest.importorskip("distributed")
    with distributed.LocalCluster(n_workers=2, threads_per_worker=1, processes=False,
                                  protocol="tcp", dashboard_address=None) as cluster, distributed.Client(cluster) as client:
        res = run_montecarlo(RORO1, DISP, runs=6, seed=11, scheduler=client, progress=False, chunk_size=2)
        by_address = run_montecarlo(RORO1, DISP, runs=6, seed=11, scheduler=cluster.scheduler_address,
                                    progress=False, chunk_size=3)
    _same(serial, res)
    _same(serial, by_address)
    assert res.where.startswith("Dask") and by_address.where.startswith("Dask tcp://")


def test_drawn_samples_match_the_requested_distributions():
    """Reference: the requested distribution; sample mean within 4 standard errors, sample std
    within 4 standard errors (sigma / sqrt(2n)); uniform draws inside their bounds. The
    parameter mapping is checked against the stated formulas (deg -> rad delta, wind from)."""
    cfg = load_rocket(RORO1)
    n = 20000
    vals, P = draw_samples(cfg, DISP, n, seed=5)
    from apogee_ctl.model.dynamics import PARAMS
    col = {s.name: P[:, i] for i, s in enumerate(PARAMS)}
    for name in DISP.names:
        sp = DISP.spread(name)
        nom = 84.0 if name == "rail_angle_deg" else (0.0 if name.startswith("wind_speed") else 1.0)
        mu, sd = sp.mean(nom), sp.std()
        v = vals[name]
        assert abs(v.mean() - mu) < 4 * sd / math.sqrt(n), name
        assert abs(v.std(ddof=1) - sd) < 4 * sd / math.sqrt(2 * n), name
        if sp.distribution == "uniform":
            assert sp.a <= v.min() and v.max() <= sp.b
    np.testing.assert_array_equal(col["cn_scale"], vals["C_N"])
    np.testing.assert_array_equal(col["drag_scale"], vals["C_A"])
    np.testing.assert_array_equal(col["dry_mass_scale"], vals["mass"])
    np.testing.assert_allclose(col["rail_angle_delta"], np.radians(vals["rail_angle_deg"] - 84.0), atol=1e-15)
    d = np.radians(vals["wind_direction_deg"])
    np.testing.assert_allclose(col["wind_u"], -vals["wind_speed_mps"] * np.sin(d), atol=1e-12)
    np.testing.assert_allclose(col["wind_v"], -vals["wind_speed_mps"] * np.cos(d), atol=1e-12)
    assert np.all(col["brake_cd0_scale"] == 1.0)  # not dispersed: nominal
    # adding a quantity leaves the others' draws unchanged
    more = parse_dispersion({**SPREADS, "brake_cd0": "1 +- 0.1"})
    vals2, _ = draw_samples(cfg, more, n, seed=5)
    np.testing.assert_array_equal(vals2["C_N"], vals["C_N"])


def test_zero_spreads_give_the_nominal_flight_with_zero_std(roro1):
    """Reference: the nominal simulation; all sigmas zero -> every flight equals it exactly, std 0
    (tolerance 1e-9 m: the rounding of the mean)."""
    zero = parse_dispersion({"C_N": "1 +- 0", "thrust": {"sigma": 0.0}, "rail_angle_deg": "84 +- 0"})
    res = run_montecarlo(roro1, zero, runs=3, seed=1, workers=1, progress=False)
    nominal = simulate(roro1).apogee_agl_m
    assert res.stats()["apogee_std_m"] < 1e-9  # rounding of the mean only
    np.testing.assert_array_equal(res.column("apogee_agl_m"), nominal)


def test_brake_command_is_applied(roro1_ab):
    """Reference: the single simulation with the same brake step; a braked study flies lower."""
    zero = parse_dispersion({"C_A": "1 +- 0"})
    step = BrakeStep(40.0, 6.0)
    res = run_montecarlo(roro1_ab, zero, runs=2, seed=0, workers=1, progress=False, brake=step)
    assert res.column("apogee_agl_m")[0] == simulate(roro1_ab, brake=step).apogee_agl_m


def _half_open(model, p):
    return lambda t, x: 0.5 * model.brake_angle_max_rad if t > 6.0 else 0.0


def test_controller_factory_runs_on_processes():
    """Reference: the serial run of the same factory (a fresh controller per flight)."""
    d = parse_dispersion({"C_A": "1 +- 0.03"})
    a = run_montecarlo(RORO1_AB, d, runs=4, seed=3, workers=1, progress=False, controller_factory=_half_open)
    b = run_montecarlo(RORO1_AB, d, runs=4, seed=3, workers=2, progress=False, controller_factory=_half_open)
    _same(a, b)
    plain = run_montecarlo(RORO1_AB, d, runs=4, seed=3, workers=1, progress=False)
    assert np.all(a.column("apogee_agl_m") < plain.column("apogee_agl_m") - 50)


def test_rocket_file_dispersion_table_and_outputs(tmp_path):
    """The [dispersion] table of a rocket file is read strictly; CSV and plots are written."""
    text = RORO1.read_text().replace('file = "motors/', f'file = "{ROOT}/models/motors/')
    model = tmp_path / "r.toml"
    model.write_text(text + '\n[dispersion]\nC_A = "1 +- 0.02"\nwind_speed_mps = "2 +- 0.5"\nwind_direction_deg = "270 +- 5"\n')
    cfg = load_rocket(model)
    assert isinstance(cfg.dispersion, Dispersion) and cfg.dispersion.names == ("C_A", "wind_speed_mps", "wind_direction_deg")
    res = run_montecarlo(model, runs=3, seed=0, workers=1, progress=False)
    res.to_csv(tmp_path / "mc.csv")
    rows = (tmp_path / "mc.csv").read_text().splitlines()
    assert rows[0].split(",") == ["run", "C_A", "wind_speed_mps", "wind_direction_deg", *OUTPUT_COLUMNS, "error"]
    assert len(rows) == 4
    assert all(p.is_file() for p in res.plot(tmp_path / "plots"))
    bad = tmp_path / "bad.toml"
    bad.write_text(text + '\n[dispersion]\nC_Q = "1 +- 0.1"\n')
    with pytest.raises(ModelError, match=r"bad.toml: dispersion.C_Q: unknown quantity"):
        load_rocket(bad)


@pytest.mark.parametrize("body, match", [
    ('C_N = "1 +/ 0.05"', r"dispersion.C_N: expected \"MEAN \+- SIGMA\""),
    ('C_N = { distribution = "gauss", sigma = 0.1 }', r"dispersion.C_N.distribution: expected one of normal, uniform"),
    ('C_N = { sigma = -0.1 }', r"dispersion.C_N.sigma: expected sigma >= 0"),
    ('C_N = { distribution = "uniform", low = 1.1, high = 0.9 }', r"dispersion.C_N.high: expected low < high"),
    ('C_N = { distribution = "uniform", low = 0.9 }', r"dispersion.C_N.high: required key missing"),
    ('C_N = { distribution = "uniform", low = 0.9, high = 1.1, sigma = 1 }', r"dispersion.C_N.sigma: unknown key"),
    ('C_N = { mean = "one", sigma = 0.1 }', r"dispersion.C_N.mean: expected a finite number"),
    ('C_N = 1.0', r"dispersion.C_N: expected \"MEAN \+- SIGMA\" or a table"),
    ('C_N = "1 +- 0.1"\ncn_scale = "1 +- 0.1"', r"dispersion.cn_scale: sets model parameter cn_scale already set by C_N"),
    ('wind_speed_mps = "3 +- 1"', r"dispersion.wind_direction_deg: required with the other wind key"),
    ('rail_elevation = "84 +- 1"', r"dispersion.rail_elevation: unknown quantity"),
    ('', r"dispersion: no dispersed quantities"),
])
def test_dispersion_file_errors_are_one_line(tmp_path, body, match):
    """Every malformed dispersion gives a one-line ModelError naming the file and the key."""
    f = tmp_path / "disp.toml"
    f.write_text("[dispersion]\n" + body + "\n")
    with pytest.raises(ModelError, match=match) as e:
        load_dispersion(f)
    assert "\n" not in str(e.value) and str(e.value).startswith(str(f))


def test_dispersion_file_structure_errors(tmp_path):
    """Missing file, bad TOML, a stray table, and spreads too wide for the quantity."""
    with pytest.raises(ModelError, match="not found"):
        load_dispersion(tmp_path / "nope.toml")
    f = tmp_path / "d.toml"
    f.write_text("[dispersion\n")
    with pytest.raises(ModelError, match="TOML"):
        load_dispersion(f)
    f.write_text('[dispersion]\nC_N = "1 +- 0.1"\n[extra]\na = 1\n')
    with pytest.raises(ModelError, match="extra: unknown key"):
        load_dispersion(f)
    cfg = load_rocket(RORO1)
    with pytest.raises(ModelError, match="dispersion.C_A: draws a non-positive multiplier"):
        draw_samples(cfg, parse_dispersion({"C_A": "1 +- 2"}), 200, 0)
    with pytest.raises(ModelError, match="dispersion.rail_angle_deg: draws a rail elevation outside"):
        draw_samples(cfg, parse_dispersion({"rail_angle_deg": "89 +- 2"}), 200, 0)
    with pytest.raises(ModelError, match="runs: expected a positive integer"):
        run_montecarlo(RORO1, DISP, runs=0)
    with pytest.raises(ModelError, match="scheduler: expected an address"):
        run_montecarlo(RORO1, DISP, runs=1, scheduler=42, progress=False)


def test_cli_montecarlo(tmp_path, capsys):
    """The CLI writes JSON statistics and exits 2 with one line on a bad dispersion file."""
    import json
    from apogee_ctl.cli import main
    disp = tmp_path / "d.toml"
    disp.write_text('[dispersion]\nC_A = "1 +- 0.02"\n')
    out = tmp_path / "mc.json"
    argv = ["montecarlo", str(RORO1), "--dispersion", str(disp), "--runs", "3", "--seed", "4",
            "--workers", "1", "--json", str(out), "--no-progress"]
    assert main(argv) == 0
    s = json.loads(out.read_text())
    assert s["runs"] == 3 and s["failed"] == 0 and s["apogee_std_m"] > 0
    capsys.readouterr()
    disp.write_text('[dispersion]\nC_A = "1 +- -0.02"\n')
    assert main(argv) == 2
    err = capsys.readouterr().err
    assert len(err.strip().splitlines()) == 1 and "dispersion.C_A" in err


def test_plain_callable_brake_is_refused():
    """A controller must come as a factory (fresh per flight), not as a shared callable."""
    with pytest.raises(ModelError, match="controller_factory"):
        run_montecarlo(RORO1_AB, parse_dispersion({"C_A": "1 +- 0.01"}), runs=1, workers=1,
                       progress=False, brake=lambda t, x: 0.0)


def test_parquet_output_or_a_clear_error(serial, tmp_path):
    """Parquet is written when pyarrow is installed, else a one-line ModelError says what is missing."""
    import importlib.util
    path = tmp_path / "mc.parquet"
    if importlib.util.find_spec("pyarrow") is None:
        with pytest.raises(ModelError, match="needs pyarrow"):
            serial.to_parquet(path)
    else:
        import pyarrow.parquet as pq
        serial.to_parquet(path)
        t = pq.read_table(path)
        np.testing.assert_array_equal(t.column("apogee_agl_m").to_numpy(), serial.column("apogee_agl_m"))


def test_packaged_default_dispersion_is_the_typical_file():
    """A rocket file without [dispersion] flies models/dispersion_typical.toml (the packaged
    default); one with its own table flies that table."""
    from apogee_ctl.model.dispersion import default_dispersion_file, study_dispersion
    DEFAULT_DISPERSION_FILE = default_dispersion_file()
    assert DEFAULT_DISPERSION_FILE == ROOT / "models" / "dispersion_typical.toml"
    cfg = load_rocket(ROOT / "models" / "roro1.toml")
    assert cfg.dispersion is None
    assert study_dispersion(cfg).spreads == load_dispersion(DEFAULT_DISPERSION_FILE).spreads
    ab = load_rocket(ROOT / "models" / "roro1_airbrakes.toml")
    assert study_dispersion(ab) is ab.dispersion and "brake_cd0" in ab.dispersion.names


def test_dispersion_composes_with_the_files_effects(tmp_path):
    """Reference: ``simulate`` on the same file. A model with ``[effects] drag_scale = 0.58``
    (what ``identify --write-model`` writes) and zero spreads flies the Monte Carlo at drag 0.58,
    to the simulator's apogee (1e-6 m, the same compiled RK4); a 2 % C_A spread is a multiplier
    on 0.58 and the rail angle's spread is added to the site's."""
    src = RORO1.read_text().replace('"motors/', f'"{ROOT / "models" / "motors"}/')
    path = tmp_path / "identified.toml"
    path.write_text(src + "\n[effects]\ndrag_scale = 0.58\nthrust_misalign_deg = 0.1\n")
    model = FlightModel.from_config(load_rocket(path))
    zero = parse_dispersion({"C_A": "1 +- 0", "thrust": "1 +- 0", "fin_cant": "0 +- 0",
                             "rail_angle_deg": {"distribution": "normal", "sigma": 0.0}})
    mc = run_montecarlo(model, zero, runs=2, seed=1, workers=1, progress=False)
    ref = simulate(model).apogee_agl_m
    np.testing.assert_allclose(mc.column("apogee_agl_m"), ref, atol=1e-6)
    assert simulate(FlightModel.from_config(load_rocket(RORO1))).apogee_agl_m < ref - 100   # drag 1.0 flies lower
    _, P = draw_samples(model.cfg, parse_dispersion({"C_A": "1 +- 0.02", "thrust_misalign": "0 +- 0.001",
                                                     "rail_angle_deg": "80 +- 0"}), 4000, seed=2)
    i = model.param_names.index
    assert abs(P[:, i("drag_scale")].mean() / 0.58 - 1) < 2e-3 and abs(P[:, i("drag_scale")].std() / 0.58 - 0.02) < 2e-3
    assert abs(P[:, i("thrust_misalign")].mean() - math.radians(0.1)) < 1e-4
    rail = math.radians(80 - model.cfg.site.rail_angle_deg)
    np.testing.assert_allclose(P[:, i("rail_angle_delta")], rail)


def test_shipped_dispersion_file_is_the_bench_dispersion():
    """models/dispersion_typical.toml parses and holds the spreads the benchmark uses."""
    from apogee_ctl.model.dispersion import TYPICAL_DISPERSION
    assert load_dispersion(ROOT / "models" / "dispersion_typical.toml").spreads == parse_dispersion(TYPICAL_DISPERSION).spreads
