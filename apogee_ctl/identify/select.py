"""``identify(model, log)``: the nominal residuals, the candidate sweep, the cause, the gain."""
from __future__ import annotations

import dataclasses
import math
import time
from dataclasses import dataclass
from itertools import combinations

import numpy as np
from scipy import stats
from threadpoolctl import threadpool_limits
from tqdm import tqdm

from apogee_ctl.model.dynamics import FlightModel
from apogee_ctl.errors import SolverError
from apogee_ctl.model.signals import CHANNELS
from .checks import ALIAS_COS, aliases, altimeter_scale_expected, drag_buildup, parallel, residual_oscillations
from .effects import REGISTRY, Effect
from .cut import truncated
from .fit import (BRAKE_ON_RAD, CLOCK_MAX_S, CLOCK_WIDE_S, Data, Evaluator, Fit, effects_max, evaluate_many, fit_effects,
                  fit_many, prepare)
from . import localise
from .relevance import fit_flight
from .result import Candidate, Identification, Nominal
from .relevance import relevance as judge_relevance

PRUNE = localise.PRUNE_SHARE

__all__ = ["ALPHA", "HELDOUT_WORSE_SHARE", "FLOOR_STANDS_FOR", "APOGEE_TOL_M", "Candidate", "Identification", "candidates_for", "identify"]

ALPHA = 1e-3  #: family-wise false-alarm probability of naming an effect in a clean log
PAIR_MAX_ITER = 25  #: Gauss-Newton iterations of a pair fit (a single's 15 stop pairs of coupled effects early)
PAIR_MAX_EVAL = 30  #: and its model evaluations
APOGEE_TOL_M = 1.0  #: a held-out apogee prediction this much worse still counts as "not worse" [m] ...
APOGEE_FLOOR_FACTOR = 2.0  #: ... or this many altitude floors, if larger
HELDOUT_WORSE_SHARE = 0.25  #: the held-out part predicted worse than by the nominal model by less than this share of the floor's chi-square there (half the floor, RMS) still counts as "not worse" [-] (half the floor's RMS, the apogee test's own tolerance in kind; on the independent simulator's logs a burn 9 % longer, an effect of the boost alone, predicted the coast worse than the nominal by 0.007 of it: the model-form gap and the noise, not the effect)
#: what the built-in floor stands for (the source of the model's accuracy)
FLOOR_STANDS_FOR = ("the model's accuracy on other rockets: ten rockets, motors and sites against the independent "
                    "simulator (tests/calibrate_floor.py) differ by 0.14-0.80 % of apogee RMS in their worst phase and "
                    "0.04-1.16 % at apogee; on its first-compared rocket 0.06 % and 0.08 %; the real flights in models/logs "
                    "differ from their files by 0.5 % and 1.3 % at apogee (their own departures included)")


def data_units(channel: str) -> str:
    """SI unit of a fitted channel."""
    return CHANNELS[channel]


def candidates_for(data: Data, names=None) -> list[Effect]:
    """The registered effects a log can show (its channels, its brake use).

    Parameters
    ----------
    data : Data
        The log on the model's clock (:func:`~apogee_ctl.identify.fit.prepare`).
    names : sequence of str, optional
        Effect names; every registered one when None.

    Returns
    -------
    list of Effect
        Those the log can show.
    """
    effs = [REGISTRY[n] for n in (names or REGISTRY)]
    return [e for e in effs if e.applicable(data.channels, data.brakes_used)]


def _phase_masks(data: Data, nominal, u, tau: float = 0.0):
    # the samples on the model's clock (offset tau), where the brake angle flown u is
    tb = data.model.motor.burn_time_s
    out = {}
    for c in data.channels:
        t = data.t[c] + tau
        brk = np.interp(t, data.t_grid[:-1], u) > BRAKE_ON_RAD
        out[c] = {"rail": t < nominal.t_rail_exit_s, "boost": (t >= nominal.t_rail_exit_s) & (t < tb),
                  "coast": (t >= tb) & ~brk, "braking": (t >= tb) & brk}
    return out


def _rmse(data: Data, pred, phases):
    tot, ph = {}, {}
    for c in data.channels:
        e = pred[c][0] - data.y[c]
        tot[c] = float(np.sqrt(np.mean(e**2)))
        ph[c] = {k: (float(np.sqrt(np.mean(e[m] ** 2))) if m.any() else None) for k, m in phases[c].items()}
    return tot, ph


def _at_bound(f: Fit) -> bool:
    """A parameter stopped at its physical bound: the effect is not the explanation, the fit
    only leans on it."""
    i = 0
    for e in f.effects:
        for lo, hi in e.bounds:
            span = 1e-6 * (hi - lo)
            if f.theta[i] <= lo + span or f.theta[i] >= hi - span:
                return True
            i += 1
    return False


def _test(lr, k, n, n_tests):
    p = float(stats.chi2.sf(max(lr, 0.0), k))
    bic = lr - k * math.log(n)
    return p, bic, bool(bic > 0 and p < ALPHA / max(n_tests, 1))


def _better_starts(data: Data, tries) -> list:
    """For each ``(effects, starts)`` of ``tries``, the start with the lowest chi-square (the first
    if none can be evaluated), all evaluated together."""
    reqs, where = [], []
    for j, (effects, starts) in enumerate(tries):
        ev = Evaluator(data, tuple(effects))
        lo, hi = ev.bounds()
        for x in starts:
            reqs.append((ev, np.clip(x, lo, hi), None))
            where.append(j)
    best = [(starts[0], float("inf")) for _, starts in tries]
    for j, (_, x, _), res in zip(where, reqs, evaluate_many(reqs)):
        if not isinstance(res, SolverError) and float(res[0] @ res[0]) < best[j][1]:
            best[j] = (x, float(res[0] @ res[0]))
    return [b for b, _ in best]


def _check_notes(data: Data, fit: Fit | None, cands, meas, nominal=None, found=None) -> list[str]:
    """What the weather, the library's own drag build-up and the log's own sensitivities say
    about the answer."""
    out = []
    if fit is not None and nominal is not None and "drag_scale" in fit.param_dict():
        cd = drag_buildup(data.model, nominal)
        if cd is not None:
            k = fit.param_dict()["drag_scale"]
            out.append(f"drag: the file's drag table gives C_A {cd[0]:.3f} in the coast; the model's own build-up "
                       f"(Barrowman/Mandell) gives {cd[1]:.3f} for this rocket along the same flight "
                       f"({cd[1] / cd[0]:.2f} x the table); identified: drag_scale {k:.3f}, C_A {k * cd[0]:.3f}")
    if "altitude_agl" in data.channels and meas is not None and meas > 0:
        k_exp = altimeter_scale_expected(data.model, meas)
        k_fit = None if fit is None else fit.param_dict().get("altimeter_scale")
        if k_fit is not None:
            lo, hi = fit.ci_dict()["altimeter_scale"]
            verdict = ("consistent with it" if lo <= k_exp <= hi else
                       "not that: another disagreement between the sensors (or a scaled channel)")
            out.append(f"altimeter_scale: a standard-atmosphere altimeter on this day's weather would read "
                       f"{k_exp:+.2%}; the fitted {k_fit:+.2%} is {verdict}")
        elif abs(k_exp) >= 0.005:
            out.append(f"if the altitude channel is a standard-atmosphere altimeter, on this day's weather it reads "
                       f"{k_exp:+.2%} off the true height: the measured apogee {meas:.1f} m would be "
                       f"{meas / (1 + k_exp):.1f} m (not applied)")
    if fit is not None:
        from .checks import separating_measurement
        for a, b, cos in (aliases(data, fit, cands) if found is None else found):
            out.append(f"{b} acts on this log like {a} (sensitivities parallel, |cos| = {cos:.4f}): "
                       f"the data cannot tell them apart; {separating_measurement(a, b)} would")
    return out


def _align_nominal(data: Data, floor: dict | None) -> Nominal:
    """The nominal model on its best clock, its simulation, the floor and the log's phases."""
    nom = Evaluator(data, ())
    nom_fit = fit_effects(data, ())        # the nominal model, its clock aligned on the log
    if not nom_fit.success:
        raise SolverError(f"aligning the nominal model on the log failed: {nom_fit.status}")
    tau0 = nom_fit.theta
    nominal_res = fit_flight(data, nom, tau0)
    return Nominal(data, nom, tau0, nom.predict(tau0), nom_fit.chi2, nom_fit.n, nominal_res,
                    localise.floors(data, nominal_res.apogee_agl_m, floor),
                    localise.phases(data, nominal_res.t_rail_exit_s, float(tau0[-1])))


def _order_candidates(nom: Nominal, cands) -> tuple[list, dict, dict, list]:
    """Localisation before fitting: the candidates by the share of the nominal chi-square one
    linear step removes, without those that cannot reach the floor.

    Returns ``(candidates, screen, columns, pruned names)``.
    """
    data, fl = nom.data, nom.floor
    cols = {}
    screen = localise.screen(data, cands, nom.tau0, cols)
    n_min = {c: min(int(m[c].sum()) for m in nom.phases.values() if c in m and m[c].any()) for c in data.channels}
    least = PRUNE * min(n_min[c] * (fl[c] / data.sigma[c]) ** 2 for c in data.channels)
    pruned = [e.name for e in cands if screen.get(e.name, 1.0) * nom.chi2_0 < least]
    kept = sorted([e for e in cands if e.name not in pruned], key=lambda e: -screen.get(e.name, 1.0))
    return kept, screen, cols, pruned


def _sweep_singles(nom: Nominal, cands, bar) -> list[Fit]:
    """Each candidate fitted alone (with the clock), from its start and the nominal clock."""
    singles = fit_many(nom.data, [{"effects": (e,), "x0": np.concatenate([e.start, nom.tau0]), **e.extra.get("fit", {})}
                                  for e in cands])
    bar.update(len(singles))
    return singles


def _judge(nom: Nominal, f: Fit, ref_chi2: float, ref_k: int, tests: int, ref_pred=None) -> Candidate:
    """A fit as a candidate: its gain over the reference (the nominal, or the best single),
    the statistical test, and whether it explains more than the model's accuracy."""
    if not f.success:
        return Candidate(f.name, tuple(e.name for e in f.effects), f.param_dict(), f.ci_dict(), f.chi2,
                         float("nan"), float("nan"), float("nan"), 1.0, False, f.status)
    # an unconverged fit's chi-square is an upper bound: its gain is a lower bound, and it
    # is never named
    lr = (ref_chi2 - f.chi2) / max(f.s2, 1e-300)
    k = f.k - ref_k
    p, bic, screened = _test(lr, k, nom.n, tests)
    ok = f.status.startswith("converged") and not _at_bound(f)
    sig = ok and _test(lr / f.inflation, k, nom.n, tests)[2]
    # and it must explain more than the model's own accuracy somewhere in the flight
    try:
        above, where = localise.explained(nom.data, nom.pred0 if ref_pred is None else ref_pred, nom.pred_of(f),
                                          nom.phases, nom.floor)
    except SolverError:
        above, where = 0.0, ""
    return Candidate(f.name, tuple(e.name for e in f.effects), f.param_dict(), f.ci_dict(), f.chi2, lr,
                     lr - 2 * k, bic, p, sig and above > 1.0, f.status, inflation=f.inflation,
                     screened=screened and ok and above > 1.0, above_floor=above, above_floor_where=where)


def _pair_plan(nom: Nominal, singles, cand_s, order, sig_singles, cols, max_pairs: int, pair_bases: int) -> list:
    """Which pairs of singles (indices) to fit.

    Every pair among the best few singles that pass the (uncorrected) test (a pair can be far
    from both of its singles: two effects whose signs cancel in one channel), and for the two
    best singles, the partners one Gauss-Newton step from the single fit ranks highest (the
    single can be a stand-in for the true pair's partner). The bases are the best singles of
    distinct directions: a single whose sensitivity at the nominal is parallel to a better
    one's (|cos| >= ALIAS_COS: a moving average beside a lag of the same channel) is the same
    explanation on this log, so it takes no base's place (and a pair of the two could not be
    fitted apart).
    """
    data = nom.data
    bases = []
    for i in sig_singles:
        ci = cols.get(singles[i].name)
        if ci is None or all(cols.get(singles[j].name) is None or parallel(ci, cols[singles[j].name]) < ALIAS_COS
                             for j in bases):
            bases.append(i)
    plan = list(combinations(bases[:pair_bases], 2))
    for bi in bases[:2]:
        best = singles[bi]
        scores, asked = {}, {}
        for i in order:
            if i == bi:
                continue
            e2 = singles[i].effects[0]
            if best.k_effects + e2.k > effects_max(data):
                continue
            asked[i] = (Evaluator(data, best.effects + (e2,)), np.concatenate([best.effect_theta, e2.start, best.nuisance_theta]),
                        None)
        for i, res in zip(asked, evaluate_many(list(asked.values()))):
            if isinstance(res, SolverError):
                continue
            r, J = res
            g = J.T @ r
            try:
                scores[i] = float(r @ r) - float(g @ np.linalg.lstsq(J.T @ J, g, rcond=None)[0])
            except np.linalg.LinAlgError:
                continue
            if not np.isfinite(scores[i]):
                del scores[i]
        plan += [(bi, i) for i in sorted(scores, key=scores.get)[:max_pairs]]
    seen = set()
    plan = [pq for pq in plan if not (frozenset(pq) in seen or seen.add(frozenset(pq)))]
    return [(a, b) for a, b in plan if singles[a].k + singles[b].k - 2 <= effects_max(data) and not (
        singles[a].name in cols and singles[b].name in cols and
        parallel(cols[singles[a].name], cols[singles[b].name]) >= ALIAS_COS)]


def _pair_stage(nom: Nominal, singles, cand_s, cols, max_pairs: int, pair_bases: int, bar) -> tuple[list, list]:
    """Second effects, and the ranked explanations.

    Returns ``(pairs, ranked)``: the fitted pairs as ``(Fit, Candidate)`` and the explanations
    that may be named, best first (significant pairs, which beat the best single, then singles).
    """
    data = nom.data
    order = sorted(range(len(cand_s)), key=lambda i: -np.nan_to_num(cand_s[i].bic_gain, nan=-np.inf))
    sig_singles = [i for i in order if cand_s[i].screened]
    if not sig_singles:
        return [], []
    best_single = min((f for f in singles if f.success), key=lambda f: f.chi2, default=None)
    if localise.excess(data, nom.pred_of(best_single), nom.phases, nom.floor) <= 1.0:
        # the best single leaves nothing above the model's accuracy anywhere: no pair can beat it
        # by more than the floor, so none is fitted
        return [], [(singles[i], cand_s[i]) for i in sig_singles if cand_s[i].significant]
    plan = _pair_plan(nom, singles, cand_s, order, sig_singles, cols, max_pairs, pair_bases)
    bar.total = bar.total - 2 * max_pairs + len(plan)
    bar.refresh()
    tries = []
    for a, b in plan:
        if cand_s[b].bic_gain > cand_s[a].bic_gain:
            a, b = b, a
        base = singles[a]
        # from the base's fitted values with the partner at its start or, if its own single
        # fit gained (converged, inside its bounds), at that fit, whichever fits better; with
        # the budget of a pair: an unconverged pair is reported as such, never named
        own = [singles[b].effect_theta] if cand_s[b].screened else []
        tries.append((base.effects + singles[b].effects, [np.concatenate([base.effect_theta, p, base.nuisance_theta])
                                                         for p in [singles[b].effects[0].start] + own]))
    fits = fit_many(data, [{"effects": effs, "max_iter": PAIR_MAX_ITER, "max_eval": PAIR_MAX_EVAL, "x0": x0}
                           for (effs, _), x0 in zip(tries, _better_starts(data, tries))])
    # each judged against the best single of all (the lowest chi-square any single reached)
    pairs = [(f, _judge(nom, f, best_single.chi2, best_single.k, len(plan), nom.pred_of(best_single))) for f in fits]
    bar.update(len(pairs))
    ranked = sorted([(f, c) for f, c in pairs if c.significant], key=lambda fc: -fc[1].bic_gain)
    ranked += [(singles[i], cand_s[i]) for i in sig_singles if cand_s[i].significant]
    return pairs, ranked


@dataclass(frozen=True)
class _Heldout:
    """The held-out test of the ranked explanations and the one it chose."""

    splits: tuple          #: model times of the splits [s]
    masks: list            #: ``(early, late)`` sample masks per split
    err0: float | None     #: the nominal's apogee error [m]
    table: dict            #: per explanation tried: its splits and sums
    fit: Fit | None        #: the chosen explanation's fit
    chosen: Candidate | None
    apogee_error_m: float | None  #: the chosen one's mean held-out apogee error [m]
    notes: tuple


def _heldout_choice(nom: Nominal, ranked, split_fractions, max_heldout: int, bar, singles=()) -> _Heldout:
    """Held-out prediction, from several origins (rolling-origin validation: one split alone is
    a coin toss on a real flight): fit on the early part, predict the rest and the apogee; the
    first ranked explanation whose late residuals are in sum no larger (within
    :data:`HELDOUT_WORSE_SHARE` of the floor's chi-square there) and whose apogee error is on
    average no larger (within the apogee tolerance) is the cause. A pair must also beat each of its effects alone that is an
    answer of its own (``singles``: ``(Fit, Candidate)`` of the single fits; significant, and passing
    the held-out test) on the held-out part by more than the model's accuracy (late chi-square lower
    by more than a floor-sized discrepancy would leave there); where it does not, that single effect
    is the answer."""
    data = nom.data
    t_ap = data.t_apogee_measured if data.t_apogee_measured is not None else max(data.t[c][-1] for c in data.channels)
    splits = tuple(data.t_offset + fr * (t_ap - data.t_offset) for fr in split_fractions)
    masks = [({c: data.t[c] < ts for c in data.channels}, {c: data.t[c] >= ts for c in data.channels}) for ts in splits]
    meas = data.apogee_measured_m
    err0 = None if meas is None else nom.result.apogee_agl_m - meas
    chi2_late0 = []
    for (early, late), f0 in zip(masks, fit_many(data, [{"effects": (), "mask": early, "x0": nom.tau0}
                                                        for early, _ in masks])):
        r0, _ = nom.ev.residuals(f0.theta, late)
        chi2_late0.append(float(r0 @ r0))
    late_floor = sum(localise.floor_chi2(data, nom.floor, late) for _, late in masks)
    notes, heldout = [], {}
    # "no worse" within the model's own accuracy at apogee (a correct effect may undo a nominal
    # error that happened to cancel the model-form gap): at one point, twice the altitude floor
    # (an RMS over a phase: tests/calibrate_floor.py)
    tol = max(APOGEE_TOL_M, APOGEE_FLOOR_FACTOR * nom.floor.get(
        "altitude_agl", localise.FLOOR_ALTITUDE_SHARE * nom.result.apogee_agl_m))

    def held_out(f: Fit):
        """The held-out figures of fit ``f`` (None when a split's fit fails)."""
        if f.name in heldout:
            return heldout[f.name] if "splits" in heldout[f.name] else None
        ev = Evaluator(data, f.effects)
        per = []
        fits = fit_many(data, [{"effects": f.effects, "mask": early, "x0": f.theta} for early, _ in masks])
        for (early, late), ts, c0, fe in zip(masks, splits, chi2_late0, fits):
            if not fe.success:
                heldout[f.name] = {"status": fe.status}
                return None
            r_late, _ = ev.residuals(fe.theta, late)
            # compared in the log's frame: the apogee the logged altimeter would read
            g, o = ev.sensor(fe.theta, "altitude_agl")
            ap = g * fit_flight(data, ev, fe.theta).apogee_agl_m + o
            per.append({"t_split_s": float(ts - data.t_offset), "params": fe.param_dict(),
                        "chi2_late_before": c0, "chi2_late_after": float(r_late @ r_late), "apogee_m": ap,
                        "apogee_error_m": None if meas is None else ap - meas})
        h = {"splits": per, "chi2_late_before": sum(x["chi2_late_before"] for x in per),
             "chi2_late_after": sum(x["chi2_late_after"] for x in per), "chi2_late_floor": late_floor,
             "apogee_m": float(np.mean([x["apogee_m"] for x in per]))}
        if err0 is not None:
            h["apogee_error_m"] = float(np.mean([x["apogee_error_m"] for x in per]))
            h["apogee_abs_error_m"] = float(np.mean([abs(x["apogee_error_m"]) for x in per]))
        heldout[f.name] = h
        return h

    def passes(h) -> bool:
        # no worse on the held-out part within the model's accuracy: an effect acting in the boost
        # only (a longer burn, a thrust shape) predicts the coast as the nominal model does, and
        # the two differ there by the model-form gap and the noise, not by the effect
        better = h["chi2_late_after"] < h["chi2_late_before"] + HELDOUT_WORSE_SHARE * late_floor
        return better and (err0 is None or h["apogee_abs_error_m"] <= abs(err0) + tol)

    def chosen(f, c, h):
        return _Heldout(splits, masks, err0, heldout, f, Candidate(**{**c.__dict__, "heldout": h}),
                        h.get("apogee_error_m"), tuple(notes))

    by_name = {fc[1].name: fc for fc in singles}
    for f, c in ranked[:max_heldout]:
        h = held_out(f)
        bar.update()
        if h is None:
            continue
        if not passes(h):
            notes.append(f"{f.name} fits the whole flight but does not predict the held-out part "
                         f"{'and apogee ' if err0 is not None else ''}better: rejected")
            continue
        if len(f.effects) < 2:
            return chosen(f, c, h)
        # a second effect only when the pair beats each of its effects alone on the held-out part by
        # more than the model's accuracy (and predicts the apogee no worse)
        # (against the singles that are answers of their own: significant on the whole flight and
        # predicting the held-out part better than the nominal model; a pair is never dropped for
        # `none`, since an effect acting early in the flight, a sensor scale in the boost, shows
        # little on the late part)
        for e in f.effects:
            if e.name not in by_name or not by_name[e.name][1].significant:
                continue
            fs, cs = by_name[e.name]
            hs = held_out(fs)
            if hs is None or not passes(hs):
                continue
            gain = hs["chi2_late_after"] - h["chi2_late_after"]
            no_worse = err0 is None or h["apogee_abs_error_m"] <= hs["apogee_abs_error_m"] + tol
            if not (gain > late_floor and no_worse):
                notes.append(f"{f.name} does not predict the held-out part better than {fs.name} alone by more than the "
                             f"model's accuracy (late chi-square {gain:+.0f} against the floor's {late_floor:.0f}): the "
                             "second effect is not named")
                return chosen(fs, cs, hs)
        return chosen(f, c, h)
    return _Heldout(splits, masks, err0, heldout, None, None, None, tuple(notes))


def _none_note(nom: Nominal, cand_s) -> str:
    """Why no effect is named: the residual is within the model's accuracy."""
    data, fl, ap0 = nom.data, nom.floor, nom.result.apogee_agl_m
    within = ", ".join(f"{c} {fl[c]:.3g} {data_units(c)} RMS" for c in data.channels)
    alt = f", {100 * fl['altitude_agl'] / ap0:.2f} % of apogee" if "altitude_agl" in fl else ""
    best_c = max((c for c in cand_s if c.above_floor == c.above_floor), key=lambda c: c.above_floor, default=None)
    return f"none: residual within the model's accuracy ({within}{alt})" + (
        f"; the best candidate, {best_c.name}, explains {best_c.above_floor:.2f} x the floor "
        f"({best_c.above_floor_where})" if best_c is not None else "")


def _ambiguity(nom: Nominal, ho: _Heldout, cands, cand_s) -> tuple[list, tuple]:
    """The checks of the answer (weather, drag build-up, effects the log cannot tell apart) as
    notes, and the ambiguity sets with the figures of each member."""
    from .checks import ambiguity_sets
    data = nom.data
    if ho.fit is None:
        return _check_notes(data, None, cands, data.apogee_measured_m, nom.result, []), ()
    found = aliases(data, ho.fit, cands)
    return (_check_notes(data, ho.fit, cands, data.apogee_measured_m, nom.result, found),
            tuple(ambiguity_sets(data, ho.fit, cands, cand_s, found)))


def _extension(nom: Nominal, ho: _Heldout, pred1) -> dict:
    """A structured residual above the model's accuracy left by the answer (the nominal model or
    the library's cause): the correction beyond the library against it."""
    from .extend import extension as fit_extension
    data = nom.data

    def apogee_of(ev_, th):
        g, o = ev_.sensor(th, "altitude_agl")
        return g * fit_flight(data, ev_, th).apogee_agl_m + o
    ref = None if ho.chosen is None else {"name": ho.chosen.name, "pred": pred1, "chi2": ho.fit.chi2, "k": ho.fit.k,
                                          "chi2_late": ho.chosen.heldout["chi2_late_after"],
                                          "abs_err": ho.chosen.heldout.get("apogee_abs_error_m")}
    return fit_extension(data, nom.tau0, nom.pred0, nom.phases, nom.floor, ho.masks, apogee_of,
                         data.apogee_measured_m, ho.err0, ref)


def identify(model: FlightModel, log, effects=None, split_fractions=(0.5, 0.6, 0.7), progress: bool = False,
             max_pairs: int = 3, dt: float = 0.01, channels=None, max_heldout: int = 3,
             pair_bases: int = 4, floor: dict | None = None, extend: bool = True,
             fit_until: float | None = None, instruments: bool = True,
             temp_spread_K: float = 5.0) -> Identification:
    """Find what the nominal simulation gets wrong in ``log`` and which effect explains it.

    Parameters
    ----------
    model : FlightModel
    log : FlightLog
        Channels among altitude_agl, vz, accel_axial, pressure, gyro_x/y/z (fitted) and
        brake_angle (the model's input).
    effects : list of str, optional
        Candidate effect names (default: every registered effect the log can show).
    split_fractions : tuple of float
        Held-out test [-]: fit on the first fraction of the time to apogee, predict the rest; once
        from each fraction (rolling origin), the verdict on the sums and means over them.
    progress : bool
        Show a progress bar over the candidate fits (stderr).
    max_pairs : int
        Second effects fitted with each of the two best single ones (those a Gauss-Newton step
        from the single fit ranks highest).
    pair_bases : int
        Every pair among this many best significant single effects is fitted too (the best of
        distinct directions: one whose sensitivity is parallel to a better one's takes no place).
    dt : float
        RK4 step [s] of the model rollout.
    channels : list of str, optional
        Fit only these channels (e.g. leave out a sensor the model cannot describe).
    max_heldout : int
        Ranked explanations tried on the held-out test before answering ``none``.
    floor : dict, optional
        ``{channel: RMS [SI]}``: the model's accuracy, overriding the defaults and the rocket
        file's ``[identify]`` (:mod:`~apogee_ctl.identify.localise`).
    extend : bool
        When a structured residual above the floor remains, fit the non-parametric correction
        localisation points to (drag against Mach, thrust against time, brake drag against
        angle: :mod:`~apogee_ctl.identify.extend`).
    fit_until : float, optional
        Fit only the first this share of the time from lift-off to apogee [-], the measured
        apogee held out (a fit window: :mod:`~apogee_ctl.identify.windows`).
    instruments : bool
        Check the instruments by kinematics first (:mod:`~apogee_ctl.identify.instruments`) and
        fit the airframe on the channels corrected for what it names.
    temp_spread_K : float
        Spread of the site's air temperature [K] (a barometric height's gain in that check).

    Returns
    -------
    Identification

    Raises
    ------
    ModelError
        The log has no usable channel, time not increasing, brake angles out of range.
    SolverError
        The nominal model cannot be evaluated on the log.
    """

    t_start = time.perf_counter()
    # the linear algebra is of tall, thin matrices (samples x a few parameters): threads of the
    # BLAS only wait on each other (on a loaded 2-core machine they cost half the sweep's time)
    with threadpool_limits(limits=1, user_api="blas"):
        ins = None
        if instruments:
            from .instruments import check_instruments
            try:
                ins = check_instruments(model, log, temp_spread_K=temp_spread_K)
                log = ins.correct(log)
            except (ValueError, np.linalg.LinAlgError, SolverError) as exc:
                ins = None
                log = dataclasses.replace(log, notes=tuple(log.notes) + (f"instruments: the kinematic check failed ({exc})",))
        lags = ins.lag_priors() if ins is not None else ()

        def prep(**kw):
            return _handed_over(prepare(model, log, dt, channels, **kw), lags)
        data = prep()
        if fit_until is not None:
            data = truncated(data, fit_until)
        cands = _without_measured_lags(candidates_for(data, effects), data)
        bar = tqdm(total=len(cands) + 2 * max_pairs + max_heldout + 1, desc="identify", disable=not progress,
                   leave=False)
        nom = _align_nominal(data, floor)
        if abs(float(nom.tau0[-1])) >= data.clock_max_s * (1 - 1e-3):
            # the log's zero may not be lift-off: aligned once more with the bound widened and the
            # whole log (brake command too) moved by that offset; kept when the nominal model then
            # follows the log within its accuracy everywhere (the offset alone explains it), else the
            # clock stays at its bound (a faster or slower flight, not the log's zero) and is flagged
            wide = _align_nominal(prep(clock_max_s=CLOCK_WIDE_S), floor)
            shift = float(wide.tau0[-1])
            moved = prep(clock_shift_s=shift)
            if fit_until is not None:
                moved = truncated(moved, fit_until)
            nom_moved = _align_nominal(moved, floor)
            if localise.excess(moved, nom_moved.pred0, nom_moved.phases, nom_moved.floor) <= 1.0:
                data = dataclasses.replace(moved, notes=moved.notes + (
                    f"clock offset reached its bound +-{CLOCK_MAX_S} s: aligned again within +-{CLOCK_WIDE_S} s, "
                    f"the log's time moved by {shift:+.3f} s (its zero is not lift-off) and fitted from there",))
                nom = _align_nominal(data, floor)
            else:
                data = dataclasses.replace(data, notes=data.notes + (
                    f"clock offset at its bound +-{CLOCK_MAX_S} s: moving the log by {shift:+.3f} s would not bring the "
                    "nominal model within its accuracy, so the bound is kept (an effect, not the log's zero)",))
                nom = dataclasses.replace(nom, data=data)
        bar.update()
        cands, screen, cols, pruned = _order_candidates(nom, cands)
        bar.total -= len(pruned)
        singles = _sweep_singles(nom, cands, bar)
        cand_s = [_judge(nom, f, nom.chi2_0, 0, len(cands)) for f in singles]
        pairs, ranked = _pair_stage(nom, singles, cand_s, cols, max_pairs, pair_bases, bar)
        ho = _heldout_choice(nom, ranked, split_fractions, max_heldout, bar, list(zip(singles, cand_s)))
        ho = _simplest(nom, ho, list(zip(singles, cand_s)))
        bar.close()
        res = _assemble(nom, cands, cand_s, pairs, ho, screen, pruned, floor, extend, t_start,
                        list(zip(singles, cand_s)), temp_spread_K)
        return _zero_or_lag(_with_instruments(res, ins), data)


def _zero_or_lag(res: Identification, data: Data) -> Identification:
    """The answer of a one-channel log moved in time, with the reading it cannot tell from that.

    A log whose rise comes later than the model's by more than the clock's bound is moved by that
    offset (its zero is not lift-off). With one height channel, an on-board first-order filter of
    that channel (a lag of ``tau``) delays the rise alike: to first order it is a time shift, its
    second-order part (``a tau^2 / 2`` through the boost's edges: about 10 m for 0.45 s) under
    the model's accuracy. The answer says both readings, and what would tell them (an
    accelerometer's channel, whose edges the instruments stage reads, or the lift-off's time).
    A log moved later (its rise earlier than the model's) has no lag reading: a filter cannot
    advance a channel. The lag is also a reading of the instruments section, ``height_lag_s``
    ``undecided`` (the kinematics, which need a second channel, did not check it).
    """
    heights = [c for c in data.channels if c != "accel_axial"]
    off = float(res.clock_offset_s)
    if not data.clock_shift_s or len(data.channels) != 1 or not heights or off >= 0.0:
        return res
    text = (f"the log's time moved by {off:+.3f} s: its zero is not lift-off, or its one channel ({heights[0]}) lags by "
            f"about {-off:.2f} s (an on-board filter); one channel cannot tell them, an accelerometer's channel or the "
            "lift-off's time would")
    ins = res.instruments
    if ins:
        reading = {"name": "height_lag_s", "value": -off, "ci95": [None, None], "unit": "s", "band": None,
                   "speed_error_mps": None, "speed_ci95": [None, None], "verdict": "undecided",
                   "meaning": f"the fit's clock: {text}"}
        ins = {**ins, "estimates": list(ins.get("estimates", [])) + [reading],
               "summary": f"{ins.get('summary', '')}; undecided: height_lag_s {-off:.3g} s, or the log's zero "
                          f"{off:+.3g} s from lift-off (one channel cannot tell them)"}
    return dataclasses.replace(res, answer=f"{res.answer} ({text})", notes=tuple(res.notes) + (text,), instruments=ins)


LAG_HELD_SD = 1e-4  #: the prior's spread of a lag the instruments gave no finite interval: held at its value [s]


def _handed_over(data: Data, lags) -> Data:
    """``data`` whose predictions go through the lags the instruments stage named
    (:meth:`~apogee_ctl.identify.instruments.Instruments.lag_priors`): the airframe fit runs on the
    channels as the instruments read them, each lag a nuisance of every fit with the instruments'
    interval as its prior (the accelerometer's bias and scale are corrections of the log)."""
    known, held = [], []
    for name, lag, sd, chans in lags:
        chans = tuple(c for c in chans if c in data.channels)
        if chans:
            if sd <= 0.0:          # no finite interval: held at its value (a prior this narrow)
                held.append(name)
                sd = LAG_HELD_SD
            known.append((name, lag, sd, chans))
    if not known:
        return data
    note = ("instruments: the airframe fit's predictions lagged by what the instruments stage named, each fitted "
            "with its interval as a prior: " +
            ", ".join(f"{name} {lag:.3g} +- {sd:.2g} s ({', '.join(chans)})" for name, lag, sd, chans in known) +
            "".join(f"; {name} held at its value (the instruments gave it no finite interval)" for name in held))
    return dataclasses.replace(data, known_lags=tuple(known), notes=data.notes + (note,))


def _without_measured_lags(cands, data: Data) -> list:
    """The candidates without the on-board filters of a channel whose lag the instruments stage
    named and handed over (a lag is named once: a second filter of it would be its remainder)."""
    measured = {c for *_, chans in data.known_lags for c in chans}
    return [e for e in cands if e.extra.get("filter", (None,))[0] not in measured]


def _prediction_gap(nom: Nominal, fa: Fit, fb: Fit) -> float:
    """Largest RMS difference of two fits' predictions over phases and channels, in floors [-]."""
    fl = nom.floor
    pa, pb = nom.pred_of(fa), nom.pred_of(fb)
    worst = 0.0
    for ph, masks in nom.phases.items():
        for ch, m in masks.items():
            if ch in fl and fl[ch] > 0 and m.any():
                d = pa[ch][0][m] - pb[ch][0][m]
                worst = max(worst, float(np.sqrt(np.mean(d**2))) / localise.phase_floor(fl, ph, ch))
    return worst


def _simplest(nom: Nominal, ho: _Heldout, singles) -> _Heldout:
    """A pair whose predictions one of its own effects alone matches within the model's accuracy
    everywhere is that effect (the second one explains less than the floor)."""
    if ho.fit is None or len(ho.fit.effects) < 2:
        return ho
    best = None
    for f, c in singles:
        h = ho.table.get(c.name)
        if (c.name in ho.chosen.effects and c.significant and f.status.startswith("converged")
                and h is not None and "splits" in h):
            gap = _prediction_gap(nom, ho.fit, f)
            if gap < 1.0 and (best is None or gap < best[0]):
                best = (gap, f, c, h)
    if best is None:
        return ho
    gap, f, c, h = best
    note = (f"{ho.chosen.name}: {c.name} alone predicts the log within {gap:.2f} x the model's accuracy of the pair "
            f"everywhere: the second effect is not named")
    return dataclasses.replace(ho, fit=f, chosen=Candidate(**{**c.__dict__, "heldout": h}),
                               apogee_error_m=h.get("apogee_error_m"), notes=ho.notes + (note,))


def _within_spread(nom: Nominal, ho: _Heldout, cand_s, ambiguity, spread_K: float) -> list[dict]:
    """On a barometer-only log, the day's air temperature inside its stated spread that explains
    the log too (significant on its own): the answer leans on the assumed temperature, an
    ambiguity set with that input named."""
    data = nom.data
    if "pressure" not in data.channels or "altitude_agl" in data.channels or ho.chosen.name == "air_temperature":
        return []
    c = next((c for c in cand_s if c.name == "air_temperature"), None)
    if c is None or not c.significant or abs(c.params.get("air_temp_delta", math.inf)) > spread_K:
        return []
    if any("air_temperature" in a["effects"] for a in ambiguity):
        return []
    return [{"effects": ["air_temperature"], "alias": [ho.chosen.name, "air_temperature"], "cos": float("nan"),
             "figures": {"air_temperature": {"params": c.params, "ci95": c.ci95, "chi2": c.chi2}},
             "separated_by": f"a sounding of the day's air (the fitted {c.params['air_temp_delta']:+.1f} K lies within "
                             f"the site temperature's +-{spread_K:g} K spread)"}]


def _near_equal(nom: Nominal, ho: _Heldout, fits, ambiguity) -> list[dict]:
    """Explanations the model's accuracy cannot tell from the chosen one, parallel or not: each
    significant alternative whose predictions differ from the chosen one's by less than the floor
    in every phase and channel (RMS)."""
    have = {frozenset(a["effects"]) for a in ambiguity}
    out = []
    for f, c in fits:
        if (not c.significant or c.name == ho.chosen.name or frozenset(c.effects) in have
                or not f.status.startswith("converged")):
            continue
        worst = _prediction_gap(nom, ho.fit, f)
        if worst < 1.0:
            out.append({"effects": list(c.effects), "alias": [ho.chosen.name, c.name], "cos": float("nan"),
                        "figures": {c.name: {"params": c.params, "ci95": c.ci95, "chi2": c.chi2}},
                        "separated_by": f"nothing within the model's accuracy: the two predictions differ by "
                                        f"{worst:.2f} x the floor at most (near-equal, not parallel)"})
    return out


def _floor_sensitivity(nom: Nominal, cand_s, chosen, left: float, verdict: str) -> dict:
    """The decision at half and twice the floor (the floor test of each candidate and of the
    residual left recomputed; the fits are the same)."""
    out = {}
    for name, f in (("half", 0.5), ("twice", 2.0)):
        named = chosen is not None and chosen.above_floor / f > 1.0
        others = sorted(c.name for c in cand_s if c.screened is not None and c.above_floor == c.above_floor
                        and c.p_value < ALPHA and c.above_floor / f > 1.0 and c.status.startswith("converged"))
        if chosen is not None:
            v = "cause" if named else ("unexplained" if left / f > 1.0 else "none")
        else:
            v = "unexplained" if left / f > 1.0 else "none"
            if f < 1 and others:
                v = "a candidate would pass the floor: " + ", ".join(others[:3])
        out[name] = v
    base = "cause" if chosen is not None else verdict
    depends = any(v != base for v in out.values())
    out["depends"] = depends
    out["text"] = (f"the answer depends on the floor: at half of it {out['half']}, at twice {out['twice']}"
                   if depends else "the answer holds at half and twice the floor")
    return out


def _with_instruments(res: Identification, ins) -> Identification:
    """The answer with the instruments stage first."""
    if ins is None:
        return res
    named = [e for e in ins.named]
    answer = res.answer
    if named:
        answer = "instruments: " + ", ".join(f"{e.name} {e.value:.3g} {e.unit}" for e in named) + "; airframe: " + answer
    return dataclasses.replace(res, instruments=ins.to_json(), answer=answer,
                               notes=(f"instruments (kinematics only): {ins.summary()}",) + tuple(res.notes),
                               instruments_series=ins.series)


def _named_with_aliases(name: str, ambiguity) -> str:
    """The one-line answer for a library cause: the cause, and each explanation the log cannot
    tell from it with the measurement that would (ambiguity is an answer, not a footnote)."""
    alts = []
    for a in ambiguity:
        alt = "+".join(e for e in a["effects"] if e != a["alias"][0])
        if alt != name and alt not in [x for x, _ in alts]:
            alts.append((alt, a))
    if not alts:
        return name
    return name + "".join(f", or {alt} (the log cannot tell them apart, |cos| {a['cos']:.4f}; "
                          f"{a['separated_by'].split(':')[0]} would)" if a["cos"] == a["cos"] else
                          f", or {alt} (near-equal: their predictions differ by less than the model's accuracy)"
                          for alt, a in alts)


def _assemble(nom: Nominal, cands, cand_s, pairs, ho: _Heldout, screen, pruned, floor, extend: bool,
              t_start: float, singles=(), temp_spread_K: float = 5.0) -> Identification:
    """The answer: the chosen explanation (or none), its checks, ambiguity, the extension beyond
    the library, the residuals before and after, and every candidate with its held-out figures."""
    data, fl, nominal_res = nom.data, nom.floor, nom.result
    chosen = ho.chosen
    significant = chosen is not None
    if significant:
        ev = Evaluator(data, ho.fit.effects)
        theta = ho.fit.theta
        after_res = fit_flight(data, ev, theta)
        pred1 = ev.predict(theta)
    else:
        ev, theta, after_res, pred1 = nom.ev, nom.tau0, nominal_res, nom.pred0
    meas = data.apogee_measured_m
    checks, ambiguity = _ambiguity(nom, ho, cands, cand_s)
    if ho.fit is not None:
        ambiguity = tuple(ambiguity) + tuple(_near_equal(nom, ho, list(singles) + list(pairs), ambiguity))
        ambiguity = tuple(ambiguity) + tuple(_within_spread(nom, ho, cand_s, ambiguity, temp_spread_K))
    notes = list(data.notes) + list(ho.notes) + checks
    ap0 = nominal_res.apogee_agl_m
    floor_info = {"rms": fl, "apogee_share": {c: v / ap0 for c, v in fl.items() if c == "altitude_agl"},
                  "how": localise.floor_source(data, floor), "stands_for": FLOOR_STANDS_FOR}
    if not significant:
        notes.insert(0, _none_note(nom, cand_s))
    extension = {}
    if extend and localise.excess(data, pred1, nom.phases, fl) > 1.0 and "altitude_agl" in data.channels:
        extension = _extension(nom, ho, pred1)
        if extension.get("summary"):
            notes.append(extension["summary"])
    if extension.get("accepted"):
        answer = (f"{extension['variable']} correction beyond the library"
                  + ("" if not significant else f" (replaces the library's {chosen.name})"))
    elif significant:
        answer = _named_with_aliases(chosen.name, ambiguity)
    else:
        answer = "none: residual within the model's accuracy"
    left = localise.excess(data, pred1, nom.phases, fl)
    relevance = {}
    if extension.get("accepted"):
        verdict = "cause"
    elif significant:
        relevance = judge_relevance(nom, chosen, after_res.apogee_agl_m, ho.fit, temp_spread_K)
        verdict = relevance["verdict"]
        small = [e for e, m in relevance["members"].items() if m["verdict"] == "negligible"]
        if verdict == "cause" and small and any(m["verdict"] == "cause" for m in relevance["members"].values()):
            # a pair's effect whose own consequence lies inside the band is negligible, not a cause
            kept = tuple(e for e in chosen.effects if e not in small)
            keep = {p for e in kept for p in REGISTRY[e].params}
            notes.append("; ".join(f"{e} alone: {relevance['members'][e]['apogee_change_m']:+.1f} m at apogee "
                                   f"[{relevance['members'][e]['apogee_change_ci95_m'][0]:+.1f}, "
                                   f"{relevance['members'][e]['apogee_change_ci95_m'][1]:+.1f}] inside the band of "
                                   f"+-{relevance['band_m']:.1f} m" for e in small)
                         + f": negligible beside {'+'.join(kept)}, not named")
            chosen = Candidate(**{**chosen.__dict__, "name": "+".join(kept), "effects": kept,
                                  "params": {k: v for k, v in chosen.params.items() if k in keep},
                                  "ci95": {k: v for k, v in chosen.ci95.items() if k in keep}})
            relevance["negligible_members"] = small
            answer = _named_with_aliases(chosen.name, ambiguity)
        if verdict == "negligible":
            answer = f"none: {relevance['text']} (negligible; {answer} is the largest effect)"
        elif verdict == "undecided":
            answer = f"undecided: {relevance['text']}; {answer} or nothing: {relevance['decide']}"
    elif left > 1.0:
        verdict = "unexplained"
        where = max(((ph, c, math.sqrt(max(v**2 - data.sigma[c] ** 2, 0.0)) / localise.phase_floor(fl, ph, c))
                     for ph, r in localise.phase_rms(data, pred1, nom.phases).items() for c, v in r.items()
                     if fl.get(c, 0) > 0), key=lambda x: x[2], default=("", "", 0.0))
        answer = (f"unexplained: the residual is {left:.1f} x the model's accuracy; no library effect or correction "
                  f"explains it (largest in {where[1]}, {where[0]}: {where[2]:.1f} x)")
        notes[0] = answer
    else:
        verdict = "none"
    floor_info["left_excess"] = left
    floor_info["sensitivity"] = _floor_sensitivity(nom, cand_s, chosen, left, verdict)
    if floor_info["sensitivity"].get("depends"):
        notes.append(floor_info["sensitivity"]["text"])
    if ev.n_lags:
        fitted = np.asarray(theta, float)[ev.k_eff:ev.k_eff + ev.n_lags]
        notes.append("instruments' lags as the airframe fit took them (their priors beside): " + ", ".join(
            f"{name} {v:.3g} s ({lag:.3g} +- {sd:.2g})" for (name, lag, sd, _), v in zip(ev.lags, fitted)))
    clock = float(theta[-1])
    if abs(clock) >= data.clock_max_s * (1 - 1e-3):
        notes.append(f"clock offset {clock:+.3f} s is at its bound (+-{data.clock_max_s} s"
                     f"{'' if not data.clock_shift_s else f' after moving the log by {data.clock_shift_s:+.3f} s'}): the log's time zero is not "
                     f"lift-off, or the model is early/late for another reason (a slower burn, a filter lag)")
    oscillations = tuple(residual_oscillations(data, pred1, nominal_res))
    notes += [o.describe() for o in oscillations]
    # "before" is the nominal model on its own best clock (the gain is not inflated by a clock
    # chosen for the extended model)
    phases = _phase_masks(data, nominal_res, ev.brake(theta), float(theta[-1]) if ev.clock else 0.0)
    rb, rpb = _rmse(data, nom.pred0, phases)
    ra, rpa = _rmse(data, pred1, phases)
    all_c = [Candidate(**{**c.__dict__, "heldout": ho.table.get(c.name),
                          "significant": c.significant and (c.name not in ho.table or
                                                            (chosen is not None and c.name == chosen.name))})
             for c in cand_s + [c for _, c in pairs]]
    localisation = {"phase_rms_before": localise.phase_rms(data, nom.pred0, nom.phases),
                    "phase_rms_after": localise.phase_rms(data, pred1, nom.phases),
                    "signature": {k: {"share": v[0], "effect": v[1]} for k, v in localise.signatures(screen).items()},
                    "screen": screen, "pruned": pruned}
    series = {c: {"t": data.t[c] - data.t_offset, "measured": data.y[c], "before": nom.pred0[c][0],
                  "after": pred1[c][0], "unit": CHANNELS[c]} for c in data.channels}
    return Identification(
        source=data.source,
        cause=chosen.name if significant else "none",
        effects=tuple(chosen.effects) if significant else (),
        significant=significant,
        params=chosen.params if significant else {},
        ci95=chosen.ci95 if significant else {},
        noise=dict(data.sigma),
        rmse_before=rb, rmse_after=ra, rmse_phase_before=rpb, rmse_phase_after=rpa,
        apogee_measured_m=meas,
        apogee_before_m=ap0,
        apogee_after_m=after_res.apogee_agl_m,
        heldout_apogee_error_before_m=ho.err0,
        heldout_apogee_error_after_m=ho.apogee_error_m if significant else ho.err0,
        t_split_s=tuple(float(ts - data.t_offset) for ts in ho.splits),
        candidates=tuple(all_c), notes=tuple(notes),
        sweep_time_s=time.perf_counter() - t_start, clock_offset_s=data.clock_shift_s + clock,
        clock_offset_before_s=data.clock_shift_s + float(nom.tau0[-1]), oscillations=oscillations,
        apogee_after_as_logged_m=float(np.polyval(ev.sensor(theta, "altitude_agl"), after_res.apogee_agl_m)),
        floor=floor_info, localisation=localisation, ambiguity=tuple(ambiguity), extension=extension, answer=answer,
        verdict=verdict, relevance=relevance,
        apogee_standard_m=None if meas is None or meas <= 0 else meas * (1 + altimeter_scale_expected(data.model, meas)),
        series=series)
