"""The boost's edges against the motor file: the file's thrust over mass, the speed the
accelerometer's samples miss through the motor's rise, and the accelerometer's total lag read from
the rise and the burnout's fall (:mod:`apogee_ctl.identify.instruments`)."""
from __future__ import annotations

import math

import numpy as np
from scipy.optimize import least_squares

from apogee_ctl.model.dynamics import FlightModel, mass_properties
from .fit import correlation_inflation, noise_sigma
from .kinematics import KIN_PARAMS, first_order, gravity_line, reconstruct

__all__ = ["rise_gap", "boost_template", "edge_lag"]

EDGE_BEFORE_S, EDGE_AFTER_S = 1.2, 1.5  #: the burnout window [s]
EDGE_RISE_BEFORE_S, EDGE_RISE_AFTER_S = 0.3, 1.2  #: the ignition window round the reconstructed lift-off [s]
EDGE_DT_S = 0.005      #: step of the boost's template (the file's thrust rises within tens of ms) [s]
#: the edges' model-form error: one standard error of this share of the lag joins its interval (set on
#: the independent simulator's logs, whose lags the edges read 1.5-2 % low in median, 8 % at worst) [-]
EDGE_FORM_REL = 0.03
EDGE_PROFILE_S = 0.02  #: step of the lag's profile (a fifth of the negligible band's lag) [s]


RISE_WINDOW_S = 0.5    #: the rise's interpolation loss counted this long after lift-off (the rise and its corner) [s]
RISE_PHASES = 64       #: sample phases the rise's loss is averaged over [-]


RISE_FORM_REL = 0.1    #: the rise in the log against the motor file's: this share of the specific force above rest [-]


def rise_gap(tm, tpl, ge: float, dt: float, first=None, sigma_a: float = 0.3, before: bool = True) -> tuple:
    """Mean and spread of the speed the accelerometer's samples miss through the motor's rise [m/s].

    The motor's thrust rises within tens of milliseconds, inside a sample gap or two: the
    samples, linearly interpolated, cut the rise's corners, by an amount set by where the samples
    fall in the rise (the ignition's phase in the gap). A concave corner whose slopes differ by
    ``ds`` loses ``ds u (dt - u) / 2`` for a sample ``u`` after it, ``ds dt^2 / 12`` on average
    over the phase: averaged over the phase the corners of a rise from rest to the plateau
    cancel, but a log whose first sample falls at lift-off (a logger started by the launch) misses
    1.3 m/s at 10 Hz of the file's rise (1300 m/s^3 for 75 ms), which left out reads as an
    accelerometer bias (a speed error at lift-off grows the height like ``t``, a bias like
    ``t^2 / 2``). For each phase the loss is the motor file's thrust over mass (the specific force
    along the rail: the drag is nil in the rise) against its samples' interpolation, samples
    before lift-off reading ``ge``; the phase is uniform over the gap, or, given the log's samples
    round the rise, weighted by how well the file's rise through that phase predicts them
    (their noise and :data:`RISE_FORM_REL` of the rise: the log's motor is not the file's to the
    percent). The spread for a step from ``ge`` to ``a_first`` is ``(a_first - ge) dt / sqrt(12)``.

    Parameters
    ----------
    tm, tpl : ndarray
        The motor file's time [s] and thrust over mass [m/s^2] (:func:`boost_template`).
    ge : float
        The reading at rest on the rail [m/s^2].
    dt : float
        The accelerometer's sample step [s].
    first : sequence of float, optional
        The log's samples from the first one above ``ge`` plus the detection threshold, up to
        three, after the one before it when ``before`` [m/s^2]: the phase weighted by them.
    sigma_a : float
        The accelerometer's noise [m/s^2].
    before : bool
        Whether ``first`` starts with the sample before the first above the threshold (a log
        that starts in flight has none).

    Returns
    -------
    tuple of float
        ``(mean, spread)``: the speed beyond the samples' interpolation [m/s] (the spread at least 0.01).
    """
    above = np.nonzero(tpl > ge)[0]
    if len(above) == 0 or dt <= 0.0:
        return 0.0, 0.01
    t_lift = float(tm[above[0]])

    def spec(t):
        return np.where(t < t_lift, ge, np.maximum(np.interp(t, tm, tpl), ge))
    # from a gap before lift-off: the interpolation rises from the last sample at rest
    fine = np.arange(t_lift - 2 * dt, t_lift + RISE_WINDOW_S, min(dt / 50.0, 5e-4))
    area_true = np.trapezoid(spec(fine) - ge, fine)
    # u: the time after lift-off of the first sample above the threshold (the one before it may
    # already be on the rise, under the threshold)
    u = (np.arange(2 * RISE_PHASES) + 0.5) / RISE_PHASES * dt
    miss, chi2 = np.zeros(len(u)), np.zeros(len(u))
    for n, uu in enumerate(u):
        ts = np.arange(t_lift + uu - 3 * dt, t_lift + RISE_WINDOW_S + 2 * dt, dt)
        miss[n] = area_true - np.trapezoid(np.interp(fine, ts, spec(ts)) - ge, fine)
        if first is not None and len(first):
            pred = spec(t_lift + uu + dt * (np.arange(len(first)) - int(before)))
            var = sigma_a**2 + (RISE_FORM_REL * (pred - ge)) ** 2
            chi2[n] = float(np.sum((np.asarray(first, float) - pred) ** 2 / var))
    if first is None or not len(first):
        w = (u < dt).astype(float)                  # the phase uniform over one gap
    else:
        w = np.exp(-0.5 * (chi2 - chi2.min()))
    mean = float(np.sum(w * miss) / np.sum(w))
    sd = float(np.sqrt(np.sum(w * (miss - mean) ** 2) / np.sum(w)))
    # the file's rise is not the log's: the loss itself known to that share of its size over the phase
    typical = float(np.sqrt(np.mean(miss[u < dt] ** 2)))
    return mean, max(math.hypot(sd, RISE_FORM_REL * math.hypot(mean, typical)), 0.01)


def boost_template(model: FlightModel):
    """The motor file's thrust over mass on a fine grid of file time (:data:`EDGE_DT_S`).

    Parameters
    ----------
    model : FlightModel
        The rocket (its motor file and mass properties).

    Returns
    -------
    tuple
        ``(tm [s], T/m [m/s^2], mass [kg], file time where the rise ends: half the peak thrust [s],
        file time of burnout: the fastest fall of T/m after its peak [s])``.
    """
    motor, cfg = model.motor, model.cfg
    tm = np.arange(0.0, motor.burn_time_s * 1.3, EDGE_DT_S)
    thrust = np.array([float(motor.thrust(t)) for t in tm])
    coarse = tm[::40]
    mass = np.interp(tm, coarse, [float(mass_properties(cfg, motor, t).mass) for t in coarse])
    tpl = thrust / mass
    ip = int(np.argmax(thrust > 0.5 * thrust.max()))     # the rise is over once half the peak is reached
    k_tb = int(np.argmax(tpl)) + int(np.argmin(np.diff(tpl[int(np.argmax(tpl)):])))
    return tm, tpl, mass, float(tm[ip]), float(tm[k_tb])


def edge_lag(model: FlightModel, ta, aa, t_scale: float = 1.0, rec=None):
    """The accelerometer's total lag from both edges of the boost: the ignition's rise and the
    burnout's fall against the motor file's thrust over mass, through a first-order filter.

    The specific force the accelerometer would read with no lag is, on true time ``t``: at rest on
    the rail ``g sin(elevation)`` until the file's thrust over mass (``gain`` x, on the file's clock
    ``tsc (t - t_ign)``) exceeds it, then thrust over mass minus the drag over mass
    (``c0 exp(c1 (v / v_max - 1)) v^2 rho / (rho0 m)``, c0 [kg/m]: a drag coefficient that is positive and
    grows or falls with the speed along the accelerometer's own reconstructed
    path ``rec``, read ``lag`` later). Its first-order filter of time constant ``lag`` is fitted to the accelerometer in
    a window round lift-off and one round burnout. The lag rounds both edges alike; the ignition
    (a rise of some 10 g within tens of milliseconds in the file) fixes the time shift, and the time
    between the edges the file's time scale, so the tail-off's stretch does not pass for a lag.

    Parameters
    ----------
    model : FlightModel
        The rocket (its motor file, rail and gravity).
    ta, aa : ndarray
        Accelerometer times [s of the log's clock] and axial specific force [m/s^2].
    t_scale : float
        The log's clock over true time [-] (1 + its rate).
    rec : dict, optional
        The accelerometer's reconstructed path (:func:`~apogee_ctl.identify.kinematics.reconstruct`);
        reconstructed at the neutral instruments when None.

    Returns
    -------
    dict or None
        ``lag`` [s] with its standard error ``se`` [s] (the fit's ``se_fit``, the two edges' difference
        and :data:`EDGE_FORM_REL`), each edge's own lag ``rise_lag``, ``burnout_lag`` [s], the ignition's
        ``shift`` [s], the file's ``time_scale`` [-] and the fit's ``chi2`` per degree of freedom [-];
        None when the log has no such edges.
    """
    g0, _ = gravity_line(model)
    ge = g0 * math.sin(math.radians(model.cfg.site.rail_angle_deg))
    tm, tpl, mass, t_rise, t_tb = boost_template(model)
    tau = np.asarray(ta, float) / t_scale
    a = np.asarray(aa, float)
    if len(a) < 20:
        return None
    if rec is None:
        rec = reconstruct(model, ta, aa, np.zeros(len(KIN_PARAMS)), float(tau[-1]), noise_sigma(a))
    dt_a = float(np.median(np.diff(tau)))
    # the rise: the first sample past half the climb from the rail's reading to the boost's (the
    # step lies between it and the sample before); the file's rise at the same half
    k_up = np.flatnonzero(a > ge + 0.5 * (np.percentile(a, 95) - ge))
    if not len(k_up):
        return None
    t_lift = float(tau[k_up[0]]) - 0.5 * dt_a if k_up[0] > 0 else float(tau[0])   # else: a log from lift-off
    w = max(1, int(round(0.1 / max(dt_a, 1e-3))))
    sm = np.convolve(a, np.ones(w) / w, mode="same")
    jp = int(np.argmax(sm))
    if jp >= len(sm) - 5:
        return None
    jb = jp + int(np.argmin(np.diff(sm[jp:])))
    t_b = float(tau[jb])
    win = (((tau >= t_lift - EDGE_RISE_BEFORE_S) & (tau <= t_lift + EDGE_RISE_AFTER_S))
           | ((tau >= t_b - EDGE_BEFORE_S) & (tau <= t_b + EDGE_AFTER_S)))
    if win.sum() < 15 or tau[-1] < t_b + 0.5 * EDGE_AFTER_S or t_b - t_lift < 0.5:
        return None
    grid = np.arange(min(t_lift - 1.0, float(tau[0])), t_b + EDGE_AFTER_S + EDGE_DT_S, EDGE_DT_S)
    tw, aw = tau[win], a[win]
    sig = noise_sigma(a)
    # the drag's speed: the accelerometer's path is its lagged speed integrated, so it runs ``lag``
    # late; it is read that much later (drag is slow next to the edges)
    ext = np.arange(grid[0], grid[-1] + 1.6, EDGE_DT_S)
    v = np.interp(ext, rec["tau"], rec["v"], left=0.0)
    rho = np.asarray(model.atmosphere.density(np.interp(ext, rec["tau"], rec["h"], left=0.0)), float).ravel()
    k_lo = int(np.argmax(tpl > ge + 0.5 * (np.percentile(tpl[tpl > 0], 95) - ge)))
    t_ign0 = t_lift - float(tm[k_lo])
    tsc0 = float(np.clip((t_tb - float(tm[k_lo])) / max(t_b - t_lift, 0.1), 0.75, 1.25))
    m = np.interp(tsc0 * (ext - t_ign0), tm, mass)
    qn_ext = v**2 * rho / float(model.atmosphere.density(0.0)) / m
    vrel_ext = v / max(float(v.max()), 1.0) - 1.0

    def model_acc(p):
        lag, t_ign, gain, tsc, c0, c1 = p
        qn, vrel = np.interp(grid + lag, ext, qn_ext), np.interp(grid + lag, ext, vrel_ext)
        ft = tsc * (grid - t_ign)
        f = gain * np.interp(ft, tm, tpl, left=0.0, right=0.0)
        f = np.where(ft < t_rise, np.maximum(f, ge), f) - c0 * np.exp(c1 * vrel) * qn
        return np.interp(tw, grid, first_order(f, lag, EDGE_DT_S))

    def resid(p):
        return (model_acc(p) - aw) / sig

    lvl = float(np.median(aw[(tw > t_b - 0.8) & (tw < t_b - 0.3)])) if ((tw > t_b - 0.8) & (tw < t_b - 0.3)).any() else ge
    gain0 = float(np.clip(max(lvl, 1.0) / max(float(np.interp(t_tb - 0.5, tm, tpl)), 1.0), 0.6, 1.4))
    after = aw[tw > t_b + 0.5]
    q_b = float(np.interp(t_b + 0.5, ext, qn_ext))
    c00 = float(np.clip(-np.median(after) / max(q_b, 1.0), 0.0, 0.05)) if len(after) else 0.0
    sc = np.array([0.05, 0.02, 0.05, 0.05, 1e-4, 0.1])
    lo = np.array([0.0, t_ign0 - 0.6, 0.5, 0.7, 0.0, -2.0])
    hi = np.array([1.5, t_ign0 + 0.3, 1.5, 1.3, 0.05, 5.0])
    best = None
    for lag0 in (0.02, 0.2, 0.5):
        # the ignition's time for this lag first by a scan (between samples the cost is flat in it)
        scan = np.arange(t_ign0 - 0.3, t_ign0 + 0.1, 0.25 * min(dt_a, 0.04))
        costs = [float(np.sum(resid(np.array([lag0, ti, gain0, tsc0, c00, 0.0])) ** 2)) for ti in scan]
        p0 = np.clip(np.array([lag0, scan[int(np.argmin(costs))], gain0, tsc0, c00, 0.0]), lo, hi)
        s = least_squares(lambda z: resid(z * sc), p0 / sc, bounds=(lo / sc, hi / sc), diff_step=1e-3, max_nfev=100)
        s.x, s.jac = s.x * sc, s.jac / sc
        if best is None or s.cost < best.cost:
            best = s
    r = best.fun
    dof = max(len(r) - len(best.x), 1)
    s2 = max(float(r @ r) / dof, 1.0)
    infl = correlation_inflation(r, [len(r)])
    # the lag's standard error from its profile: the lag moved by EDGE_PROFILE_S, the rest refitted
    # (at a lag near zero the filter's slope vanishes and a linearised covariance says nothing)
    lag_p = float(best.x[0]) + EDGE_PROFILE_S

    def profile(z):
        return resid(np.concatenate([[lag_p], z * sc[1:]]))
    sp = least_squares(profile, best.x[1:] / sc[1:], bounds=(lo[1:] / sc[1:], hi[1:] / sc[1:]), diff_step=1e-3,
                       max_nfev=40)
    d_chi2 = 2.0 * max(sp.cost - best.cost, 0.0) / (s2 * infl)
    se_fit = EDGE_PROFILE_S / math.sqrt(max(d_chi2, 1e-12))
    # the template's own error: each edge alone (the rest held) reads the lag; were the file's edges
    # the flown ones they would agree, so half their difference joins the interval, with the
    # model-form share EDGE_FORM_REL
    each = []
    for mask in (tw <= t_lift + EDGE_RISE_AFTER_S, tw >= t_b - EDGE_BEFORE_S):
        def one(z, mask=mask):
            return resid(np.concatenate([[z[0] * sc[0]], best.x[1:]]))[mask]
        s1 = least_squares(one, [best.x[0] / sc[0]], bounds=([0.0], [hi[0] / sc[0]]), diff_step=1e-3, max_nfev=40)
        each.append(float(s1.x[0] * sc[0]))
    se = math.sqrt(se_fit**2 + (0.5 * (each[0] - each[1]))**2 + (EDGE_FORM_REL * float(best.x[0]))**2)
    return {"lag": float(best.x[0]), "se": se, "se_fit": se_fit, "rise_lag": each[0], "burnout_lag": each[1],
            "shift": float(best.x[1] - t_ign0), "time_scale": float(best.x[3]), "chi2": float(r @ r) / dof}
