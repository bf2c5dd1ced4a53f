"""Flight-log reader: the two shipped logs, column SPECs, units, liftoff, malformed files.

References: the logs' READMEs (NDRT: max of the altitude column 1320.4 m; Bella Lui: apogee
458.97 m at 10.53 s in the file's time), unit definitions (1 ft = 0.3048 m, 1 g = 9.80665 m/s^2),
and synthetic logs whose truth is known by construction.
"""
from pathlib import Path

import numpy as np
import pytest

from apogee_ctl.model.atmosphere import Atmosphere
from apogee_ctl.errors import ModelError
from apogee_ctl.logs.flightlog import CHANNELS, Channel, FlightLog, read_log, write_log

LOGS = Path(__file__).resolve().parents[1] / "models" / "logs"
NDRT = LOGS / "ndrt_2020_flight_data.csv"
BELLA = LOGS / "bella_lui_flight_data_filtered.csv"
G0 = 9.80665


def test_ndrt_known_file_two_time_bases():
    """NDRT: altitude [ft] on one clock, axial acceleration [g] on another; max altitude 1320.4 m
    (README, to 0.05 m); the 400 Hz channel is 10x denser in time than the 20 Hz one."""
    log = read_log(NDRT)
    h, a = log["altitude_agl"], log["accel_axial"]
    assert h.unit == "m" and a.unit == "m/s^2"
    assert h.values.max() == pytest.approx(1320.4, abs=0.05)
    assert np.median(np.diff(h.t)) == pytest.approx(0.05, rel=1e-3)
    assert np.median(np.diff(a.t)) == pytest.approx(0.0025, rel=1e-3)
    assert a.values.max() > 8 * G0  # boost of an L motor, in m/s^2 not g
    assert log.dropped_nan_rows == 0
    assert any("NDRT" in n for n in log.notes)
    # liftoff on the accelerometer clock: the last pad sample before the boost (> 2 g)
    raw = np.genfromtxt(NDRT, delimiter=",", skip_header=1, usecols=(0, 1))
    first_boost = raw[np.flatnonzero(raw[:, 1] > 2.0)[0], 0]
    t_lo_acc = raw[0, 0] - a.t[0]           # the accelerometer clock's liftoff, in file time
    assert abs(t_lo_acc - first_boost) < 0.05  # first sample above 2 g: 0.125 s (a spike), boost from 0.14 s


def test_ndrt_explicit_spec_equals_known_file():
    """The same file read with an explicit SPEC (two time bases) gives the same channels."""
    spec = ("time=Time (s):s,altitude_agl=Altitude (Ft-AGL):ft,"
            "time2=Time-Axial Accel (Gs):s,accel_axial=Axial Accel (Gs):g")
    a, b = read_log(NDRT), read_log(NDRT, columns=spec)
    for k in ("altitude_agl", "accel_axial"):
        np.testing.assert_array_equal(a[k].values, b[k].values)
        np.testing.assert_array_equal(a[k].t, b[k].t)
    c = read_log(NDRT, columns="time=Time (s):s,altitude_agl=Altitude (Ft-AGL):m")
    np.testing.assert_allclose(c["altitude_agl"].values * 0.3048, a["altitude_agl"].values)
    assert not c.has("accel_axial")


def test_bella_lui_apogee_time():
    """Bella Lui: apogee 458.97 m at 10.53 s in the file's time (README), i.e. at
    10.53 s - liftoff_time_s since liftoff; liftoff within the first 0.3 s."""
    log = read_log(BELLA)
    h = log["altitude_agl"]
    i = int(np.argmax(h.values))
    assert h.values[i] == pytest.approx(458.971, abs=1e-3)
    assert h.t[i] + log.liftoff_time_s == pytest.approx(10.53, abs=0.01)
    assert 0.0 <= log.liftoff_time_s < 0.3
    assert log["vz"].values.max() == pytest.approx(90.0, abs=1e-6)


def _write(path, text):
    path.write_text(text)
    return path


def _synthetic(tmp_path, t_lo=1.0, rate=100.0, noise=0.02, seed=0):
    """Pad at 1 g, then 5 g from t_lo; altitude 0 then 0.5 * 4 g * (t - t_lo)^2."""
    rng = np.random.default_rng(seed)
    t = np.arange(0.0, 3.0, 1 / rate)
    a = np.where(t < t_lo, 1.0, 5.0) + noise * rng.standard_normal(t.size)
    h = np.where(t < t_lo, 0.0, 0.5 * 4 * G0 * (t - t_lo) ** 2)
    rows = "\n".join(f"{ti * 1000:.3f},{ai:.5f},{hi / 0.3048:.5f}" for ti, ai, hi in zip(t, a, h))
    return _write(tmp_path / "syn.csv", "t_ms,acc,alt\n" + rows + "\n"), t, a, h


def test_spec_units_and_liftoff_from_acceleration(tmp_path):
    """ms, g and ft converted; liftoff from acceleration within one sample (10 ms) of the truth."""
    path, t, a, h = _synthetic(tmp_path)
    log = read_log(path, columns="time=t_ms:ms,accel_axial=acc:g,altitude_agl=alt:ft")
    assert log.liftoff_time_s == pytest.approx(1.0, abs=0.0101)
    np.testing.assert_allclose(log["altitude_agl"].values, h, atol=1e-4)
    np.testing.assert_allclose(log["accel_axial"].values, a * G0, rtol=1e-5)
    np.testing.assert_allclose(log["accel_axial"].t, t - log.liftoff_time_s, atol=1e-9)


def test_liftoff_from_altitude(tmp_path):
    """Without acceleration, from the altitude rise: at most the time the rocket takes to rise
    LIFTOFF_QUIET_M (0.2 m at 4 g: 0.101 s) plus one sample late, never early."""
    path, *_ = _synthetic(tmp_path)
    log = read_log(path, columns="time=t_ms:ms,altitude_agl=alt:ft")
    assert 1.0 - 1e-9 <= log.liftoff_time_s <= 1.0 + np.sqrt(2 * 0.2 / (4 * G0)) + 0.0101


def test_pressure_to_altitude_through_site_atmosphere(tmp_path):
    """Static pressure [hPa] -> altitude above the pad through the site's atmosphere: the exact
    inverse of Atmosphere.pressure, so the synthetic altitude is recovered to 1 mm."""
    atm = Atmosphere.from_site(1400.0, 35.0, 86000.0)
    t = np.arange(0.0, 20.0, 0.05)
    h = np.where(t < 1.0, 0.0, 150.0 * (t - 1.0))
    p = np.array([float(atm.pressure(x)) for x in h]) / 100.0
    rows = "\n".join(f"{ti:.3f},{pi:.8f}" for ti, pi in zip(t, p))
    path = _write(tmp_path / "baro.csv", "time [s],pressure [hPa]\n" + rows + "\n")
    log = read_log(path, atmosphere=atm)
    np.testing.assert_allclose(log["altitude_agl"].values, h, atol=1e-3)
    np.testing.assert_allclose(log["pressure"].values, p * 100.0)
    assert log.liftoff_time_s == pytest.approx(1.0, abs=0.051)


@pytest.mark.parametrize("body, where", [
    ("time [s],altitude_agl [m]\n0,0\n0.2,1\n0.1,2\n", "line 4"),      # unsorted
    ("time [s],altitude_agl [m]\n0,0\n0.1,1\n0.1,2\n", "line 4"),      # repeated
])
def test_bad_time_names_line(tmp_path, body, where):
    """Unsorted time, or a repeated one under duplicates="error": ModelError naming the file,
    the time column and the line."""
    path = _write(tmp_path / "bad.csv", body)
    with pytest.raises(ModelError) as exc:
        read_log(path, duplicates="error")
    msg = str(exc.value)
    assert "bad.csv" in msg and "time [s]" in msg and where in msg


def test_missing_unit_is_an_error(tmp_path):
    """A header that names a channel but gives no unit: ModelError naming the file and the
    column and saying what was expected (never read as SI silently, never dropped)."""
    path = _write(tmp_path / "log.csv", "time [s],altitude_agl\n0,0\n1,1\n")
    with pytest.raises(ModelError, match=r"log.csv.*'altitude_agl'.*no unit: expected 'altitude_agl \[m\]'"):
        read_log(path)
    path = _write(tmp_path / "log2.csv", "time,altitude_agl [m]\n0,0\n1,1\n")
    with pytest.raises(ModelError, match=r"'time'.*no unit: expected 'time \[s\]'"):
        read_log(path)


def test_unknown_unit_and_missing_column(tmp_path):
    """An unknown unit or a missing column: ModelError naming the file and the column."""
    path = _write(tmp_path / "log.csv", "t,alt\n0,0\n1,1\n")
    with pytest.raises(ModelError, match="furlong"):
        read_log(path, columns="time=t:s,altitude_agl=alt:furlong")
    with pytest.raises(ModelError, match="'alt'.*unit 'g' is not a unit of altitude_agl"):
        read_log(path, columns="time=t:s,altitude_agl=alt:g")
    with pytest.raises(ModelError, match="log.csv.*Altitude.*column missing"):
        read_log(path, columns="time=t:s,altitude_agl=Altitude:m")
    with pytest.raises(ModelError, match="unknown channel"):
        read_log(path, columns="time=t:s,height=alt:m")
    with pytest.raises(ModelError, match="'t': no unit"):
        read_log(path)
    with pytest.raises(ModelError, match="no time column"):
        read_log(_write(tmp_path / "notime.csv", "alt [m],x\n0,0\n1,1\n"))
    bad = _write(tmp_path / "text.csv", "time [s],altitude_agl [m]\n0,0\n1,abc\n")
    with pytest.raises(ModelError, match="text.csv.*line 3: expected a number, found 3 characters"):
        read_log(bad)


def test_nan_rows_dropped_with_count(tmp_path):
    """NaN and empty cells: the rows are dropped, counted and named in a note, never silently."""
    body = "time [s],altitude_agl [m],vz [m/s]\n0,0,0\n0.1,nan,1\n0.2,2,\n0.3,3,3\n0.4,4,4\n"
    log = read_log(_write(tmp_path / "nan.csv", body))
    assert log.dropped_nan_rows == 2
    assert any("2 row(s)" in n and "lines 3, 4" in n for n in log.notes)
    assert len(log["altitude_agl"].t) == 3


def test_write_log_round_trip(tmp_path):
    """write_log -> read_log returns the same channels, two time bases kept apart, t = 0 kept."""
    ta, tb = np.linspace(-0.5, 5.0, 23), np.linspace(-0.1, 2.0, 400)
    log = FlightLog(source="mem", channels={
        "altitude_agl": Channel(ta, 3.0 * ta, "m"), "vz": Channel(ta, np.cos(ta), "m/s"),
        "accel_axial": Channel(tb, 9.8 + tb, "m/s^2"), "brake_angle": Channel(tb, 0.1 * tb, "rad")},
        liftoff_time_s=0.0)
    back = read_log(write_log(tmp_path / "out.csv", log))
    assert set(back.channels) == set(log.channels)
    for k, ch in log.channels.items():
        np.testing.assert_allclose(back[k].t, ch.t, atol=1e-9)
        np.testing.assert_allclose(back[k].values, ch.values, rtol=1e-9)
        assert back[k].unit == CHANNELS[k]
    assert back.liftoff_time_s == 0.0


# ------------------------------------------------------------------ logs as they come from the field
def _climb_log(tmp_path, name="climb.csv", t_unit="s", scale=1.0):
    """Pad 1 s, then 4 g for 3 s, a coast to apogee and a 4 s descent, 20 Hz: altitude [m]."""
    t = np.arange(0.0, 25.0, 0.05)
    tb = np.clip(t - 1.0, 0.0, 3.0)
    v_b = 4 * G0 * 3.0
    h = np.where(t < 4.0, 0.5 * 4 * G0 * tb ** 2,
                 0.5 * 4 * G0 * 9.0 + v_b * (t - 4.0) - 0.5 * G0 * (t - 4.0) ** 2)
    rows = "\n".join(f"{ti * scale:.6f},{hi:.4f}" for ti, hi in zip(t, h))
    return _write(tmp_path / name, f"time [{t_unit}],altitude_agl [m]\n" + rows + "\n"), t, h


def test_repeated_stamps_policies(tmp_path):
    """Ten repeated stamps (a logger writing twice per tick): first keeps the first row of each and
    counts 10; drop removes both rows of each (20); mean averages them; error names the line."""
    t = np.round(np.arange(0.0, 6.0, 0.05), 3)
    h = np.where(t < 1.0, 0.0, 30.0 * (t - 1.0) ** 2)
    lines = ["time [s],altitude_agl [m]"]
    dup = set(range(30, 50, 2))
    for k, (ti, hi) in enumerate(zip(t, h)):
        lines.append(f"{ti:g},{hi:.4f}")
        if k in dup:
            lines.append(f"{ti:g},{hi + 1.0:.4f}")
    path = _write(tmp_path / "dup.csv", "\n".join(lines) + "\n")
    first = read_log(path)
    assert len(first["altitude_agl"].t) == t.size
    np.testing.assert_allclose(first["altitude_agl"].values, h, atol=1e-4)
    assert any("10 row(s) repeating a time stamp dropped, the first of each kept" in n for n in first.notes)
    drop = read_log(path, duplicates="drop")
    assert len(drop["altitude_agl"].t) == t.size - 10
    assert any("20 row(s) at 10 repeated time stamp(s) dropped" in n for n in drop.notes)
    mean = read_log(path, duplicates="mean")
    k = sorted(dup)[0]
    assert mean["altitude_agl"].values[k] == pytest.approx(h[k] + 0.5, abs=1e-4)
    with pytest.raises(ModelError, match=r"dup.csv.*line 33.*time repeated.*10 repeated row"):
        read_log(path, duplicates="error")
    with pytest.raises(ModelError, match="--duplicates"):
        read_log(path, duplicates="last")


def test_time_unit_that_cannot_be_right(tmp_path):
    """Seconds declared ms: a 25 s flight would span 0.025 s -> 'seconds?'. Milliseconds declared
    s: 25000 s (6.9 h) at a sample every 50 'seconds' -> 'milliseconds?'. One line each."""
    path, *_ = _climb_log(tmp_path, "s_as_ms.csv", t_unit="ms")
    with pytest.raises(ModelError, match=r"s_as_ms.csv.*time declared ms but spans 0.02\d* s.*seconds\?") as exc:
        read_log(path)
    assert "\n" not in str(exc.value)
    path, *_ = _climb_log(tmp_path, "ms_as_s.csv", t_unit="s", scale=1000.0)
    with pytest.raises(ModelError, match=r"ms_as_s.csv.*time declared s but spans 6.93 h.*milliseconds\?"):
        read_log(path)


def test_pressure_and_accel_units_that_cannot_be_right(tmp_path):
    """A pad pressure of 1013 'Pa' is hPa; an accelerometer in m/s^2 declared g reads 9.8 g on the pad."""
    t = np.arange(0.0, 5.0, 0.05)
    path = _write(tmp_path / "p.csv", "time [s],pressure [Pa]\n" + "\n".join(f"{ti:g},1013.25" for ti in t) + "\n")
    with pytest.raises(ModelError, match=r"p.csv.*pressure reads 1013.25 Pa on the pad.*hPa\?"):
        read_log(path)
    a = np.where(t < 1.0, G0, 5 * G0)
    path = _write(tmp_path / "a.csv", "time [s],accel_axial [g]\n" + "\n".join(f"{ti:g},{ai:.4f}" for ti, ai in zip(t, a)) + "\n")
    with pytest.raises(ModelError, match=r"a.csv.*declared g but reads 9.81 g on the pad: m/s\^2\?"):
        read_log(path)


def test_gravity_removed_accelerometer(tmp_path):
    """An accelerometer reading 0 on the pad (gravity removed by the logger) gets +1 g back, noted;
    liftoff is then found as for a specific-force sensor (within one 10 ms sample of 1 s)."""
    t = np.arange(0.0, 4.0, 0.01)
    lin = np.where(t < 1.0, 0.0, 4 * G0)       # linear acceleration along the axis: 0 on the pad
    noise = 0.02 * G0 * np.random.default_rng(1).standard_normal(t.size)
    body = "time [s],accel_axial [m/s^2]\n" + "\n".join(f"{ti:.3f},{ai:.5f}" for ti, ai in zip(t, lin + noise))
    log = read_log(_write(tmp_path / "grav.csv", body + "\n"))
    np.testing.assert_allclose(log["accel_axial"].values, lin + noise + G0, atol=1e-4)
    assert any("gravity removed" in n and "1 g added back" in n for n in log.notes)
    assert log.liftoff_time_s == pytest.approx(1.0, abs=0.0101)


def test_descent_masked_and_window(tmp_path):
    """Samples after apogee (ejection, descent) are cut with a count; keep_descent keeps them. The
    apogee of the synthetic climb is at 4 + 12 = 16 s in the file's time (one 50 ms sample)."""
    path, t, h = _climb_log(tmp_path)
    log = read_log(path)
    a = log["altitude_agl"]
    assert a.t[-1] + log.liftoff_time_s == pytest.approx(16.0, abs=0.051)
    n_after = int((t - log.liftoff_time_s > a.t[-1] + 1e-9).sum())
    assert any(f"{n_after} sample(s) after apogee" in n for n in log.notes)
    assert len(read_log(path, keep_descent=True)["altitude_agl"].t) == t.size
    w = log.window(2.0, 5.0)
    assert w["altitude_agl"].t[0] >= 2.0 and w["altitude_agl"].t[-1] <= 5.0
    assert any("window 2 to 5 s" in n for n in w.notes)
    with pytest.raises(ModelError, match="--window.*leaves channel altitude_agl 0 sample"):
        log.window(100.0, 200.0)
    from apogee_ctl.logs.flightlog import parse_window
    assert parse_window("2:") == (2.0, np.inf)
    with pytest.raises(ModelError, match="--window"):
        parse_window("5:2")
