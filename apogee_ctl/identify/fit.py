"""Fitting and selection: where the simulation departs from a log, which effect explains it.

1. The log is put on the model's clock (model time = log time + the model's lift-off time + the
   fitted clock offset, for the channels' samples and the logged brake command alike), cut
   at the measured apogee, and each channel's noise is estimated from the data itself (robust
   second differences: for white noise ``var(x[k+1] - 2 x[k] + x[k-1]) = 6 sigma^2``).
2. The nominal residuals (model - log) per channel and per phase (rail, boost, coast, braking).
3. Each candidate effect is fitted by weighted least squares (Levenberg-Marquardt on the
   Jacobian of :mod:`~apogee_ctl.identify.rollout`: CasADi forward sensitivities of the model's
   RK4 step), with a clock offset between log and model as a nuisance parameter. 95 % intervals
   from the Gauss-Newton Hessian
   ``J^T J`` scaled by the fit's residual variance.
   Residuals correlated in time (a real flight's unmodelled detail, a filtered log) count as
   fewer independent samples: the intervals are widened by the first-order autoregressive
   factor of :func:`correlation_inflation` (1 for white residuals). The selection's likelihood
   ratios are not: there the correlation of a wrong candidate's residuals is its misfit, the
   very thing being ranked.
4. Selection: the likelihood-ratio gain over the nominal model, penalised by BIC
   (``k ln N``) and tested at ``alpha / n_candidates``; confirmed by held-out prediction (fit on
   the early part of the flight, predict the rest and the apogee). ``none`` when no candidate
   passes; a second effect is added when it passes the same test against the best single one.
"""
from __future__ import annotations

import math
from collections import OrderedDict
from dataclasses import dataclass

import casadi as ca
import numpy as np

from apogee_ctl.model.dynamics import FlightModel, day_scale
from apogee_ctl.errors import ModelError, SolverError
from apogee_ctl.model.simulate import BrakeSchedule, simulate
from .effects import Effect, channel_filter, model_param_vector, sensor_maps, split_theta
from .logs import liftoff_time
from .rollout import NS, OBS, sensitivity_rollout

__all__ = ["FIT_CHANNELS", "PHASES", "BRAKE_ON_RAD", "BRAKE_TOL_RAD", "CLOCK_MAX_S", "CLOCK_WIDE_S", "CLOCK", "KNOWN_LAG", "is_nuisance", "noise_sigma", "Data",
           "prepare", "Evaluator", "Fit", "fit_effects", "fit_many", "fit_job", "evaluate_many", "run_jobs", "lm_requests",
           "gauss_newton_steps", "stalled", "STALL_CHI2_SHARE", "STALL_SIGMA_SHARE", "RHO_MAX", "correlation_inflation", "gauss_newton",
           "chi2_of", "command_moves", "effects_max", "brake_command"]

FIT_CHANNELS = ("altitude_agl", "vz", "accel_axial", "pressure", "gyro_x", "gyro_y", "gyro_z")
PHASES = ("rail", "boost", "coast", "braking")
BRAKE_ON_RAD = math.radians(0.5)  #: brake angle above which a sample counts as braking [rad]
BRAKE_TOL_RAD = math.radians(0.5)  #: logged brake angles this far outside the range are an error [rad]
CLOCK_MAX_S = 0.3  #: largest lift-off timing error of a log the fit may absorb [s]
CLOCK_WIDE_S = 1.5  #: the bound once the nominal fit has reached :data:`CLOCK_MAX_S` (the log's zero is not lift-off) [s]
CLOCK = "clock_offset_s"  #: name of the nuisance parameter: model time = log time + t_liftoff + offset
#: prefix of a measured lag's nuisance parameter (``instruments:shared_lag_s``: :attr:`Data.known_lags`)
KNOWN_LAG = "instruments:"
#: a measured lag's bounds in the fit: its value +- this many of its standard deviations (and >= 0)
KNOWN_LAG_SPAN = 6.0


def noise_sigma(values: np.ndarray) -> float:
    """White-noise standard deviation of a sampled signal from its second differences (robust:
    1.4826 x median absolute deviation), in the signal's unit.

    Parameters
    ----------
    values : ndarray
        Evenly sampled signal [its unit].

    Returns
    -------
    float
        Noise standard deviation [the signal's unit]; NaN for fewer than 7 samples.
    """
    d2 = np.diff(np.asarray(values, dtype=float), 2)
    if len(d2) < 5:
        return float("nan")
    mad = 1.4826 * np.median(np.abs(d2 - np.median(d2)))
    s = mad / math.sqrt(6.0)
    if s <= 0:
        s = float(np.std(d2)) / math.sqrt(6.0)
    return float(s)


@dataclass(frozen=True)
class Data:
    """A log prepared for fitting (model clock, cut at apogee, noise estimated)."""

    model: FlightModel
    source: str
    channels: tuple
    t: dict                 #: channel -> model time [s since ignition]
    y: dict                 #: channel -> measured values [SI]
    sigma: dict             #: channel -> noise estimate [SI]
    t_offset: float         #: model time of the log's t = 0 [s]
    K: int                  #: model steps
    t_grid: np.ndarray      #: step grid [s], (K + 1,)
    u_cmd: np.ndarray       #: logged brake command on the grid at clock offset 0 [rad], (K,) (a fit's: :func:`brake_command`)
    brakes_used: bool
    apogee_measured_m: float | None
    t_apogee_measured: float | None
    notes: tuple = ()
    dt: float = 0.01        #: RK4 step of the rollout [s]
    clock_max_s: float = 0.3  #: bound of the fitted clock offset [s] (:data:`CLOCK_MAX_S`, or wider for a first alignment)
    clock_shift_s: float = 0.0  #: added to the log's times before fitting (the log's zero was not lift-off) [s]
    #: on-board first-order filters measured before the fit (the instruments stage,
    #: :meth:`~apogee_ctl.identify.instruments.Instruments.lag_priors`): ``(name, time constant [s],
    #: its standard deviation [s], channels)``; every prediction of a channel goes through the sum of
    #: those on it, each fitted as a nuisance (:data:`KNOWN_LAG`) with that prior
    known_lags: tuple = ()
    brake_t: np.ndarray | None = None  #: the logged brake command's times, ``clock_shift_s`` added [s since the log's zero]; None without one
    brake_v: np.ndarray | None = None  #: its angles as logged (clipped to the brakes' travel once on the grid) [rad]

    @property
    def n(self) -> int:
        """Number of fitted samples."""
        return sum(len(self.t[c]) for c in self.channels)

    def brake_schedule(self, u: np.ndarray) -> BrakeSchedule:
        """The brake angle ``u`` [rad] on the grid as a schedule for :func:`simulate`.

        Parameters
        ----------
        u : ndarray
            Brake angle on the grid [rad].

        Returns
        -------
        BrakeSchedule
            The same angles in degrees (the schedule's unit), clipped to the brakes' travel.
        """
        return BrakeSchedule(tuple(self.t_grid[:-1]), tuple(np.degrees(np.clip(u, 0.0, self.model.brake_angle_max_rad))), "log")


def _apogee_of(t, h):
    """Apogee height and time from altitude samples: a parabola through the samples within 1 s
    of the highest one (less biased by noise than the maximum)."""
    j = int(np.argmax(h))
    sel = np.abs(t - t[j]) <= 1.0
    if sel.sum() >= 5 and 0 < j < len(t) - 1:
        c = np.polyfit(t[sel] - t[j], h[sel], 2)
        if c[0] < 0:
            tau = -c[1] / (2 * c[0])
            if abs(tau) <= 1.0:
                return float(np.polyval(c, tau)), float(t[j] + tau)
    return float(h[j]), float(t[j])


def _ends_climbing(log, model: FlightModel, clock_shift_s: float) -> bool:
    """Whether the log's height channel (altitude, else pressure) ends before apogee: no descent
    after its highest sample and still climbing at its end (a window cut before apogee)."""
    from apogee_ctl.logs.logcheck import DESCENT_MIN_FRAC, DESCENT_MIN_M, climbing_at_end
    if log.has("altitude_agl"):
        t, h = np.asarray(log["altitude_agl"].t, float), np.asarray(log["altitude_agl"].values, float)
    elif log.has("pressure"):
        t = np.asarray(log["pressure"].t, float)
        h = np.asarray(model.atmosphere.height_from_pressure(np.asarray(log["pressure"].values, float)), float).ravel()
    else:
        return False
    sel = t + clock_shift_s >= 0
    t, h = t[sel], h[sel]
    if len(h) < 3:
        return False
    i = int(np.argmax(h))
    notes = getattr(log, "notes", ())
    # the reader cut the log at its apogee, unless a window ended it before that since
    cut = (any("after apogee" in n and "masked" in n for n in notes)
           and not any(n.startswith("window ") and "the log's end" not in n for n in notes))
    return bool(h[i] - h[i:].min() < max(DESCENT_MIN_M, DESCENT_MIN_FRAC * h[i]) and not cut
                and climbing_at_end(t, h))


def prepare(model: FlightModel, log, dt: float = 0.01, channels=None, clock_shift_s: float = 0.0,
            clock_max_s: float = 0.3) -> Data:
    """Put ``log`` (a :class:`FlightLog`) on the model's clock and estimate its noise;
    ``channels`` restricts the fitted channels (default: all of :data:`FIT_CHANNELS` present).

    Parameters
    ----------
    model : FlightModel
        The rocket.
    log : FlightLog
        The flight log.
    dt : float
        RK4 step of the rollout [s].
    channels : sequence of str, optional
        Fitted channels; all of :data:`FIT_CHANNELS` present when None.
    clock_shift_s : float
        Added to the log's times before anything else (brake command too): a log whose zero is
        not lift-off, its offset found by a first alignment [s].
    clock_max_s : float
        Bound of the clock offset the fits may use [s] (:data:`CLOCK_MAX_S`; wider for that first
        alignment).

    Returns
    -------
    Data
        The log on the model's grid with its noise sigmas and measured apogee.

    Raises
    ------
    ModelError
        No usable channel, too few samples, or a brake angle outside the model's range.
    """
    src = getattr(log, "source", "<log>")
    if channels is not None:
        unknown = [c for c in channels if c not in FIT_CHANNELS]
        if unknown:
            raise ModelError(src, "channels", f"unknown channel {unknown[0]!r} (fitted channels: {', '.join(FIT_CHANNELS)})")
    chans = [c for c in FIT_CHANNELS if log.has(c) and len(log[c].t) >= 10 and (channels is None or c in channels)]
    notes = list(getattr(log, "notes", ()))
    for c in list(chans):
        src_c = getattr(log[c], "derived_from", None)
        if src_c in chans:   # the same measurement twice would count its information twice
            chans.remove(c)
            notes.append(f"{c} is computed from {src_c}: {src_c} is fitted, not both")
    if not chans:
        raise ModelError(src, "channels", f"no usable channel: expected at least 10 samples of one of {', '.join(FIT_CHANNELS)}")
    for c in chans:
        t = np.asarray(log[c].t, dtype=float)
        if np.any(np.diff(t) <= 0):
            raise ModelError(src, c, "time not increasing")
    ro = sensitivity_rollout(model, dt, 1)
    # the measured apogee, from altitude, else pressure, else the sign change of vz
    ap_h = ap_t = None
    if log.has("altitude_agl"):
        ap_h, ap_t = _apogee_of(np.asarray(log["altitude_agl"].t, float) + clock_shift_s,
                                np.asarray(log["altitude_agl"].values, float))
    elif log.has("pressure"):
        h = np.asarray(model.atmosphere.height_from_pressure(np.asarray(log["pressure"].values, float)), float).ravel()
        ap_h, ap_t = _apogee_of(np.asarray(log["pressure"].t, float) + clock_shift_s, h)
    elif log.has("vz"):
        tv, vv = np.asarray(log["vz"].t, float) + clock_shift_s, np.asarray(log["vz"].values, float)
        down = np.nonzero((vv[1:] <= 0) & (vv[:-1] > 0) & (tv[1:] > 2.0))[0]
        ap_t = float(tv[down[0] + 1]) if len(down) else None
    if ap_t is not None and _ends_climbing(log, model, clock_shift_s):
        notes.append(f"the log ends at t = {ap_t - clock_shift_s:.2f} s still climbing (its highest sample "
                     f"{ap_h:.1f} m is no apogee): no measured apogee, no apogee error and no official reading")
        ap_h = ap_t = None
    nominal = simulate(model, dt=dt, dt_coast=None)  # the rollout's grid
    t_lo = liftoff_time(nominal.t, nominal.x, model)
    t_end = max(float(np.asarray(log[c].t)[-1]) for c in chans) + clock_shift_s
    if ap_t is not None:
        t_end = min(t_end, ap_t)
    else:
        t_end = min(t_end, nominal.t_apogee_s - t_lo)
        if not (log.has("altitude_agl") or log.has("pressure") or log.has("vz")):
            notes.append("no altitude, pressure or vz channel: the log is fitted up to the nominal apogee time")
    K = ro.n_steps(t_end + t_lo + clock_max_s)
    tg = ro.times(K)
    t_d, y_d, sig = {}, {}, {}
    for c in chans:
        t = np.asarray(log[c].t, float) + clock_shift_s
        v = np.asarray(log[c].values, float)
        sel = (t <= t_end + 1e-9) & (t >= 0)
        if sel.sum() < 10:
            continue
        tm = t[sel] + t_lo
        t_d[c], y_d[c] = tm, v[sel]
        sig[c] = noise_sigma(v[sel])
        if not (sig[c] > 0 and math.isfinite(sig[c])):
            sig[c] = max(1e-6, 1e-4 * float(np.std(v[sel])))
            notes.append(f"{c}: no noise measurable in the data, sigma floored at {sig[c]:.3g}")
    chans = [c for c in chans if c in t_d]
    if not chans:
        raise ModelError(src, "channels", "no channel has 10 samples between lift-off and apogee")
    u_cmd = np.zeros(K)
    used = False
    if log.has("brake_angle"):
        b = log["brake_angle"]
        bv = np.asarray(b.values, float)
        lo, hi = -BRAKE_TOL_RAD, model.brake_angle_max_rad + BRAKE_TOL_RAD
        bad = (bv < lo) | (bv > hi)
        if np.any(bv > BRAKE_ON_RAD) and model.cfg.air_brakes is None:
            raise ModelError(src, "brake_angle", f"the log deploys brakes but the rocket in {model.cfg.source} has no [air_brakes]")
        if np.any(bad):
            raise ModelError(src, "brake_angle", f"angle {math.degrees(bv[bad][0]):.2f} deg outside [0, {math.degrees(model.brake_angle_max_rad):.1f}] deg")
        if np.any((bv < 0) | (bv > model.brake_angle_max_rad)):
            notes.append("brake_angle: readings within 0.5 deg outside the range were clipped to it")
        brake_t, brake_v = np.asarray(b.t, float) + clock_shift_s, bv
        u_cmd = np.clip(np.interp(tg[:-1] - t_lo, brake_t, brake_v), 0.0, model.brake_angle_max_rad)
        used = bool(np.any(u_cmd > BRAKE_ON_RAD))
    else:
        brake_t = brake_v = None
    return Data(model, src, tuple(chans), t_d, y_d, sig, t_lo, K, tg, u_cmd, used,
                ap_h, None if ap_t is None else ap_t + t_lo, tuple(notes), dt, clock_max_s, clock_shift_s,
                brake_t=brake_t, brake_v=brake_v)


def command_moves(data: Data) -> bool:
    """Whether the logged brake command changes, so that the fitted clock offset moves it on the
    model's grid (:func:`brake_command`): its derivative is then one more sensitivity of the
    roll-out, and a fit has one parameter fewer for its effects (:func:`effects_max`).

    Parameters
    ----------
    data : Data
        The log on the model's clock.

    Returns
    -------
    bool
        True when the log's brake command is not one constant.
    """
    return data.brake_v is not None and len(data.brake_v) > 1 and bool(np.ptp(data.brake_v) > 0)


def effects_max(data: Data) -> int:
    """The most effect parameters fitted together on ``data`` with the clock offset: the roll-out's
    :data:`~apogee_ctl.identify.rollout.NS` sensitivities, less the clock offset's own where it moves
    the brake command (:func:`command_moves`).

    Parameters
    ----------
    data : Data
        The log on the model's clock.

    Returns
    -------
    int
        Effect parameters [-].
    """
    return NS - int(command_moves(data))


_COMMANDS: OrderedDict = OrderedDict()


def brake_command(data: Data) -> ca.Function:
    """The logged brake command on the model's grid as a function of the clock offset ``tau`` [s],
    ``tau -> (U (K,) [rad], dU/dtau (K,) [rad/s])``: the command the board logged at its time
    ``t`` acts at model time ``t + t_offset + tau``, the same clock the fitted samples are on
    (:meth:`Evaluator.predict`); linear between the logged samples, held beyond them, and held over
    each grid step from its start (as ``Data.u_cmd``, its value at ``tau = 0``). ``U`` and its
    derivative come from this one expression (CasADi's linear interpolant and its Jacobian). Built
    once per log and kept for the last :data:`MAPS_CACHED` logs.

    Parameters
    ----------
    data : Data
        The log on the model's clock, with a brake command (``brake_t``).

    Returns
    -------
    casadi.Function
        ``tau [s] -> (U [rad], dU/dtau [rad/s])``, both ``(K, 1)``.
    """
    hit = _COMMANDS.get(id(data))
    if hit is not None and hit[0] is data:
        _COMMANDS.move_to_end(id(data))
        return hit[1]
    bt, bv = np.asarray(data.brake_t, float), np.asarray(data.brake_v, float)
    tau = ca.MX.sym("tau")
    q = ca.DM(data.t_grid[:data.K] - data.t_offset).T - tau               # the log's time of each step's start
    q = ca.fmin(ca.fmax(q, bt[0]), bt[-1])                                # held beyond the logged samples
    if len(bt) > 1:
        lin = ca.interpolant("brake_command", "linear", [bt], bv)
        u = lin.map(data.K)(q).T
    else:
        u = ca.MX(ca.DM.ones(data.K, 1) * bv[0]) + 0 * tau
    u = ca.fmin(ca.fmax(u, 0.0), data.model.brake_angle_max_rad)
    fn = ca.Function("brake_command_of_clock", [tau], [u, ca.jacobian(u, tau)])
    _COMMANDS[id(data)] = (data, fn)
    if len(_COMMANDS) > MAPS_CACHED:
        _COMMANDS.popitem(last=False)
    return fn


def _first_moving_step(data: Data) -> int:
    """The first grid step whose brake command may differ from the log's first for some clock offset
    of the fit's interval (``+-clock_max_s``): from there on the coast is stepped in grid steps
    (:meth:`~apogee_ctl.identify.rollout.SensitivityRollout.coast_plan`), before it the command is
    the same at every offset."""
    bt, bv = np.asarray(data.brake_t, float), np.asarray(data.brake_v, float)
    moved = np.flatnonzero(bv != bv[0])
    if not len(moved):
        return data.K
    t_change = bt[max(int(moved[0]) - 1, 0)] + data.t_offset - data.clock_max_s   # model time, earliest offset
    return max(int(np.searchsorted(data.t_grid[:data.K], t_change, side="right")) - 2, 0)


MAPS_CACHED = 64  #: effect combinations whose parameter, brake and sensor maps are kept
_MAPS: OrderedDict = OrderedDict()


def is_nuisance(name: str) -> bool:
    """Whether a fitted parameter is a nuisance (the clock offset, a measured lag), not an effect's.

    Parameters
    ----------
    name : str
        A fitted parameter's name (:meth:`Evaluator.names`).

    Returns
    -------
    bool
        True for :data:`CLOCK` and a :data:`KNOWN_LAG` name.
    """
    return name == CLOCK or name.startswith(KNOWN_LAG)


def _maps(data: Data, effects: tuple, k_eff: int) -> tuple:
    """The CasADi maps of ``effects`` on ``data``: model parameters, brake angle flown (from the
    command on the fit's clock) and sensor gains and offsets as functions of theta, with their Jacobians.

    Built once per log and combination (a brake filter is a symbolic recursion over every step
    of the log, the costliest part of an :class:`Evaluator`) and kept for the last
    :data:`MAPS_CACHED` combinations.
    """
    key = (id(data), tuple(id(e) for e in effects))
    hit = _MAPS.get(key)
    if hit is not None and hit[0] is data and all(a is b for a, b in zip(hit[1], effects)):
        _MAPS.move_to_end(key)
        return hit[2]
    th = ca.SX.sym("theta", k_eff)
    p = model_param_vector(data.model, effects, th)
    p_fn = ca.Function("p_of_theta", [th], [p, ca.jacobian(p, th)])
    # the brake angle flown from the command on the fit's clock (:func:`brake_command`) and its
    # derivative there: ``(theta, U, dU/dtau) -> (u, du/dtheta, du/dtau)`` (None: the command itself)
    cmd, dcmd = ca.SX.sym("u_cmd", data.K), ca.SX.sym("du_cmd_dtau", data.K)
    u = cmd
    for e, te in zip(effects, split_theta(effects, th)):
        if e.brake_filter is not None:
            u = e.brake_filter(te, u, data.t_grid[:-1])
    u_fn = None if all(e.brake_filter is None for e in effects) else ca.Function(
        "u_of_theta", [th, cmd, dcmd], [u, ca.jacobian(u, th), ca.jtimes(u, cmd, dcmd)])
    # sensor side: logged = gain * model output + offset, per channel
    sensor = {}
    for c, (g, o) in sensor_maps(effects, th).items():
        g, o = ca.SX(g), ca.SX(o)
        sensor[c] = ca.Function(f"sensor_{c}", [th], [g, o, ca.jacobian(g, th), ca.jacobian(o, th)])
    _MAPS[key] = (data, tuple(effects), (p_fn, u_fn, sensor))
    if len(_MAPS) > MAPS_CACHED:
        _MAPS.popitem(last=False)
    return p_fn, u_fn, sensor


class Evaluator:
    """Predictions and Jacobians of one combination of effects on one prepared log."""

    def __init__(self, data: Data, effects: tuple[Effect, ...], clock: bool = True):
        self.data, self.effects, self.clock = data, tuple(effects), clock
        self.k_eff = sum(e.k for e in effects)
        #: the measured lags, fitted after the effects and before the clock, each with its prior
        self.lags = tuple(data.known_lags)
        self.n_lags = len(self.lags)
        self.k = self.k_eff + self.n_lags + int(clock)
        if self.k_eff > NS:
            raise ValueError(f"at most {NS} effect parameters can be fitted together, got {self.k_eff}")
        #: the fitted clock offset moves the brake command on the grid
        self.moves = bool(clock and command_moves(data))
        #: and its derivative through the command is a sensitivity of the roll-out, where the roll-out
        #: has a column left (a correction of NS parameters: the command follows the offset, the
        #: Jacobian's offset column holds the samples' move only)
        self.clock_u = self.moves and self.k_eff < NS
        m = data.model
        self._p, self._u, self._sensor = _maps(data, self.effects, self.k_eff)
        # a barometer-only log's apogee is a height in the site's weather: on another day's air the
        # model's apogee h reads h s there (:func:`~apogee_ctl.model.dynamics.day_scale`)
        self._baro_apogee = "altitude_agl" not in data.channels and "pressure" in data.channels
        self._i_air = m.param_names.index("air_temp_delta")
        # on-board filters of logged channels: applied to the prediction after the sensor map
        self._filters, i0 = {}, 0
        for e in self.effects:
            if "filter" in e.extra:
                self._filters.setdefault(e.extra["filter"][0], []).append((e, i0))
            i0 += e.k
        self.rollout = sensitivity_rollout(m, data.dt, self.k_eff + self.clock_u,
                                           any(e.extra.get("long_burn") for e in self.effects))
        self._command = brake_command(data) if data.brake_t is not None else None
        self._single_from = _first_moving_step(data) if self.moves else None
        self._cache = (None, None)

    def _spec(self, field_):
        out = [v for e in self.effects for v in getattr(e, field_)]
        for _, lag, sd, _ in self.lags:
            out.append({"start": lag, "neutral": lag, "scale": sd,
                        "bounds": (max(lag - KNOWN_LAG_SPAN * sd, 0.0), lag + KNOWN_LAG_SPAN * sd)}[field_])
        if self.clock:
            b = self.data.clock_max_s
            out.append({"start": 0.0, "neutral": 0.0, "scale": 0.01, "bounds": (-b, b)}[field_])
        return out

    def names(self):
        """Names of the fitted parameters (the effects', the measured lags', the clock offset last).

        Returns
        -------
        list of str
            The parameter names.
        """
        return ([p for e in self.effects for p in e.params] + [KNOWN_LAG + name for name, *_ in self.lags]
                + ([CLOCK] if self.clock else []))

    def theta0(self):
        """Start of the fit.

        Returns
        -------
        ndarray
            Start parameters [each parameter's unit].
        """
        return np.array(self._spec("start"), float)

    def neutral(self):
        """Parameters of the nominal model (clock offset 0).

        Returns
        -------
        ndarray
            Neutral parameters [each parameter's unit].
        """
        return np.array(self._spec("neutral"), float)

    def scale(self):
        """Typical size of each parameter.

        Returns
        -------
        ndarray
            Typical sizes [each parameter's unit].
        """
        return np.array(self._spec("scale"), float)

    def bounds(self):
        """(lower, upper) arrays.

        Returns
        -------
        tuple of ndarray
            ``(lower, upper)`` [each parameter's unit].
        """
        b = self._spec("bounds")
        return np.array([x[0] for x in b], float), np.array([x[1] for x in b], float)

    def params(self, theta):
        """Model parameter vector at ``theta``.

        Parameters
        ----------
        theta : array_like
            Stacked effect parameters [each in its effect's unit], the clock offset [s] last when
            fitted.

        Returns
        -------
        ndarray
            Model parameter vector [SI units of ``model.param_names``].
        """
        return np.array(self._p(np.asarray(theta)[:self.k_eff])[0]).ravel()

    def brake(self, theta):
        """Brake angle flown [rad] on the grid at ``theta``: the logged command on the fitted clock
        (:func:`brake_command`) through the effects' brake filters.

        Parameters
        ----------
        theta : array_like
            Stacked effect parameters [each in its effect's unit], the clock offset [s] last when
            fitted.

        Returns
        -------
        ndarray
            Brake angle flown on the grid [rad].
        """
        return self._flown(theta)[0]

    def _flown(self, theta) -> tuple:
        """The brake angle flown on the grid at ``theta`` [rad] (the command on the fit's clock,
        :func:`brake_command`, through the effects' brake filters), its derivatives with respect to
        the effects' parameters (K, k_eff) and to the clock offset (K,) [rad/s]."""
        d = self.data
        theta = np.asarray(theta, float)
        te, tau = theta[:self.k_eff], (float(theta[-1]) if self.clock else 0.0)
        if self._command is None:
            return d.u_cmd.copy(), np.zeros((d.K, self.k_eff)), np.zeros(d.K)
        U, dU = (np.array(v).ravel() for v in self._command(tau))
        if self._u is None:
            return U, np.zeros((d.K, self.k_eff)), dU
        u, ju, jt = self._u(te, U, dU)
        return np.array(u).ravel(), np.array(ju).reshape(d.K, self.k_eff), np.array(jt).ravel()

    def sensor(self, theta, channel: str) -> tuple[float, float]:
        """``(gain, offset)`` of the sensor-side effects on ``channel`` at ``theta``: the log
        reads ``gain * model output + offset`` ((1, 0) when no effect touches it). The altitude of
        a barometer-only log is its pressure's height in the site's weather: on a day of other air
        (``air_temp_delta``) the gain holds that day's height scale.

        Parameters
        ----------
        theta : array_like
            Stacked effect parameters [each in its effect's unit], the clock offset [s] last when
            fitted.
        channel : str
            A fitted channel.

        Returns
        -------
        tuple of float
            ``(gain [-], offset [channel unit])``.
        """
        scale = 1.0
        if channel == "altitude_agl" and self._baro_apogee:
            scale = float(day_scale(self.data.model.atmosphere, self.params(theta)[self._i_air]))
        if channel not in self._sensor:
            return scale, 0.0
        g, o, _, _ = self._sensor[channel](np.asarray(theta, float)[:self.k_eff])
        return scale * float(np.array(g).ravel()[0]), float(np.array(o).ravel()[0])

    def rollout_inputs(self, theta) -> tuple:
        """What the roll-out at ``theta`` takes: ``(p, dP, U, dU)`` of
        :meth:`~apogee_ctl.identify.rollout.SensitivityRollout.run`.

        Parameters
        ----------
        theta : array_like
            Stacked effect parameters [each in its effect's unit], the clock offset [s] last when
            fitted.

        Returns
        -------
        tuple of ndarray
            Model parameters [SI], their derivatives, the brake angle flown [rad] on the grid and its
            derivatives.
        """
        d = self.data
        te = np.asarray(theta, float)[:self.k_eff]
        p, jp = self._p(te)
        p, jp = np.array(p).ravel(), np.array(jp)
        u, ju, jt = self._flown(theta)
        ns = self.rollout.ns
        dP = np.zeros((d.model.np_, ns))
        dP[:, :self.k_eff] = jp
        U = np.zeros((d.model.nu, d.K))
        U[0] = u
        dU = np.zeros((d.K, d.model.nu, ns))
        dU[:, 0, :self.k_eff] = ju
        if self.clock_u:                 # the clock offset's column after the effects'
            dU[:, 0, self.k_eff] = jt
        return p, dP, U, dU

    def rollout_request(self, theta) -> tuple:
        """:meth:`rollout_inputs` and, where the clock offset moves the brake command, the grid step
        from which the coast is stepped in grid steps for every offset of the fit
        (:meth:`~apogee_ctl.identify.rollout.SensitivityRollout.coast_plan`'s ``single_from``): what
        :meth:`~apogee_ctl.identify.rollout.SensitivityRollout.run_many` takes.

        Parameters
        ----------
        theta : array_like
            Stacked effect parameters [each in its effect's unit], the clock offset [s] last when
            fitted.

        Returns
        -------
        tuple
            ``(p, dP, U, dU[, single_from])``.
        """
        return self.rollout_inputs(theta) + (() if self._single_from is None else (self._single_from,))

    def cached(self, theta) -> bool:
        """Whether the predictions at ``theta`` are at hand (the last ones asked for).

        Parameters
        ----------
        theta : array_like
            Stacked effect parameters [each in its effect's unit], the clock offset [s] last when
            fitted.

        Returns
        -------
        bool
            True when :meth:`predict` needs no roll-out.
        """
        return self._cache[0] == np.asarray(theta, float).tobytes()

    def predict(self, theta, rollout=None):
        """``{channel: (prediction (n,), d prediction / d theta (n, k))}`` at the log's samples.

        Parameters
        ----------
        theta : array_like
            Stacked effect parameters [each in its effect's unit], the clock offset [s] last when
            fitted.
        rollout : Rollout, optional
            The roll-out at ``theta`` when already computed (:func:`evaluate_many`).

        Returns
        -------
        dict
            ``{channel: (prediction (n,) [channel unit], Jacobian (n, k))}``.
        """
        key = np.asarray(theta, float).tobytes()
        if self._cache[0] == key:
            return self._cache[1]
        d = self.data
        theta = np.asarray(theta, float)
        te, tau = theta[:self.k_eff], (float(theta[-1]) if self.clock else 0.0)
        ro = self.rollout.run(*self.rollout_request(theta)) if rollout is None else rollout
        if not np.all(np.isfinite(ro.y)):
            raise SolverError(f"the model became non-finite at theta = {np.round(theta, 6).tolist()}")
        # (derivatives may be undefined at a singular point of an effect's mapping, e.g. the
        # azimuth of a zero thrust tilt: the fit's Jacobian check below refuses those)
        out = {}
        tg = d.t_grid
        at = None               # the grid interval of each sample (channels on one clock share it)
        ke, nl = self.k_eff, self.n_lags
        for c in d.channels:
            j = OBS.index(c)
            Y, dY = ro.y[:, j], ro.dy[:, j, :ke + self.clock_u]   # (the clock offset's through the brake command last)
            # the measured on-board filters of this channel: their sum, run from the pad on the grid
            on = [q for q, (*_, chans) in enumerate(self.lags) if c in chans]
            if on:
                Y, dY, dlag = channel_filter("first_order", float(sum(theta[ke + q] for q in on)), tg[:len(Y)], Y, dY)
            if at is None or not np.array_equal(at[0], d.t[c]):
                tm = d.t[c] + tau
                i = np.clip(np.searchsorted(tg, tm, side="right") - 1, 0, len(tg) - 2)
                h = tg[i + 1] - tg[i]
                at = (d.t[c], i, h, (tm - tg[i]) / h)
            _, i, h, w = at
            y = Y[i] * (1 - w) + Y[i + 1] * w
            dy = dY[i] * (1 - w)[:, None] + dY[i + 1] * w[:, None]
            lag_cols = np.zeros((len(y), nl))
            if on:
                lag_cols[:, on] = (dlag[i] * (1 - w) + dlag[i + 1] * w)[:, None]
            if self.clock:      # the samples move on the grid with the offset, and the command with them
                shift = (Y[i + 1] - Y[i]) / h
                dy = np.column_stack([dy[:, :ke], lag_cols, shift + dy[:, ke] if self.clock_u else shift])
            elif nl:
                dy = np.column_stack([dy[:, :ke], lag_cols])
            if c in self._sensor:
                g, o, jg, jo = (np.array(v, float) for v in self._sensor[c](te))
                g, o = float(g.ravel()[0]), float(o.ravel()[0])
                pad = np.zeros(nl + int(self.clock))
                dy = g * dy + y[:, None] * np.r_[jg.ravel(), pad][None, :] + np.r_[jo.ravel(), pad][None, :]
                y = g * y + o
            for e, i0 in self._filters.get(c, ()):
                y, dy, dtau = channel_filter(e.extra["filter"][1], float(theta[i0]), d.t[c], y, dy)
                dy = dy.copy()
                dy[:, i0] += dtau
            out[c] = (y, dy)
        self._cache = (key, out)
        return out

    def residuals(self, theta, mask=None, rollout=None):
        """Weighted residuals ``(model - log)/sigma`` stacked over channels, and their Jacobian.

        Parameters
        ----------
        theta : array_like
            Stacked effect parameters [each in its effect's unit], the clock offset [s] last when
            fitted.
        mask : dict, optional
            ``{channel: boolean mask}`` of the samples used; all when None.
        rollout : Rollout, optional
            The roll-out at ``theta`` when already computed.

        Returns
        -------
        tuple of ndarray
            ``(r, J)``: residuals over the noise sigma [-] and their Jacobian; a measured lag's
            prior ``(lag - its value) / its standard deviation`` after the samples, one row a lag.
        """
        pred = self.predict(theta, rollout)
        r, J = [], []
        for c in self.data.channels:
            y, dy = pred[c]
            s = self.data.sigma[c]
            sel = slice(None) if mask is None else mask[c]
            r.append((y - self.data.y[c])[sel] / s)
            J.append(dy[sel] / s)
        if self.n_lags:         # the measured lags' priors, after the samples
            th = np.asarray(theta, float)[self.k_eff:self.k_eff + self.n_lags]
            mean, sd = (np.array([lag[i] for lag in self.lags], float) for i in (1, 2))
            r.append((th - mean) / sd)
            Jp = np.zeros((self.n_lags, self.k))
            Jp[np.arange(self.n_lags), self.k_eff + np.arange(self.n_lags)] = 1.0 / sd
            J.append(Jp)
        return np.concatenate(r), np.concatenate(J)


@dataclass(frozen=True)
class Fit:
    """One least-squares fit of a combination of effects."""

    name: str
    effects: tuple
    names: tuple
    theta: np.ndarray
    cov: np.ndarray
    chi2: float
    n: int
    k: int
    status: str
    success: bool
    inflation: float = 1.0  #: variance factor for correlated residuals (:func:`correlation_inflation`)

    @property
    def k_effects(self) -> int:
        """Parameters of the effects, first in ``theta`` (the nuisances after them) [-]."""
        return sum(e.k for e in self.effects)

    @property
    def effect_theta(self) -> np.ndarray:
        """The effects' fitted parameters [each in its effect's unit]."""
        return self.theta[:self.k_effects]

    @property
    def nuisance_theta(self) -> np.ndarray:
        """The nuisances' fitted values: the measured lags' [s], the clock offset [s] last."""
        return self.theta[self.k_effects:]

    @property
    def s2(self) -> float:
        """Residual variance factor chi2 / (n - k) (1 when the noise estimate is right)."""
        return self.chi2 / max(self.n - self.k, 1)

    def param_dict(self, nuisance: bool = False) -> dict:
        """Fitted values by parameter name (the clock offset only with ``nuisance``).

        Parameters
        ----------
        nuisance : bool
            Also the clock offset.

        Returns
        -------
        dict
            ``{name: value}`` [each parameter's unit].
        """
        return {n: float(v) for n, v in zip(self.names, self.theta) if nuisance or not is_nuisance(n)}

    def ci_dict(self, nuisance: bool = False) -> dict:
        """95 % intervals by parameter name: [low, high].

        Parameters
        ----------
        nuisance : bool
            Also the clock offset.

        Returns
        -------
        dict
            ``{name: [low, high]}`` [each parameter's unit].
        """
        half = 1.959964 * np.sqrt(np.maximum(np.diag(self.cov), 0.0))
        return {n: [float(v - h), float(v + h)] for n, v, h in zip(self.names, self.theta, half)
                if nuisance or not is_nuisance(n)}


def fit_effects(data: Data, effects, mask=None, max_iter: int = 15, x0=None, clock: bool = True,
                max_eval: int = 40) -> Fit:
    """Weighted least squares of the parameters of ``effects`` (:func:`gauss_newton` with the
    CasADi Jacobian), from ``x0`` (default: the effects' ``start``), at most ``max_iter``
    iterations and ``max_eval`` model evaluations; a failed solve is returned with
    ``success=False`` and the solver's status.

    Parameters
    ----------
    data : Data
        The log on the model's clock (:func:`~apogee_ctl.identify.fit.prepare`).
    effects : sequence of Effect
        The effects fitted together.
    mask : dict, optional
        ``{channel: boolean mask}`` of the samples used; all when None.
    max_iter : int
        Levenberg-Marquardt iterations at most.
    x0 : array_like, optional
        Start [each parameter's unit]; the effects' ``start`` when None.
    clock : bool
        Also fit the clock offset [s].
    max_eval : int
        Model evaluations (roll-outs) at most.

    Returns
    -------
    Fit
        Parameters, covariance, chi-square and the solver's status.
    """
    return run_jobs([fit_job(data, effects, mask, max_iter, x0, clock, max_eval)])[0]


def fit_many(data: Data, specs, threads: int | None = None) -> list[Fit]:
    """Several fits on one log together: their Levenberg-Marquardt iterations in step, each round's
    roll-outs computed in one mapped call (:func:`evaluate_many`); each fit is the one
    :func:`fit_effects` returns for it, bit for bit.

    Parameters
    ----------
    data : Data
        The log on the model's clock (:func:`~apogee_ctl.identify.fit.prepare`).
    specs : sequence of dict
        Keywords of :func:`fit_effects` per fit (``effects`` required).
    threads : int, optional
        Threads of the mapped roll-outs (default: the cores this process may use).

    Returns
    -------
    list of Fit
        In the order of ``specs``.
    """
    return run_jobs([fit_job(data, **sp) for sp in specs], threads)


def fit_job(data: Data, effects, mask=None, max_iter: int = 15, x0=None, clock: bool = True, max_eval: int = 40):
    """:func:`fit_effects` as a job of :func:`run_jobs`: a generator that yields its evaluations
    ``(Evaluator, theta, mask)``, is sent their ``(r, J)`` (or thrown their :class:`SolverError`) and
    returns the :class:`Fit`.

    Parameters
    ----------
    data : Data
        The log on the model's clock (:func:`~apogee_ctl.identify.fit.prepare`).
    effects : sequence of Effect
        The effects fitted together.
    mask : dict, optional
        ``{channel: boolean mask}`` of the samples used; all when None.
    max_iter : int
        Levenberg-Marquardt iterations at most.
    x0 : array_like, optional
        Start [each parameter's unit]; the effects' ``start`` when None.
    clock : bool
        Also fit the clock offset [s].
    max_eval : int
        Model evaluations (roll-outs) at most.

    Returns
    -------
    generator
        Yields ``(Evaluator, theta, mask)``; returns the :class:`Fit`.
    """
    ev = Evaluator(data, tuple(effects), clock)
    name = "+".join(e.name for e in ev.effects) or "nominal"
    lo, hi = ev.bounds()
    scale = ev.scale()
    if len(scale) == 0:
        r, _ = yield ev, np.zeros(0), mask
        return Fit(name, (), (), np.zeros(0), np.zeros((0, 0)), float(r @ r), len(r), 0, "nothing to fit", True)
    x0 = np.clip(ev.theta0() if x0 is None else np.asarray(x0, float), lo, hi)
    try:
        theta, r, J, status, ok = yield from lm_requests(ev, mask, gauss_newton_steps(x0, lo, hi, scale, max_iter,
                                                                                  max_eval=max_eval))
    except SolverError as exc:
        return Fit(name, ev.effects, tuple(ev.names()), x0, np.full((len(x0),) * 2, np.nan), float("inf"), 0, len(x0),
                   str(exc), False)
    chi2 = float(r @ r)
    n, k = len(r), len(theta)
    sizes = [len(data.t[c]) if mask is None else int(np.count_nonzero(mask[c])) for c in data.channels]
    infl = correlation_inflation(r, sizes)
    try:
        cov = np.linalg.inv(J.T @ J) * chi2 / max(n - k, 1) * infl
    except np.linalg.LinAlgError:
        cov = np.full((k, k), np.inf)
    return Fit(name, ev.effects, tuple(ev.names()), theta, cov, chi2, n, k, status, bool(np.isfinite(chi2)), infl)


def lm_requests(ev, mask, steps, wrap=None):
    """The thetas a :func:`gauss_newton_steps` run asks for, as evaluations of ``ev`` on ``mask``
    (their ``(r, J)`` passed through ``wrap(theta, r, J)`` when given); returns what the run returns.

    Parameters
    ----------
    ev : Evaluator
        The combination evaluated.
    mask : dict or None
        ``{channel: boolean mask}`` of the samples used; all when None.
    steps : generator
        A :func:`gauss_newton_steps` run.
    wrap : callable, optional
        ``wrap(theta, r, J) -> (r, J)``: rows added to or weights put on the residuals.

    Returns
    -------
    generator
        Yields ``(Evaluator, theta, mask)``; returns ``(theta, r, J, status, converged)``.
    """
    try:
        th = next(steps)
        while True:
            try:
                res = yield ev, th, mask
            except SolverError as exc:
                th = steps.throw(exc)
                continue
            th = steps.send(res if wrap is None else wrap(th, *res))
    except StopIteration as stop:
        return stop.value


def evaluate_many(requests, threads: int | None = None) -> list:
    """Weighted residuals and Jacobians of several evaluations ``(Evaluator, theta, mask)``, the
    roll-outs they need computed together: one mapped call per compiled roll-out
    (:meth:`~apogee_ctl.identify.rollout.SensitivityRollout.run_many`).

    Parameters
    ----------
    requests : sequence of tuple
        ``(Evaluator, theta, mask)``.
    threads : int, optional
        Threads of the mapped roll-outs.

    Returns
    -------
    list
        ``(r, J)`` of each (:meth:`Evaluator.residuals`), or the :class:`SolverError` it raised.
    """
    out = [None] * len(requests)
    need = {}
    for i, (ev, th, _) in enumerate(requests):
        if not ev.cached(th):
            need.setdefault(id(ev.rollout), (ev.rollout, []))[1].append((i, ev.rollout_request(th)))
    rolled = {}
    for ro, items in need.values():
        rolled.update(zip((i for i, _ in items), ro.run_many([a for _, a in items], threads)))
    for i, (ev, th, mask) in enumerate(requests):
        try:
            out[i] = ev.residuals(th, mask, rolled.get(i))
        except SolverError as exc:
            out[i] = exc
    return out


def run_jobs(jobs, threads: int | None = None) -> list:
    """Run generators that ask for evaluations (``yield (Evaluator, theta, mask)``, sent ``(r, J)``
    or thrown the :class:`SolverError` of that evaluation) in step: each round's evaluations
    together (:func:`evaluate_many`). Each job sees what it would see alone.

    Parameters
    ----------
    jobs : sequence of generator
        The jobs (:func:`fit_job`).
    threads : int, optional
        Threads of the mapped roll-outs.

    Returns
    -------
    list
        What each job returned, in their order.
    """
    jobs = list(jobs)
    results, asked = [None] * len(jobs), {}
    for i, job in enumerate(jobs):
        try:
            asked[i] = next(job)
        except StopIteration as stop:
            results[i] = stop.value
    while asked:
        order = list(asked)
        for i, ans in zip(order, evaluate_many([asked[i] for i in order], threads)):
            try:
                asked[i] = jobs[i].throw(ans) if isinstance(ans, SolverError) else jobs[i].send(ans)
            except StopIteration as stop:
                results[i] = stop.value
                del asked[i]
    return results


RHO_MAX = 0.99  #: largest lag-one autocorrelation used (the inflation is then at most 199)


def correlation_inflation(r: np.ndarray, sizes) -> float:
    """Variance inflation of a least-squares fit whose residuals are correlated in time.

    Residuals that follow one another (a model error the fit cannot remove, a filtered log)
    carry fewer independent samples than they number: for a first-order autoregressive
    sequence with lag-one correlation rho, ``(1 + rho) / (1 - rho)`` samples count as one.
    Per channel (``sizes``: the consecutive lengths in ``r``), rho clipped to
    ``[0, RHO_MAX]``; the channels' factors averaged with their share of the chi-square.
    1 for white residuals, so the intervals of a correct model stay as they are.

    Parameters
    ----------
    r : ndarray
        Weighted residuals, channel after channel [-].
    sizes : sequence of int
        Length of each channel's run in ``r``.

    Returns
    -------
    float
        Variance inflation factor [-], >= 1.
    """
    num = den = 0.0
    i = 0
    for n in sizes:
        rc = np.asarray(r[i:i + n], float)
        i += n
        if n < 3:
            continue
        c2 = float(rc @ rc)
        rho = float(rc[1:] @ rc[:-1]) / c2 if c2 > 0 else 0.0
        rho = min(max(rho, 0.0), RHO_MAX)
        num += c2 * (1 + rho) / (1 - rho)
        den += c2
    return num / den if den > 0 else 1.0


DAMPING_FLOOR = 1e-3  #: least Marquardt damping of a parameter, as a share of the stiffest one's [-]


def gauss_newton(fun, x0, lo, hi, scale, max_iter=30, tol=1e-3, max_eval=40):
    """Levenberg-Marquardt on ``fun(theta) -> (r, J)`` inside the box ``[lo, hi]``.

    Converged when the Gauss-Newton decrement ``g^T (J^T J)^-1 g`` (the chi-square a full
    step would still remove) is below ``tol``: the statistically relevant test, unlike a relative
    cost change, which stops early where the cost is large. When the iterations or the steps run
    out, a decrement below one unit of chi-square in the fit's residual variance
    (``max(1, chi2 / (n - k))`` times :func:`correlation_inflation`) also counts as converged. A
    fit that has stalled stops at once (:func:`stalled`): were its last accepted step repeated for
    the whole budget left, it would remove less than :data:`STALL_CHI2_SHARE` of that unit and move
    no parameter by :data:`STALL_SIGMA_SHARE` of its own 1-sigma interval. It is then unconverged
    where its evaluations would run out before its iterations even at one an iteration (the status
    at the evaluations' end), converged where the decrement is below the unit (as at the
    iterations' end), and otherwise goes on. Returns
    ``(theta, r, J, status, converged)``.

    Parameters
    ----------
    fun : callable
        ``fun(theta) -> (r, J)``, residuals [-] and Jacobian.
    x0 : array_like
        Start [each parameter's unit].
    lo, hi : array_like
        Box bounds [each parameter's unit].
    scale : array_like
        Typical parameter sizes [each parameter's unit].
    max_iter : int
        Iterations at most.
    tol : float
        Gauss-Newton decrement at convergence [-] (chi-square).
    max_eval : int
        Model evaluations at most.

    Returns
    -------
    tuple
        ``(theta, r, J, status, converged)``.
    """
    steps = gauss_newton_steps(x0, lo, hi, scale, max_iter, tol, max_eval)
    try:
        th = next(steps)
        while True:
            try:
                res = fun(th)
            except SolverError as exc:
                th = steps.throw(exc)
                continue
            th = steps.send(res)
    except StopIteration as stop:
        return stop.value


def gauss_newton_steps(x0, lo, hi, scale, max_iter=30, tol=1e-3, max_eval=40):
    """:func:`gauss_newton` as a generator: yields each theta to evaluate and is sent its
    ``(r, J)`` (or thrown the :class:`SolverError` of that evaluation); returns
    ``(theta, r, J, status, converged)``.

    Parameters
    ----------
    x0 : array_like
        Start [each parameter's unit].
    lo, hi : array_like
        Box bounds [each parameter's unit].
    scale : array_like
        Typical parameter sizes [each parameter's unit].
    max_iter : int
        Iterations at most.
    tol : float
        Gauss-Newton decrement at convergence [-] (chi-square).
    max_eval : int
        Model evaluations at most.

    Returns
    -------
    generator
        Yields theta; returns ``(theta, r, J, status, converged)``.
    """
    th = np.asarray(x0, float).copy()
    r, J = yield th
    _finite_jac(J, th)
    cost = float(r @ r)
    lam = 0.0
    evals = 1
    last = None   # the last accepted step: (chi-square it removed, its step in scaled parameters)
    for it in range(1, max_iter + 1):
        # one unit of chi-square in the fit's own residual variance, its correlated residuals counted
        # as fewer samples (> 1 where the model's accuracy, not the noise, sets the residual): a
        # decrement below it is nothing the statistics can see
        unit = max(1.0, cost / max(len(r) - len(th), 1) * correlation_inflation(r, [len(r)]))
        Js = J * scale
        g = Js.T @ r
        # parameters held at a bound by the gradient take no part in the step
        free = ~(((th <= lo) & (g > 0)) | ((th >= hi) & (g < 0)))
        H = _curvature(Js)
        if H is None:  # only at the start: a step to such a point is refused below
            raise SolverError(f"the Gauss-Newton curvature overflows at theta = {np.round(th, 8).tolist()} "
                              f"(sensitivities up to {np.abs(Js).max():.1e})")
        gf, Hf = g[free], H[np.ix_(free, free)]
        try:
            dec = float(gf @ np.linalg.lstsq(Hf, gf, rcond=None)[0]) if free.any() else 0.0
        except np.linalg.LinAlgError as exc:
            raise SolverError(f"the Gauss-Newton system is singular at theta = {np.round(th, 8).tolist()}: {exc}") from None
        if dec < tol:
            return th, r, J, f"converged: Gauss-Newton decrement {dec:.1e} after {it - 1} iterations", True
        iters_left, evals_left = max_iter - it + 1, max_eval - evals
        if last is not None and stalled(last[0], last[1][free], Hf, unit, min(iters_left, evals_left)):
            # ended as its budget would have ended it: unconverged where the evaluations run out
            # before the iterations even at one an iteration (a pair's short budget); else converged
            # where the decrement is below the unit (as at the iterations' end); else it goes on
            if evals_left < iters_left:
                return th, r, J, f"stopped: stalled before its {max_eval} model evaluations (decrement {dec:.1e})", dec < unit
            if dec < unit:
                return th, r, J, (f"converged: stalled, Gauss-Newton decrement {dec:.1e} < {unit:.3g} after {it - 1} "
                                  "iterations"), True
        for _ in range(12):
            if evals >= max_eval:
                return th, r, J, f"stopped: {max_eval} model evaluations (decrement {dec:.1e})", dec < unit
            evals += 1
            # Marquardt's damping on the curvature of each parameter, floored at DAMPING_FLOOR of
            # the stiffest: a parameter the residuals hardly see at this point (a cross wind at
            # calm, its effect even in its speed) is otherwise left undamped and thrown to its
            # bound at every trial step, so that no step ever reduces the cost
            d = np.diag(Hf)
            A = Hf + lam * np.diag(np.maximum(d, DAMPING_FLOOR * d.max()) + 1e-12)
            step = np.zeros_like(th)
            try:
                step[free] = -np.linalg.lstsq(A, gf, rcond=None)[0] * scale[free]
            except np.linalg.LinAlgError:
                lam = max(lam * 10, 1e-3)
                continue
            cand = np.clip(th + step, lo, hi)
            try:
                rc, Jc = yield cand
                cc = float(rc @ rc)
            except SolverError:
                cc = float("inf")
            if cc < cost and _curvature(_finite_jac(Jc, cand) * scale) is not None:
                last = (cost - cc, (cand - th) / scale)
                th, r, J, cost = cand, rc, Jc, cc
                lam = 0.0 if lam <= 1e-3 else lam / 10
                break
            lam = max(lam * 10, 1e-3)
        else:
            return th, r, J, f"stopped: no step reduces the cost (decrement {dec:.1e})", dec < unit
    if dec < unit:  # less than one unit of chi-square left: statistically nothing more to fit
        return th, r, J, f"converged: Gauss-Newton decrement {dec:.1e} < {unit:.3g} after {max_iter} iterations", True
    return th, r, J, f"stopped after {max_iter} iterations (decrement {dec:.1e})", False


STALL_CHI2_SHARE = 0.05  #: a stalled fit's last step, over the budget left, removes less than this share of one unit of chi-square [-]
STALL_SIGMA_SHARE = 0.04  #: and moves no parameter by this share of its 1-sigma interval (1 % of its 95 % interval) [-]


def stalled(gain: float, step: np.ndarray, H: np.ndarray, unit: float, left: int) -> bool:
    """Whether a Levenberg-Marquardt fit has stalled: its last accepted step, repeated for each of
    the ``left`` iterations of its budget, would remove less than :data:`STALL_CHI2_SHARE` of one
    unit of chi-square (below anything the likelihood-ratio and held-out tests resolve) and move
    every parameter by less than :data:`STALL_SIGMA_SHARE` of its own 1-sigma interval (the
    Gauss-Newton covariance ``unit H^-1``): what is left of the budget cannot change the fit's
    figures by more than that.

    Parameters
    ----------
    gain : float
        Chi-square the last accepted step removed [-].
    step : ndarray
        That step in the scaled parameters of ``H`` (the free ones) [-].
    H : ndarray
        Gauss-Newton curvature ``J^T J`` of the scaled free parameters [-].
    unit : float
        One unit of chi-square in the fit's residual variance [-].
    left : int
        Iterations (model evaluations) the budget has left [-].

    Returns
    -------
    bool
        True when the fit has stalled.
    """
    if left * gain >= STALL_CHI2_SHARE * unit:
        return False
    sigma = np.sqrt(np.maximum(np.diag(np.linalg.pinv(H)), 0.0) * unit)
    return bool(np.all(left * np.abs(step) < STALL_SIGMA_SHARE * sigma))


def _curvature(Js):
    # the Gauss-Newton curvature, or None where a finite Jacobian's overflows: the roll-out's
    # sensitivities have run away there (a drag law driven negative), no point to step from
    with np.errstate(over="ignore", invalid="ignore"):
        H = Js.T @ Js
    return H if np.all(np.isfinite(H)) else None


def _finite_jac(J, th):
    if not np.all(np.isfinite(J)):
        raise SolverError(f"the Jacobian is not finite at theta = {np.round(th, 8).tolist()}")
    return J


def chi2_of(data: Data, effects=(), theta=None, mask=None, clock: bool = False) -> float:
    """Weighted sum of squared residuals of the nominal model (``effects=()``) or of a fit.

    Parameters
    ----------
    data : Data
        The log on the model's clock (:func:`~apogee_ctl.identify.fit.prepare`).
    effects : sequence of Effect
        Effects fitted; none for the nominal model.
    theta : array_like, optional
        Their parameters [each in its effect's unit]; neutral when None.
    mask : dict, optional
        ``{channel: boolean mask}`` of the samples used; all when None.
    clock : bool
        ``theta`` ends with a clock offset [s].

    Returns
    -------
    float
        Chi-square [-].
    """
    ev = Evaluator(data, tuple(effects), clock)
    r, _ = ev.residuals(ev.neutral() if theta is None else theta, mask)
    return float(r @ r)
