"""The identification's array forms give the numbers of the per-sample computations they replace.

Each test states its reference (an independent implementation, or the loop it replaces) and its
tolerance.
"""
from __future__ import annotations

import numpy as np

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
