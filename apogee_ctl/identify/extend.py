"""Beyond the library: a regularised non-parametric correction where the residual points.

When the answer (the nominal model, or the library's cause) leaves a residual above the model's
accuracy (:mod:`~apogee_ctl.identify.localise`), the model is corrected in one variable by a
piecewise-linear factor ``1 + sum_i w_i hat_i(x)`` (:func:`apogee_ctl.model.dynamics.correction`: the
same CasADi expressions the model flies, its sensitivities by forward AD):

- ``drag``: C_A against Mach (knots :data:`apogee_ctl.model.signals.DRAG_CORR_MACH`);
- ``thrust``: the thrust against the motor's clock (knots at fractions
  :data:`apogee_ctl.model.signals.THRUST_CORR_BURN` of the burn);
- ``brake``: the brake plates' C_D0 against the deployment angle (knots at fractions
  :data:`apogee_ctl.model.signals.BRAKE_CORR_DEPLOY` of full deployment);
- ``<channel>_response``: not the model but a logged channel's own lag, a regularised response
  over delays (:mod:`~apogee_ctl.identify.response`).

**Which variable.** Localisation's linearised screen (:func:`~apogee_ctl.identify.localise.screen`)
of each correction against the nominal residual orders them; since one linearised step of any of
them may remove most of a large residual (drag and thrust both move the whole altitude), each
applicable correction is then fitted and the one of least ``chi2 + df ln N`` is judged. The drag
is fitted on two knot layouts (the model's, and one between its knots,
:data:`DRAG_KNOTS_BETWEEN`: four hat functions cannot follow a feature narrower than their spacing).

**The fit.** The weights by the same Levenberg-Marquardt with a smoothness prior (second
differences of the weights, standard deviation :data:`SMOOTH_SIGMA`) and a ridge towards no
correction (:data:`RIDGE_SIGMA`), as Morelli and Klein's regularised output-error fits; each
sample's error counts the model's accuracy besides the noise (:func:`floor_weights`: the
correction is not drawn to the phases where the nominal model is itself least exact, the boost's
accelerometer); the 95 % band from the regularised Gauss-Newton covariance, inflated for
correlated residuals; its effective degrees of freedom ``trace(J (J^T J + R^T R)^-1 J^T)``.

**Against the library.** The correction competes with the answer it would replace (the library's
named cause, or the nominal model when none was named) and is accepted only when all hold:

1. over the whole flight it removes more than the model's accuracy somewhere (a phase's RMS,
   :func:`~apogee_ctl.identify.localise.explained`);
2. charged for its degrees of freedom: its likelihood-ratio gain over the answer exceeds
   ``(df - k_answer) ln N`` (the BIC charge the library's effects pay);
3. on held-out data (fitted on the early flight, from each split): the late residual is smaller
   than the answer's by more than the floor (``chi2_answer - chi2 > sum_late n (floor/sigma)^2``),
   and the held-out apogee error is on average no larger than the answer's.

``apogee-ctl identify --write-model`` writes an accepted correction into ``[effects]`` as the table
the model reads (``drag_correction`` rows ``[mach, factor]``, ``thrust_correction``
``[time_s, factor]``, ``brake_correction`` ``[angle_deg, factor]``).
"""
from __future__ import annotations

import math
from dataclasses import dataclass

import casadi as ca
import numpy as np

from apogee_ctl.model.dynamics import CORRECTION_TABLES, correction_knots, hat_basis
from apogee_ctl.errors import SolverError
from .effects import Effect
from .fit import Data, Evaluator, correlation_inflation, gauss_newton_steps, lm_requests, run_jobs
from . import localise, response

__all__ = ["Correction", "CORRECTIONS", "correction_effect", "hat_matrix", "fit_correction", "choose",
           "extension", "floor_weights", "SMOOTH_SIGMA", "RIDGE_SIGMA", "DRAG_KNOTS_BETWEEN"]

SMOOTH_SIGMA = 0.15   #: prior standard deviation of a second difference of the knot weights
RIDGE_SIGMA = 0.5     #: prior standard deviation of a knot weight
FLOOR_WEIGHTED = True  #: fit with the floor counted in each sample's error (:func:`floor_weights`)
MAX_ITER = 25         #: Levenberg-Marquardt iterations of a correction fit (four coupled weights)
MAX_EVAL = 50         #: and its model evaluations


@dataclass(frozen=True)
class Correction:
    """One kind of correction beyond the library: what it corrects, against what.

    Parameters
    ----------
    name : str
        ``drag``, ``thrust`` or ``brake`` (the model parameters ``{name}_corr_i``).
    variable : str
        What it is plotted against, with its display unit.
    quantity : str
        What the factor multiplies.
    display : float
        Display unit per model unit of the variable (180/pi for an angle).
    needs_brakes : bool
        Only when the log shows the brakes deployed.
    """

    name: str
    variable: str
    quantity: str
    display: float = 1.0
    needs_brakes: bool = False

    @property
    def table(self) -> str:
        """The rocket file's ``[effects]`` key."""
        return CORRECTION_TABLES[self.name][0]

    @property
    def column(self) -> str:
        """The table's variable column."""
        return CORRECTION_TABLES[self.name][1]


CORRECTIONS = {
    "drag": Correction("drag", "Mach", "drag (C_A factor)"),
    "thrust": Correction("thrust", "time since ignition [s]", "thrust (factor)"),
    "brake": Correction("brake", "brake angle [deg]", "brake plate drag (C_D0 factor)", 180 / math.pi, True),
}


#: the drag correction's alternative knot layout: between the default's knots (four hat functions
#: cannot follow a feature narrower than their spacing; the layout that fits better is judged)
DRAG_KNOTS_BETWEEN = (0.25, 0.5, 0.7, 0.9)


def correction_effect(model, name: str, knots=None) -> Effect:
    """The correction ``name`` as an :class:`Effect` of its knot weights (model parameters
    ``{name}_corr_i``).

    Parameters
    ----------
    model : FlightModel
        The rocket.
    name : str
        A key of :data:`CORRECTIONS`.
    knots : sequence of float, optional
        The drag correction's Mach knots [-] (model parameters ``drag_knot_i``); the model's when None.

    Returns
    -------
    Effect
        The weights' effect (neutral 0: no correction).
    """
    c = CORRECTIONS[name]
    default = correction_knots(model.cfg, model.motor, name)
    n = len(default)
    shift = {} if knots is None else {f"drag_knot_{i}": float(k) - float(model.p_default[model.param_names.index(f"drag_knot_{i}")])
                                      for i, k in enumerate(knots)}
    return Effect(name=f"{name}_correction", params=tuple(f"{name}_corr_{i}" for i in range(n)), units=("-",) * n,
                  neutral=(0.0,) * n, start=(0.0,) * n, scale=(0.05,) * n, bounds=((-0.8, 2.0),) * n,
                  doc=f"a correction of the {c.quantity} against {c.variable} (piecewise linear factor)",
                  sample=lambda rng: (0.0,) * n, needs_brakes=c.needs_brakes,
                  model_params=lambda th: {**{f"{name}_corr_{i}": th[i] for i in range(n)}, **shift})


def hat_matrix(knots, x) -> np.ndarray:
    """``(len(x), len(knots))``: the correction's basis at ``x`` (the model's own hat functions,
    :func:`apogee_ctl.model.dynamics.hat_basis`, evaluated through CasADi).

    Parameters
    ----------
    knots : sequence of float
        Strictly increasing knots [the variable's unit] (:func:`apogee_ctl.model.dynamics.correction_knots`).
    x : array_like
        The variable in the knots' unit (Mach [-], the motor's clock [s], angle [rad], delay [s]).

    Returns
    -------
    ndarray
        ``(len(x), len(knots))`` basis values [-].
    """
    s = ca.SX.sym("x")
    f = ca.Function("hats", [s], [ca.vertcat(*hat_basis(s, tuple(float(k) for k in knots)))])
    x = np.asarray(x, float).ravel()
    return np.array(f.map(len(x))(x.reshape(1, -1))).T


def _prior_rows(n):
    D = np.zeros((n - 2, n))
    for i in range(n - 2):
        D[i, i:i + 3] = (1.0, -2.0, 1.0)
    return np.vstack([D / SMOOTH_SIGMA, np.eye(n) / RIDGE_SIGMA])


def fit_correction(data: Data, effect: Effect, tau0, mask=None, x0=None, weights=None):
    """Regularised fit of a correction's weights (and the clock).

    Parameters
    ----------
    data : Data
        The log on the model's clock (:func:`~apogee_ctl.identify.fit.prepare`).
    effect : Effect
        The correction (:func:`correction_effect`).
    tau0 : array_like
        Clock offset of the nominal fit [s], as a 1-vector.
    mask : dict, optional
        ``{channel: boolean mask}`` of the samples used; all when None.
    x0 : array_like, optional
        Start: weights [-] and clock [s]; no correction at the clock ``tau0`` when None.
    weights : dict, optional
        ``{channel: (n,) factor on the weighted residuals}`` (:func:`floor_weights`); 1 when None.

    Returns
    -------
    tuple
        ``(theta, cov, status, ok, chi2, df)``: knot weights [-] and clock offset [s], their
        covariance, the solver's status, converged, the data's chi-square [-] and the fit's
        effective degrees of freedom [-] (the clock's included).
    """
    return run_jobs([correction_job(data, effect, tau0, mask, x0, weights)])[0]


def correction_job(data: Data, effect: Effect, tau0, mask=None, x0=None, weights=None):
    """:func:`fit_correction` as a job of :func:`~apogee_ctl.identify.fit.run_jobs` (its roll-outs
    computed with other fits').

    Parameters
    ----------
    data : Data
        The log on the model's clock (:func:`~apogee_ctl.identify.fit.prepare`).
    effect : Effect
        The correction (:func:`correction_effect`).
    tau0 : array_like
        Clock offset of the nominal fit [s], as a 1-vector.
    mask : dict, optional
        ``{channel: boolean mask}`` of the samples used; all when None.
    x0 : array_like, optional
        Start: weights [-] and clock [s]; no correction at the clock ``tau0`` when None.
    weights : dict, optional
        ``{channel: (n,) factor on the weighted residuals}`` (:func:`floor_weights`); 1 when None.

    Returns
    -------
    generator
        Yields ``(Evaluator, theta, mask)``; returns what :func:`fit_correction` returns.
    """
    ev = Evaluator(data, (effect,))
    n = effect.k
    P = _prior_rows(n)
    Jp = np.column_stack([P, np.zeros((len(P), ev.k - n))])
    # (the measured lags' prior rows, after the samples, unweighted)
    wt = None if weights is None else np.concatenate([weights[c] if mask is None else weights[c][mask[c]]
                                                      for c in data.channels] + [np.ones(ev.n_lags)])

    def wrap(th, r, J):
        if wt is not None:
            r, J = r * wt, J * wt[:, None]
        return np.concatenate([r, P @ th[:n]]), np.vstack([J, Jp])
    lo, hi = ev.bounds()
    x0 = np.concatenate([np.zeros(n), np.asarray(tau0, float)]) if x0 is None else np.asarray(x0, float)
    theta, r, J, status, ok = yield from lm_requests(ev, mask, gauss_newton_steps(x0, lo, hi, ev.scale(), MAX_ITER,
                                                                                  max_eval=MAX_EVAL), wrap)
    m = len(r) - len(P)
    if wt is not None:   # the data's chi-square in noise units, as every other fit reports it
        r, J = yield ev, theta, mask
        r, J = np.concatenate([r, P @ theta[:n]]), np.vstack([J, Jp])
    chi2 = float(r[:m] @ r[:m])
    s2 = chi2 / max(m - ev.k, 1)
    infl = correlation_inflation(r[:m], [len(data.t[c]) if mask is None else int(mask[c].sum()) for c in data.channels])
    Jd = J[:m]
    try:
        Hinv = np.linalg.inv(J.T @ J)
        cov = Hinv * s2 * infl
        df = float(np.trace(Jd.T @ Jd @ Hinv))
    except np.linalg.LinAlgError:
        cov, df = np.full((ev.k, ev.k), np.inf), float(ev.k)
    return theta, cov, status, ok, chi2, df


def floor_weights(data: Data, ph: dict, fl: dict) -> dict:
    """``{channel: (n,) sigma / sqrt(sigma^2 + floor^2)}``: the model's accuracy counted as part of
    each sample's error (the phase's floor, :func:`~apogee_ctl.identify.localise.phase_floor`), so
    that a correction is not drawn to the phases where the nominal model is itself least exact.

    Parameters
    ----------
    data : Data
        The log on the model's clock (:func:`~apogee_ctl.identify.fit.prepare`).
    ph : dict
        ``{phase: {channel: mask}}`` of :func:`~apogee_ctl.identify.localise.phases`.
    fl : dict
        ``{channel: RMS}`` floor [SI unit of the channel].

    Returns
    -------
    dict
        Factors on the residuals [-].
    """
    out = {}
    for c in data.channels:
        f = np.full(len(data.t[c]), fl.get(c, 0.0))
        for name, masks in ph.items():
            if c in masks:
                f[masks[c]] = localise.phase_floor(fl, name, c)
        out[c] = data.sigma[c] / np.sqrt(data.sigma[c] ** 2 + f**2)
    return out


def choose(data: Data, tau0, names=None) -> tuple[str | None, dict]:
    """The correction localisation points to: the one whose linearised step removes the largest
    share of the nominal residual (:func:`~apogee_ctl.identify.localise.screen`).

    Parameters
    ----------
    data : Data
        The log on the model's clock (:func:`~apogee_ctl.identify.fit.prepare`).
    tau0 : array_like
        Clock offset of the nominal fit [s], as a 1-vector.
    names : sequence of str, optional
        Corrections considered (default: all of :data:`CORRECTIONS` the log can show).

    Returns
    -------
    tuple
        ``(name or None, {name: share of the nominal chi-square removed [-]})``.
    """
    effs = {n: correction_effect(data.model, n) for n in (names or CORRECTIONS)}
    effs = {n: e for n, e in effs.items() if e.applicable(data.channels, data.brakes_used)}
    shares = localise.screen(data, list(effs.values()), tau0)
    shares = {n: shares.get(e.name, 0.0) for n, e in effs.items()}
    best = max(shares, key=shares.get, default=None)
    return best, shares


class _ModelCandidate:
    """A correction of the model (:data:`CORRECTIONS`): fitted through the roll-out."""

    baseline = 1.0

    def __init__(self, data, name, tau0, wts, knots=None):
        self.data, self.name, self.tau0, self.wts = data, name, tau0, wts
        self.corr = CORRECTIONS[name]
        self.effect = correction_effect(data.model, name, knots)
        self.ev = Evaluator(data, (self.effect,))
        self.knots = np.asarray(correction_knots(data.model.cfg, data.model.motor, name) if knots is None else knots)
        self.display = self.corr.display
        self.against, self.quantity, self.table, self.column = (self.corr.variable, self.corr.quantity,
                                                                 self.corr.table, self.corr.column)
        self.what = f"a {name} correction against {self.corr.variable.split(' [')[0]}"

    def fit(self, mask=None, x0=None):
        return fit_correction(self.data, self.effect, self.tau0, mask, x0, self.wts)

    def job(self, mask=None, x0=None):
        return correction_job(self.data, self.effect, self.tau0, mask, x0, self.wts)

    def predict(self, theta):
        return self.ev.predict(theta)

    def late_residuals(self, theta, late):
        return self.ev.residuals(theta, late)[0]

    def apogee(self, theta, apogee_of, nominal_apogee):
        return apogee_of(self.ev, theta)


class _ResponseCandidate:
    """A logged channel's own response (:mod:`~apogee_ctl.identify.response`): linear in its weights."""

    baseline = 0.0

    def __init__(self, data, channel, tau0, pred0, wts):
        self.data, self.channel, self.tau0, self.pred0, self.wts = data, channel, tau0, pred0, wts
        self.name = f"{channel}_response"
        self.knots = np.asarray(response.DELAYS_S)
        self.display = 1.0
        self.against, self.quantity = "delay [s]", f"share of the logged {channel} that old"
        self.table, self.column = None, "delay_s"
        self.what = f"a lag of the logged {channel} (a response over {response.DELAYS_S[-1]:g} s)"
        self.prior = _prior_rows(len(self.knots))
        nom = Evaluator(data, ())
        self._r = {c: (pred0[c][0] - data.y[c]) / data.sigma[c] for c in data.channels}
        self._nom = nom

    def job(self, mask=None, x0=None):
        return self.fit(mask, x0)
        yield   # a job that asks for no roll-out: solved at once

    def fit(self, mask=None, x0=None):
        w, cov, chi2_c, df, self._A = response.fit_response(self.data, self.channel, self.pred0, self.prior, mask, self.wts)
        sel = {c: (slice(None) if mask is None else mask[c]) for c in self.data.channels}
        chi2 = chi2_c + sum(float(self._r[c][sel[c]] @ self._r[c][sel[c]]) for c in self.data.channels if c != self.channel)
        return np.concatenate([w, self.tau0]), cov, "solved (linear least squares)", True, chi2, df

    def predict(self, theta):
        out = dict(self.pred0)
        y, dy = self.pred0[self.channel]
        out[self.channel] = (y + self._A @ theta[:len(self.knots)], dy)
        return out

    def late_residuals(self, theta, late):
        pred = self.predict(theta)
        return np.concatenate([((pred[c][0] - self.data.y[c]) / self.data.sigma[c])[late[c]] for c in self.data.channels])

    def apogee(self, theta, apogee_of, nominal_apogee):
        if self.channel != "altitude_agl":
            return nominal_apogee
        return nominal_apogee - float(np.sum(theta[:len(self.knots)] * response.G_APOGEE * self.knots**2 / 2))


def _candidates(data, tau0, pred0, wts, names):
    out = {}
    for n in CORRECTIONS:
        if (names is None or n in names) and correction_effect(data.model, n).applicable(data.channels, data.brakes_used):
            out[n] = _ModelCandidate(data, n, tau0, wts)
            if n == "drag":
                out["drag between"] = _ModelCandidate(data, n, tau0, wts, DRAG_KNOTS_BETWEEN)
    for c in response.CHANNELS:
        if c in data.channels and (names is None or f"{c}_response" in names):
            out[f"{c}_response"] = _ResponseCandidate(data, c, tau0, pred0, wts)
    return out


def extension(data: Data, tau0, pred0, ph, fl, masks, apogee_of, meas, err0, ref=None, name=None) -> dict:
    """Fit, judge and describe the correction the residual points to (the JSON ``extension``).

    Parameters
    ----------
    data : Data
        The log on the model's clock (:func:`~apogee_ctl.identify.fit.prepare`).
    tau0 : array_like
        Clock offset of the nominal fit [s], as a 1-vector.
    pred0 : dict
        The nominal model's predictions (:meth:`~apogee_ctl.identify.fit.Evaluator.predict`).
    ph : dict
        ``{phase: {channel: mask}}`` of :func:`~apogee_ctl.identify.localise.phases`.
    fl : dict
        ``{channel: RMS}`` floor [SI unit of the channel].
    masks : sequence of tuple
        ``(early, late)`` channel masks per held-out split.
    apogee_of : callable
        ``apogee_of(evaluator, theta) -> apogee [m]`` as the log's altimeter reads it.
    meas : float or None
        Measured apogee [m].
    err0 : float or None
        Nominal held-out apogee error [m].
    ref : dict, optional
        The library's named answer the correction must beat: ``name``, ``pred`` (its predictions),
        ``chi2`` (whole flight), ``k`` (its parameters, the clock's included), ``chi2_late``
        (held-out, summed over the splits), ``abs_err`` (mean held-out |apogee error| [m]).
    name : str, optional
        The correction to fit: ``drag``, ``thrust``, ``brake`` or ``<channel>_response``
        (default: each that applies, the best by ``chi2 + df ln N``).

    Returns
    -------
    dict
        The JSON ``extension``: the variable and why, the correction with its 95 % band [-],
        the criteria, held-out figures [m], and whether it is accepted.
    """
    wts = floor_weights(data, ph, fl) if FLOOR_WEIGHTED else None
    nom = Evaluator(data, ())
    try:
        cands = _candidates(data, tau0, pred0, wts, None if name is None else [name])
        if not cands:
            return {"status": "no correction applies to this log"}
        model_names = [n for n in cands if n in CORRECTIONS]
        shares = choose(data, tau0, model_names)[1] if model_names else {}
        # the screen orders the variables; the regularised fits decide, each charged for its
        # effective degrees of freedom (one linearised step of any of them may remove most of a
        # large residual: the screen alone does not tell drag from thrust)
        order = sorted(cands, key=lambda c: -shares.get(cands[c].name, 0.0))
        # chi-square + df ln N (BIC, noise units)
        fits = {c: (f, f[4] + f[5] * math.log(data.n)) for c, f in zip(order, run_jobs([cands[c].job() for c in order]))}
        chosen = min(fits, key=lambda c: fits[c][1])
        cand = cands[chosen]
        theta, cov, status, ok, chi2, df = fits[chosen][0]
        pred = cand.predict(theta)
        nominal_apogee = apogee_of(nom, tau0)
    except SolverError as exc:
        return {"status": f"failed: {exc}"}
    n = len(cand.knots)
    ref_pred = pred0 if ref is None else ref["pred"]
    above, where = localise.explained(data, ref_pred, pred, ph, fl)
    # charged for its degrees of freedom, as the library's effects are (BIC)
    r_nom, _ = nom.residuals(tau0)
    chi2_ref, k_ref = (float(r_nom @ r_nom), 1) if ref is None else (ref["chi2"], ref["k"])
    s2 = chi2 / max(data.n - df, 1)
    lr = (chi2_ref - chi2) / s2
    charge = max(df - k_ref, 0.0) * math.log(data.n)
    grid = np.linspace(cand.knots[0], cand.knots[-1], 25)
    H = hat_matrix(cand.knots, grid)
    C = cov[:n, :n]
    band = 1.959964 * np.sqrt(np.maximum(np.einsum("ij,jk,ik->i", H, C, H), 0.0))
    factor = cand.baseline + H @ theta[:n]
    per = []
    try:
        early_fits = run_jobs([cand.job(early, theta) for early, _ in masks])
    except SolverError as exc:
        return {"status": f"held-out fit failed: {exc}", "variable": cand.name}
    for (early, late), fe in zip(masks, early_fits):
        try:
            th_e = fe[0]
            r1 = cand.late_residuals(th_e, late)
            r0, _ = nom.residuals(tau0, late)
            ap = cand.apogee(th_e, apogee_of, nominal_apogee)
        except SolverError as exc:
            return {"status": f"held-out fit failed: {exc}", "variable": cand.name}
        per.append({"chi2_late_before": float(r0 @ r0), "chi2_late_after": float(r1 @ r1),
                    "chi2_late_floor": localise.floor_chi2(data, fl, late), "apogee_m": ap,
                    "apogee_error_m": None if meas is None else ap - meas})
    if isinstance(cand, _ResponseCandidate):
        cand.fit()   # its sensitivities back on the whole flight
    late = sum(p["chi2_late_after"] for p in per)
    late_ref = sum(p["chi2_late_before"] for p in per) if ref is None else ref["chi2_late"]
    late_floor = sum(p["chi2_late_floor"] for p in per)
    err = None if meas is None else float(np.mean([p["apogee_error_m"] for p in per]))
    abs_err = None if meas is None else float(np.mean([abs(p["apogee_error_m"]) for p in per]))
    abs_ref = None if err0 is None else (abs(err0) if ref is None or ref.get("abs_err") is None else ref["abs_err"])
    criteria = {"above_floor": above > 1.0, "dof_charge": lr > charge,
                "heldout_beyond_floor": late_ref - late > late_floor,
                "heldout_apogee_not_worse": abs_err is None or abs_ref is None or abs_err <= abs_ref}
    accepted = bool(ok and all(criteria.values()))
    disp = cand.knots * cand.display
    at = cand.baseline + theta[:n]
    shape = ", ".join((f"x{v:.3f} at {x:.3g}" if cand.baseline == 1.0 else f"{v:.3f} at {x:.3g} s") for x, v in zip(disp, at))
    lead = "no library effect" if ref is None else f"the library's {ref['name']} leaves a structured residual"
    than = "" if ref is None else f" better than {ref['name']}"
    failed = ", ".join(k.replace("_", " ") for k, v in criteria.items() if not v) or "not converged"
    summary = (f"{lead}; {cand.what} of this shape explains it{than}: {shape} "
               f"({above:.1f} x the model's accuracy, {where})" if accepted else
               f"{lead}; {cand.what} does not explain it{than} ({shape}; {above:.2f} x the floor; fails: {failed})")
    return {"variable": cand.name, "layout": chosen, "against": cand.against, "quantity": cand.quantity, "baseline": cand.baseline,
            "screen": shares, "criterion_by_variable": {c: v[1] for c, v in fits.items()},
            "reference": "nominal" if ref is None else ref["name"], "accepted": accepted,
            "summary": summary, "criteria": criteria, "table": cand.table, "column": cand.column,
            "knots": disp.tolist(), "factor_at_knots": [float(v) for v in at],
            "weights": [float(w) for w in theta[:n]], "grid": (grid * cand.display).tolist(), "factor": factor.tolist(),
            "band95": band.tolist(), "above_floor": above, "above_floor_where": where, "status": status,
            "lr": lr, "df": df, "dof_charge": charge, "chi2": chi2, "chi2_reference": chi2_ref,
            "chi2_late": late, "chi2_late_reference": late_ref, "chi2_late_floor": late_floor,
            "clock_offset_s": float(theta[-1]), "heldout": per, "heldout_apogee_error_m": err,
            "heldout_apogee_abs_error_m": abs_err, "heldout_apogee_abs_error_reference_m": abs_ref,
            "heldout_apogee_error_before_m": err0,
            "params": {f"{cand.name}_{i}": float(w) for i, w in enumerate(theta[:n])}}
