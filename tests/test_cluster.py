"""Studies on processes and clusters: addresses checked, lost workers and Ctrl-C handled, and
the numbers of the serial run whenever a study completes.

References: the serial run of the same seed (each flight depends only on its inputs); the
2 s stop after SIGINT is the requirement itself, measured on a subprocess.
"""
from __future__ import annotations

import os
import signal
import subprocess
import sys
import time
from pathlib import Path

import numpy as np
import pytest

from apogee_ctl.studies.cluster import validate_address
from apogee_ctl.errors import ModelError

ROOT = Path(__file__).resolve().parents[1]
ROCKET = ROOT / "models" / "roro1_airbrakes.toml"
DISPERSION = ROOT / "models" / "dispersion_typical.toml"


@pytest.mark.parametrize("address", ["tcp://10.0.0.5:8786", "tls://sched.example.org:8786", "tcp://[::1]:8786",
                                     "tcp://localhost:1"])
def test_good_addresses(address):
    assert validate_address(address) == address


@pytest.mark.parametrize("address, why", [
    ("nonsense", "SCHEME://HOST:PORT"), ("tcp://", "SCHEME://HOST:PORT"), ("tcp://localhost", "SCHEME://HOST:PORT"),
    ("tcp://localhost:99999", "port 99999"), ("tcp://localhost:0", "port 0"), ("tcp://256.1.1.1:8786", "IPv4"),
    ("http://host:80", "scheme"), ("tcp://[::zz]:8786", "IPv6"), ("tcp://bad_host!:8786", "host name"),
    ("tcp://[::1:8786", "SCHEME://HOST:PORT")])
def test_bad_addresses(address, why):
    with pytest.raises(ModelError, match="--scheduler") as exc:
        validate_address(address)
    assert why in str(exc.value) and "\n" not in str(exc.value)


def _interrupt(argv, after_s):
    env = dict(os.environ, PYTHONPATH=str(ROOT))
    p = subprocess.Popen([sys.executable, "-m", "apogee_ctl.cli", *argv], stdout=subprocess.PIPE,
                         stderr=subprocess.PIPE, text=True, start_new_session=True, env=env, cwd=ROOT)
    time.sleep(after_s)
    t0 = time.monotonic()
    p.send_signal(signal.SIGINT)
    out, err = p.communicate(timeout=60)
    stopped = time.monotonic() - t0
    time.sleep(0.5)
    left = subprocess.run(["ps", "-o", "pid=,stat=", "-g", str(p.pid)], capture_output=True, text=True).stdout
    alive = [ln for ln in left.splitlines() if ln.split() and not ln.split()[1].startswith("Z")]
    return p.returncode, stopped, err, alive


@pytest.mark.slow
@pytest.mark.parametrize("argv", [
    ["montecarlo", str(ROCKET), "--dispersion", str(DISPERSION), "--runs", "5000", "--workers", "2", "--no-progress"],
    ["montecarlo", str(ROCKET), "--dispersion", str(DISPERSION), "--runs", "5000", "--workers", "1", "--no-progress"],
    ["mpc", str(ROCKET), "--runs", "40", "--workers", "2"],
    ["mpc", str(ROCKET), "--runs", "40", "--workers", "1"],
    ["optimize", str(ROCKET), "--target", "3048", "--intervals", "200"],
    ["mpc", str(ROCKET), "--runs", "4", "--workers", "1"],      # interrupted while importing / compiling
], ids=["montecarlo-2", "montecarlo-1", "mpc-2", "mpc-1", "optimize", "mpc-early"])
def test_ctrl_c_stops_within_2_s(argv, request):
    early = request.node.callspec.id == "mpc-early"
    code, stopped, err, alive = _interrupt(argv, 1.0 if early else 12.0)
    assert code == 130, err
    assert stopped < 2.0, f"stopped {stopped:.2f} s after SIGINT"
    assert "Traceback" not in err and err.strip().splitlines()[-1].startswith("interrupted"), err
    if argv[0] in ("montecarlo", "mpc") and not early and "flights" in err:   # (under load: may be still loading)
        assert " of " in err and "flights finished" in err
    assert not alive, f"processes left running: {alive}"


@pytest.fixture(scope="module")
def local_cluster():
    distributed = pytest.importorskip("distributed")
    cluster = distributed.LocalCluster(n_workers=2, threads_per_worker=1, processes=True, dashboard_address=None)
    yield cluster
    cluster.close()


@pytest.mark.slow
def test_dask_same_numbers_as_serial(local_cluster):
    from apogee_ctl.studies.montecarlo import run_montecarlo
    serial = run_montecarlo(str(ROCKET), _dispersion(), runs=12, seed=3, workers=1)
    dask = run_montecarlo(str(ROCKET), _dispersion(), runs=12, seed=3, scheduler=local_cluster.scheduler_address)
    np.testing.assert_array_equal(serial.out, dask.out)


@pytest.mark.slow
def test_dask_lost_worker_is_retried(local_cluster):
    """Kill a worker mid-study: its tasks run on the other, and the numbers are the serial ones."""
    import threading
    from apogee_ctl.studies.montecarlo import run_montecarlo
    serial = run_montecarlo(str(ROCKET), _dispersion(), runs=24, seed=5, workers=1)
    workers = list(local_cluster.workers.values())

    def kill():
        time.sleep(4.0)
        os.kill(workers[0].process.pid, signal.SIGKILL)
    threading.Thread(target=kill, daemon=True).start()
    res = run_montecarlo(str(ROCKET), _dispersion(), runs=24, seed=5, scheduler=local_cluster.scheduler_address,
                         chunk_size=1)
    np.testing.assert_array_equal(serial.out, res.out)


@pytest.mark.slow
def test_dask_no_worker_is_a_clean_error(monkeypatch):
    distributed = pytest.importorskip("distributed")
    from apogee_ctl.studies import cluster
    from apogee_ctl.studies.montecarlo import run_montecarlo
    monkeypatch.setattr(cluster, "WORKER_WAIT_S", 2.0)
    with distributed.LocalCluster(n_workers=0, dashboard_address=None) as empty:
        t0 = time.monotonic()
        with pytest.raises(ModelError, match="no worker"):
            run_montecarlo(str(ROCKET), _dispersion(), runs=4, seed=0, scheduler=empty.scheduler_address)
        assert time.monotonic() - t0 < 15.0


def _dispersion():
    from apogee_ctl.model.dispersion import load_dispersion
    return load_dispersion(DISPERSION)
