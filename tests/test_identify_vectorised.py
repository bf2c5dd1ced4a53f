"""The identification's array forms give the numbers of the per-sample computations they replace.

Each test states its reference (an independent implementation, or the loop it replaces) and its
tolerance.
"""
from __future__ import annotations

import numpy as np
import pytest

from apogee_ctl.model.shipped import shipped


def test_lomb_scargle_tables_are_scipys_periodogram():
    # reference: scipy.signal.lombscargle(t - mean, d, 2 pi f, normalize=True) on each window of a
    # real flight's channels (NDRT 2020: a 20 Hz altimeter and a 400 Hz accelerometer, their own
    # stamps), detrended as the residual check detrends; the tables over the whole channel
    # (absolute times: the periodogram does not change under a shift of time); 1e-12 of the
    # power (a share in [0, 1]) and the same peak
    from scipy.signal import lombscargle

    from apogee_ctl.identify.checks import _frequencies, _trig_tables, lomb_scargle
    from apogee_ctl.logs.flightlog import read_log
    log = read_log(shipped("logs/ndrt_2020_flight_data.csv"))
    rng = np.random.default_rng(0)
    windows = 0
    for ch in log.channels.values():
        t, y = np.asarray(ch.t, float), np.asarray(ch.values, float)
        f = _frequencies(min(5.0, 0.4 / float(np.median(np.diff(t)))))
        C, S = _trig_tables(t, f)
        for a in range(0, len(t) - 40, max(1, len(t) // 15)):
            w = slice(a, a + 40)
            tc = t[w] - t[w].mean()
            d = y[w] - np.polyval(np.polyfit(tc, y[w], 3), tc) + 1e-3 * rng.standard_normal(40)
            want = lombscargle(tc, d, 2 * np.pi * f, normalize=True)
            got = lomb_scargle(C[:, w], S[:, w], d)
            assert np.max(np.abs(got - want)) < 1e-12
            assert np.argmax(got) == np.argmax(want)
            windows += 1
    assert windows >= 20


def test_observations_from_the_steps_are_the_observations_alone(roro1_ab, monkeypatch):
    # reference: every grid point's observations and sensitivities by the compiled observations
    # alone on the grid's states (rollout.FUSED_OBS False, the path the steps' own observations
    # replace at each step's start); roll-outs from the pad through the boost, the rail's window,
    # long and single coast steps and a brake step, one and two at a time, with 1 sensitivity and
    # with 2 and a burn stretched beyond the file's (its substeps); 1e-12 of each channel's largest value (the compiled code may contract
    # multiply-adds differently in the two functions: a few ulp)
    from apogee_ctl.identify import rollout
    rng = np.random.default_rng(5)
    for ns, long_burn in ((1, False), (2, True)):
        ro = rollout.sensitivity_rollout(roro1_ab, 0.01, ns, long_burn)
        K = ro.n_steps(12.0)
        ins = []
        for i in range(2):
            p = np.asarray(roro1_ab.p_default, float).copy()
            p[roro1_ab.param_names.index("drag_scale")] *= 1 + 0.02 * rng.standard_normal()
            U = np.zeros((roro1_ab.nu, K))
            U[0, 700 + 50 * i:] = 0.3
            dU = np.zeros((K, roro1_ab.nu, ns))
            dU[900:, 0, 0] = 1e-3 * rng.standard_normal(K - 900)     # single steps from here on
            ins.append((p, rng.standard_normal((roro1_ab.np_, ns)) * 1e-3, U, dU))
        monkeypatch.setattr(rollout, "FUSED_OBS", False)
        want = ro._run(ins, 1)
        monkeypatch.setattr(rollout, "FUSED_OBS", True)
        for got in (ro._run(ins, 1), [ro._run([a], 1)[0] for a in ins]):
            for w, g in zip(want, got):
                assert np.array_equal(w.t, g.t)
                assert np.all(np.abs(g.y - w.y) <= 1e-12 * np.max(np.abs(w.y), axis=0))
                assert np.all(np.abs(g.dy - w.dy) <= 1e-12 * np.max(np.abs(w.dy), axis=(0, 2))[None, :, None])


def _heun_loop(f, i0, elev, g0, dg, rail, dt):
    """The accelerometer's flight path as a loop over the samples (the reference)."""
    import math
    n = len(f)
    h, vz, vv = np.zeros(n), np.zeros(n), np.zeros(n)
    s, v, gam, z = 0.0, 0.0, elev, 0.0
    on_rail = True
    sg = math.sin(elev)
    for i in range(i0, n - 1):
        if on_rail:
            a1 = max(f[i] - (g0 + dg * z) * sg, 0.0)
            v2 = v + a1 * dt
            a2 = max(f[i + 1] - (g0 + dg * (s + v2 * dt) * sg) * sg, 0.0)
            v2 = v + 0.5 * (a1 + a2) * dt
            s += 0.5 * (v + v2) * dt
            v = v2
            z = s * sg
            if s >= rail:
                on_rail = False
        else:
            g = g0 + dg * z
            sgm, cgm = math.sin(gam), math.cos(gam)
            a1, w1, z1 = f[i] - g * sgm, -g * cgm / max(v, 1.0), v * sgm
            vp, gp = v + a1 * dt, gam + w1 * dt
            zp = z + z1 * dt
            g2 = g0 + dg * zp
            sgp, cgp = math.sin(gp), math.cos(gp)
            a2, w2, z2 = f[i + 1] - g2 * sgp, -g2 * cgp / max(vp, 1.0), vp * sgp
            v += 0.5 * (a1 + a2) * dt
            gam += 0.5 * (w1 + w2) * dt
            z += 0.5 * (z1 + z2) * dt
        h[i + 1], vz[i + 1], vv[i + 1] = z, v * math.sin(gam), v
    return h, vz, vv


def test_accelerometer_path_is_the_loop_over_samples():
    # reference: Heun's method stepped sample by sample in Python (the loop the accumulated CasADi
    # step replaces), on NDRT 2020's accelerometer (a real flight, 400 Hz through the boost) with
    # its rocket's rail, at the neutral instruments and at a biased, scaled, slower-clocked one
    # from a given lift-off step (the rail's elevation as the path flies it: a vertical one tilted
    # by its least tilt); 1e-12 of the largest height and speed
    import math

    from apogee_ctl.identify.kinematics import DT_S, gravity_line, path_elevation, reconstruct
    from apogee_ctl.logs.flightlog import read_log
    from apogee_ctl.model.config import load_rocket
    from apogee_ctl.model.dynamics import FlightModel
    model = FlightModel.from_config(load_rocket(shipped("ndrt_2020.toml")))
    acc = read_log(shipped("logs/ndrt_2020_flight_data.csv"))["accel_axial"]
    t, a = np.asarray(acc.t, float), np.asarray(acc.values, float)
    g0, dg = gravity_line(model)
    for theta, i_start in ((np.zeros(7), None), (np.array([0.3, 0.02, 1e-3, 0.0, 0.0, 0.0, 0.01]), 40)):
        rec = reconstruct(model, t, a, theta, float(t[-1]), 0.3, i_start)
        elev = path_elevation(math.radians(model.cfg.site.rail_angle_deg) + theta[6])   # NDRT's rail is vertical
        want = _heun_loop(rec["f"], rec["i_start"], elev, g0, dg, model.cfg.site.rail_length_m, DT_S)
        assert np.max(rec["h"]) > 100.0
        for got, w in zip((rec["h"], rec["vz"], rec["v"]), want):
            assert np.max(np.abs(got - w)) <= 1e-12 * np.max(np.abs(w))


def test_predictions_are_each_channels_own_interpolation(roro1_ab):
    # reference: numpy.interp of the roll-out's observations on the grid at each channel's own
    # sample times (shifted by the clock offset), the channel's derivative likewise, and the clock
    # column the slope of the grid interval; channels on one clock share their grid intervals, one
    # channel moved to another clock (3 ms later) has its own; 1e-12 of each channel's largest value
    import dataclasses

    from apogee_ctl.identify import synthetic_log
    from apogee_ctl.identify.effects import get
    from apogee_ctl.identify.fit import Evaluator, prepare
    from apogee_ctl.identify.rollout import OBS
    log, _ = synthetic_log(roro1_ab, {}, seed=2)
    data = prepare(roro1_ab, log)
    t = dict(data.t)
    t["gyro_y"] = t["gyro_y"] + 0.003
    data = dataclasses.replace(data, t=t)
    ev = Evaluator(data, (get("drag_scale"),))
    theta = np.array([1.02, 0.0123])
    pred = ev.predict(theta)
    ro = ev.rollout.run(*ev.rollout_inputs(theta))
    tg = data.t_grid
    for c in data.channels:
        y, dy = pred[c]
        tm = data.t[c] + theta[-1]
        Y, dY = ro.y[:, OBS.index(c)], ro.dy[:, OBS.index(c), 0]
        i = np.searchsorted(tg, tm, side="right") - 1
        want = (np.interp(tm, tg, Y), np.interp(tm, tg, dY), (Y[i + 1] - Y[i]) / (tg[i + 1] - tg[i]))
        for got, w in zip((y, dy[:, 0], dy[:, 1]), want):
            assert np.max(np.abs(got - w)) <= 1e-12 * np.max(np.abs(w))


def _first_order_loop(t, y, dy, tau):
    """The first-order channel filter stepped sample by sample in Python (the loop the accumulated
    CasADi recursion replaces): ``y_f``, its derivatives and ``dy_f / dtau``."""
    a = np.exp(-np.diff(t) / tau)
    da = a * np.diff(t) / tau**2
    yf, dyf, z = np.empty_like(y), np.empty_like(dy), np.zeros_like(y)
    yf[0], dyf[0] = y[0], dy[0]
    for k in range(1, len(y)):
        yf[k] = a[k - 1] * yf[k - 1] + (1 - a[k - 1]) * y[k]
        dyf[k] = a[k - 1] * dyf[k - 1] + (1 - a[k - 1]) * dy[k]
        z[k] = a[k - 1] * z[k - 1] + da[k - 1] * (yf[k - 1] - y[k])
    return yf, dyf, z


@pytest.mark.parametrize("m", [0, 1, 3])
def test_first_order_channel_filter_is_the_loop_over_samples(m):
    # reference: the sample-by-sample loop it replaces (_first_order_loop), on uneven sample times
    # (a real log's clock jitter) with 0, 1 and 3 derivative columns; 1e-12 of the largest value;
    # and a single sample, the channel itself
    from apogee_ctl.identify.effects import channel_filter
    rng = np.random.default_rng(7)
    t = np.cumsum(rng.uniform(0.005, 0.015, 3000))
    y = np.cumsum(rng.normal(size=t.size))
    dy = rng.normal(size=(t.size, m))
    got = channel_filter("first_order", 0.3, t, y, dy)
    want = _first_order_loop(t, y, dy, 0.3)
    for g, w in zip(got, want):
        assert g.shape == w.shape
        assert np.max(np.abs(g - w), initial=0.0) <= 1e-12 * np.max(np.abs(w), initial=1.0)
    one = channel_filter("first_order", 0.3, t[:1], y[:1], dy[:1])
    assert one[0].tolist() == y[:1].tolist() and one[1].shape == (1, m) and one[2].tolist() == [0.0]
