"""What ``identify`` answers: each candidate explanation as fitted and judged, and the
identification of a log as a whole (the cause, its checks, the instruments stage, the residuals
before and after), with their JSON; and the nominal model aligned on the log, which every
candidate is judged against."""
from __future__ import annotations

from dataclasses import dataclass, field

import numpy as np

from apogee_ctl.jsonsafe import json_safe
from .fit import Data, Evaluator, Fit

__all__ = ["Candidate", "Identification", "Nominal"]


@dataclass(frozen=True)
class Candidate:
    """One candidate explanation and how much it gains.

    ``lr`` is the likelihood-ratio statistic against the reference model (the nominal model, or
    for a pair the best single effect) in units of the fit's noise; ``bic_gain = lr - k ln N``
    (positive: better than the reference after the penalty), ``aic_gain = lr - 2 k``; these
    rank the candidates and decide which pairs are tried. ``significant`` (may be named) tests
    ``lr / inflation`` instead: the candidate's own residuals, if still correlated in time,
    count as fewer samples (:func:`~apogee_ctl.identify.fit.correlation_inflation`), so a log
    whose noise is correlated (a filtered log) does not pass its noise for an effect.
    """

    name: str
    effects: tuple
    params: dict
    ci95: dict
    chi2: float
    lr: float
    aic_gain: float
    bic_gain: float
    p_value: float
    significant: bool
    status: str
    heldout: dict | None = None
    inflation: float = 1.0
    screened: bool = False   #: passes the test on the uncorrected ``lr`` (pairs are tried on it)
    above_floor: float = float("nan")  #: how far above the model's accuracy it improves (> 1: named)
    above_floor_where: str = ""        #: the channel and phase where it does

    def to_json(self) -> dict:
        """Plain-data form.

        Returns
        -------
        dict
            Plain data.
        """
        return {"name": self.name, "effects": list(self.effects), "params": self.params, "ci95": self.ci95,
                "chi2": self.chi2, "lr": self.lr, "aic_gain": self.aic_gain, "bic_gain": self.bic_gain,
                "criterion_gain": self.bic_gain, "p_value": self.p_value, "significant": self.significant,
                "inflation": self.inflation, "status": self.status, "heldout": self.heldout,
                "above_floor": self.above_floor, "above_floor_where": self.above_floor_where}


@dataclass(frozen=True)
class Identification:
    """What the simulation gets wrong in one log, the cause, and the gain of the extended model.

    RMSE are per channel in the channel's SI unit; apogees [m] above the pad (the model's;
    ``apogee_after_as_logged_m`` through any identified altimeter effect); the held-out
    errors are predicted minus measured apogee (in the log's frame, through any identified
    sensor map) of a model fitted on the flight up to ``t_split_s`` only, averaged over the
    split times (each split's figures in the chosen candidate's ``heldout``).
    """

    source: str
    cause: str
    effects: tuple
    significant: bool
    params: dict
    ci95: dict
    noise: dict
    rmse_before: dict
    rmse_after: dict
    rmse_phase_before: dict
    rmse_phase_after: dict
    apogee_measured_m: float | None
    apogee_before_m: float
    apogee_after_m: float
    heldout_apogee_error_before_m: float | None
    heldout_apogee_error_after_m: float | None
    t_split_s: tuple
    candidates: tuple
    notes: tuple
    sweep_time_s: float
    clock_offset_s: float = 0.0
    clock_offset_before_s: float = 0.0
    oscillations: tuple = ()   #: :class:`~apogee_ctl.identify.checks.Oscillation` left in the residuals
    apogee_after_as_logged_m: float | None = None  #: the extended model's apogee as the log's altimeter reads it
    floor: dict = field(default_factory=dict)         #: the model's accuracy per channel and how it was set
    localisation: dict = field(default_factory=dict)  #: the nominal residual by phase and by signature
    ambiguity: tuple = ()                             #: sets of effects the log cannot tell apart
    extension: dict = field(default_factory=dict)     #: a non-parametric correction beyond the library
    #: the log's apogee as a standard-atmosphere altimeter zeroed on the pad reads it (the official reading of a
    #: competition), beside ``apogee_measured_m`` in the site's weather [m]
    apogee_standard_m: float | None = None
    #: the answer in one line: the library's cause, ``none`` within the model's accuracy, or the
    #: correction beyond the library that replaces the cause when the extension is accepted
    answer: str = ""
    #: the instruments stage, checked before the airframe (:mod:`~apogee_ctl.identify.instruments`)
    instruments: dict = field(default_factory=dict)
    #: ``"none"``, ``"negligible"``, ``"undecided"``, ``"unexplained"`` or ``"cause"``
    verdict: str = ""
    #: the chosen effect's consequence at this flight: metres of apogee, its interval and band
    relevance: dict = field(default_factory=dict)
    series: dict = field(default_factory=dict, compare=False, repr=False)
    instruments_series: dict = field(default_factory=dict, compare=False, repr=False)

    def to_json(self) -> dict:
        """The JSON of ``apogee-ctl identify --json``.

        Returns
        -------
        dict
            The JSON document (NaN as null).
        """
        keys = ("source", "cause", "significant", "params", "ci95", "noise", "rmse_before", "rmse_after",
                "rmse_phase_before", "rmse_phase_after", "apogee_measured_m", "apogee_before_m",
                "apogee_after_m", "heldout_apogee_error_before_m", "heldout_apogee_error_after_m",
                "t_split_s", "notes", "sweep_time_s", "clock_offset_s", "clock_offset_before_s",
                "apogee_after_as_logged_m", "apogee_standard_m", "answer", "verdict", "relevance", "instruments")
        out = {k: getattr(self, k) for k in keys}
        out["effects"] = list(self.effects)
        out["notes"] = list(self.notes)
        out["candidates"] = [c.to_json() for c in self.candidates]
        out["oscillations"] = [o.to_json() for o in self.oscillations]
        out["floor"], out["localisation"] = self.floor, self.localisation
        out["ambiguity"], out["extension"] = list(self.ambiguity), self.extension
        return json_safe(out)


@dataclass(frozen=True)
class Nominal:
    """The nominal model aligned on the log: what every candidate is judged against."""

    data: Data
    ev: Evaluator
    tau0: np.ndarray       #: its fitted nuisances as a parameter vector (the measured lags, the clock offset last)
    pred0: dict            #: its predictions per channel
    chi2_0: float
    n: int                 #: fitted samples
    result: object         #: its simulation (:class:`~apogee_ctl.model.simulate.SimResult`)
    floor: dict            #: the model's accuracy per channel [SI]
    phases: dict           #: the log's phases (:func:`~apogee_ctl.identify.localise.phases`)
    preds: dict = field(default_factory=dict, compare=False, repr=False)

    def pred_of(self, f: Fit) -> dict:
        """The predictions of a fit (computed once per candidate).

        Parameters
        ----------
        f : Fit
            A candidate's fit on this log.

        Returns
        -------
        dict
            ``{channel: (prediction [channel unit], Jacobian)}``.
        """
        if f.name not in self.preds:
            self.preds[f.name] = Evaluator(self.data, f.effects).predict(f.theta)
        return self.preds[f.name]
