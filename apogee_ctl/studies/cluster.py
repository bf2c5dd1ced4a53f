"""Flights run elsewhere: local worker processes and Dask clusters, with their failures named.

:class:`~apogee_ctl.studies.runner.StudyRunner` (Monte Carlo, the closed-loop study) collects its tasks'
results here. What can go wrong outside the flight model is handled once:

- a scheduler address is checked before anything connects (:func:`validate_address`);
- a scheduler that does not answer, or has no worker, is a one-line error after a stated timeout
  (:func:`connect`: :data:`CONNECT_TIMEOUT_S`, :data:`WORKER_WAIT_S`);
- a worker lost mid-study: its tasks are retried on the others (:data:`RETRIES`; nothing is
  scattered, so no single copy of the rocket lives on one worker); when no worker is left for
  :data:`WORKER_WAIT_S` (or a task's last worker died with it) the cluster is lost: a one-line
  :class:`~apogee_ctl.errors.ModelError` saying how many flights had finished, exit 2 as for a
  cluster without a worker at the start; a task that kept killing its workers while others live
  is a :class:`~apogee_ctl.errors.SolverError` (exit 3);
- Ctrl-C stops the study at once: local workers are killed (they ignore SIGINT themselves, so a
  terminal's Ctrl-C does not print one traceback per worker), Dask tasks are cancelled, and
  :class:`~apogee_ctl.errors.Interrupted` says how many flights had finished.

Whatever runs where, each flight's numbers depend only on its inputs, so a completed study gives
the numbers of the serial run.
"""
from __future__ import annotations

import ipaddress
import re
import signal
import time

from apogee_ctl.errors import Interrupted, ModelError, SolverError

__all__ = ["CONNECT_TIMEOUT_S", "WORKER_WAIT_S", "RETRIES", "SCHEMES", "Tally", "validate_address", "connect",
           "ignore_sigint", "serial_results", "local_results", "dask_results", "cluster_lost"]

CONNECT_TIMEOUT_S = 10.0   #: a scheduler that does not answer within this is an error
WORKER_WAIT_S = 30.0       #: a scheduler without any worker for this long is an error
RETRIES = 3                #: times a task is re-run after its worker died
SCHEMES = ("tcp", "tls", "ws", "wss", "ucx")
_HOST = re.compile(r"^(?=.{1,253}$)[A-Za-z0-9]([A-Za-z0-9-]{0,61}[A-Za-z0-9])?(\.[A-Za-z0-9]([A-Za-z0-9-]{0,61}[A-Za-z0-9])?)*$")


def validate_address(address, option: str = "--scheduler") -> str:
    """``address`` if it reads ``SCHEME://HOST:PORT`` (scheme one of :data:`SCHEMES`, host a
    name, an IPv4 address or a bracketed IPv6 address, port 1-65535); else :class:`ModelError`."""
    want = "expected SCHEME://HOST:PORT, e.g. tcp://10.0.0.5:8786"
    if not isinstance(address, str):
        raise ModelError(option, repr(address), want)
    m = re.fullmatch(r"([a-z]+)://(\[[^\]]*\]|[^:/\[\]]+):(\d{1,5})/?", address.strip())
    if m is None:
        raise ModelError(option, address, want)
    scheme, host, port = m.group(1), m.group(2), int(m.group(3))
    if scheme not in SCHEMES:
        raise ModelError(option, address, f"unknown scheme {scheme!r}: expected one of {', '.join(SCHEMES)}")
    if not 1 <= port <= 65535:
        raise ModelError(option, address, f"port {port}: expected 1 to 65535")
    if host.startswith("["):
        try:
            ipaddress.IPv6Address(host[1:-1])
        except ValueError:
            raise ModelError(option, address, f"{host} is not an IPv6 address") from None
    elif re.fullmatch(r"[\d.]+", host):
        try:
            ipaddress.IPv4Address(host)
        except ValueError:
            raise ModelError(option, address, f"{host} is not an IPv4 address") from None
    elif not _HOST.match(host):
        raise ModelError(option, address, f"{host!r} is not a host name")
    return address.strip()


def connect(address, option: str = "--scheduler"):
    """A ``distributed.Client`` on ``address`` with at least one worker, or a one-line error."""
    try:
        from distributed import Client
    except ImportError:
        raise ModelError(option, str(address), "a Dask scheduler needs dask[distributed] "
                         "(pip install 'apogee-ctl[cluster]')") from None
    validate_address(address, option)
    try:
        client = Client(address, timeout=f"{CONNECT_TIMEOUT_S:g}s")
    except (OSError, TimeoutError, ValueError) as exc:
        raise ModelError(option, address, f"no Dask scheduler answered within {CONNECT_TIMEOUT_S:g} s "
                         f"({type(exc).__name__})") from None
    try:
        client.wait_for_workers(1, timeout=WORKER_WAIT_S)
    except (TimeoutError, OSError):
        client.close()
        raise ModelError(option, address, f"the scheduler has no worker (waited {WORKER_WAIT_S:g} s)") from None
    return client


def ignore_sigint():
    """Worker initialiser: Ctrl-C is the parent's to handle (it stops the workers)."""
    signal.signal(signal.SIGINT, signal.SIG_IGN)


def _descendants(pid: int) -> list[int]:
    """Process ids below ``pid`` (a worker's compiler, say), from ``/proc`` (Linux; else none)."""
    import os
    children: dict[int, list[int]] = {}
    try:
        for entry in os.listdir("/proc"):
            if entry.isdigit():
                try:
                    with open(f"/proc/{entry}/stat") as fh:
                        ppid = int(fh.read().rsplit(")", 1)[1].split()[1])
                except (OSError, ValueError, IndexError):
                    continue
                children.setdefault(ppid, []).append(int(entry))
    except OSError:
        return []
    out, todo = [], [pid]
    while todo:
        for c in children.get(todo.pop(), []):
            out.append(c)
            todo.append(c)
    return out


def _kill_pool(executor):
    import os
    for proc in list(getattr(executor, "_processes", {}).values()):
        for pid in [proc.pid, *_descendants(proc.pid)]:
            try:
                os.kill(pid, signal.SIGKILL)
            except (OSError, TypeError):
                pass
    executor.shutdown(wait=False, cancel_futures=True)


class Tally:
    """Flights finished so far out of the study's, for the message of an interrupted study."""

    def __init__(self, sizes):
        self.sizes = list(sizes)
        self.total, self.done = sum(self.sizes), 0

    def add(self, i: int):
        self.done += self.sizes[i]

    def message(self) -> str:
        return f"{self.done} of {self.total} flights finished; no results written"


def serial_results(results, tally: Tally):
    """Yield from ``results`` (computed as they are asked for); Ctrl-C raises :class:`Interrupted`."""
    try:
        for i, r in enumerate(results):
            tally.add(i)
            yield r
    except KeyboardInterrupt:
        raise Interrupted(tally.message()) from None


def local_results(executor, futures: dict, tally: Tally):
    """Yield each finished future's result (``futures``: future -> item index). Ctrl-C kills the
    workers at once and raises :class:`Interrupted`; a worker that died is a :class:`SolverError`."""
    from concurrent.futures import as_completed
    from concurrent.futures.process import BrokenProcessPool
    try:
        for fu in as_completed(futures):
            r = fu.result()
            tally.add(futures[fu])
            yield r
    except KeyboardInterrupt:
        _kill_pool(executor)
        raise Interrupted(tally.message()) from None
    except BrokenProcessPool:
        _kill_pool(executor)
        raise SolverError(f"a worker process died (out of memory?); {tally.done} of {tally.total} flights "
                          "finished") from None
    except GeneratorExit:       # the caller stopped early (or failed): no worker keeps running
        _kill_pool(executor)
        raise


def cluster_lost(address: str, tally: Tally, how: str) -> ModelError:
    """The error of a cluster that lost every worker mid-study (``how``: what was seen)."""
    return ModelError("--scheduler", address, f"the cluster lost every worker ({how}); {tally.done} of "
                      f"{tally.total} flights finished, no results written")


def _workers(client) -> int | None:
    """Workers the scheduler knows now (None: the scheduler itself no longer answers)."""
    try:
        return len(client.scheduler_info().get("workers", {}))
    except Exception:       # a closed comm, a timeout: the scheduler is gone with its workers
        return None


def dask_results(client, futures: list, tally: Tally):
    """As :func:`local_results` on a Dask cluster: a study left without any worker for
    :data:`WORKER_WAIT_S` is an error; so is a task whose workers kept dying (:data:`RETRIES`)."""
    from distributed import wait
    index = {fu: i for i, fu in enumerate(futures)}
    pending, alone_since = set(futures), None
    address = client.scheduler.address
    try:
        while pending:
            try:
                finished, pending = wait(pending, timeout=1.0, return_when="FIRST_COMPLETED")
            except TimeoutError:
                finished = set()
            for fu in finished:
                try:
                    r = fu.result()
                except Exception as exc:
                    if type(exc).__name__ in ("KilledWorker", "FutureCancelledError", "CancelledError"):
                        if not _workers(client):      # its last worker went with it: the cluster is lost
                            raise cluster_lost(address, tally, f"a task's workers died {RETRIES + 1} times "
                                               "and none is left") from None
                        raise SolverError(f"Dask at {address}: a task failed with its worker {RETRIES + 1} times "
                                          f"({type(exc).__name__}); {tally.done} of {tally.total} flights "
                                          "finished") from None
                    raise
                tally.add(index[fu])
                yield r
            if pending:
                n = _workers(client)
                if n is None:
                    raise cluster_lost(address, tally, "the scheduler no longer answers")
                if n:
                    alone_since = None
                elif alone_since is None:
                    alone_since = time.monotonic()
                elif time.monotonic() - alone_since > WORKER_WAIT_S:
                    raise cluster_lost(address, tally, f"none for {WORKER_WAIT_S:g} s mid-study")
    except KeyboardInterrupt:
        client.cancel(list(pending))
        raise Interrupted(tally.message()) from None
    except BaseException:
        client.cancel(list(pending))
        raise
