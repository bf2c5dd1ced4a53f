"""Errors name the input and never quote a file they could not parse; a window without samples and
a body of 1e300 m are errors, not silence or an overflow.

Reference: the error contract of :mod:`apogee_ctl.cli` (exit 2, one line naming the file and the
field) and, for the quoting, a file whose every line carries a marker: no message may contain
the marker, whichever role (motor, weather, table, log, schedule, dispersion) the file was
given. The NDRT 2020 log (a real flight, models/logs) ends its altitude channel at apogee
(16.75 s after liftoff), so a window of 500-600 s after liftoff holds none of its samples.
"""
from __future__ import annotations

import sys
from pathlib import Path

import pytest

from apogee_ctl.cli import main

sys.path.insert(0, str(Path(__file__).resolve().parent))
import hostile  # noqa: E402

ROOT = Path(__file__).resolve().parents[1]
MARK = "SECRET-7f3a"


@pytest.fixture(scope="module")
def secret(tmp_path_factory):
    d = tmp_path_factory.mktemp("secret")
    text = "".join(f"{MARK}{i}:x:{i}:{i}:{MARK} user:/home/{MARK}:/bin/sh\n" for i in range(5))
    for name in ("secret", "secret.eng", "secret.csv", "secret.rse"):
        (d / name).write_text(text)
    return d


def _one_line_error(capsys, argv):
    code = main([str(a) for a in argv])
    cap = capsys.readouterr()
    lines = [ln for ln in cap.err.splitlines() if ln.startswith("error:")]
    assert code == 2 and len(lines) == 1, cap.err
    return lines[0]


@pytest.mark.parametrize("role", ["motor__file", "site__weather", "aero__drag_table_power_off",
                                  "aero__brake_drag_table", "wind__profile", "effects__thrust_correction"])
@pytest.mark.parametrize("name", ["secret", "secret.eng", "secret.csv"])
def test_rocket_file_roles_never_quote(secret, tmp_path, capsys, role, name):
    """The marked file given as each file a rocket file names: one error, no marker in it."""
    changes = {role: str(secret / name)}
    if role == "site__weather":
        changes.update(site__temperature_C=None, site__pressure_Pa=None)
    rocket = tmp_path / "r.toml"
    rocket.write_text(hostile._toml_dump(hostile._rocket(**changes)))
    line = _one_line_error(capsys, ["simulate", rocket])
    assert MARK not in line, line


@pytest.mark.parametrize("argv", [
    ("compare", "{base}", "{f}"), ("compare", "{base}", "{f}", "--columns", "time=t:s,altitude_agl=h:m"),
    ("simulate", "{base}", "--brake-schedule", "{f}"), ("montecarlo", "{base}", "--dispersion", "{f}", "--runs", "2")])
def test_command_line_files_never_quote(secret, capsys, argv):
    """The marked file as a log, a schedule, a dispersion: one error, no marker in it."""
    base = str(ROOT / "models" / "roro1_airbrakes.toml")
    line = _one_line_error(capsys, [a.format(base=base, f=secret / "secret.csv") for a in argv])
    assert MARK not in line, line


def test_window_without_samples_is_an_error(capsys):
    """``compare --window 500:600`` on a flight that reached apogee at 16.75 s: exit 2 naming the window."""
    line = _one_line_error(capsys, ["compare", ROOT / "models" / "ndrt_2020.toml",
                                    ROOT / "models" / "logs" / "ndrt_2020_flight_data.csv", "--window", "500:600"])
    assert "--window" in line and "500:600" in line and "fewer than two samples" in line


def test_window_inside_the_flight_still_compares(capsys):
    """The control: a window of 2-10 s gives the RMS lines."""
    assert main(["compare", str(ROOT / "models" / "ndrt_2020.toml"),
                 str(ROOT / "models" / "logs" / "ndrt_2020_flight_data.csv"), "--window", "2:10"]) == 0
    assert "RMS altitude_agl" in capsys.readouterr().out


def test_body_of_1e300_m(tmp_path, capsys):
    """A 1e300 m body: the length named, no overflow in the drag build-up."""
    rocket = tmp_path / "long.toml"
    rocket.write_text(hostile._toml_dump(hostile._rocket(body__length_m=1e300)))
    line = _one_line_error(capsys, ["simulate", rocket])
    assert "body.length_m" in line and "at most 200 m" in line
