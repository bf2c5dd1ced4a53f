"""The model's own accuracy (the floor) and where a residual departs (localisation).

**Floor.** No simulation matches an independent one, or a rocket, to the noise level. The floor
is the smooth discrepancy the nominal model is allowed, per channel, as an RMS [SI]. It stands for
the model's measured accuracy on rockets it was not compared against before
(``tests/calibrate_floor.py``, its rows in ``tests/data/calibrate_floor.json``): ten rockets,
motors and sites drawn from the untunable benchmark's ranges with a seed of their own, flown clean
by our model and by the independent simulator (``tests/independent_sim.py``: its own atmosphere,
gravity, drag spline and integrator), the clock aligned:

- altitude RMS in the worst phase of each flight (boost, coast, each brake step): 0.14-0.80 % of
  apogee, median 0.43 %; over the whole ascent 0.07-0.54 %; apogee 0.04-1.16 %, median 0.65 %
  (largest at low, cool sites: the gap is the two codes' drag against the air, not their
  atmospheres, which agree to 1e-4);
- axial specific force after burnout: 0.04-0.12 m/s^2 RMS;
- on the rocket both codes were first compared on (the air-brake rocket at its own site): 0.06 %
  RMS, 0.08 % of apogee; the shipped real flights (``models/logs``) differ from their rocket files
  by 0.5 % (Bella Lui) and 1.3 % (NDRT 2020) of apogee, their own departures included (what identification is for).

Hence the defaults: altitude 0.80 % of the nominal apogee (the largest worst-phase gap of the
ten; at least 1 m), accelerometer 0.5 m/s^2 (three times that on the rail and in the boost, where a
motor's thrust curve is itself good to a few per cent), vertical speed 0.5 m/s, pressure the
altitude floor times the pad's rho g, gyros 0.003 rad/s. Only the independent simulator set them;
RocketPy and the third truth of the benchmark only score them. A rocket whose model has been
validated more closely (against its own flights or another code) states its floor in its file's
``[identify]`` table (``floor_altitude_m``, ``floor_accel_mps2``, ``floor_vz_mps``,
``floor_pressure_Pa``, ``floor_gyro_radps``), or the command line does
(``--floor altitude_agl=3,accel_axial=0.8``); the answer says which.

An effect is named only when, in some phase of the flight, it removes more than the floor's
share of the residual: ``sqrt(ms_before - ms_after) > floor`` (mean squares over that phase's
samples of one channel); a second effect only when the pair does that against the best single,
and predicts the held-out part of the flight better than each of its effects alone by more than
the floor's chi-square there (:func:`floor_chi2`; ``select._heldout_choice``).

**Localisation.** The nominal residual by phase (rail, boost, unbraked coast, each brake step)
and by signature: how much of it one linearised step of each library effect removes, grouped
as a scale, a time shift, a lag, a Mach-correlated, an angle-correlated, an offset or another
shape. The screening orders the candidate fits and prunes those that cannot reach the floor.
"""
from __future__ import annotations

import math

import numpy as np

from apogee_ctl.errors import SolverError
from .fit import BRAKE_ON_RAD, Data, Evaluator, brake_command, evaluate_many

__all__ = ["floors", "phases", "phase_floor", "phase_rms", "explained", "screen", "signatures", "floor_chi2", "floor_source", "excess", "FLOOR_KEYS", "FLOOR_ALTITUDE_SHARE", "FLOOR_MIN", "PRUNE_SHARE", "SIGNATURE", "MIN_PHASE_S", "BOOST_ACCEL_FACTOR"]

FLOOR_KEYS = {"altitude_agl": "floor_altitude_m", "accel_axial": "floor_accel_mps2", "vz": "floor_vz_mps",
              "pressure": "floor_pressure_Pa", "gyro_x": "floor_gyro_radps", "gyro_y": "floor_gyro_radps",
              "gyro_z": "floor_gyro_radps"}
FLOOR_ALTITUDE_SHARE = 8.0e-3   #: altitude floor as a share of the nominal apogee (tests/calibrate_floor.py: the largest of ten other rockets' worst-phase gaps)
FLOOR_MIN = {"altitude_agl": 1.0, "accel_axial": 0.5, "vz": 0.5, "gyro_x": 0.003, "gyro_y": 0.003, "gyro_z": 0.003}
PRUNE_SHARE = 0.25  #: a candidate whose linearised step removes less than this share of the floor is not fitted

#: signature group of each library effect (effects registered from outside go to "other")
SIGNATURE = {"drag_scale": "scale", "thrust_scale": "scale", "mass": "scale", "altimeter_scale": "scale",
             "vz_scale": "scale", "brake_cd0_scale": "scale",
             "brake_lag": "lag", "altitude_lag": "lag", "accel_lag": "lag", "altitude_average": "lag",
             "accel_average": "lag",
             "drag_mach": "mach", "brake_mach": "mach",
             "brake_cd_angle": "angle", "brake_exponent": "angle",
             "accel_bias": "offset", "altimeter_offset": "offset",
             "burn_time": "time shift", "thrust_warp": "time shift", "thrust_tilt": "other", "air_temperature": "scale"}


def floors(data: Data, apogee_m: float, overrides: dict | None = None) -> dict:
    """The floor per fitted channel [SI RMS]: defaults (module docstring), then the rocket file's
    ``[identify]`` table, then ``overrides`` ({channel: value}).

    Parameters
    ----------
    data : Data
        The log on the model's clock (:func:`~apogee_ctl.identify.fit.prepare`).
    apogee_m : float
        Nominal apogee [m].
    overrides : dict, optional
        ``{channel: RMS}`` [SI unit of the channel] given on the command line.

    Returns
    -------
    dict
        ``{channel: RMS}`` [SI unit of the channel].
    """
    out = {}
    rho_g = float(data.model.atmosphere.air(0.0).density) * 9.80665 if "pressure" in data.channels else 0.0
    alt = max(FLOOR_MIN["altitude_agl"], FLOOR_ALTITUDE_SHARE * apogee_m)
    file = getattr(data.model.cfg, "identify", None)
    for c in data.channels:
        v = {"altitude_agl": alt, "pressure": alt * rho_g}.get(c, FLOOR_MIN.get(c, 0.0))
        key = FLOOR_KEYS.get(c)
        if file is not None and key and getattr(file, key, None) is not None:
            v = float(getattr(file, key))
        if overrides and c in overrides:
            v = float(overrides[c])
        out[c] = v
    return out


MIN_PHASE_S = 1.0  #: a phase shorter than this joins the next (a floor over a few samples is noise)
BOOST_ACCEL_FACTOR = 3.0  #: the accelerometer floor is this many times larger on the rail and in the boost


def phases(data: Data, t_rail_exit: float, tau: float = 0.0) -> dict:
    """``{phase: {channel: mask}}``: rail, boost, unbraked coast, and each brake step (from a
    change of the logged command to the next change that follows a hold); a phase shorter than
    :data:`MIN_PHASE_S` joins the next one. The samples, the model's rail exit and burnout and the
    brake command are on one clock, the log's moved by the clock offset ``tau``
    (:func:`~apogee_ctl.identify.fit.brake_command`); the brake steps are labelled in the log's time.

    Parameters
    ----------
    data : Data
        The log on the model's clock (:func:`~apogee_ctl.identify.fit.prepare`).
    t_rail_exit : float
        Rail exit [s since ignition].
    tau : float
        Clock offset of the log (the nominal model's fitted one) [s].

    Returns
    -------
    dict
        ``{phase label: {channel: mask}}``.
    """
    tb = data.model.motor.burn_time_s
    tg = data.t_grid[:-1]
    u = data.u_cmd if data.brake_t is None else np.array(brake_command(data)(tau)[0]).ravel()
    ts = {c: data.t[c] + tau for c in data.channels}     # the samples on the model's clock
    on = u > BRAKE_ON_RAD
    du = np.abs(np.diff(u, prepend=u[0])) > 1e-6
    bounds = [("rail", tg[0]), ("boost", t_rail_exit), ("coast", tb)]
    last_change = -np.inf
    for k in np.nonzero(du)[0]:
        if tg[k] - last_change > MIN_PHASE_S and tg[k] >= tb:
            bounds.append(("step", tg[k]))
        last_change = tg[k]
    bounds.sort(key=lambda b: b[1])
    t_end = max(float(ts[c][-1]) for c in data.channels) + 1e-9
    segs = []
    for i, (name, a) in enumerate(bounds):
        b = bounds[i + 1][1] if i + 1 < len(bounds) else t_end
        if b - a <= 0:
            continue
        if segs and segs[-1][2] - segs[-1][1] < MIN_PHASE_S:
            segs[-1] = (segs[-1][0] + "+" + name, segs[-1][1], b)
        else:
            segs.append((name, a, b))
    out, n_brake, n_coast = {}, 0, 0
    for name, a, b in segs:
        if name.endswith("step"):   # a brake step while the command holds deployed, else coast
            name = name[:-4] + ("brake step" if np.mean(on[(tg >= a) & (tg < b)]) > 0.5 else "coast")
        if "brake step" in name:
            n_brake += 1
            label = f"brake step {n_brake} ({a - tau - data.t_offset:.1f} s)"
        elif name == "coast":
            n_coast += 1
            label = "coast" if n_coast == 1 else f"coast {n_coast} ({a - tau - data.t_offset:.1f} s)"
        else:
            label = name
        out[label] = {c: (ts[c] >= a) & (ts[c] < b) for c in data.channels}
    return {k: v for k, v in out.items() if any(m.any() for m in v.values())}


def phase_floor(floor: dict, phase: str, channel: str) -> float:
    """The floor of ``channel`` in ``phase`` (the accelerometer's is wider where the motor burns:
    a motor's thrust curve is itself good to a few per cent).

    Parameters
    ----------
    floor : dict
        ``{channel: RMS}`` the model's accuracy [SI unit of the channel].
    phase : str
        Phase label of :func:`phases`.
    channel : str
        Fitted channel.

    Returns
    -------
    float
        The floor [SI unit of the channel].
    """
    f = floor.get(channel, 0.0)
    if channel == "accel_axial" and ("rail" in phase or "boost" in phase):
        return f * BOOST_ACCEL_FACTOR
    return f


def phase_rms(data: Data, pred: dict, ph: dict) -> dict:
    """``{phase: {channel: RMS of prediction - log}}`` (phases with samples of that channel).

    Parameters
    ----------
    data : Data
        The log on the model's clock (:func:`~apogee_ctl.identify.fit.prepare`).
    pred : dict
        ``{channel: (prediction, its Jacobian)}`` of :meth:`~apogee_ctl.identify.fit.Evaluator.predict`.
    ph : dict
        ``{phase: {channel: mask}}`` of :func:`phases`.

    Returns
    -------
    dict
        ``{phase: {channel: RMS}}`` [SI unit of the channel].
    """
    out = {}
    for name, masks in ph.items():
        for c, m in masks.items():
            if m.any():
                e = pred[c][0][m] - data.y[c][m]
                out.setdefault(name, {})[c] = float(np.sqrt(np.mean(e**2)))
    return out


def explained(data: Data, pred_ref: dict, pred: dict, ph: dict, floor: dict) -> tuple[float, str]:
    """Largest ``sqrt(ms_ref - ms) / floor`` over phases and channels, and where: how far above the
    model's accuracy ``pred`` improves on ``pred_ref`` (>1: more than the floor).

    Parameters
    ----------
    data : Data
        The log on the model's clock (:func:`~apogee_ctl.identify.fit.prepare`).
    pred_ref : dict
        Reference predictions (:meth:`~apogee_ctl.identify.fit.Evaluator.predict`).
    pred : dict
        ``{channel: (prediction, its Jacobian)}`` of :meth:`~apogee_ctl.identify.fit.Evaluator.predict`.
    ph : dict
        ``{phase: {channel: mask}}`` of :func:`phases`.
    floor : dict
        ``{channel: RMS}`` the model's accuracy [SI unit of the channel].

    Returns
    -------
    tuple
        ``(improvement in floors [-], where: channel and phase)``.
    """
    best, where = 0.0, ""
    for name, masks in ph.items():
        for c, m in masks.items():
            fc = phase_floor(floor, name, c)
            if not m.any() or fc <= 0:
                continue
            ms0 = float(np.mean((pred_ref[c][0][m] - data.y[c][m]) ** 2))
            ms1 = float(np.mean((pred[c][0][m] - data.y[c][m]) ** 2))
            # the noise is not the model's: what the floor measures is the discrepancy above it
            v = math.sqrt(max(ms0 - ms1, 0.0)) / fc
            if v > best:
                best, where = v, f"{c} in {name}"
    return best, where


def screen(data: Data, effects, tau0, columns: dict | None = None) -> dict:
    """One linearised (Gauss-Newton) step of each effect from its start, the clock at ``tau0``:
    ``{name: share of the nominal chi-square it removes}``.

    Parameters
    ----------
    data : Data
        The log on the model's clock (:func:`~apogee_ctl.identify.fit.prepare`).
    effects : sequence of Effect
        The effects, in the order of their stacked parameters.
    tau0 : array_like
        Clock offset of the nominal fit [s], as a 1-vector.
    columns : dict, optional
        Filled with ``{effect name: its weighted sensitivity}`` (the Jacobian columns of its
        parameters, without the clock's) at that point.

    Returns
    -------
    dict
        ``{effect name: share of the nominal chi-square removed}`` [-].
    """
    nom = Evaluator(data, ())
    r0, _ = nom.residuals(tau0)
    chi0 = float(r0 @ r0)
    out = {}
    asked = [(Evaluator(data, (e,)), np.concatenate([e.start, tau0]), None) for e in effects]
    for e, res in zip(effects, evaluate_many(asked)):
        if isinstance(res, SolverError):
            continue
        r, J = res
        if not np.all(np.isfinite(J)):
            continue
        if columns is not None:
            columns[e.name] = J[:, :e.k]
        g = J.T @ r
        try:
            dec = float(g @ np.linalg.lstsq(J.T @ J, g, rcond=None)[0])
        except np.linalg.LinAlgError:
            continue
        out[e.name] = max(0.0, min(1.0, (chi0 - (float(r @ r) - dec)) / max(chi0, 1e-300)))
    return out


def signatures(screened: dict) -> dict:
    """``{signature: (best share of the nominal chi-square removed, by which effect)}``.

    Parameters
    ----------
    screened : dict
        :func:`screen`'s shares [-] by effect name.

    Returns
    -------
    dict
        ``{signature: (share [-], effect name)}``, best first.
    """
    out = {}
    for name, share in screened.items():
        g = SIGNATURE.get(name, "other")
        if g not in out or share > out[g][0]:
            out[g] = (share, name)
    return dict(sorted(out.items(), key=lambda kv: -kv[1][0]))


def floor_chi2(data: Data, floor: dict, masks: dict | None = None) -> float:
    """The chi-square a discrepancy of the floor's RMS in every channel would leave (over the
    samples of ``masks`` only, e.g. the held-out part of the flight).

    Parameters
    ----------
    data : Data
        The log on the model's clock (:func:`~apogee_ctl.identify.fit.prepare`).
    floor : dict
        ``{channel: RMS}`` the model's accuracy [SI unit of the channel].
    masks : dict, optional
        ``{channel: sample mask}``; every sample when None.

    Returns
    -------
    float
        Chi-square [-].
    """
    return sum((len(data.t[c]) if masks is None else int(masks[c].sum())) * (floor.get(c, 0.0) / data.sigma[c]) ** 2
               for c in data.channels)


def floor_source(data: Data, overrides: dict | None) -> dict:
    """``{channel: how its floor was set}``: command line, rocket file or default.

    Parameters
    ----------
    data : Data
        The log on the model's clock (:func:`~apogee_ctl.identify.fit.prepare`).
    overrides : dict or None
        Floors given on the command line [SI unit of the channel].

    Returns
    -------
    dict
        ``{channel: where its floor came from}``.
    """
    file = getattr(data.model.cfg, "identify", None)
    out = {}
    for c in data.channels:
        key = FLOOR_KEYS.get(c)
        if overrides and c in overrides:
            out[c] = "command line"
        elif file is not None and key and getattr(file, key, None) is not None:
            out[c] = f"rocket file [identify] {key}"
        else:
            out[c] = (f"default: {100 * FLOOR_ALTITUDE_SHARE:.2f} % of the nominal apogee, the model's accuracy on ten "
                      "other rockets against the independent simulator (worst phase 0.14-0.80 %, median 0.43 %)"
                      if c == "altitude_agl" else "default: comparison with independent simulators")
    return out


def excess(data: Data, pred: dict, ph: dict, floor: dict) -> float:
    """Largest residual above the noise, in floors: ``sqrt(ms - sigma^2) / floor`` over phases and
    channels (<= 1: the prediction is within the model's accuracy everywhere).

    Parameters
    ----------
    data : Data
        The log on the model's clock (:func:`~apogee_ctl.identify.fit.prepare`).
    pred : dict
        ``{channel: (prediction, its Jacobian)}`` of :meth:`~apogee_ctl.identify.fit.Evaluator.predict`.
    ph : dict
        ``{phase: {channel: mask}}`` of :func:`phases`.
    floor : dict
        ``{channel: RMS}`` the model's accuracy [SI unit of the channel].

    Returns
    -------
    float
        Largest residual above the noise in floors [-].
    """
    return max((math.sqrt(max(v**2 - data.sigma[c] ** 2, 0.0)) / phase_floor(floor, name, c)
                for name, r in phase_rms(data, pred, ph).items() for c, v in r.items() if floor.get(c, 0) > 0),
               default=0.0)
