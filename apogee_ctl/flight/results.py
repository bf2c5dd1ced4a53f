"""The closed-loop study's result: per-run true apogees of every controller, aggregated."""
from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from apogee_ctl.control.air import altimeter_reading
from apogee_ctl.model.simulate import simulate
from apogee_ctl.model.landing import landing_dispersion

__all__ = ["StudyResult", "account_summary", "study_from_rows"]


@dataclass(frozen=True)
class StudyResult:
    """Closed-loop Monte Carlo: per-run true apogees of every controller and the reachable band.

    Attributes
    ----------
    target, rate_hz : float
        Target apogee AGL [m] and control rate [Hz].
    seed : int
    P : np.ndarray
        The runs' dispersed parameters (``runs x n_params``).
    apogee : dict
        Controller name -> true apogee AGL per run [m] (NaN where the flight failed).
    full_brakes_m, unbraked_m : np.ndarray
        The reachable band's edges per run [m].
    step_ms, seed_ms : np.ndarray
        Every MPC step and first plan [ms].
    fallbacks : int
    wall_s : float
    errors : dict
        Controller name -> what failed.
    flights : tuple
        The MPC's :class:`~apogee_ctl.flight.loop.ClosedLoopFlight` per run (with ``keep_logs``).
    accounts : dict
        Closed-loop controller name -> each run's flight-computer account
        (:attr:`~apogee_ctl.flight.loop.ClosedLoopFlight.account`; None for a failed flight).
    landing : dict
        Closed-loop controller name -> ``runs x 4`` (landing time [s], east, north [m], landing
        rate [m/s]) of its flights flown on to the ground (a rocket with recovery devices).
    range : Range or None
        The range's edge (:class:`~apogee_ctl.model.recovery.Range`).
    altimeter : dict
        Controller name -> each run's apogee as a standard-atmosphere altimeter zeroed on the pad
        reads it in that run's air [m] (:func:`~apogee_ctl.control.air.altimeter_reading`); None
        without the model.
    target_scale : str
        The scale the rocket file states the target on (``[control] target_scale``).
    """

    target: float
    rate_hz: float
    seed: int
    P: np.ndarray
    apogee: dict
    full_brakes_m: np.ndarray
    unbraked_m: np.ndarray
    step_ms: np.ndarray
    seed_ms: np.ndarray
    fallbacks: int
    wall_s: float
    errors: dict
    flights: tuple = ()
    accounts: dict = None
    landing: dict = None
    range: object = None
    altimeter: dict = None
    target_scale: str = "geometric"

    def landing_figures(self, name) -> dict:
        """The landing points of controller ``name``'s flights: ellipses, drift, distance to the
        range's edge (:func:`~apogee_ctl.model.landing.landing_dispersion`), landing rate [m/s]."""
        a = (self.landing or {}).get(name)
        if a is None:
            return {}
        a = a[np.isfinite(a).all(axis=1)]
        out = landing_dispersion(a[:, 1], a[:, 2], self.range)
        if len(a):
            out["t_landing_mean_s"] = float(a[:, 0].mean())
            out["landing_rate_max_mps"] = float(a[:, 3].max())
        return out

    @property
    def reachable(self) -> np.ndarray:
        """Runs whose target lies between the fully braked and the unbraked apogee."""
        return (self.full_brakes_m <= self.target) & (self.target <= self.unbraked_m)

    def error_figures(self, name, reachable_only: bool = True) -> dict:
        """Mean, p95 and max |apogee - target| [m] over the reachable runs (``reachable_only``) or
        over every run (a failed flight, NaN, counts as an infinite miss in the p95 and the max and
        is left out of the mean; ``n_failed`` counts them)."""
        a = self.apogee[name][self.reachable] if reachable_only else self.apogee[name]
        e = np.abs(a - self.target)
        failed = int(np.sum(~np.isfinite(e)))
        fin = e[np.isfinite(e)]
        if fin.size == 0:
            return {"mean_abs_error_m": float("nan"), "p95_abs_error_m": float("nan"), "max_abs_error_m": float("nan"), "n": 0,
                    "n_failed": failed}
        full = np.where(np.isfinite(e), e, np.inf) if not reachable_only else fin
        return {"mean_abs_error_m": float(fin.mean()), "p95_abs_error_m": float(np.percentile(full, 95, method="higher")
                                                                                if not reachable_only else np.percentile(fin, 95)),
                "max_abs_error_m": float(full.max()), "n": int(fin.size), "n_failed": failed}

    def to_dict(self) -> dict:
        """The JSON of ``apogee-ctl mpc``."""
        d = {"runs": int(len(self.P)), "reachable": int(self.reachable.sum()), "target_m": self.target,
             "rate_hz": self.rate_hz, "seed": self.seed}
        if "mpc" in self.apogee:
            d.update({k: v for k, v in self.error_figures("mpc").items() if k not in ("n", "n_failed")})
            every = self.error_figures("mpc", reachable_only=False)   # reachable or not: what the flights score
            d.update({"mean_abs_error_all_m": every["mean_abs_error_m"], "p95_abs_error_all_m": every["p95_abs_error_m"],
                      "max_abs_error_all_m": every["max_abs_error_m"], "failed_all": every["n_failed"]})
        d["step_ms_median"] = float(np.median(self.step_ms)) if self.step_ms.size else float("nan")
        d["step_ms_max"] = float(np.max(self.step_ms)) if self.step_ms.size else float("nan")
        d["seed_ms_median"] = float(np.median(self.seed_ms)) if self.seed_ms.size else float("nan")
        d["seed_ms_max"] = float(np.max(self.seed_ms)) if self.seed_ms.size else float("nan")
        d["fallbacks"] = int(self.fallbacks)
        d["baselines"] = {k: {kk: v for kk, v in self.error_figures(k).items() if kk != "n"}
                          for k in self.apogee if k != "mpc"}
        d["failed_flights"] = {k: v for k, v in self.errors.items() if v}
        d["faults"] = {k: account_summary(v) for k, v in (self.accounts or {}).items()}
        if self.landing:
            d["landing"] = {k: self.landing_figures(k) for k in self.landing}
        d["target_scale"] = self.target_scale
        d["apogee_by_scale"] = {k: {"geometric_m": self.apogee[k].tolist(),
                                    "standard_altimeter_m": None if self.altimeter is None else self.altimeter[k].tolist()}
                                for k in self.apogee}
        d["wall_s"] = self.wall_s
        return d

    def plot(self, folder):
        """Histograms per controller and one flight's plots (see :mod:`apogee_ctl.plotting.mpc`)."""
        from apogee_ctl.plotting.mpc import plot_study
        return plot_study(self, folder)


def _kind(event: str) -> str:
    """An event's kind: its words before the figures (``baro dead``, ``brake stuck``, ``mode full -> accel_only``)."""
    for sep in (" (", " at ", " from "):
        event = event.split(sep)[0]
    return event


def account_summary(accounts) -> dict:
    """What the flight computers of a study saw and did, over its flights: the faults injected,
    per kind of event the number of flights that saw it, per mode the number of flights that flew
    it, and every count summed (samples not used, rejections, mode changes, re-plans that fell
    back, ...)."""
    flown = [a for a in accounts if a]
    seen, modes, counts = {}, {}, {}
    for a in flown:
        for k in {_kind(w) for _, w in a["faults_seen"]}:
            seen[k] = seen.get(k, 0) + 1
        for m in a["modes_s"]:
            modes[m] = modes.get(m, 0) + 1
        for k, v in a["counts"].items():
            counts[k] = counts.get(k, 0) + int(v)
    return {"flights": len(flown), "faults_injected": sorted({f for a in flown for f in a["faults_injected"]}),
            "flights_with_faults_seen": sum(1 for a in flown if a["faults_seen"]),
            "faults_seen": dict(sorted(seen.items())), "modes_flown": modes, "counts": counts}


def study_from_rows(rows, P, opts, seed: int, wall_s: float, errors=None, model=None) -> StudyResult:
    """A :class:`StudyResult` from the per-run dicts of :func:`~apogee_ctl.flight.study.fly_one` (any
    subset of runs, in any order: partial studies summarise too) flown with ``opts``
    (:class:`~apogee_ctl.flight.study.StudyOptions`); ``model`` flies the unbraked edge when
    ``no_brakes`` was not among the controllers."""
    errors = dict(errors or {})
    rows = sorted(rows, key=lambda r: r["run"])
    P = np.asarray(P)[[r["run"] for r in rows]]
    names = [n for n in opts.controllers if rows and n in rows[0]]
    apogee = {n: np.array([r[n]["apogee_m"] for r in rows]) for n in names}
    full = np.array([r["full_brakes"]["apogee_m"] for r in rows])
    if "no_brakes" in apogee:
        unbraked = apogee["no_brakes"]
    elif rows and all("unbraked_m" in r for r in rows):     # flown on the truth by each task
        unbraked = np.array([r["unbraked_m"] for r in rows], dtype=float)
    else:
        unbraked = np.array([simulate(model, p=p).apogee_agl_m for p in P])
    has = "mpc" in apogee
    step = np.concatenate([np.array(r["mpc"]["step_ms"]) for r in rows]) if has else np.zeros(0)
    seeds = np.concatenate([np.array(r["mpc"]["seed_ms"]) for r in rows]) if has else np.zeros(0)
    fb = int(sum(r["mpc"]["fallbacks"] for r in rows)) if has else 0
    for n in names:
        bad = [f"run {r['run']}: {r[n]['error']}" for r in rows if r[n]["error"]]
        if bad:
            errors[n] = "; ".join(bad[:5]) + (f" (+{len(bad) - 5} more)" if len(bad) > 5 else "")
    flights = tuple(r.get("mpc", {}).get("flight") for r in rows) if opts.keep_logs else ()
    accounts = {n: [r[n].get("account") for r in rows] for n in names if any(r[n].get("account") for r in rows)}
    landing = {n: np.array([r[n]["landing"] if r[n].get("landing") is not None else [np.nan] * 4 for r in rows], float)
               for n in names if any(r[n].get("landing") is not None for r in rows)}
    rng = model.cfg.range if model is not None else None
    altimeter, scale = None, "geometric"
    if model is not None:
        dT = P[:, model.param_names.index("air_temp_delta")] if len(P) else np.zeros(0)
        altimeter = {n: np.asarray(altimeter_reading(model.atmosphere, a, dT), float).reshape(-1) for n, a in apogee.items()}
        scale = model.cfg.control.target_scale
    return StudyResult(opts.target, opts.rate_hz, seed, P, apogee, full, unbraked, step, seeds, fb, wall_s, errors,
                       flights, accounts, landing or None, rng, altimeter, scale)
