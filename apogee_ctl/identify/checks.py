"""Checks of an identification against what the fit did not use: the day's weather, whether
the log can tell two effects apart at all, and oscillations left in the residuals compared with
the rocket's own pitch and roll frequencies (linearised from the same model)."""
from __future__ import annotations

import math
from dataclasses import dataclass, replace

import numpy as np

from apogee_ctl.model.atmosphere import Atmosphere
from apogee_ctl.model.dynamics import FlightModel
from apogee_ctl.errors import SolverError
from apogee_ctl.control.linear import OperatingPoint, linearise
from apogee_ctl.model.signals import CHANNELS
from .effects import Effect
from .fit import Data, Evaluator, Fit, effects_max

__all__ = ["ALIAS_COS", "altimeter_scale_expected", "drag_buildup", "aliases", "OSC_WINDOW_S", "OSC_POWER",
           "OSC_AMPLITUDE", "OSC_BAND_HZ", "MODE_TOL", "Oscillation", "lomb_scargle", "residual_oscillations"]

ALIAS_COS = 0.999  #: sensitivities this parallel (|cos|) make two effects indistinguishable in a log


def altimeter_scale_expected(model, height_m: float) -> float:
    """Scale error ``k`` of a barometric altimeter that converts pressure with the standard
    atmosphere (ISA, sea-level 101325 Pa and 288.15 K) on the model's day: it reads
    ``(1 + k) h`` at the true height ``h`` [m] above the pad, the pressures being those of the
    model's atmosphere (the site's weather). Cold air: k > 0 (the altimeter reads high).

    Parameters
    ----------
    model : FlightModel
    height_m : float
        Height above the pad [m] (e.g. the apogee), > 0.

    Returns
    -------
    float
        Scale error ``k`` [-].
    """
    isa = Atmosphere(0.0, None, None)
    atm = model.atmosphere
    p0, ph = float(atm.pressure(0.0)), float(atm.pressure(height_m))
    h_isa = float(isa.height_from_pressure(ph)) - float(isa.height_from_pressure(p0))
    return h_isa / height_m - 1.0


def drag_buildup(model, result) -> tuple[float, float] | None:
    """Mean axial-force coefficient C_A in the coast of ``result`` (a flight of ``model``):
    ``(the model's, the same rocket's without the file's drag tables)``, i.e. the table the
    file imposes against the library's own build-up (Barrowman/Mandell, seed section 3) along
    the same states. None when the file has no drag table (then they are the same).

    Parameters
    ----------
    model : FlightModel
        The rocket.
    result : FlightResult
        A flight of ``model``.

    Returns
    -------
    tuple of float or None
        Mean coast C_A [-] of the model and of the library's own build-up; None without a drag table
        or a coast.
    """

    cfg = model.cfg
    if cfg.aero.drag_table_power_off is None and cfg.aero.drag_table_power_on is None:
        return None
    own = FlightModel.from_config(replace(cfg, aero=replace(cfg.aero, drag_table_power_off=None,
                                                               drag_table_power_on=None)))
    coast = result.t > model.motor.burn_time_s
    n = int(coast.sum())
    if n == 0:
        return None
    t, X, U = result.t[coast], result.x[coast], result.u[:len(result.t)][coast]
    j = own.out_index("cd")
    Y = np.array(own.y.map(n)(t[None, :], X.T, U.T, result.p))
    return float(np.mean(result.series("cd")[coast])), float(np.mean(Y[j]))


def parallel(a: np.ndarray, b: np.ndarray) -> float:
    """Largest ``|cos|`` between a column of ``a`` and a column of ``b`` (weighted sensitivities
    of two effects): 1 when one parameter of each moves the residuals the same way."""
    best = 0.0
    for u in np.atleast_2d(a.T):
        for v in np.atleast_2d(b.T):
            nu, nv = np.linalg.norm(u), np.linalg.norm(v)
            if nu > 0 and nv > 0:
                best = max(best, abs(float(u @ v)) / (nu * nv))
    return best


def aliases(data: Data, fit: Fit, candidates, threshold: float = ALIAS_COS) -> list[tuple[str, str, float]]:
    """Effects the log cannot tell apart from one of ``fit``'s: ``(effect of the fit, other
    effect, |cos|)`` for each pair whose weighted sensitivities at the fitted values are
    parallel to better than ``threshold`` (one rollout per candidate).

    Parameters
    ----------
    data : Data
        The log on the model's clock (:func:`~apogee_ctl.identify.fit.prepare`).
    fit : Fit
        The chosen fit.
    candidates : sequence of Effect
        The other effects to compare with.
    threshold : float
        Smallest |cos| between sensitivities counted as parallel [-].

    Returns
    -------
    list of tuple
        ``(effect of the fit, other effect, |cos| [-])``.
    """
    chosen = {e.name for e in fit.effects}
    base = fit.effect_theta
    cols, i = {}, 0
    out = []
    for e in fit.effects:
        cols[e.name] = (i, e.k)
        i += e.k
    for c in candidates:
        c: Effect
        if c.name in chosen or fit.k_effects + c.k > effects_max(data):
            continue
        ev = Evaluator(data, fit.effects + (c,))
        try:
            _, J = ev.residuals(np.concatenate([base, c.neutral, fit.nuisance_theta]))
        except SolverError:
            continue
        jc = J[:, i:i + c.k]
        for name, (j0, k) in cols.items():
            best = parallel(J[:, j0:j0 + k], jc)
            if best >= threshold:
                out.append((name, c.name, best))
    return out


OSC_WINDOW_S = 2.0      #: length of the residual windows searched for an oscillation [s]
OSC_POWER = 0.5         #: share of a window's detrended residual variance one sinusoid must carry
OSC_AMPLITUDE = 4.0     #: ... with an amplitude of at least this many noise sigmas
OSC_BAND_HZ = (0.3, 5.0)  #: frequencies searched [Hz] (below: trends; above: the sampling)
MODE_TOL = 0.2          #: a frequency within this fraction of a model mode's is that mode


@dataclass(frozen=True)
class Oscillation:
    """A periodic residual the model leaves in one channel, and what it is (or is not).

    ``pitch_hz`` and ``roll_hz`` are the model's damped pitch (short-period) frequency and roll
    rate / 2 pi over the same span, each (first window, last window) [Hz].
    """

    channel: str
    frequency_hz: float
    amplitude: float
    t_from_s: float
    t_to_s: float
    pitch_hz: tuple
    roll_hz: tuple
    mode: str            #: "pitch", "roll" or "none"
    sample_rate_hz: float = float("nan")  #: the channel's sampling rate

    def aliases_hz(self, n: int = 2) -> tuple:
        """Frequencies [Hz] that the sampling folds onto this one: k fs -/+ f, k = 1..n.

        Parameters
        ----------
        n : int
            Folds counted [-].

        Returns
        -------
        tuple of float
            The aliases [Hz]; empty when the sample rate is unknown.
        """
        fs, f = self.sample_rate_hz, self.frequency_hz
        return tuple(v for k in range(1, n + 1) for v in (k * fs - f, k * fs + f)) if fs == fs else ()

    def describe(self) -> str:
        """One line for the notes.

        Returns
        -------
        str
            The oscillation, its frequency [Hz] and which mode (or instrument) it is.
        """
        span = f"{self.t_from_s:.1f}-{self.t_to_s:.1f} s after lift-off"
        head = (f"{self.channel} residual oscillates at {self.frequency_hz:.2f} Hz (amplitude up to "
                f"{self.amplitude:.3g} {CHANNELS.get(self.channel, '')}, {span})")
        modes = (f"model pitch {self.pitch_hz[0]:.2f}->{self.pitch_hz[1]:.2f} Hz, roll "
                 f"{self.roll_hz[0]:.2f}->{self.roll_hz[1]:.2f} Hz")
        if self.mode == "pitch":
            return f"{head}: the rocket's pitch oscillation ({modes}) seen by the sensor; no effect models it"
        if self.mode == "roll":
            return f"{head}: at the roll rate ({modes}), a sensor turning with the rocket; no effect models it"
        alias = ", ".join(f"{v:.1f}" for v in self.aliases_hz())
        alias = f" (sampled at {self.sample_rate_hz:.0f} Hz, it may be {alias} Hz folded down)" if alias else ""
        return (f"{head}: not a mode of the model ({modes}), so not flight dynamics: an instrument "
                f"artefact, e.g. a port or mounting resonance, or a faster oscillation aliased by the sampling{alias}")

    def to_json(self) -> dict:
        """Plain-data form.

        Returns
        -------
        dict
            Plain data, with the aliases [Hz].
        """
        return {**self.__dict__, "aliases_hz": list(self.aliases_hz())}


def _frequencies(fmax: float) -> np.ndarray:
    """The frequencies searched for an oscillation, up to ``fmax`` [Hz]: 600 from the band's lower end."""
    return np.linspace(OSC_BAND_HZ[0], fmax, 600)


def _trig_tables(t, f) -> tuple:
    """``cos(2 pi f t)`` and ``sin(2 pi f t)``, (frequencies, samples): a channel's once for all its windows."""
    arg = np.outer(2 * np.pi * f, t)
    return np.cos(arg), np.sin(arg)


def lomb_scargle(C, S, d) -> np.ndarray:
    """Normalised Lomb-Scargle power of ``d`` at the frequencies of the tables ``C``, ``S`` (the
    window's ``cos`` and ``sin`` of ``2 pi f t``, :func:`_trig_tables`): the share of ``d . d``
    that the least-squares sinusoid at each frequency (no offset) explains,
    ``b^T G^-1 b / d . d`` with ``b = (C d, S d)`` and ``G`` the Gram matrix of the window's
    cosine and sine. This is what ``scipy.signal.lombscargle(t, d, 2 pi f, normalize=True)``
    computes (its phase ``tau`` makes ``G`` diagonal), and it does not change when the times are
    shifted, so the tables of a whole channel serve every window of it.

    Parameters
    ----------
    C, S : ndarray
        ``cos(2 pi f t)`` and ``sin(2 pi f t)`` at the window's samples (n_f, n) [-].
    d : ndarray
        The window's detrended residual (n,) [its unit].

    Returns
    -------
    ndarray
        Normalised power (n_f,) [-], in [0, 1].
    """
    yc, ys = C @ d, S @ d
    cc, ss, cs = np.einsum("ij,ij->i", C, C), np.einsum("ij,ij->i", S, S), np.einsum("ij,ij->i", C, S)
    return (ss * yc * yc - 2.0 * cs * yc * ys + cc * ys * ys) / (cc * ss - cs * cs) / float(d @ d)


def _peak(t, r, f, tables):
    """Detrended (cubic) residual window -> (frequency [Hz], share of variance, amplitude);
    ``tables``: the window's columns of its channel's :func:`_trig_tables` at the frequencies ``f``."""
    tc = t - t.mean()
    d = r - np.polyval(np.polyfit(tc, r, 3), tc)
    var = float(np.var(d))
    if var <= 0:
        return float("nan"), 0.0, 0.0
    P = lomb_scargle(*tables, d)
    k = int(np.argmax(P))
    # amplitude of the least-squares sinusoid at the peak
    w = 2 * np.pi * f[k]
    A = np.column_stack([np.sin(w * tc), np.cos(w * tc)])
    c = np.linalg.lstsq(A, d, rcond=None)[0]
    return float(f[k]), float(P[k]), float(np.hypot(*c))


def residual_oscillations(data: Data, pred: dict, result) -> list[Oscillation]:
    """Oscillations left in the residuals ``pred - log`` after the burn, and whether each is the
    rocket's pitch or roll motion.

    Windows of :data:`OSC_WINDOW_S` (half overlapping) from burnout to the log's end: one where
    a single sinusoid carries :data:`OSC_POWER` of the detrended residual and is
    :data:`OSC_AMPLITUDE` noise sigmas high oscillates; neighbouring ones at frequencies within
    :data:`MODE_TOL` form one oscillation. Its windows' frequencies are compared with the model's
    damped pitch frequency (:func:`apogee_ctl.control.linear.linearise` on ``result``, the nominal
    flight) and roll rate at the same times. White noise never qualifies (its amplitude is
    about 1.4 sigma).

    Parameters
    ----------
    data : Data
        The log on the model's clock (:func:`~apogee_ctl.identify.fit.prepare`).
    pred : dict
        ``{channel: (prediction, its Jacobian)}`` of :meth:`~apogee_ctl.identify.fit.Evaluator.predict`.
    result : FlightResult
        The nominal flight (for the model's pitch frequency and roll rate).

    Returns
    -------
    list of Oscillation
        One per oscillation found.
    """
    model = data.model
    t_b = model.motor.burn_time_s
    out, tables = [], {}
    for c in data.channels:
        t, r = data.t[c], pred[c][0] - data.y[c]
        if len(t) < 16:
            continue
        fs = 1.0 / float(np.median(np.diff(t)))
        fmax = min(OSC_BAND_HZ[1], 0.4 * fs)
        if fmax <= 2 * OSC_BAND_HZ[0]:
            continue
        found = []
        t0 = t_b
        freqs = _frequencies(fmax)
        after = np.flatnonzero(t >= t_b)
        key = (t[after].tobytes(), fmax)
        if key not in tables:       # channels on the same clock share them
            tables[key] = _trig_tables(t[after], freqs)
        C, S = tables[key]
        while t0 + OSC_WINDOW_S <= t[-1]:
            sel = (t >= t0) & (t < t0 + OSC_WINDOW_S)
            if sel.sum() >= 16:
                cols = np.flatnonzero(sel[after])
                f, share, amp = _peak(t[sel], r[sel], freqs, (C[:, cols], S[:, cols]))
                if share >= OSC_POWER and amp >= OSC_AMPLITUDE * data.sigma[c]:
                    found.append((t0, f, amp))
            t0 += OSC_WINDOW_S / 2
        groups = []
        for w in found:
            g = groups[-1] if groups else None
            if g and w[0] - g[-1][0] <= OSC_WINDOW_S / 2 + 1e-9 and abs(w[1] / g[-1][1] - 1) <= MODE_TOL:
                g.append(w)
            else:
                groups.append([w])
        for g in groups:
            if len(g) < 2:   # one window is a coincidence more often than an oscillation
                continue
            centres = [w[0] + OSC_WINDOW_S / 2 for w in g]
            pitch, roll = [], []
            for tc in centres:
                if not (result.t[0] <= tc <= result.t[-1]):
                    continue
                lin = linearise(model, OperatingPoint.from_flight(result, tc))
                wn, zeta = lin.pitch_mode()
                pitch.append(wn * math.sqrt(max(1 - zeta ** 2, 0.0)) / (2 * math.pi))
                roll.append(abs(float(np.interp(tc, result.t, result.series("p")))) / (2 * math.pi))
            freqs = [w[1] for w in g][:len(pitch)]

            def matches(mode):
                return bool(mode) and all(abs(f / m - 1) <= MODE_TOL for f, m in zip(freqs, mode) if m > 0) \
                    and all(m > 0 for m in mode)
            kind = "pitch" if matches(pitch) else "roll" if matches(roll) else "none"
            off = data.t_offset
            out.append(Oscillation(c, float(np.median([w[1] for w in g])), float(max(w[2] for w in g)),
                                   float(g[0][0] - off), float(g[-1][0] + OSC_WINDOW_S - off),
                                   (pitch[0], pitch[-1]) if pitch else (float("nan"),) * 2,
                                   (roll[0], roll[-1]) if roll else (float("nan"),) * 2, kind, fs))
    return out


#: what would tell two effects apart, by effect pair (any order); first match wins
SEPARATES = (
    ({"wind"}, {"rail_angle"}, "a horizontal position channel (GPS): wind drifts the rocket downwind, a rail angle along the rail's heading"),
    ({"wind", "rail_angle"}, {"thrust_misalignment"}, "a gyro (pitch/yaw rates in the boost)"),
    ({"thrust_scale", "thrust_tilt"}, {"mass"}, "the rocket weighed at the pad, or an accelerometer through the whole coast"),
    ({"thrust_tilt", "thrust_warp", "burn_time"}, set(), "a static firing of the motor batch, or an accelerometer sampled fast through the burn"),
    ({"drag_scale"}, {"drag_mach"}, "a flight over another Mach range, or a measured drag curve (tunnel, CFD)"),
    ({"altimeter_scale", "altimeter_offset"}, set(), "a second altimeter or a GPS altitude"),
    ({"brake_cd0_scale", "brake_exponent", "brake_cd_angle", "brake_mach", "brake_lag"}, set(),
     "a flight with another brake schedule (several angles, steps at another speed) or a brake-angle sensor"),
    ({"altitude_lag", "altitude_average", "accel_lag", "accel_average"}, set(),
     "a second, unfiltered sensor of the same quantity, or the flight computer's filter settings"),
)


def separating_measurement(a: str, b: str) -> str:
    """The measurement that would tell effects ``a`` and ``b`` apart."""
    for g1, g2, what in SEPARATES:
        if (a in g1 and (b in g2 or (not g2 and b in g1))) or (b in g1 and (a in g2 or (not g2 and a in g1))):
            return what
    for g1, _, what in SEPARATES:
        if a in g1 or b in g1:
            return what
    return "a second independent sensor of the affected quantity (a gyro, a second altimeter, GPS)"


def _member_figures(single) -> dict | None:
    """One ambiguity member's own figures: its single fit (values, 95 % intervals, chi-square),
    with the solver's status and whether it converged: a member whose own fit did not converge
    (e.g. a wind on a log without horizontal channels, whose fit stalls) is reported as such,
    its values the fit's last iterate, not a result."""
    if single is None:
        return None
    return {"params": single.params, "ci95": single.ci95, "chi2": single.chi2, "above_floor": single.above_floor,
            "status": single.status, "converged": single.status.startswith("converged")}


def ambiguity_sets(data: Data, fit: Fit, candidates, singles, found=None) -> list[dict]:
    """Sets of effects the log cannot tell apart from the chosen ones: for each alias (parallel
    sensitivities, :func:`aliases`), the set, each member's own single fit (values, 95 %
    intervals, chi-square) and the measurement that would separate them."""
    by_name = {c.name: c for c in singles}
    out = []
    for a, b, cos in (aliases(data, fit, candidates) if found is None else found):
        members = [a, b]
        figures = {m: _member_figures(by_name.get(m)) for m in members}
        out.append({"effects": [e.name for e in fit.effects if e.name != a] + members, "alias": [a, b], "cos": cos,
                    "figures": figures, "separated_by": separating_measurement(a, b)})
    return out
