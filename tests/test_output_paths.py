"""Output paths are checked by trying to write them, before any work.

Reference: POSIX semantics, not our model: ``/dev/full`` fails every write with ENOSPC (the Linux
null/full devices, ``man 4 full``), procfs refuses to create files (for root too), a FIFO without
a reader refuses a non-blocking open for writing (ENXIO, ``man 7 fifo``). Permission bits
(``os.access``) say "writable" to root in each of these, which is what the check used to trust.
"""
from __future__ import annotations

import os
import subprocess
import sys
import time
from pathlib import Path

import pytest

from apogee_ctl.errors import ModelError
from apogee_ctl.output import check_file_target, check_folder_target

ROOT = Path(__file__).resolve().parents[1]


def test_full_device_refused():
    """``/dev/full`` opens for writing but takes no byte: refused, naming the option and the reason."""
    with pytest.raises(ModelError, match=r"--write-model.*/dev/full.*No space left"):
        check_file_target("/dev/full", "--write-model")


def test_dev_null_accepted():
    """``/dev/null`` takes everything: accepted."""
    check_file_target("/dev/null", "--json")


def test_uncreatable_file_refused_even_for_root():
    """procfs refuses new files whatever the permission bits say."""
    with pytest.raises(ModelError, match=r"--json.*cannot be written"):
        check_file_target("/proc/apogee_ctl_result.json", "--json")
    with pytest.raises(ModelError, match=r"--plot.*cannot"):
        check_folder_target("/proc/apogee_ctl_plots/deeper", "--plot")


def test_fifo_without_reader_refused_at_once(tmp_path):
    """A FIFO nobody reads would block a blocking open forever: refused within a second."""
    fifo = tmp_path / "pipe"
    os.mkfifo(fifo)
    t0 = time.perf_counter()
    with pytest.raises(ModelError, match="cannot be written"):
        check_file_target(fifo, "--csv")
    assert time.perf_counter() - t0 < 1.0


def test_probe_leaves_no_trace(tmp_path):
    """An existing file keeps its bytes; a new one is not left behind; a folder holds no probe."""
    f = tmp_path / "old.json"
    f.write_text("keep me\n")
    check_file_target(f, "--json")
    assert f.read_text() == "keep me\n"
    check_file_target(tmp_path / "new.json", "--json")
    assert not (tmp_path / "new.json").exists()
    check_folder_target(tmp_path, "--out")
    check_folder_target(tmp_path / "a" / "b", "--out")
    assert sorted(p.name for p in tmp_path.iterdir()) == ["old.json"]


def test_empty_names_refused():
    """``--out ''`` would write into the current folder: refused."""
    with pytest.raises(ModelError, match="empty"):
        check_folder_target("", "--out")
    with pytest.raises(ModelError, match="empty"):
        check_file_target("", "--json")


def test_cli_refuses_before_the_work(tmp_path):
    """``identify ... --write-model /dev/full`` exits 2 with one line, before any fit (well under the
    seconds an identification takes)."""
    env = {**os.environ, "PYTHONPATH": str(ROOT), "APOGEE_CTL_NO_COMPILE": "1"}
    t0 = time.perf_counter()
    r = subprocess.run([sys.executable, "-c", "from apogee_ctl.cli import main; raise SystemExit(main())",
                        "identify", str(ROOT / "models" / "ndrt_2020.toml"),
                        str(ROOT / "models" / "logs" / "ndrt_2020_flight_data.csv"), "--no-progress",
                        "--write-model", "/dev/full"], capture_output=True, text=True, env=env, timeout=120)
    assert r.returncode == 2, r.stderr
    assert r.stderr.strip().splitlines() == [r.stderr.strip()] and "/dev/full" in r.stderr
    assert "Traceback" not in r.stderr
    assert time.perf_counter() - t0 < 30.0
