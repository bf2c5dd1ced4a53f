"""A logged channel's own response beyond the library: a non-parametric lag of the sensor.

The library's sensor lags are one-parameter filters (a first-order low-pass, a moving average).
An on-board filter of another kind (second order, a lag and a delay, a Kalman filter's) reads,
at time ``t``, a weighted mix of the recent true signal. Here that mix is the correction:

    logged(t) = (1 - sum_j w_j) y(t) + sum_j w_j y(t - d_j)

on the delays :data:`DELAYS_S` (``y``: the model's channel, held at its first sample before it:
the rocket on the pad), the weights ``w_j`` the share of the reading that is ``d_j`` old (their
sum is the filter's lag in samples of the delays; a first-order filter of time constant tau puts
weight falling as exp(-d/tau)). The logged channel is linear in the weights, so the fit is a
regularised linear least squares on the nominal model's prediction (no roll-out): the same
smoothness prior and ridge as the model corrections (:mod:`~apogee_ctl.identify.extend`).

It is the sensor's, not the flight's: it changes what the log reads, not the rocket's apogee
(the altimeter's apogee reading only by ``-sum_j w_j g d_j^2 / 2``, the height lost over ``d_j``
before apogee), and ``--write-model`` records it as a note, as it does the library's filters.
"""
from __future__ import annotations

import numpy as np

from .fit import Data, correlation_inflation

__all__ = ["DELAYS_S", "CHANNELS", "delayed_columns", "fit_response", "G_APOGEE"]

DELAYS_S = (0.1, 0.25, 0.5, 1.0)  #: delays of the response's weights [s]
CHANNELS = ("altitude_agl", "accel_axial")  #: channels a response is fitted to
G_APOGEE = 9.80665  #: deceleration at apogee [m/s^2] (vz = 0: gravity alone, drag is nil)


def delayed_columns(t, y) -> np.ndarray:
    """``(n, len(DELAYS_S))``: ``y(t - d_j) - y(t)`` (``y`` held at its first value before ``t[0]``).

    Parameters
    ----------
    t : ndarray
        Sample times [s].
    y : ndarray
        The model's channel at ``t`` [its unit].

    Returns
    -------
    ndarray
        The response's sensitivities [the channel's unit].
    """
    t, y = np.asarray(t, float), np.asarray(y, float)
    return np.column_stack([np.interp(t - d, t, y, left=y[0]) - y for d in DELAYS_S])


def fit_response(data: Data, channel: str, pred0: dict, prior: np.ndarray, mask=None, weights=None):
    """Regularised least squares of the response weights of ``channel`` on the nominal prediction.

    Parameters
    ----------
    data : Data
        The log on the model's clock (:func:`~apogee_ctl.identify.fit.prepare`).
    channel : str
        One of :data:`CHANNELS` present in the log.
    pred0 : dict
        The nominal model's predictions (:meth:`~apogee_ctl.identify.fit.Evaluator.predict`).
    prior : ndarray
        Prior rows ``R`` [-] (the fit minimises ``|r|^2 + |R w|^2``).
    mask : dict, optional
        ``{channel: boolean mask}`` of the samples used; all when None.
    weights : dict, optional
        ``{channel: (n,) factor on the weighted residuals}``; 1 when None.

    Returns
    -------
    tuple
        ``(w, cov, chi2_channel, df, columns)``: weights [-], their covariance, the channel's
        chi-square [-] at ``w``, the effective degrees of freedom [-], and the sensitivities of
        :func:`delayed_columns`.
    """
    y = pred0[channel][0]
    A = delayed_columns(data.t[channel], y)
    s = data.sigma[channel]
    sel = np.ones(len(y), bool) if mask is None else mask[channel]
    wt = np.ones(len(y)) if weights is None else weights[channel]
    r0 = ((y - data.y[channel]) / s)[sel]
    Aw = (A / s)[sel]
    M = np.vstack([Aw * wt[sel, None], prior])
    b = np.concatenate([-r0 * wt[sel], np.zeros(len(prior))])
    w = np.linalg.lstsq(M, b, rcond=None)[0]
    r = r0 + Aw @ w
    chi2 = float(r @ r)
    Hinv = np.linalg.inv(Aw.T @ Aw + prior.T @ prior)
    df = float(np.trace(Aw.T @ Aw @ Hinv))
    cov = Hinv * chi2 / max(len(r) - df, 1) * correlation_inflation(r, [len(r)])
    return w, cov, chi2, df, A
