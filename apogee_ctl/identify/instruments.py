"""The instruments before the airframe: a data-compatibility check from kinematics alone.

Flight-test practice (data compatibility analysis, or flight-path reconstruction: Klein and
Morelli, *Aircraft System Identification*, ch. 10; Jategaonkar, ch. 10) checks the sensors against
each other before any aerodynamic model is fitted: the measured specific force, integrated through
the kinematic equations, must reproduce the measured height. What does not is an instrument error.

Here, with no aerodynamic model at all:

- **the pad segment** (samples before lift-off): at rest on the rail the accelerometer reads
  ``g sin(rail elevation)`` (times its scale, plus its bias) and the altitude is flat;
- **the flight**: the accelerometer's specific force ``f`` (corrected: ``(a - b) / (1 + k)``,
  on the log's clock corrected for its rate ``r``: true time = log time / (1 + r)) drives the point
  mass along the rail (``s'' = f - g sin(elevation)``) and then on a gravity turn (``v' = f - g sin
  gamma``, ``gamma' = -g cos gamma / v``, ``h' = v sin gamma``: no angle of attack, no wind; the
  rail elevation is a nuisance parameter with its spread); the reconstructed height, through the
  relative lag of the height channel against the accelerometer and the height channel's own gain
  and offset (the barometric height's gain is the day's air temperature: a nuisance with its
  spread), is compared with the measured height. The residual covariance holds the height noise
  and the accelerometer's noise integrated twice (a random walk of the reconstructed speed), so the
  intervals are those of a generalised least-squares fit;
- **the edges**: a lag of the accelerometer as a whole (its own filter plus one shared by every
  channel) shows where the specific force changes fastest, at burnout: the measured edge against
  the motor file's thrust over mass (a first-order filter, its time shift, thrust level, time
  scale and a linear drag trend fitted in a window around burnout). Together with the kinematic
  relative lag this gives each channel's total lag; the part both share is the shared lag.

A lag shared by all channels cannot be seen kinematically (the relations between filtered
signals are those between the true ones); the edge is what shows it. A log with a single channel
says which of these checks it cannot make. Nor can the log's clock rate be judged: a clock fast by
``r`` stretches both channels alike, and on the log's clock the height then obeys ``h'' = (1 - 2r)
(a - g)`` to first order, the reading of an accelerometer of scale ``2r`` and bias ``-2 r g`` (no
error at 1 g, so the pad cannot tell them either); only second-order terms (the gravity turn, the
rail) part them, too weakly for the fit's local slope, which along that line is the accelerometer
noise's under the sliding time grid. The clock is held true in the fit and reported as one reading
of the height channel's gain against the accelerometer (the day's air, an altimeter's gain and an
accelerometer's scale with its bias read the same): *undecided* among them when a gain is measured
whose clock reading is not inside the band; a true clock (GPS time) or a sounding decides it.

Each estimate has a 95 % interval and a negligible band stated in what it does: metres per second
of the flight computer's speed estimate (the accelerometer integrated, or the height
differentiated) by apogee. It is *named* when its interval lies outside the band, *negligible* when
inside, *undecided* when it straddles (with what would decide).
"""
from __future__ import annotations

import dataclasses
import math
from dataclasses import dataclass, field

import numpy as np
from scipy import linalg
from scipy.optimize import least_squares

from apogee_ctl.jsonsafe import json_safe
from apogee_ctl.logs.flightlog import Channel, FlightLog
from apogee_ctl.model.dynamics import FlightModel, day_scale
from .boost_edges import boost_template, edge_lag, rise_gap
from .fit import correlation_inflation, noise_sigma
from .kinematics import KIN_PARAMS as _KIN
from .kinematics import gravity_line, lagged, path_elevation, reconstruct, rw_covariance

__all__ = ["SPEED_BAND_MPS", "TEMP_SPREAD_K", "RAIL_SPREAD_DEG", "Estimate", "Instruments", "check_instruments",
           "reconstruct"]

SPEED_BAND_MPS = 1.0   #: an instrument error smaller than this in the flight computer's speed estimate is negligible [m/s]
TEMP_SPREAD_K = 5.0    #: spread of the site's air temperature when no sounding is given [K] (a barometric height's gain)
RAIL_SPREAD_DEG = 1.0  #: spread of the rail's elevation [deg]
N_HEIGHT_MAX = 400     #: height samples in the generalised least-squares fit (evenly thinned) [-]
Z95 = 1.959963984540054
CLOSURE_CHI2 = 1.5     #: the kinematic relation closes when the whitened height residual is at most this x its noise [-] ...
CLOSURE_PULL = 3.0     #: ... and each nuisance within this many of its spreads [-]


@dataclass(frozen=True)
class Estimate:
    """One instrument quantity, its 95 % interval, its negligible band and the verdict.

    ``speed_error_mps`` is what the value does to the flight computer's speed estimate by apogee
    [m/s] (its interval ``speed_ci95``), ``band`` the negligible band in the estimate's own unit.
    """

    name: str
    value: float
    ci95: tuple
    unit: str
    band: float
    speed_error_mps: float
    speed_ci95: tuple
    verdict: str          #: "named", "negligible", "undecided", "nuisance" or "not checked" (the kinematic relation does not close)
    meaning: str = ""     #: one line: what it is and what would decide it

    def to_json(self) -> dict:
        """Plain-data form.

        Returns
        -------
        dict
            Plain data.
        """
        return json_safe({"name": self.name, "value": self.value, "ci95": list(self.ci95), "unit": self.unit,
                          "band": self.band, "speed_error_mps": self.speed_error_mps,
                          "speed_ci95": list(self.speed_ci95), "verdict": self.verdict, "meaning": self.meaning})


@dataclass(frozen=True)
class Instruments:
    """The instruments stage of one log: what was checked, what could not be, and the verdicts."""

    channels: tuple               #: the channels it used
    estimates: tuple              #: :class:`Estimate` per quantity
    unchecked: tuple              #: what this log cannot check, one sentence each
    pad: dict                     #: the pad segment's figures (empty without one)
    residual_rms_m: float | None  #: height residual of the reconstruction [m]
    notes: tuple = ()
    series: dict = field(default_factory=dict, compare=False, repr=False)

    def get(self, name: str) -> Estimate | None:
        """The estimate of ``name`` (None when not checked).

        Parameters
        ----------
        name : str
            Quantity name.

        Returns
        -------
        Estimate or None
            The estimate.
        """
        return next((e for e in self.estimates if e.name == name), None)

    @property
    def named(self) -> tuple:
        """The estimates whose interval lies outside their negligible band."""
        return tuple(e for e in self.estimates if e.verdict == "named")

    def summary(self) -> str:
        """One line: the instrument errors named, or that none is.

        Returns
        -------
        str
            The line.
        """
        if self.named:
            return "; ".join(f"{e.name} {e.value:.4g} {e.unit} [{e.ci95[0]:.4g}, {e.ci95[1]:.4g}] "
                             f"({e.speed_error_mps:+.1f} m/s of speed by apogee)" for e in self.named)
        und = [e.name for e in self.estimates if e.verdict == "undecided"]
        unjudged = [e.name for e in self.estimates if e.verdict == "not checked"]
        if unjudged:
            return "none named" + (f"; undecided: {', '.join(und)}" if und else "") + \
                "; not checked (the kinematic relation does not close): " + ", ".join(unjudged)
        if und:
            return "none named; undecided: " + ", ".join(und)
        return "none: every checked instrument within its negligible band" if self.estimates else \
            "not checked: " + "; ".join(self.unchecked)

    def correct(self, log: FlightLog) -> FlightLog:
        """``log`` with the named accelerometer bias and scale and clock rate removed (the
        channels the airframe fit then reads); lags are not undone in the log (a deconvolution
        amplifies the noise): the airframe fit lags its predictions by them instead (:meth:`lags`).

        Parameters
        ----------
        log : FlightLog
            The log this stage checked.

        Returns
        -------
        FlightLog
            The corrected log (the same log when nothing is named), with a note per correction.
        """
        names = {e.name: e.value for e in self.named}
        if "accel_one_g_error" in names and not {"accel_bias", "accel_scale"} & set(names):
            # the error at 1 g is measured, its split into bias and scale is not: the kinematic
            # fit's own split (its best estimate) is removed, so the reading at 1 g is the measured one
            # and the boost's gain the fit's
            names.update({n: self.get(n).value for n in ("accel_bias", "accel_scale") if self.get(n) is not None})
        if not set(names) & {"accel_bias", "accel_scale", "clock_rate"}:
            return log
        b, k, r = names.get("accel_bias", 0.0), names.get("accel_scale", 0.0), names.get("clock_rate", 0.0)
        out = {}
        for c, ch in log.channels.items():
            t = np.asarray(ch.t, float) / (1 + r)
            v = np.asarray(ch.values, float)
            if c == "accel_axial":
                v = (v - b) / (1 + k)
            out[c] = Channel(t, v, ch.unit, ch.derived_from)
        note = ("instruments: corrected before the airframe fit: " +
                ", ".join(f"{n} {names[n]:.4g}" for n in ("accel_bias", "accel_scale", "clock_rate") if n in names))
        return FlightLog(log.source, out, log.liftoff_time_s, log.dropped_nan_rows, log.notes + (note,))

    def lags(self) -> tuple:
        """The named lags handed to the airframe fit: ``(channel, time constant [s])`` per channel
        with a named lag, the sum of the lags named on it (one shared by every channel, and the
        channel's own). The airframe fit's predictions of that channel go through that filter
        (:attr:`~apogee_ctl.identify.fit.Data.known_lags`), so a lag is named once, here, and not
        again by the airframe fit's lag effects.

        Returns
        -------
        tuple of (str, float)
            ``(channel, lag [s])``, channels without a named lag absent.
        """
        named = {e.name: e.value for e in self.named if e.name in ("shared_lag_s", "accel_lag_s", "height_lag_s")}
        out = []
        for c in self.channels:
            own = named.get("accel_lag_s" if c == "accel_axial" else "height_lag_s", 0.0)
            lag = max(named.get("shared_lag_s", 0.0) + own, 0.0)
            if ("shared_lag_s" in named or own) and lag > 0.0:
                out.append((c, float(lag)))
        return tuple(out)

    def lag_priors(self) -> tuple:
        """The named lags as the airframe fit's nuisance parameters: each named lag, its interval's
        spread as its prior's, and the channels it delays (one shared by every channel; a channel's
        own). The airframe fit delays each channel by the sum of the lags on it and fits them with
        its effects (:attr:`~apogee_ctl.identify.fit.Data.known_lags`): a lag the kinematics
        measured to a few per cent is not held to its point estimate, whose error would otherwise
        be left for an airframe effect to explain.

        Returns
        -------
        tuple of (str, float, float, tuple)
            ``(name, lag [s], its standard deviation [s], channels)``, in :meth:`lags`' order; the
            standard deviation 0 where the interval is not finite (the lag is then held at its value).
        """
        out = []
        for e in self.named:
            if e.name not in ("shared_lag_s", "accel_lag_s", "height_lag_s"):
                continue
            chans = tuple(c for c in self.channels if e.name == "shared_lag_s"
                          or (c == "accel_axial") == (e.name == "accel_lag_s"))
            sd = (float(e.ci95[1]) - float(e.ci95[0])) / (2 * 1.959964)
            out.append((e.name, float(e.value), sd if np.isfinite(sd) and sd > 0.0 else 0.0, chans))
        return tuple(out)

    def to_json(self) -> dict:
        """The ``instruments`` section of ``apogee-ctl identify --json``.

        Returns
        -------
        dict
            Plain data.
        """
        return json_safe({"channels": list(self.channels), "estimates": [e.to_json() for e in self.estimates],
                          "named": [e.name for e in self.named], "summary": self.summary(),
                          "lags_handed_over": [list(x) for x in self.lags()],
                          "unchecked": list(self.unchecked), "pad": self.pad,
                          "residual_rms_m": self.residual_rms_m, "notes": list(self.notes)})


def _height_channel(model: FlightModel, log):
    if log.has("altitude_agl"):
        ch = log["altitude_agl"]
        return "altitude_agl", np.asarray(ch.t, float), np.asarray(ch.values, float)
    if log.has("pressure"):
        ch = log["pressure"]
        h = np.asarray(model.atmosphere.height_from_pressure(np.asarray(ch.values, float)), float).ravel()
        return "pressure", np.asarray(ch.t, float), h
    return None, None, None


def _apogee_index(h):
    return int(np.argmax(h))


def _interval(x, se):
    return (float(x - Z95 * se), float(x + Z95 * se))


def _verdict(val, lo, hi, band) -> str:
    if lo > band or hi < -band:
        return "named"
    if -band <= lo and hi <= band:
        return "negligible"
    return "undecided"


#: what decides each nuisance, said when an accelerometer's bias or scale apart moves with it
_DECIDES = {"height_scale": "the day's air temperature (a sounding decides)",
            "rail_angle_delta": "the rail's elevation (a measured rail angle decides)"}


def _moves_within_spreads(x, cov, i: int, band: float, prior_sd: dict, names) -> str:
    """Whether the verdict on ``x[i]`` changes while a nuisance runs over its spread.

    The accelerometer's bias and scale apart rest on the height's gain (a barometric height's
    gain is the day's air temperature: a scale error ``s`` of the height reads as the
    accelerometer's scale ``s`` with bias ``-s g``, no error at 1 g) and on the gravity turn's
    second-order terms, which a small angle of attack or wind bends. What the fit's posterior
    says about the nuisance is then no better than the path's model, so the verdict is taken
    with the nuisance held at each end of its stated spread and at the file's value (the
    Gaussian conditional of the fit: mean ``x_i + S_in / S_nn (v - x_n)``, variance
    ``S_ii - S_in^2 / S_nn``); a verdict that changes (a named error changing sign included) is
    undecided, that nuisance named.

    Returns
    -------
    str
        What it moves with and what decides it; empty when the verdict holds.
    """
    def signed(m, se):
        v = _verdict(m, *_interval(m, se), band)
        return v + ("+" if m > 0 else "-") if v == "named" else v
    base = signed(x[i], math.sqrt(max(cov[i, i], 0.0)))
    out = []
    for nuis, sd in prior_sd.items():
        n = names.index(nuis)
        if not (np.isfinite(cov[n, n]) and cov[n, n] > 0.0):
            continue
        for v in (-sd, 0.0, sd):
            m = x[i] + cov[i, n] / cov[n, n] * (v - x[n])
            se = math.sqrt(max(cov[i, i] - cov[i, n] ** 2 / cov[n, n], 0.0))
            if signed(m, se) != base:
                out.append(f"it moves with {_DECIDES[nuis]} within its spread")
                break
    return "; ".join(out)


def check_instruments(model: FlightModel, log, temp_spread_K: float = TEMP_SPREAD_K,
                      rail_spread_deg: float = RAIL_SPREAD_DEG, speed_band_mps: float = SPEED_BAND_MPS) -> Instruments:
    """Check the log's instruments against each other by kinematics, before any airframe fit.

    Parameters
    ----------
    model : FlightModel
        The rocket: its rail, gravity, atmosphere (a barometer's height) and motor (the burnout
        edge); never its aerodynamics.
    log : FlightLog
        The flight log (times in s since the reader's lift-off; samples before it are the pad).
    temp_spread_K : float
        Spread of the site's air temperature [K]: the prior of the barometric height's gain.
    rail_spread_deg : float
        Spread of the rail's elevation [deg]: the prior of its delta.
    speed_band_mps : float
        Negligible band of an instrument error in the flight computer's speed estimate by
        apogee [m/s].

    Returns
    -------
    Instruments
        The estimates with intervals and verdicts, and what could not be checked.
    """
    hc, t_h, h_m = _height_channel(model, log)
    has_a = log.has("accel_axial") and len(log["accel_axial"].t) >= 10
    unchecked, notes, estimates, pad = [], [], [], {}
    chans = tuple(c for c in (("accel_axial",) if has_a else ()) + ((hc,) if hc else ()))
    g0, _ = gravity_line(model)
    elev = math.radians(model.cfg.site.rail_angle_deg)
    t_a = a_m = None
    if has_a:
        t_a, a_m = np.asarray(log["accel_axial"].t, float), np.asarray(log["accel_axial"].values, float)
    if hc is not None:
        still = t_h < -0.2
        if still.sum() >= 10:
            pad["height_mean_m"] = float(np.mean(h_m[still]))
            pad["height_drift_m"] = float(np.polyfit(t_h[still], h_m[still], 1)[0] * (t_h[still][-1] - t_h[still][0]))
            pad["height_samples"] = int(still.sum())
    if has_a:
        still = t_a < -0.2
        if still.sum() >= 10:
            pad["accel_mean_mps2"] = float(np.mean(a_m[still]))
            pad["accel_expected_mps2"] = g0 * math.sin(elev)
            pad["accel_samples"] = int(still.sum())
        else:
            unchecked.append("no pad segment before lift-off: the accelerometer's reading at rest (g along the rail) "
                             "is not checked")
    if not (has_a and hc is not None):
        one = chans[0] if chans else "no channel"
        unchecked.append(f"a single channel ({one}): the accelerometer cannot be integrated against a height, so its "
                         "bias, scale, the lag between channels and the clock's rate are not checked")
        if has_a:
            edge = edge_lag(model, t_a, a_m)
            if edge is not None:
                band_lag = speed_band_mps / g0
                ci = _interval(edge["lag"], edge["se"])
                estimates.append(Estimate("accel_lag_s", edge["lag"], ci, "s", band_lag, edge["lag"] * g0,
                                          (ci[0] * g0, ci[1] * g0), _verdict(edge["lag"], ci[0], ci[1], band_lag),
                                          "the accelerometer's total lag (its own and any shared by every channel: "
                                          "one channel cannot tell them), from the boost's edges"))
            unchecked.append("a lag shared by every channel cannot be told from the accelerometer's own")
        return Instruments(chans, tuple(estimates), tuple(unchecked), pad, None, tuple(notes))
    sig_h = noise_sigma(h_m[t_h >= 0])
    sig_a = noise_sigma(a_m)
    ia = _apogee_index(np.where(t_h >= 0, h_m, -np.inf))
    t_ap = float(t_h[ia])
    sel_h = (t_h >= -2.0) & (t_h <= t_ap)
    th, hh = t_h[sel_h], h_m[sel_h]
    if len(th) > N_HEIGHT_MAX:
        keep = np.unique(np.linspace(0, len(th) - 1, N_HEIGHT_MAX).round().astype(int))
        th, hh = th[keep], hh[keep]
    sel_a = t_a <= t_ap + 0.5
    ta, aa = t_a[sel_a], a_m[sel_a]
    dt_a = float(np.median(np.diff(ta)))
    q = sig_a**2 * dt_a
    T_site = float(model.atmosphere.temperature(0.0))
    prior_sd = {"height_scale": max(1.0 / float(day_scale(model.atmosphere, temp_spread_K)) - 1.0, 1e-5), "rail_angle_delta": max(math.radians(rail_spread_deg), 1e-5)}
    tpl_boost, ge = boost_template(model), g0 * math.sin(path_elevation(elev))
    over = np.nonzero(aa > ge + max(3 * sig_a, 2.0))[0]
    j = int(over[0]) if len(over) else -1
    first = aa[max(j - 1, 0):j + 3] if j >= 0 else None
    mu_launch, sd_launch = rise_gap(tpl_boost[0], tpl_boost[1], ge, float(np.median(np.diff(ta))), first, sig_a,
                                    before=j > 0)
    names = [p[0] for p in _KIN]
    x0 = np.array([p[2] for p in _KIN], float)
    if "accel_mean_mps2" in pad:
        x0[0] = pad["accel_mean_mps2"] - pad["accel_expected_mps2"]
    if "height_mean_m" in pad:
        x0[5] = pad["height_mean_m"]
    x0[7] = mu_launch
    lo = np.array([p[4][0] for p in _KIN])
    hi = np.array([p[4][1] for p in _KIN])
    x_scale = np.array([p[3] for p in _KIN])
    pad_a = t_a < -0.2
    n_pad = int(pad_a.sum())
    chol = {}

    def parts(x):
        rec = reconstruct(model, ta, aa, x, float(th[-1]) / (1 + x[2]) + 0.1, sig_a, chol.get("i0"))
        chol.setdefault("i0", rec["i_start"])
        hp = lagged(rec["tau"], rec["h"], rec["vz"], x[3])
        tau_h = th / (1 + x[2])
        pred = (1 + x[4]) * np.interp(tau_h, rec["tau"], hp, left=0.0) + x[5]
        return rec, pred, tau_h

    def resid(x):
        rec, pred, tau_h = parts(x)
        e = pred - hh
        if "L" not in chol:   # the covariance at the start's lift-off (it moves by a sample at most)
            u = np.maximum(tau_h - rec["t_lift"], 0.0)
            C = rw_covariance(u, q) + sig_h**2 * np.eye(len(u))
            chol["L"] = linalg.cholesky(C, lower=True)
        out = [linalg.solve_triangular(chol["L"], e, lower=True)]
        if n_pad:
            out.append(np.array([(np.mean(a_m[pad_a]) - ((1 + x[1]) * g0 * math.sin(path_elevation(elev + x[6])) + x[0]))
                                 / (sig_a / math.sqrt(n_pad))]))
        out.append(np.array([x[4] / prior_sd["height_scale"], x[6] / prior_sd["rail_angle_delta"],
                              (x[7] - mu_launch) / sd_launch]))
        return np.concatenate(out)

    # fitted in units of each parameter's typical size (finite-difference steps of 1e-3 of it)
    # the clock is held true: a rate r reads as the accelerometer's scale 2r with bias -2 r g (see
    # the module), so fitted it would only let bias and scale wander along that line
    free = np.array([n != "clock_rate" for n in names])

    def full(z):
        out = np.zeros(len(names))
        out[free] = z * x_scale[free]
        return out
    sol = least_squares(lambda z: resid(full(z)), np.clip(x0, lo, hi)[free] / x_scale[free],
                        bounds=(lo[free] / x_scale[free], hi[free] / x_scale[free]),
                        diff_step=1e-3, max_nfev=60, method="trf", x_scale=1.0)
    x = full(sol.x)
    r = resid(x)
    # the Jacobian at the solution by central differences: the solver's own is the last
    # accepted step's forward difference, and after an `xtol` stop it can be stale (seen: a
    # bias-scale correlation of -0.07 where the solution's is -0.997, intervals 14x too tight)
    h = 1e-3
    J = np.stack([(resid(full(sol.x + h * e)) - resid(full(sol.x - h * e))) / (2 * h)
                  for e in np.eye(len(sol.x))], axis=1) / x_scale[free]
    n_h = len(th)
    dof = max(len(r) - int(free.sum()), 1)
    s2 = max(float(r @ r) / dof, 1.0)
    infl = correlation_inflation(r[:n_h], [n_h])
    notes.append(f"kinematic fit: chi2/dof {s2:.2f}, inflation {infl:.1f}, {sol.nfev} evaluations, {sol.message}")
    cov = np.zeros((len(x), len(x)))
    try:
        cov[np.ix_(free, free)] = np.linalg.pinv(J.T @ J) * s2 * infl
    except np.linalg.LinAlgError:
        cov[np.ix_(free, free)] = np.inf
    se = np.sqrt(np.maximum(np.diag(cov), 0.0))
    rec, pred, tau_h = parts(x)
    t_ap_true = t_ap / (1 + x[2])
    # does the kinematic relation close? The height residual at its noise (whitened chi-square per
    # sample) and the nuisances inside their spreads; if not, the path is not the gravity turn the
    # check assumes (a thrust misalignment, wind, a tumbling rocket) and nothing is named from it
    pulls = {"height_scale": x[4] / prior_sd["height_scale"], "rail_angle_delta": x[6] / prior_sd["rail_angle_delta"],
             "launch_dv_mps": (x[7] - mu_launch) / sd_launch}
    chi_h = float(r[:n_h] @ r[:n_h]) / max(n_h - len(x), 1)
    closed = chi_h <= CLOSURE_CHI2 and all(abs(v) <= CLOSURE_PULL for v in pulls.values())
    if not closed:
        far = ", ".join(f"{k} {v:+.1f} of its spread" for k, v in pulls.items() if abs(v) > CLOSURE_PULL)
        notes.append(f"the kinematic relation does not close (height residual {chi_h:.2f} x its noise"
                     f"{'; ' + far if far else ''}): the path is not a gravity turn without angle of attack (a thrust "
                     "misalignment, wind, a tumbling rocket; gyros would tell), so nothing is named from it")
    # what each quantity does to the flight computer's speed estimate by apogee (the accelerometer
    # integrated on the log's clock): the speed implied with it minus without it, at its largest
    band_lag = speed_band_mps / g0
    for i, name in enumerate(names):
        unit = _KIN[i][1]
        val, ci = float(x[i]), _interval(x[i], se[i])
        if name in ("accel_bias", "accel_scale", "clock_rate"):
            dv = _speed_fc(ta, aa, x, t_ap_true, name)
            per = dv / val if abs(val) > 1e-12 else 0.0
            band = speed_band_mps / abs(per) if per else float("inf")
            sp_ci = tuple(sorted((ci[0] * per, ci[1] * per)))
            if name == "clock_rate":
                continue    # held true in the fit: read from the height's gain below
            verdict = _verdict(val, ci[0], ci[1], band)
            meaning = {"accel_bias": "the accelerometer's zero (a pad segment, or a longer one, decides it)",
                       "accel_scale": "the accelerometer's gain (the boost's specific force against the height)"}[name]
            moved = _moves_within_spreads(x, cov, i, band, prior_sd, names)
            if moved:
                verdict = "undecided"
                meaning += f" (undecided: {moved})"
            estimates.append(Estimate(name, val, ci, unit, band, dv, sp_ci, verdict, meaning))
        elif name == "relative_lag_s":
            estimates.append(Estimate(name, val, ci, unit, band_lag, val * g0, (ci[0] * g0, ci[1] * g0), "nuisance",
                                      "the height channel's lag minus the accelerometer's (kinematics sees only it)"))
        else:
            meaning = {"height_scale": f"the height channel's gain ({hc}: the day's air temperature, prior "
                                       f"+-{temp_spread_K:g} K)",
                       "height_offset_m": "the height channel's zero on the pad (the pad pressure for a barometer)",
                       "rail_angle_delta": f"the rail's elevation against the file's (prior +-{rail_spread_deg:g} deg)",
                       "launch_dv_mps": f"the launch's speed beyond the accelerometer's samples (the thrust's rise "
                                        f"inside one sample gap and the rise's corner the interpolation cuts; prior "
                                        f"{mu_launch:+.2f} +-{sd_launch:.2f} m/s)"}[name]
            estimates.append(Estimate(name, val, ci, unit, float("nan"), float("nan"), (float("nan"), float("nan")),
                                      "nuisance", meaning))
    # what pad and flight measure alike: the accelerometer's error at 1 g (k g + b); bias and scale
    # apart only through the height's gain and the clock (a sounding, a GPS height, a true clock)
    wv = np.zeros(len(x))
    wv[0], wv[1] = 1.0, g0
    one_g, se_1g = float(x[0] + g0 * x[1]), float(math.sqrt(max(wv @ cov @ wv, 0.0)))
    per = estimates[0].speed_error_mps / x[0] if abs(x[0]) > 1e-12 else 0.0
    ci = _interval(one_g, se_1g)
    band = estimates[0].band
    estimates.append(Estimate("accel_one_g_error", one_g, ci, "m/s^2", band, one_g * per, (ci[0] * per, ci[1] * per),
                              _verdict(one_g, ci[0], ci[1], band),
                              "the accelerometer's error at 1 g (bias + scale x g): what the pad and the flight both "
                              "measure; bias and scale apart need the height's gain and the clock (a sounding, a GPS "
                              "height)"))
    # the height channel's gain against the accelerometer, the one combination the gain line
    # leaves free of the height's prior: G = height_scale - accel_scale
    wg = np.zeros(len(x))
    wg[4], wg[1] = 1.0, -1.0
    gain, se_gain = float(x[4] - x[1]), float(math.sqrt(max(wg @ cov @ wg, 0.0)))
    estimates = _on_the_height_gain_line(estimates, gain, T_site)
    estimates.insert(2, _clock_reading(estimates, gain, se_gain, ta, aa, x, t_ap_true, speed_band_mps, hc,
                                       T_site, prior_sd["height_scale"]))
    estimates.append(Estimate("clock_offset_s", float(rec["t_lift"] * (1 + x[2])), _interval(rec["t_lift"], dt_a),
                              "s", float("nan"), float("nan"), (float("nan"), float("nan")), "nuisance",
                              "the accelerometer's lift-off on the log's clock (the log's zero is the reader's)"))
    edge = edge_lag(model, ta, (aa - x[0]) / (1 + x[1]), t_scale=1 + x[2], rec=rec)
    if edge is not None:
        estimates += _split_lags(edge, next(e for e in estimates if e.name == "relative_lag_s"), band_lag, speed_band_mps, g0)
    else:
        unchecked.append("no burnout edge in the accelerometer: its total lag, and a lag shared by every channel, "
                         "are not checked")
    if not closed:      # what rests on the kinematic fit is not judged (the edge's lags are the edge's)
        estimates = [dataclasses.replace(e, verdict="not checked", meaning=e.meaning + " (not judged: the kinematic "
                                         "relation does not close)")
                     if e.verdict != "nuisance" and e.name not in ("shared_lag_s", "accel_lag_s") else e
                     for e in estimates]
    res_rms = float(np.sqrt(np.mean((pred - hh) ** 2)))
    series = {"t": th, "height": hh, "reconstructed": pred, "channel": hc, "t_rec": rec["tau"] * (1 + x[2]),
              "v_rec": rec["v"]}
    if not sol.success:
        notes.append(f"the kinematic fit stopped without converging ({sol.message})")
    return Instruments(chans, tuple(estimates), tuple(unchecked), pad, res_rms, tuple(notes), series)


def _on_the_height_gain_line(estimates, gain: float, T_site: float) -> list:
    """Bias and scale apart, named on the line a height gain draws, made undecided.

    A height channel reading ``(1 + c)`` x the true height is, kinematically, an accelerometer of
    scale ``-c`` and bias ``c g`` (``h'' = (1 + c)(f - g)``): no error at 1 g, so neither the pad
    nor the flight's 1 g reading tells them apart, only the height gain's prior (the day's air
    within its spread). A gain beyond that spread (a standard-atmosphere altimeter on a hot day
    reads 4-5 % low; any altimeter gain once a sounding fixes the air) then shows as bias and scale
    of opposite signs, both named, or as one of them named whose own error at 1 g (``b``, or
    ``k g``) the measured 1 g error refutes. Named that way they are undecided, the height
    channel's gain ``gain`` (the fitted gain less the scale) said as the other reading; the 1 g
    error, which both readings share, keeps its verdict.

    Parameters
    ----------
    estimates : list of Estimate
        The kinematic estimates (``accel_bias``, ``accel_scale`` among them).
    gain : float
        The height channel's gain that reads as the named bias and scale [-].
    T_site : float
        The site's air temperature [K] (a gain ``c`` is a day ``c T`` warmer than the file's).

    Returns
    -------
    list of Estimate
        ``estimates``, bias and scale undecided where they lie on the line.
    """
    by = {e.name: e for e in estimates}
    b, k, one = by.get("accel_bias"), by.get("accel_scale"), by.get("accel_one_g_error")
    if b is None or k is None:
        return estimates
    both = b.verdict == "named" and k.verdict == "named" and b.value * k.value < 0.0

    def refuted(e, at_1g):     # a named bias or scale alone whose own 1 g error the measured one excludes
        return e.verdict == "named" and one is not None and one.verdict != "named" and \
            not one.ci95[0] <= at_1g <= one.ci95[1]
    if not (both or refuted(b, b.value) or refuted(k, k.value * 9.80665)):
        return estimates
    how = "bias and scale of opposite signs lie" if both else "alone, its error at 1 g is not measured: it lies"
    why = (f" (undecided: {how} on the line a height gain draws, no error at 1 g: the height channel reading "
           f"{1 + gain:.4f} x the height, a day {gain * T_site:+.1f} K off the file's air, a standard-atmosphere "
           "altimeter or the log's clock, reads the same; a GPS height, a true altimeter or a true clock decides)")
    return [dataclasses.replace(e, verdict="undecided", meaning=e.meaning + why)
            if e in (b, k) and e.verdict == "named" else e for e in estimates]


def _clock_reading(estimates, gain: float, se_gain: float, ta, aa, x, t_end: float, speed_band_mps: float,
                   channel: str, T_site: float, sd_air: float) -> Estimate:
    """The log's clock rate as one reading of the height channel's gain against the accelerometer.

    On the log's clock a rate ``r`` makes the height read ``(1 + r)^-2`` x the accelerometer's
    height: the gain ``G`` a day's air, an altimeter's gain or an accelerometer's scale ``-G`` with
    bias ``G g`` also give (none of them with an error at 1 g). The rate is held true in the fit and
    given here as that reading, ``r = (1 + G)^-1/2 - 1`` with the gain's interval: *negligible*
    when even read as the clock it is inside the band (the flight computer's speed by apogee),
    otherwise *undecided* (a true clock, GPS time, or a sounding decides) when a gain is measured
    (its interval excludes zero); a *nuisance* when none is, or when the accelerometer's error at
    1 g agrees with a scale of ``-G`` (one cause for both readings).

    Parameters
    ----------
    estimates : list of Estimate
        The kinematic estimates (``accel_one_g_error`` among them).
    gain, se_gain : float
        The height channel's gain against the accelerometer and its standard error [-].
    ta, aa : numpy.ndarray
        The accelerometer's samples [s], [m/s^2].
    x : numpy.ndarray
        The kinematic fit's parameters.
    t_end : float
        Apogee on the true clock [s].
    speed_band_mps : float
        The negligible band in the flight computer's speed [m/s].
    channel : str
        The height channel.
    T_site : float
        The site's air temperature [K].
    sd_air : float
        The gain's spread the day's air gives [-].

    Returns
    -------
    Estimate
        ``clock_rate``.
    """
    def rate(c):
        return float((1.0 + c) ** -0.5 - 1.0)
    lo_g, hi_g = _interval(gain, se_gain)
    if not 1.0 + lo_g > 0.0:     # a height that does not rise with the accelerometer's: no clock reads that
        nan = float("nan")
        return Estimate("clock_rate", nan, (nan, nan), "-", nan, nan, (nan, nan), "not checked",
                        f"the log's clock: the height channel's gain against the accelerometer, {gain:+.4f} "
                        f"[{lo_g:+.4f}, {hi_g:+.4f}], reaches -1 (a height that does not rise with the accelerometer's); "
                        "no clock rate reads as that, so none is given")
    r, ci = rate(gain), (rate(hi_g), rate(lo_g))
    probe = np.array(x, float)
    probe[2] = 1e-3
    per = _speed_fc(ta, aa, probe, t_end, "clock_rate") / 1e-3
    band = speed_band_mps / abs(per) if per else float("inf")
    verdict = _verdict(r, ci[0], ci[1], band)
    g0 = 9.80665
    one_g = next((e for e in estimates if e.name == "accel_one_g_error"), None)
    base = (f"the log's clock, held true in the fit: a rate r reads as the height channel's gain "
            f"{gain:+.4f} [{lo_g:+.4f}, {hi_g:+.4f}] against the accelerometer")
    se_1g = (one_g.ci95[1] - one_g.ci95[0]) / (2 * Z95) if one_g is not None else float("inf")
    if one_g is not None and one_g.verdict == "named" and \
            abs(one_g.value + gain * g0) <= Z95 * math.hypot(se_1g, se_gain * g0):
        return Estimate("clock_rate", 0.0, ci, "-", band, 0.0, (ci[0] * per, ci[1] * per), "nuisance",
                        base + f"; the accelerometer's error at 1 g ({one_g.value:+.3f} m/s^2) agrees with a scale of "
                        f"{-gain:+.4f}, one cause for both")
    if verdict == "negligible":
        return Estimate("clock_rate", r, ci, "-", band, r * per, (ci[0] * per, ci[1] * per), "negligible",
                        base + f"; read as the clock, {r:+.4f} is inside its band (+-{band:.4f})")
    if lo_g <= 0.0 <= hi_g:     # no gain measured: nothing to read, though the interval reaches past the band
        return Estimate("clock_rate", r, ci, "-", band, r * per, tuple(sorted((ci[0] * per, ci[1] * per))), "nuisance",
                        base + f": no gain measured, so no clock read from it; its interval reaches past the band "
                        f"(+-{band:.4f}), which a longer or faster log, or a true clock (GPS time), would close")
    air = (f"the day's air {gain * T_site:+.1f} K off the file's ({'within' if abs(gain) <= Z95 * sd_air else 'outside'} "
           f"its spread, {channel})")
    return Estimate("clock_rate", r, ci, "-", band, r * per, tuple(sorted((ci[0] * per, ci[1] * per))), "undecided",
                    base + f" (undecided: the clock {r:+.4f} ({r * per:+.1f} m/s of speed by apogee), or "
                    + air + ", or an altimeter's gain, or the accelerometer's scale "
                    f"{-gain:+.4f} with bias {gain * g0:+.3f} m/s^2 read the same; a true clock (GPS time) or a "
                    "sounding decides)")


def _speed_fc(ta, aa, x, t_end, which: str) -> float:
    """What the instrument error ``which`` of ``x`` alone does to the flight computer's speed
    (the accelerometer integrated on the log's clock, from lift-off to apogee): its largest
    magnitude over the flight, signed [m/s]."""
    b, k, r = x[0], x[1], x[2]
    sel = (ta >= 0.0) & (ta <= t_end * (1 + r))
    t, a = ta[sel], aa[sel]
    if len(t) < 2:
        return 0.0
    dt = np.diff(t)

    def integral(y, step):
        return np.concatenate([[0.0], np.cumsum(0.5 * (y[1:] + y[:-1]) * step)])
    true = (a - b) / (1 + k)
    if which == "accel_bias":
        d = integral(a - true * (1 + k), dt)
    elif which == "accel_scale":
        d = integral(true * (1 + k) - true, dt)
    else:   # the log's clock fast by r: the same specific force integrated over a longer time
        d = integral(true - 9.80665, dt) - integral(true - 9.80665, dt / (1 + r))
    i = int(np.argmax(np.abs(d)))
    return float(d[i])


def _split_lags(edge, rel: Estimate, band_lag, speed_band_mps, g0):
    """Each channel's lag and the part they share from the accelerometer's total lag (the edge)
    and the height's lag relative to it (kinematics)."""
    la, se_a = edge["lag"], edge["se"]
    se_r = (rel.ci95[1] - rel.ci95[0]) / (2 * Z95)
    lh, se_h = la + rel.value, math.hypot(se_a, se_r)
    shared = max(min(la, lh), 0.0)
    se_s = se_a if la <= lh else se_h
    out = []

    def est(name, val, se, meaning):
        ci = _interval(val, se)
        return Estimate(name, val, ci, "s", band_lag, val * g0, (ci[0] * g0, ci[1] * g0),
                        _verdict(val, ci[0], ci[1], band_lag), meaning)
    out.append(est("shared_lag_s", shared, se_s, "one lag on every channel (an on-board filter of all of them): the "
                                                 "accelerometer's burnout edge against the motor's thrust"))
    out.append(est("accel_lag_s", la - shared, se_a if la > lh else se_r,
                   "the accelerometer's own lag beyond the shared one"))
    out.append(est("height_lag_s", lh - shared, se_r if lh > la else se_h,
                   "the height channel's own lag beyond the shared one"))
    return out
