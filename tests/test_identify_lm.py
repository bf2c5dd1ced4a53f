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
