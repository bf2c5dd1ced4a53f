"""Is this log a flight, a whole flight, and this rocket's flight? Checked before any fit.

:func:`measured_apogee` finds the apogee in a log's altitude only when the log shows one: a lift-off
(the altitude rises :data:`LIFTOFF_RISE_M` above the pad) and either a descent after the highest
sample (at least :data:`DESCENT_MIN_M`, or :data:`DESCENT_MIN_FRAC` of the height; the reader may
have cut it off and noted so) or a climb rate near zero at the end. A log that stops while the
rocket climbs has no measured apogee, and says so.

:func:`consistency_warnings` compares the boost the log shows with the boost this rocket's motor
gives in the nominal simulation: the burn time (specific force positive), the velocity gained
during it (the integral of the axial specific force, the impulse per unit mass) and the peak
acceleration; or, without an accelerometer, the apogee and its time. A ratio beyond
:data:`RATIO_LIMITS` is named in a warning: the log may be another rocket's, or another motor's.
"""
from __future__ import annotations

import math

import numpy as np

from apogee_ctl.errors import ModelError

__all__ = ["climbing_at_end", "LIFTOFF_RISE_M", "DESCENT_MIN_M", "DESCENT_MIN_FRAC", "RATE_WINDOW_S", "END_RATE_FRAC",
           "END_RATE_MIN_MPS", "RATIO_LIMITS", "measured_apogee", "consistency_warnings"]

LIFTOFF_RISE_M = 10.0      #: a log whose altitude never rises this far above the pad holds no flight [m]
DESCENT_MIN_M = 3.0        #: the altitude must fall this far after the peak for an apogee [m]
DESCENT_MIN_FRAC = 0.005   #: ... or this fraction of the peak height, if larger
RATE_WINDOW_S = 0.5        #: climb rate judged over this span [s]
END_RATE_FRAC = 0.05       #: still climbing: a final rate above this fraction of the largest
END_RATE_MIN_MPS = 5.0     #: ... and above this [m/s]
RATIO_LIMITS = (0.7, 1.4)  #: log / simulation ratios of boost figures taken as the same rocket


def measured_apogee(log) -> tuple[float | None, float | None, str]:
    """``(apogee [m], its time since lift-off [s], note)``: the apogee is None (and the note says
    why) when the log ends before apogee. :class:`ModelError` when the log holds no lift-off."""
    if not log.has("altitude_agl"):
        raise ModelError(log.source, "altitude_agl", "the log needs an altitude (or pressure) channel for the apogee")
    h = log["altitude_agl"]
    t, v = np.asarray(h.t, dtype=float), np.asarray(h.values, dtype=float)
    ok = np.isfinite(t) & np.isfinite(v) & (t >= 0.0)
    t, v = t[ok], v[ok]
    if len(v) < 3 or np.max(v) - v[0] < LIFTOFF_RISE_M:
        rise = (np.max(v) - v[0]) if len(v) else 0.0
        raise ModelError(log.source, "altitude_agl", f"no lift-off: {len(v)} samples after t = 0, the altitude rises "
                         f"{rise:.1f} m (a flight rises more than {LIFTOFF_RISE_M:g} m)")
    i = int(np.argmax(v))
    drop = v[i] - v[i:].min()
    need = max(DESCENT_MIN_M, DESCENT_MIN_FRAC * v[i])
    # the reader cuts a log at its apogee when a descent follows (and notes it): the descent was seen
    cut_at_apogee = any("after apogee" in n and "masked" in n for n in log.notes)
    if drop < need and not cut_at_apogee and climbing_at_end(t, v):
        return None, None, (f"the log ends at t = {t[-1]:.2f} s before apogee (highest altitude {v[i]:.1f} m at "
                            f"{t[i]:.2f} s, no descent after it): no measured apogee")
    return float(v[i]), float(t[i]), ""


def climbing_at_end(t, v) -> bool:
    """Whether the altitude still rises at the end of the log: its rate over the last
    :data:`RATE_WINDOW_S` above :data:`END_RATE_FRAC` of the largest rate of the flight (a log
    that ends at apogee has a climb rate near zero there)."""
    grid = np.arange(t[0], t[-1] + 1e-9, RATE_WINDOW_S)
    if len(grid) < 3:
        return True
    h = np.interp(grid, t, v)
    rate = np.diff(h) / RATE_WINDOW_S
    return bool(rate[-1] > max(END_RATE_MIN_MPS, END_RATE_FRAC * rate.max()))


def _boost(t, a):
    """Burn time [s], specific-force integral over it [m/s] and peak [m/s^2] of an axial
    specific-force series from lift-off (t >= 0): the burn ends where the force first turns
    negative after its peak (drag alone; a noisy sample at lift-off does not end it)."""
    sel = np.isfinite(t) & np.isfinite(a) & (t >= 0.0)
    t, a = t[sel], a[sel]
    if len(t) < 3:
        return None
    ip = int(np.argmax(a))
    neg = np.flatnonzero(a[ip:] < 0.0)
    k = ip + int(neg[0]) if len(neg) else len(a)
    if k < 2:
        return None
    tb = float(t[k - 1] - t[0])
    dv = float(np.sum(0.5 * (a[1:k] + a[:k - 1]) * np.diff(t[:k])))
    return tb, dv, float(a[:k].max())


def consistency_warnings(model, log, result, t_liftoff_s: float) -> list[str]:
    """Warnings naming each boost figure of ``log`` far from what ``model``'s motor gives in
    ``result`` (its nominal flight, lift-off at ``t_liftoff_s`` [s after ignition])."""
    res, t0 = result, t_liftoff_s
    ts = res.t - t0
    lo, hi = RATIO_LIMITS
    out = []
    motor = model.motor.eng.name

    def judge(what, log_v, sim_v, unit, fmt="{:.3g}"):
        if sim_v is None or log_v is None or not (math.isfinite(log_v) and math.isfinite(sim_v)) or sim_v <= 0:
            return
        r = log_v / sim_v
        if not lo <= r <= hi:
            out.append(f"{what} {fmt.format(log_v)} {unit} in the log against {fmt.format(sim_v)} {unit} for "
                       f"{model.cfg.name} on the {motor} (ratio {r:.2f}): is this the rocket's log, with this motor?")
    if log.has("accel_axial"):
        ch = log["accel_axial"]
        b_log = _boost(np.asarray(ch.t, dtype=float), np.asarray(ch.values, dtype=float))
        b_sim = _boost(ts, res.series("accel_axial"))
        if b_log and b_sim:
            judge("burn time", b_log[0], b_sim[0], "s", "{:.2f}")
            judge("velocity from the boost (impulse per unit mass)", b_log[1], b_sim[1], "m/s", "{:.0f}")
            judge("peak acceleration", b_log[2], b_sim[2], "m/s^2", "{:.0f}")
            return out
    try:
        ap, t_ap, _ = measured_apogee(log)
    except ModelError:
        return out
    if ap is not None:
        judge("apogee", ap, float(res.apogee_agl_m), "m", "{:.0f}")
        judge("time to apogee", t_ap, float(res.t_apogee_s - t0), "s", "{:.1f}")
    return out
