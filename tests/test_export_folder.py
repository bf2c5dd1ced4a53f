"""``export-fc`` writes only into a new, empty or its own folder, and only a plausible rocket with a
reachable target.

Reference: the folder contract (a file the export did not write, or changed since, is never
overwritten; its manifest's SHA-256 are those of the bytes on disk, checked with ``hashlib``
here), and for the refusals the plausibility rules of ``simulate`` (a static margin below zero)
and the rocket's envelope: no schedule can end above the apogee with the brakes shut or below
the apogee with full brakes from burnout (both flown by the 6-DoF; a target of 1e9 m is far
beyond any of them, 3048 m inside the shipped rocket's 2.5-3.3 km).
"""
from __future__ import annotations

import hashlib
import json
import os
import re
import subprocess
import sys
from pathlib import Path

import pytest

from apogee_ctl.errors import ModelError
from apogee_ctl.fc_export.export import MANIFEST, SOURCE_FILES, check_export_folder, export_flight_computer
from apogee_ctl.model.config import load_rocket
from apogee_ctl.model.dynamics import FlightModel

ROOT = Path(__file__).resolve().parents[1]
ROCKET = ROOT / "models" / "roro1_airbrakes.toml"


def _cli(*argv, cwd=None):
    env = {**os.environ, "PYTHONPATH": str(ROOT), "APOGEE_CTL_NO_COMPILE": "1"}
    return subprocess.run([sys.executable, "-c", "from apogee_ctl.cli import main; raise SystemExit(main())",
                           "export-fc", *map(str, argv)], capture_output=True, text=True, env=env, timeout=300, cwd=cwd)


def test_user_folder_refused(tmp_path):
    """A folder holding the user's own Makefile is refused; a missing or empty one is fine."""
    (tmp_path / "Makefile").write_text("all:\n\techo mine\n")
    with pytest.raises(ModelError, match="did not write.*Makefile"):
        check_export_folder(tmp_path)
    with pytest.raises(ModelError, match="did not write"):
        check_export_folder(tmp_path, force=True)        # --force never makes another's folder ours
    assert (tmp_path / "Makefile").read_text() == "all:\n\techo mine\n"
    assert check_export_folder(tmp_path / "new") == {}
    (tmp_path / "empty").mkdir()
    assert check_export_folder(tmp_path / "empty") == {}


@pytest.fixture(scope="module")
def exported(tmp_path_factory):
    folder = tmp_path_factory.mktemp("fc") / "out"
    export_flight_computer(FlightModel.from_config(load_rocket(ROCKET)), folder)
    return folder


def test_manifest_lists_every_file_with_its_hash(exported):
    """``export.json`` names every source with the SHA-256 of its bytes on disk."""
    man = json.loads((exported / MANIFEST).read_text())
    assert set(man["files"]) == set(SOURCE_FILES)
    for name, digest in man["files"].items():
        assert hashlib.sha256((exported / name).read_bytes()).hexdigest() == digest
    assert sorted(p.name for p in exported.iterdir()) == sorted(SOURCE_FILES + (MANIFEST,))


def test_earlier_export_needs_force_and_is_then_replaced(exported, tmp_path):
    """Without ``--force`` an earlier export is refused; with it, replaced, and a file of the user's
    beside it (not a name the export writes) stays untouched."""
    with pytest.raises(ModelError, match="earlier export.*--force"):
        check_export_folder(exported)
    (exported / "notes.txt").write_text("flight 3: brakes ok\n")
    before = json.loads((exported / MANIFEST).read_text())["files"]
    export_flight_computer(FlightModel.from_config(load_rocket(ROCKET)), exported, force=True)
    assert (exported / "notes.txt").read_text() == "flight 3: brakes ok\n"
    assert json.loads((exported / MANIFEST).read_text())["files"] == before     # same rocket, same bytes


def test_force_never_overwrites_a_changed_or_foreign_file(exported, tmp_path):
    """An edited source, or a file of an exported name that the manifest does not list, or a
    symbolic link put in place of one, is refused with ``--force`` too; the link's target untouched."""
    c = exported / "apc_fc.c"
    original = c.read_bytes()
    c.write_bytes(original + b"/* my fix */\n")
    with pytest.raises(ModelError, match="apc_fc.c.*changed since"):
        check_export_folder(exported, force=True)
    c.write_bytes(original)
    (exported / "libapc_fc.a").write_bytes(b"!<arch>\nmine")
    with pytest.raises(ModelError, match="libapc_fc.a.*not in the earlier export's manifest"):
        check_export_folder(exported, force=True)
    (exported / "libapc_fc.a").unlink()
    outside = tmp_path / "precious.h"
    outside.write_text("keep\n")
    h = exported / "apc_fc.h"
    saved = h.read_bytes()
    h.unlink()
    h.symlink_to(outside)
    with pytest.raises(ModelError, match="apc_fc.h.*changed since"):
        check_export_folder(exported, force=True)
    h.unlink()
    h.write_bytes(saved)
    assert outside.read_text() == "keep\n"
    check_export_folder(exported, force=True)


def test_cli_refusals(tmp_path):
    """``--out ''``, an unstable rocket and a target of 1e9 m: exit 2, one line naming the option
    or the field, nothing written."""
    r = _cli(ROCKET, "--out", "", "--no-build", cwd=tmp_path)
    assert r.returncode == 2 and "--out" in r.stderr and "empty" in r.stderr, r.stderr
    r = _cli(ROCKET, "--out", tmp_path / "a", "--target", "1e9", "--no-build")
    assert r.returncode == 2 and "--target" in r.stderr and "envelope" in r.stderr, r.stderr
    lines = r.stderr.strip().splitlines()
    assert len([ln for ln in lines if ln.startswith("error:")]) == 1 and "Traceback" not in r.stderr
    unstable = tmp_path / "unstable.toml"
    text = ROCKET.read_text().replace('file = "', 'file = "' + str(ROCKET.parent) + "/")
    text = re.sub(r"(?m)^cm_m = .*$", "cm_m = 2.55", text)
    unstable.write_text(text)
    r = _cli(unstable, "--out", tmp_path / "b", "--no-build")
    assert r.returncode == 2 and "mass.cm_m" in r.stderr and "unstable" in r.stderr, r.stderr
    assert not (tmp_path / "a").exists() and not (tmp_path / "b").exists() and os.listdir(tmp_path) == ["unstable.toml"]


def test_forged_manifest_removes_nothing_elsewhere(tmp_path):
    """A manifest listing a file outside the folder (``../victim``) with its true hash: ``--force``
    replaces the export's own files and leaves that file alone."""
    folder = tmp_path / "fc"
    folder.mkdir()
    victim = tmp_path / "victim.txt"
    victim.write_text("the team's notes\n")
    (folder / MANIFEST).write_text(json.dumps({
        "tool": "apogee-ctl export-fc", "rocket": "x", "built": {},
        "files": {"../victim.txt": hashlib.sha256(victim.read_bytes()).hexdigest()}}))
    export_flight_computer(FlightModel.from_config(load_rocket(ROCKET)), folder, force=True)
    assert victim.read_text() == "the team's notes\n"
    assert set(json.loads((folder / MANIFEST).read_text())["files"]) == set(SOURCE_FILES)
