"""A Dask cluster that loses every worker mid-study is a lost cluster: exit 2, one line saying how
many flights had finished, as for a cluster without a worker at the start; not "solver failed".

Reference: the exit-code contract of :mod:`apogee_ctl.cli` (2: the input, here the cluster named
by ``--scheduler``, is unusable; 3: a solver failed) and Dask's own account of its workers (the
scheduler's worker list). The workers are real processes (``dask worker --no-nanny``: no nanny
restarts them), killed with SIGKILL once the study has started.
"""
from __future__ import annotations

import os
import signal
import subprocess
import threading
import time
from pathlib import Path

import pytest

ROOT = Path(__file__).resolve().parents[1]
ROCKET = ROOT / "models" / "roro1_airbrakes.toml"
DISPERSION = ROOT / "models" / "dispersion_typical.toml"


@pytest.mark.slow
def test_all_workers_lost_mid_study(monkeypatch, capsys):
    distributed = pytest.importorskip("distributed")
    from apogee_ctl.cli import main
    from apogee_ctl.studies import cluster
    monkeypatch.setattr(cluster, "WORKER_WAIT_S", 3.0)
    env = {**os.environ, "PYTHONPATH": str(ROOT), "APOGEE_CTL_NO_COMPILE": "1"}
    with distributed.LocalCluster(n_workers=0, dashboard_address=None) as sched:
        addr = sched.scheduler_address
        procs = [subprocess.Popen(["dask", "worker", addr, "--no-nanny", "--nthreads", "1"], env=env,
                                  stdout=subprocess.DEVNULL, stderr=subprocess.DEVNULL, start_new_session=True)
                 for _ in range(2)]
        try:
            with distributed.Client(addr) as c:
                c.wait_for_workers(2, timeout=60)

            def kill():
                time.sleep(8.0)
                for p in procs:
                    os.kill(p.pid, signal.SIGKILL)
            threading.Thread(target=kill, daemon=True).start()
            t0 = time.monotonic()
            code = main(["montecarlo", str(ROCKET), "--dispersion", str(DISPERSION), "--runs", "400",
                         "--scheduler", addr, "--no-progress"])
            took = time.monotonic() - t0
        finally:
            for p in procs:
                if p.poll() is None:
                    os.kill(p.pid, signal.SIGKILL)
                p.wait()
    err = capsys.readouterr().err
    lines = [ln for ln in err.splitlines() if ln.startswith(("error:", "solver failed:"))]
    assert code == 2, err
    assert len(lines) == 1 and lines[0].startswith("error: --scheduler") and "lost every worker" in lines[0], err
    assert " of 400 flights finished" in lines[0]
    assert took < 90.0
