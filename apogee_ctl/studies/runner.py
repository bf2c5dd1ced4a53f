"""The study runner: independent flights in this process, on local processes or on a Dask cluster.

Monte Carlo (:mod:`apogee_ctl.studies.montecarlo`) and the closed-loop study
(:mod:`apogee_ctl.flight.study`) both hand it a picklable task, the arguments every task shares
(sent once to a Dask cluster) and one item per task. Each process builds the flight model of a
rocket once (:func:`worker_model`, the one model cache of a worker) and compiles its simulator
before the first task.
"""
from __future__ import annotations

import hashlib
import os
import threading
from concurrent.futures import ProcessPoolExecutor
from typing import Callable, Iterator

from .cluster import RETRIES, Tally, connect, dask_results, ignore_sigint, local_results, serial_results
from apogee_ctl.model.config import RocketConfig
from apogee_ctl.model.dynamics import FlightModel
from apogee_ctl.errors import ModelError, SolverError
from apogee_ctl.model.simulate import simulate

__all__ = ["StudyRunner", "worker_model", "remember_model"]

_MODELS: dict = {}
_LOCK = threading.Lock()


def _key(cfg: RocketConfig) -> str:
    return hashlib.sha256(repr(cfg).encode()).hexdigest()


def worker_model(cfg: RocketConfig, gusts: bool = False) -> FlightModel:
    """The flight model of ``cfg`` (with the gust field: a truth model), built once per process."""
    key = _key(cfg) + (":gusts" if gusts else "")
    if key not in _MODELS:
        _MODELS[key] = FlightModel.from_config(cfg, gusts=gusts)
    return _MODELS[key]


def remember_model(model: FlightModel):
    """Use ``model`` (already built in this process) for tasks on its rocket."""
    _MODELS[_key(model.cfg) + (":gusts" if model.gusts else "")] = model


def _warm(cfg: RocketConfig):
    ignore_sigint()              # Ctrl-C is the parent's: it stops the workers
    try:
        simulate(worker_model(cfg))  # compile / load the stepper once, before timing starts
    except SolverError:              # the nominal flight fails: each flight of the study says why
        pass


def _call(task, shared, item):
    with _LOCK:  # threads of one process (a Dask worker with processes=False) share the model
        return task(*shared, *item)


class StudyRunner:
    """Where the flights of a study run (a context manager).

    Parameters
    ----------
    workers : int, optional
        Local processes (default: the number of CPUs); 1 runs in this process.
    scheduler : str or distributed.Client, optional
        A Dask cluster instead: its address ``"tcp://HOST:PORT"`` or a client. The workers must be
        able to read the rocket's files at the same paths.
    source : str
        Named in the error messages (the caller's name for these options).
    """

    def __init__(self, workers: int | None = None, scheduler=None, source: str = "study"):
        self.workers = (os.cpu_count() or 1) if workers is None else workers
        self.scheduler, self.source = scheduler, source
        self.client, self._own = None, False

    def __enter__(self) -> "StudyRunner":
        if self.scheduler is not None:
            self._connect()
        return self

    def __exit__(self, *exc):
        if self._own:
            self.client.close()

    def _connect(self):
        if not isinstance(self.scheduler, str):
            if not hasattr(self.scheduler, "submit"):
                raise ModelError(self.source, "scheduler",
                                 f"expected an address tcp://HOST:PORT or a distributed.Client, found {self.scheduler!r}")
            self.client = self.scheduler
            return
        self.client = connect(self.scheduler, "--scheduler" if self.source == "command line" else "scheduler")
        self._own = True

    @property
    def slots(self) -> int:
        """Tasks that run at once (processes, or the cluster's threads)."""
        if self.client is not None:
            return max(1, sum(w.get("nthreads", 1) for w in self.client.scheduler_info()["workers"].values()))
        return self.workers

    @property
    def where(self) -> str:
        """Where the flights ran, in words."""
        if self.client is not None:
            return f"Dask {self.client.scheduler.address}"
        return "this process" if self.workers == 1 else f"{self.workers} local processes"

    def map(self, task: Callable, shared: tuple, items: list, rocket: RocketConfig, flights=None) -> Iterator:
        """``task(*shared, *item)`` for every item; yields the results as they finish.

        ``rocket`` is the rocket whose model the workers build and compile before their first task.
        ``flights``: flights per item (default one), for the count an interrupted study reports.
        On a cluster the shared arguments travel with each task (no single scattered copy a lost
        worker could take with it) and a task whose worker died is retried
        (:data:`~apogee_ctl.studies.cluster.RETRIES`); see :mod:`apogee_ctl.studies.cluster` for the failures.
        """
        tally = Tally(flights if flights is not None else [1] * len(items))
        if self.client is not None:
            futs = [self.client.submit(_call, task, shared, item, pure=False, retries=RETRIES) for item in items]
            yield from dask_results(self.client, futs, tally)
        elif self.workers == 1:
            yield from serial_results((_call(task, shared, item) for item in items), tally)
        else:
            with ProcessPoolExecutor(self.workers, initializer=_warm, initargs=(rocket,)) as ex:
                futs = {ex.submit(_call, task, shared, item): i for i, item in enumerate(items)}
                yield from local_results(ex, futs, tally)
