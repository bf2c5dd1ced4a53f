"""The answer per fit window, and whether it holds across them.

A cause read from a log should not depend on how much of the flight it was read from. The
identification is run again on the early part of the flight only (the first 50, 60, 70 % of the
time to apogee by default, the windows of the held-out test), each window on its own: its own
candidate sweep, floor judgement, pairs and held-out test inside the window, the measured apogee
held out. The answer is *stable* when every window names the same cause and each fitted value
lies inside every other window's 95 % interval; otherwise the verdict says which windows differ
and how, and which phases of the flight each window holds (an effect of the braking phase cannot
show in a window that ends before the brakes open).
"""
from __future__ import annotations

from dataclasses import dataclass, field


from apogee_ctl.jsonsafe import json_safe
from .cut import truncated, window_base
from .fit import Data

__all__ = ["APOGEE_MISS_FLOORS", "WINDOWS", "Window", "Stability", "truncated", "same_explanation", "stability", "identify_windows"]

WINDOWS = (0.5, 0.6, 0.7)  #: fit windows [share of the time from lift-off to apogee]
APOGEE_MISS_FLOORS = 5.0  #: a window whose apogee misses the measured one by more altitude floors is not stable


@dataclass(frozen=True)
class Window:
    """The answer read from one fit window.

    ``apogee_m`` is the window's model's apogee as the log's altimeter reads it [m above the
    pad]; ``apogee_error_m`` that minus the measured apogee (the whole log's), a prediction
    from outside the window.
    """

    fraction: float
    t_end_s: float          #: end of the window [s after lift-off]
    cause: str
    effects: tuple
    significant: bool
    params: dict
    ci95: dict
    apogee_m: float
    apogee_error_m: float | None
    phases: tuple = ()      #: ``(phase, share of its samples in the window)`` over the whole flight's phases
    aliases: tuple = ()     #: ``(effect, effect)`` pairs this window cannot tell apart
    ranking: dict = field(default_factory=dict)  #: candidate -> (BIC gain, x floor, significant)

    def to_json(self) -> dict:
        """Plain-data form.

        Returns
        -------
        dict
            Plain data.
        """
        return json_safe({"fraction": self.fraction, "t_end_s": self.t_end_s, "cause": self.cause,
                          "effects": list(self.effects), "significant": self.significant, "params": self.params,
                          "ci95": self.ci95, "apogee_m": self.apogee_m, "apogee_error_m": self.apogee_error_m,
                          "phases": [list(p) for p in self.phases], "aliases": [list(a) for a in self.aliases]})


@dataclass(frozen=True)
class Stability:
    """The answers of several fit windows and the verdict on them."""

    windows: tuple
    stable: bool
    verdict: str            #: one sentence: stable, or why not
    reasons: tuple          #: each difference found (causes, values outside intervals)
    within_floor: bool = False  #: the same cause, and the windows' apogees within the model's accuracy of each other

    def to_json(self) -> dict:
        """Plain-data form (the ``windows`` of ``apogee-ctl identify --json``).

        Returns
        -------
        dict
            Plain data.
        """
        return json_safe({"windows": [w.to_json() for w in self.windows], "stable": self.stable,
                          "within_floor": self.within_floor, "verdict": self.verdict, "reasons": list(self.reasons)})


def same_explanation(a: tuple, b: tuple, aliases) -> bool:
    """Whether two causes (effect names) are the same up to effects the log cannot tell apart:
    each effect of one matched, one to one, by the same effect or an alias of it in the other.

    Parameters
    ----------
    a, b : tuple of str
        The effects of two causes.
    aliases : iterable of pairs
        ``(effect, effect)`` pairs with parallel sensitivities.

    Returns
    -------
    bool
        True when they are the same explanation of the log.
    """
    if len(a) != len(b):
        return False
    alias = {frozenset(p) for p in aliases}
    rest = list(b)
    for e in a:
        m = next((x for x in rest if x == e), None) or next((x for x in rest if frozenset((e, x)) in alias), None)
        if m is None:
            return False
        rest.remove(m)
    return True


def _label(w) -> str:
    return f"{w.fraction:.0%}"


def stability(windows, aliases=(), floor_m: float | None = None) -> tuple[bool, str, tuple, bool]:
    """Whether the windows agree: the same cause in each (or one the log cannot tell from it,
    ``aliases``), and each fitted value inside every other window's 95 % interval.

    The intervals hold the noise only; on a real flight (or any log the model was not built
    from) windows can differ beyond them by the model's own inaccuracy. Whether that matters is
    told apart: when the causes agree and the windows' apogees lie within ``floor_m`` (the
    model's altitude accuracy) of each other, the values are the same within the model's
    accuracy, and the verdict says so.

    Parameters
    ----------
    windows : sequence of Window
        The answers, in order of the window's length.
    aliases : iterable of pairs
        ``(effect, effect)`` pairs the log cannot tell apart (the windows' own are added).
    floor_m : float, optional
        The model's altitude accuracy [m RMS] (:func:`~apogee_ctl.identify.localise.floors`).

    Returns
    -------
    tuple
        ``(stable, verdict, reasons, within_floor)``.
    """
    ws = list(windows)
    alias = {frozenset(p) for p in aliases} | {frozenset(p) for w in ws for p in w.aliases}
    groups = []     # windows naming the same explanation
    for w in ws:
        g = next((g for g in groups if same_explanation(g[0].effects, w.effects, alias)), None)
        if g is None:
            groups.append([w])
        else:
            g.append(w)
    reasons = []
    if len(groups) > 1:
        reasons.append("the windows name different causes: " + ", ".join(f"{_label(w)} {w.cause}" for w in ws))
        main = max(groups, key=lambda g: (len(g), max(w.fraction for w in g)))
        cause = main[-1].cause
        for g in groups:
            if g is main:
                continue
            for w in g:
                reasons.append(_why_other(w, cause))
    else:
        for a in ws:
            for b in ws:
                if a is b:
                    continue
                for k, v in a.params.items():
                    if k not in b.ci95:
                        continue
                    lo, hi = b.ci95[k]
                    if not lo <= v <= hi:
                        reasons.append(f"{k} {v:.4g} ({_label(a)}) outside the {_label(b)} window's 95 % interval "
                                       f"[{lo:.4g}, {hi:.4g}]")
    names = ", ".join(_label(w) for w in ws)
    causes = sorted({w.cause for w in ws})
    what = (f"{causes[0]} in every window" if len(causes) == 1 else
            f"{' or '.join(causes)} (the same explanation on this log: {_alias_text(ws, alias)})")
    spread = max(w.apogee_m for w in ws) - min(w.apogee_m for w in ws)
    within = len(groups) == 1 and floor_m is not None and spread <= floor_m
    if reasons and within:
        return False, (f"within the model's accuracy across the {names} fit windows: {what}, their apogees within "
                       f"{spread:.1f} m of each other (the model's accuracy: {floor_m:.1f} m RMS), though not inside "
                       f"each other's 95 % intervals, which hold the noise only: " + "; ".join(reasons)), tuple(reasons), True
    if reasons:
        return False, f"not stable across the {names} fit windows: " + "; ".join(reasons), tuple(reasons), False
    miss = [w for w in ws if w.apogee_error_m is not None and floor_m is not None
            and abs(w.apogee_error_m) > APOGEE_MISS_FLOORS * floor_m]
    if miss:
        what_miss = ", ".join(f"{_label(w)} {w.apogee_error_m:+.1f} m" for w in miss)
        return False, (f"unexplained across the {names} fit windows: {what} but the windows miss the measured apogee "
                       f"by more than {APOGEE_MISS_FLOORS:g} x the model's accuracy ({what_miss})"), \
            (f"apogee missed: {what_miss}",), False
    if causes == ["none"]:
        return True, f"stable across the {names} fit windows: none in every window", (), True
    return True, (f"stable across the {names} fit windows: {what}, each value inside the other windows' 95 % "
                  "intervals"), (), floor_m is None or spread <= floor_m


def _alias_text(ws, alias) -> str:
    used = {e for w in ws for e in w.effects}
    return ", ".join(" or ".join(sorted(p)) for p in alias if p <= used) or "aliases"


def _why_other(w, cause: str) -> str:
    """Why a window names another cause than the others: how it ranks theirs, and how much of
    the flight it holds."""
    held = ", ".join(f"{p} {share:.0%}" for p, share in w.phases if 0.0 < share < 0.999)
    where = f" (it holds part of the flight: {held})" if held else ""
    if cause in w.ranking:
        bic, above, sig = w.ranking[cause]
        own = w.ranking.get(w.cause, (float("nan"),) * 3)[0]
        how = (f"fits {cause} but ranks it below {w.cause} (BIC gain {bic:.1f} against {own:.1f}, "
               f"{above:.2f} x the floor{'' if sig else ', not significant'})")
    else:
        how = f"does not fit {cause} (a pair it did not try, or an effect it pruned)"
    return f"the {_label(w)} window {how}{where}"


def _phase_shares(data: Data, t_end: float) -> tuple:
    """``((phase, share of its samples before t_end), ...)`` over the whole log's phases."""
    from apogee_ctl.model.simulate import simulate
    from .localise import phases
    nominal = simulate(data.model, dt=data.dt, dt_coast=None)
    out = []
    for label, masks in phases(data, nominal.t_rail_exit_s).items():
        n = sum(int(m.sum()) for m in masks.values())
        k = sum(int((m & (data.t[c] < t_end)).sum()) for c, m in masks.items())
        out.append((label, k / n if n else 0.0))
    return tuple(out)


def identify_windows(model, log, fractions=WINDOWS, whole=None, **kw) -> Stability:
    """Identify the cause from each fit window on its own and judge whether the answers agree.

    Parameters
    ----------
    model : FlightModel
    log : FlightLog
    fractions : sequence of float
        The windows [share of the time from lift-off to apogee], e.g. (0.5, 0.6, 0.7).
    whole : Identification, optional
        The whole flight's answer: when its cause differs from the windows' common one, the
        verdict says so (the stability itself is judged between the windows).
    **kw
        Passed to :func:`~apogee_ctl.identify.identify` (effects, channels, floor, dt, ...).

    Returns
    -------
    Stability
        Each window's answer and the verdict.
    """
    from .fit import prepare
    from .select import identify
    data = prepare(model, log, kw.get("dt", 0.01), kw.get("channels"))
    meas = data.apogee_measured_m
    out = []
    for fr in fractions:
        r = identify(model, log, fit_until=fr, **kw)
        t_end = data.t_offset + fr * (window_base(data) - data.t_offset)
        ap = r.apogee_after_as_logged_m
        out.append(Window(float(fr), float(t_end - data.t_offset), r.cause, tuple(r.effects), r.significant,
                          dict(r.params), dict(r.ci95), ap, None if meas is None else ap - meas,
                          _phase_shares(data, t_end), tuple(tuple(a["alias"]) for a in r.ambiguity),
                          {c.name: (c.bic_gain, c.above_floor, c.significant) for c in r.candidates}))
    whole_aliases = () if whole is None else tuple(tuple(a["alias"]) for a in whole.ambiguity)
    floor_m = (whole.floor if whole is not None else r.floor).get("rms", {}).get("altitude_agl")
    stable, verdict, reasons, within = stability(out, whole_aliases, floor_m)
    if whole is not None and (stable or within):
        alias = {frozenset(p) for p in whole_aliases} | {frozenset(p) for w in out for p in w.aliases}
        if whole.cause == out[-1].cause:
            verdict += "; the whole flight names it too"
        elif same_explanation(tuple(whole.effects), out[-1].effects, alias):
            verdict += (f"; the whole flight names {whole.cause}, the same explanation on this log "
                        f"({_alias_text(out + [whole], alias)})")
        else:
            verdict += f"; the whole flight names {whole.cause}"
    elif whole is not None:     # not stable: which windows, if any, name the whole flight's answer
        alias = {frozenset(p) for p in whole_aliases} | {frozenset(p) for w in out for p in w.aliases}
        agree = [_label(w) for w in out if same_explanation(tuple(whole.effects), w.effects, alias)]
        verdict += (f"; the whole flight names {whole.cause}, " +
                    (f"as the {', '.join(agree)} window{'s' if len(agree) > 1 else ''} do{'' if len(agree) > 1 else 'es'}"
                     if agree else "which no window names"))
    return Stability(tuple(out), stable, verdict, reasons, within)
