"""Practical relevance: what an explanation does at this flight, in metres of apogee against the
band that would not matter (the model's apogee accuracy on other rockets), and the altitude
channel's gain against the day's air. Used by :func:`~apogee_ctl.identify.select.identify` to say
``cause``, ``negligible`` or ``undecided``."""
from __future__ import annotations

import math
import numpy as np

from apogee_ctl.errors import SolverError
from apogee_ctl.model.dynamics import day_scale
from apogee_ctl.model.simulate import simulate
from .effects import REGISTRY
from .fit import Data, Evaluator, Fit
from . import localise
from .result import Candidate, Nominal

__all__ = ["APOGEE_BAND_M", "APOGEE_BAND_SHARE", "apogee_band", "fit_flight", "relevance"]

APOGEE_BAND_M = 3.0      #: an airframe effect that moves this flight's apogee less than this is negligible [m] ...
APOGEE_BAND_SHARE = 1.2e-2  #: ... or this share of the apogee, if larger (the model's apogee accuracy on ten other rockets: 0.04-1.16 %, tests/calibrate_floor.py)


def fit_flight(data: Data, ev: Evaluator, theta):
    """The flight of a fit's parameters to apogee, the logged brakes through its effects' filters.

    Parameters
    ----------
    data : Data
        The prepared log.
    ev : Evaluator
        The fitted combination of effects.
    theta : array_like
        Its parameters [each in its unit], the nuisances last.

    Returns
    -------
    FlightResult
        The simulated flight (``apogee_agl_m`` [m] and the rest).
    """
    res = simulate(data.model, ev.params(theta), dt=data.dt, dt_coast=None, brake=data.brake_schedule(ev.brake(theta)) if data.brakes_used or
                   any(e.brake_filter for e in ev.effects) else None)
    return res


def apogee_band(apogee_m: float, floor_altitude_m: float | None = None) -> float:
    """The airframe's negligible band at this flight [m]: :data:`APOGEE_BAND_SHARE` of the apogee (the
    model's apogee accuracy on other rockets), narrowed in proportion where the altitude floor is
    stated below the default (a model validated more closely, :mod:`~apogee_ctl.identify.localise`),
    and at least :data:`APOGEE_BAND_M`.

    Parameters
    ----------
    apogee_m : float
        Nominal apogee [m].
    floor_altitude_m : float, optional
        The altitude floor in use [m RMS]; the default's when None.

    Returns
    -------
    float
        Half-width of the band [m].
    """
    default = localise.FLOOR_ALTITUDE_SHARE * apogee_m
    share = 1.0 if not floor_altitude_m or default <= 0 else min(1.0, floor_altitude_m / default)
    return max(APOGEE_BAND_M, APOGEE_BAND_SHARE * apogee_m * share)


def _is_sensor(name: str) -> bool:
    eff = REGISTRY[name]
    return eff.sensor is not None or "filter" in eff.extra


def _apogee_half_width(nom: Nominal, chosen: Candidate, effects, theta, apogee_m: float) -> float | None:
    """Half-width [m] of the apogee's 95 % interval from the parameters of ``effects`` (each
    :class:`Effect` with its values in ``theta``, the clock last): the apogee flown with each
    parameter at the ends of its 95 % interval (inside its bounds), the others at their fit, the
    larger change of each, added in quadrature. None when a flight at an end fails."""
    data, i0, total = nom.data, 0, 0.0
    ev = Evaluator(data, tuple(effects))
    for e in effects:
        for j, pname in enumerate(e.params):
            lo_b, hi_b = e.bounds[j]
            worst = 0.0
            for end in chosen.ci95.get(pname, (theta[i0 + j], theta[i0 + j])):
                th = np.array(theta, float)
                th[i0 + j] = min(max(float(end), lo_b), hi_b)
                try:
                    worst = max(worst, abs(fit_flight(data, ev, th).apogee_agl_m - apogee_m))
                except SolverError:
                    return None
            total += worst**2
        i0 += e.k
    return math.sqrt(total)


def _consequence(chosen: Candidate, names, d: float, band: float, half: float | None = None) -> tuple:
    """The apogee change ``d`` [m] of the effects ``names`` of ``chosen``, its interval and its
    verdict against the band ``band`` [m]. The interval is ``d +- half`` (the apogee flown at the
    parameters' 95 % ends, :func:`_apogee_half_width`) or, without it, scaled linearly from the
    parameters' relative intervals (a parameter at its neutral value, one of wind's two
    components, then widens it without bound: hence the flights)."""
    if half is not None:
        lo, hi = d - half, d + half
    else:
        rel = 0.0
        for e in names:
            eff = REGISTRY[e]
            for pname, neutral in zip(eff.params, eff.neutral):
                v, (lo, hi) = chosen.params[pname], chosen.ci95[pname]
                if abs(v - neutral) > 1e-12:
                    rel = max(rel, (hi - lo) / 2 / abs(v - neutral))
        lo, hi = sorted((d * (1 - rel), d * (1 + rel)))
    verdict = "cause" if (lo > band or hi < -band) else "negligible" if (-band <= lo and hi <= band) else "undecided"
    return lo, hi, verdict


def _height_gain_of_air(nom: Nominal, chosen: Candidate, spread_K: float) -> dict | None:
    """The altitude channel's gain alone (``altimeter_scale``) against the gain the day's air gives
    within its stated spread: a barometric altimeter converts pressure to height with an assumed
    temperature, so a day ``dT`` warmer than the rocket file's reads ``dT / T`` [-] high (the
    instruments stage's height gain has the same prior). A gain whose interval lies inside
    ``+-spread_K / T_site`` is the day's air, not the altimeter (negligible: the flight computer's
    own air estimate takes it up); one that straddles it is undecided (a sounding decides); one
    outside is the altimeter's. None when the chosen explanation is not the gain alone."""
    if tuple(chosen.effects) != ("altimeter_scale",) or "altimeter_scale" not in chosen.ci95:
        return None
    atm = nom.data.model.atmosphere
    T_site = float(atm.temperature(0.0))
    k_air = 1.0 / float(day_scale(atm, max(spread_K, 0.0))) - 1.0     # the model's own day: dT / T_site
    k = float(chosen.params["altimeter_scale"])
    lo, hi = (float(v) for v in chosen.ci95["altimeter_scale"])
    inside = -k_air <= lo and hi <= k_air
    verdict = "cause" if (lo > k_air or hi < -k_air) else "negligible" if inside else "undecided"
    what = {"negligible": "within", "undecided": "straddling", "cause": "outside"}[verdict]
    text = (f"altimeter_scale ({k:+.4f} [{lo:+.4f}, {hi:+.4f}]): the altitude channel's gain {what} what the "
            f"day's air gives for +-{spread_K:g} K at {T_site:.0f} K (+-{k_air:.4f}, a day {k * T_site:+.1f} K off "
            "the file's)")
    return {"verdict": verdict, "text": text, "gain_of_air": k_air,
            "decide": "a sounding of the day's air (or a GPS height) would tell the altimeter from the air"}


def relevance(nom: Nominal, chosen: Candidate, apogee_after_m: float, fit: Fit | None = None,
               temp_spread_K: float = 5.0) -> dict:
    """What the chosen explanation does at this flight: metres of apogee, with the interval its
    parameters' 95 % intervals give (linearly), against the negligible band; and the same for each
    airframe effect of a pair alone (``members``: each effect named must lie outside the band on its
    own, or it is negligible beside the other). The altitude channel's gain alone is judged against
    the day's air within ``temp_spread_K`` (:func:`_height_gain_of_air`).

    Parameters
    ----------
    nom : Nominal
        The nominal model aligned to the log (its flight, floor and data).
    chosen : Candidate
        The chosen explanation.
    apogee_after_m : float
        Its apogee [m].
    fit : Fit, optional
        Its fit (the parameters' intervals flown to apogee); the intervals scaled linearly when None.
    temp_spread_K : float
        Spread of the site's air temperature [K].

    Returns
    -------
    dict
        ``apogee_change_m`` [m], ``apogee_change_ci95_m`` [m], ``band_m`` [m], ``verdict``, ``members`` (each
        airframe effect of a pair alone), ``text``, ``decide`` and, for the altitude's gain alone,
        ``gain_of_air`` [-].
    """
    ap0 = nom.result.apogee_agl_m
    band = apogee_band(ap0, getattr(nom, "floor", {}).get("altitude_agl"))
    d = apogee_after_m - ap0
    half = None if fit is None else _apogee_half_width(nom, chosen, fit.effects, fit.theta, apogee_after_m)
    lo, hi, verdict = _consequence(chosen, chosen.effects, d, band, half)
    if chosen.effects and all(_is_sensor(e) for e in chosen.effects):
        verdict = "cause"     # a sensor's effect is judged by the instruments' band, not the apogee's
    members = {}
    air = [e for e in chosen.effects if not _is_sensor(e)]
    if fit is not None and len(air) >= 2:
        data, i0 = nom.data, 0
        for e in fit.effects:
            if e.name in air:
                ev1 = Evaluator(data, (e,))
                th1 = np.concatenate([fit.theta[i0:i0 + e.k], fit.nuisance_theta])
                d1 = fit_flight(data, ev1, th1).apogee_agl_m - ap0
                half1 = _apogee_half_width(nom, chosen, (e,), th1, ap0 + d1)
                lo1, hi1, v1 = _consequence(chosen, (e.name,), d1, band, half1)
                members[e.name] = {"apogee_change_m": d1, "apogee_change_ci95_m": [lo1, hi1], "verdict": v1}
            i0 += e.k
        if members and len(members) == len(chosen.effects):
            # the pair's interval from its members' (linearly, as independent): a well-determined
            # effect's interval is not widened by its small partner's relative uncertainty
            half = math.sqrt(sum(((m["apogee_change_ci95_m"][1] - m["apogee_change_ci95_m"][0]) / 2) ** 2
                                 for m in members.values()))
            lo, hi = d - half, d + half
            # and each effect judged on its own: two large effects whose apogees cancel are two
            # causes (each matters to a controller), not a negligible pair
            each = [m["verdict"] for m in members.values()]
            verdict = "cause" if "cause" in each else "negligible" if all(v == "negligible" for v in each) else "undecided"
    vals = ", ".join(f"{k} {v:.4g}" for k, v in chosen.params.items())
    text = f"{chosen.name} ({vals}): {d:+.1f} m at apogee [{lo:+.1f}, {hi:+.1f}] against a band of +-{band:.1f} m"
    decide = ("a longer flight, a second flight or a channel of another kind (an accelerometer beside a "
              "barometer) would narrow the interval")
    if chosen.effects and all(_is_sensor(e) for e in chosen.effects):
        text = (f"{chosen.name} ({vals}): the logged channels' error, the flight itself unchanged ({d:+.1f} m at "
                f"apogee): judged by its significance, not by the apogee's band of +-{band:.1f} m")
    gain = _height_gain_of_air(nom, chosen, temp_spread_K)
    if gain is not None:
        verdict, text, decide = gain["verdict"], gain["text"], gain["decide"]
    return {"apogee_change_m": d, "apogee_change_ci95_m": [lo, hi], "band_m": band, "verdict": verdict,
            "members": members, "text": text, "decide": decide,
            **({} if gain is None else {"gain_of_air": gain["gain_of_air"]})}
