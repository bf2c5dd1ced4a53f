"""The identification's Levenberg-Marquardt (:func:`apogee_ctl.identify.fit.gauss_newton`) on
residual functions whose answer is known in closed form."""
import warnings

import numpy as np
import pytest

from apogee_ctl.errors import SolverError
from apogee_ctl.identify.fit import gauss_newton


def _line(t, y):
    """Residuals of the straight line ``a + b t`` through ``(t, y)`` and their Jacobian."""
    def fun(th):
        return th[0] + th[1] * t - y, np.column_stack([np.ones_like(t), t])
    return fun


def test_a_straight_line_is_fitted_to_its_least_squares_answer():
    """Reference: numpy's linear least squares on the same points; tolerance 1e-9."""
    rng = np.random.default_rng(3)
    t = np.linspace(0.0, 10.0, 200)
    y = 2.0 - 0.3 * t + rng.normal(0.0, 0.1, t.size)
    th, _, _, status, ok = gauss_newton(_line(t, y), [0.0, 0.0], [-10, -10], [10, 10], np.array([1.0, 1.0]))
    ref = np.linalg.lstsq(np.column_stack([np.ones_like(t), t]), y, rcond=None)[0]
    assert ok, status
    np.testing.assert_allclose(th, ref, atol=1e-9)


def test_a_point_whose_sensitivities_run_away_is_never_stepped_to():
    """A residual whose cost falls beyond theta = 0.5 while its finite Jacobian there grows to 1e200
    (a roll-out whose drag law was driven negative: its sensitivities overflow the curvature J^T J):
    the fit must refuse those points, say it stopped, and raise no overflow warning. Reference: the
    construction (every point beyond 0.5 runs away, so the fit ends at theta <= 0.5 with the
    Jacobian of 1); the old code stepped there and overflowed."""
    t = np.linspace(0.0, 1.0, 50)

    def fun(th):
        r = (th[0] - 2.0) * np.ones_like(t)
        J = np.ones((t.size, 1)) * (1e200 if th[0] > 0.5 else 1.0)
        return r, J

    with warnings.catch_warnings():
        warnings.simplefilter("error", RuntimeWarning)
        th, r, J, status, ok = gauss_newton(fun, [0.0], [-5.0], [5.0], np.array([1.0]))
    assert th[0] <= 0.5 and np.all(np.isfinite(J)) and np.abs(J).max() == 1.0
    assert status.startswith("stopped"), status


def test_a_start_whose_curvature_overflows_is_a_solver_error():
    """The same runaway at the start itself: a SolverError naming the curvature, never a step from it."""
    t = np.linspace(0.0, 1.0, 50)

    def fun(th):
        return np.ones_like(t), np.full((t.size, 1), 1e200)

    with warnings.catch_warnings():
        warnings.simplefilter("error", RuntimeWarning)
        with pytest.raises(SolverError, match="curvature overflows"):
            gauss_newton(fun, [1.0], [-5.0], [5.0], np.array([1.0]))


def _staircase(t, y, sigma, step, height):
    """Weighted residuals of the line ``a + b t`` with a staircase in ``a`` that its Jacobian does
    not see (a roll-out's cost is rough where its step plan or rounding jumps), and a model-form
    wave in the data (so one unit of chi-square is more than the noise's); counts its calls."""
    A = np.column_stack([np.ones_like(t), t]) / sigma
    calls = [0]

    def fun(th):
        calls[0] += 1
        return (th[0] + th[1] * t - y) / sigma + height * np.round(th[0] / step) * t, A
    return fun, calls


def _stair_data():
    rng = np.random.default_rng(3)
    t = np.linspace(0.0, 10.0, 200)
    return t, 2.0 - 0.3 * t + 0.05 * np.sin(3 * t) + rng.normal(0.0, 0.1, t.size)


def test_a_stalled_fit_stops_early_with_the_figures_of_its_whole_budget(monkeypatch):
    """A fit whose Jacobian misses a staircase in its cost crawls: each accepted step removes a
    few thousandths of a unit of chi-square. With a pair's budget (25 iterations, 30 evaluations:
    the evaluations run out first). Reference: the same fit run to its whole budget (the stopping
    rule switched off: the version it replaces). It must stop in fewer evaluations with the same
    verdict (unconverged: "stopped") and every parameter within 1 % of its 95 % interval (the
    interval from the covariance ``unit (J^T J)^-1``), its chi-square within a tenth of a unit (the
    rule projects its last step's gain, 0.05 of a unit over the budget left; the crawl then gained
    0.051: within twice that)."""
    from apogee_ctl.identify import fit as fit_mod
    t, y = _stair_data()
    fun, calls = _staircase(t, y, 0.1, 1e-3, 1e-2)
    args = ([0.0, 0.0], [-10, -10], [10, 10], np.array([1.0, 1.0]))
    th, r, J, status, ok = gauss_newton(fun, *args, max_iter=25, max_eval=30)
    n_rule = calls[0]
    monkeypatch.setattr(fit_mod, "STALL_CHI2_SHARE", 0.0)
    calls[0] = 0
    th0, r0, J0, status0, ok0 = gauss_newton(fun, *args, max_iter=25, max_eval=30)
    assert "stalled" in status and "stalled" not in status0, (status, status0)
    assert n_rule < calls[0], (n_rule, calls[0])
    assert ok == ok0 and status.split(":")[0] == status0.split(":")[0], (status, status0)
    unit = max(1.0, float(r0 @ r0) / (len(r0) - 2))
    half = 1.959964 * np.sqrt(np.diag(np.linalg.inv(J0.T @ J0)) * unit)
    assert np.all(np.abs(th - th0) < 0.01 * 2 * half), (th - th0) / (2 * half)
    assert abs(float(r @ r) - float(r0 @ r0)) < 0.1 * unit


def test_a_fit_that_converges_is_not_touched_by_the_stopping_rule(monkeypatch):
    """An exponential decay fitted from far away converges in a few Gauss-Newton steps; the
    stopping rule must not end it. Reference: the same fit with the rule switched off, bit for bit;
    and the decay's own parameters (noise-free data: within 1e-5, the decrement's tolerance)."""
    from apogee_ctl.identify import fit as fit_mod
    t = np.linspace(0.0, 5.0, 300)
    y = 3.0 * np.exp(-0.7 * t)

    def fun(th):
        e = np.exp(-th[1] * t)
        return (th[0] * e - y) / 0.01, np.column_stack([e, -th[0] * t * e]) / 0.01
    args = ([1.0, 0.2], [0.0, 0.0], [10.0, 5.0], np.array([1.0, 1.0]))
    out = gauss_newton(fun, *args)
    monkeypatch.setattr(fit_mod, "STALL_CHI2_SHARE", 0.0)
    ref = gauss_newton(fun, *args)
    assert out[3] == ref[3] and out[3].startswith("converged") and "stalled" not in out[3]
    np.testing.assert_array_equal(out[0], ref[0])
    np.testing.assert_allclose(out[0], [3.0, 0.7], atol=1e-5)


def test_stalled_is_the_share_of_a_unit_and_of_each_parameters_sigma():
    """:func:`stalled` on a diagonal curvature whose sigmas are known (``sqrt(unit / H_ii)``):
    a step repeated over the budget left below both shares stalls; at either share, it does not."""
    from apogee_ctl.identify.fit import STALL_CHI2_SHARE, STALL_SIGMA_SHARE, stalled
    H, unit, left = np.diag([4.0, 100.0]), 9.0, 10
    sigma = np.sqrt(unit / np.diag(H))                      # 1.5 and 0.3
    small = 0.5 * STALL_SIGMA_SHARE * sigma / left
    gain = 0.5 * STALL_CHI2_SHARE * unit / left
    assert stalled(gain, small, H, unit, left)
    assert not stalled(3 * gain, small, H, unit, left)      # removes more than the share over the budget left
    assert not stalled(gain, small * [1.0, 3.0], H, unit, left)   # the second moves more than its share
    assert not stalled(gain, small * [3.0, 1.0], H, unit, left)
