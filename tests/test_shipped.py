"""Shipped data: rockets by name, the `models` command, the package-data mapping, no machine paths.

Truth: the files in the repository's models/ folder (what setup.py installs as apogee_ctl/data)
and the source of the package itself.
"""
import re
from pathlib import Path

import pytest

from apogee_ctl import load_rocket
from apogee_ctl.cli import main
from apogee_ctl.errors import ModelError
from apogee_ctl.model.shipped import models_dir, resolve_rocket, shipped_rockets

ROOT = Path(__file__).resolve().parents[1]


def test_shipped_rockets_are_the_models_folder():
    """Every rocket TOML of models/ is listed by its stem; a dispersion preset is not a rocket."""
    names = {r.name for r in shipped_rockets()}
    on_disk = {p.stem for p in (ROOT / "models").glob("*.toml") if "[body]" in p.read_text()}
    assert names == on_disk and "roro1_airbrakes" in names
    assert "dispersion_typical" not in names
    assert models_dir().samefile(ROOT / "models")


def test_a_rocket_by_name_anywhere(tmp_path, monkeypatch):
    """'roro1_airbrakes' (or 'roro1.toml') outside the source tree loads the shipped file; a
    name that is neither a file nor shipped is one error line listing the shipped names."""
    monkeypatch.chdir(tmp_path)
    assert load_rocket("roro1_airbrakes").name == "RORO1-AB"
    assert resolve_rocket("roro1.toml").samefile(ROOT / "models" / "roro1.toml")
    with pytest.raises(ModelError, match=r"no_such: file: not found \(neither a file nor a shipped rocket: .*roro1_airbrakes"):
        load_rocket("no_such")


def test_models_command_lists_rockets_motors_logs(capsys):
    assert main(["models"]) == 0
    out = capsys.readouterr().out
    for s in ("roro1_airbrakes", "AeroTech_M2100G.eng", "ndrt_2020_flight_data.csv", "dispersion_typical.toml"):
        assert s in out


def test_package_data_covers_every_shipped_file():
    """setup.py's package-data globs take every file under models/ (none left behind on install)."""
    text = (ROOT / "setup.py").read_text()
    globs = re.search(r'"apogee_ctl.data": \[([^\]]*)\]', text).group(1)
    pats = [g.strip().strip('"') for g in globs.split(",")]
    files = [p.relative_to(ROOT / "models") for p in (ROOT / "models").rglob("*") if p.is_file()
             and "__pycache__" not in p.parts]
    missed = [str(f) for f in files if not any(f.match(pat) for pat in pats)]
    assert not missed


def test_no_machine_path_in_the_package():
    """No absolute path of one machine (/work, /tmp, /home, /root) in the package's code."""
    pat = re.compile(r"['\"](/work|/tmp|/home|/root)/")
    hits = [f"{p}:{n}" for p in (ROOT / "apogee_ctl").rglob("*.py")
            for n, line in enumerate(p.read_text().splitlines(), 1) if pat.search(line)]
    assert not hits
