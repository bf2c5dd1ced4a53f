"""The one RK4 and the one crossing finder against analytic cases.

References are closed-form solutions of small ODEs and analytic roots; each test states its
tolerance. Cheap: no flight model is built.
"""
from __future__ import annotations

import math

import casadi as ca
import numpy as np
import pytest

from apogee_ctl.model.dynamics import normalise_attitude, quat_rate
from apogee_ctl.numerics.integrators import find_crossing, rk4_amplification, rk4_step, rk4_substeps


def _integrate(rhs, x0, t_end, n, **kw):
    """``n`` steps of :func:`rk4_step` compiled into one function of the start state."""
    x, t = ca.SX.sym("x", len(x0)), ca.SX.sym("t")
    h = t_end / n
    step = ca.Function("step", [x, t], [rk4_step(rhs, x, h, t=t, **kw)])
    xs = np.asarray(x0, dtype=float)
    for k in range(n):
        xs = np.array(step(xs, k * h)).ravel()
    return xs


def test_rk4_is_fourth_order():
    """The time-varying x' = cos(t) x, x(0) = 1, whose solution is x = exp(sin t).
    Reference: the closed form. Halving the step divides the error at t = 2 s by 2^4; the
    measured order must lie in [3.8, 4.2] (asymptotic range; h = 0.2 .. 0.025 s)."""
    def rhs(t, x, u):
        return ca.cos(t) * x
    exact = math.exp(math.sin(2.0))
    errs = [abs(_integrate(rhs, [1.0], 2.0, n)[0] - exact) for n in (10, 20, 40, 80)]
    orders = [math.log2(a / b) for a, b in zip(errs, errs[1:])]
    assert all(3.8 <= o <= 4.2 for o in orders), orders


def test_substeps_equal_shorter_steps():
    """Two substeps of h are two steps of h/2 (same arithmetic). Reference: the step itself;
    tolerance 1e-14 relative (rounding)."""
    def rhs(t, x, u):
        return ca.vertcat(x[1], -ca.sin(x[0]) + 0.1 * t)
    a = _integrate(rhs, [0.3, 0.0], 1.0, 5, substeps=2)
    b = _integrate(rhs, [0.3, 0.0], 1.0, 10)
    np.testing.assert_allclose(a, b, rtol=1e-14)


def test_ramped_input_is_exact_on_piecewise_linear_input():
    """x' = u(t) with u linear across each step (the brake angle of a rate-controlled servo)
    and y' = x: x is quadratic and y cubic in t, which RK4 integrates exactly when each stage
    sees the input at its own time. Reference: the closed form of the piecewise-linear input
    u = (1, -2, 0.5) at t = (0, 1, 2), integrated by hand; tolerance 1e-13 absolute. The held
    input (no ramp) is off by ~0.4 and must fail the same tolerance."""
    knots_t, knots_u = np.array([0.0, 1.0, 2.0]), np.array([1.0, -2.0, 0.5])
    x, u0, u1, t = ca.SX.sym("x", 2), ca.SX.sym("u0"), ca.SX.sym("u1"), ca.SX.sym("t")
    def rhs(tt, xx, uu):
        return ca.vertcat(uu, xx[0])
    ramp = ca.Function("ramp", [x, t, u0, u1], [rk4_step(rhs, x, 0.5, t=t, u=u0, u_end=u1)])
    held = ca.Function("held", [x, t, u0], [rk4_step(rhs, x, 0.5, t=t, u=u0)])
    xr = xh = np.zeros(2)
    for k in range(4):
        ta, tb = 0.5 * k, 0.5 * (k + 1)
        ua, ub = np.interp([ta, tb], knots_t, knots_u)
        xr = np.array(ramp(xr, ta, ua, ub)).ravel()
        xh = np.array(held(xh, ta, ua)).ravel()
    # exact: on [0,1] u = 1 - 3t; on [1,2] u = -2 + 2.5 (t - 1)
    x1, y1 = 1 - 1.5, 0.5 - 0.5           # x(1) = t - 1.5 t^2, y(1) = t^2/2 - t^3/2
    x2 = x1 + (-2 * 1 + 1.25 * 1)          # + int_0^1 (-2 + 2.5 s) ds
    y2 = y1 + x1 * 1 + (-1.0 + 2.5 / 6)    # + int_0^1 (x1 - 2 s + 1.25 s^2) ds
    np.testing.assert_allclose(xr, [x2, y2], atol=1e-13)
    assert np.max(np.abs(xh - [x2, y2])) > 1e-2


@pytest.mark.parametrize("lam", [-1.0, -115.0, -2.5 + 23.0j, -0.3 - 40.0j])
def test_amplification_is_one_rk4_step_of_a_linear_mode(lam):
    """R(h lambda) equals one rk4_step of dx/dt = lambda x from x = 1 (1e-12); the real-axis
    stability limit is -2.7853 (Hairer & Wanner, Solving ODEs II, Fig. IV.2.1: 2.785)."""
    h = 0.04
    step = rk4_step(lambda t, x, u: lam * x, 1.0 + 0.0j, h)
    assert step == pytest.approx(rk4_amplification(h * lam), abs=1e-12)
    assert abs(rk4_amplification(-2.785)) < 1.0 < abs(rk4_amplification(-2.786))


def test_substeps_keep_every_decaying_mode_stable():
    """rk4_substeps: the smallest count with |R(margin h lambda / s)| <= 1; growing modes ignored;
    a 0.04 s step on a -115 1/s mode (the imported RORO1-class design's roll at burnout) needs
    3 with the 1.25 margin (2 without), 1 at 0.01 s."""
    assert rk4_substeps([-115.0], 0.04) == 3
    assert rk4_substeps([-115.0], 0.04, margin=1.0) == 2
    assert rk4_substeps([-115.0, 0.2, 0.0], 0.01) == 1
    assert rk4_substeps([2.785 / 0.04 / 1.25 * -0.999], 0.04) == 1
    lam = np.array([-3.0 + 70.0j, -400.0])
    s = rk4_substeps(lam, 0.04)
    assert np.abs(rk4_amplification(1.25 * 0.04 * lam / s)).max() <= 1.0 < np.abs(rk4_amplification(1.25 * 0.04 * lam / (s - 1))).max()
    with pytest.raises(ValueError, match="substeps"):
        rk4_substeps([-1e6], 0.04, max_substeps=8)


def test_projection_keeps_the_quaternion_unit():
    """A 13-state tumbling at 5 rad/s about a skew axis for 10 s with a coarse step (0.05 s):
    with the model's projection the quaternion's norm stays 1 to 1e-12; without it, RK4's
    norm drift is over 1e-6 (reference: |q| = 1 of any rotation)."""
    x = ca.SX.sym("x", 13)
    w = ca.DM([3.0, -2.0, 3.4])
    def rhs(t, xx, u):
        return ca.vertcat(xx[3:6], ca.DM.zeros(3), quat_rate(xx[6:10], xx[10:13]), ca.DM.zeros(3))
    on = ca.Function("on", [x], [rk4_step(rhs, x, 0.05, projection=normalise_attitude)])
    off = ca.Function("off", [x], [rk4_step(rhs, x, 0.05)])
    x0 = np.r_[np.zeros(6), 1.0, 0.0, 0.0, 0.0, np.array(w).ravel()]
    a = b = x0
    for _ in range(200):
        a, b = np.array(on(a)).ravel(), np.array(off(b)).ravel()
    assert abs(np.linalg.norm(a[6:10]) - 1) < 1e-12
    assert abs(np.linalg.norm(b[6:10]) - 1) > 1e-6


def test_crossing_newton_against_analytic_apogee():
    """Vertical flight in vacuum from v0 = 200 m/s: v_z(t) = v0 - g t crosses zero at v0/g.
    Reference: the closed form; Newton with the derivative converges to 1e-12 s in <= 3
    evaluations (linear g), the secant without it to 1e-12 s in <= 4."""
    v0, g0 = 200.0, 9.80665
    t_star = v0 / g0
    t1 = find_crossing(lambda t: (v0 - g0 * t, -g0), 0.0, 30.0, rising=False)
    t2 = find_crossing(lambda t: v0 - g0 * t, 0.0, 30.0, rising=False, g_lo=v0, g_hi=v0 - 30 * g0)
    assert abs(t1 - t_star) < 1e-12 and t1.iterations <= 3 and t1.converged
    assert abs(t2 - t_star) < 1e-12 and t2.iterations <= 4


def test_crossing_is_safeguarded():
    """g(s) = atan(s - 0.7) (Newton from the bracket's midpoint of [-5, 10] overshoots and
    diverges unguarded) and a derivative-free cubic with a flat stretch: the bracket keeps both
    converging. Reference: the analytic roots 0.7 and cbrt(2); tolerance 1e-10."""
    r = find_crossing(lambda s: (math.atan(s - 0.7), 1 / (1 + (s - 0.7) ** 2)), -5.0, 10.0)
    assert abs(r - 0.7) < 1e-10 and r.converged
    c = find_crossing(lambda s: s ** 3 - 2.0, 0.0, 4.0, g_lo=-2.0, g_hi=62.0)
    assert abs(c - 2 ** (1 / 3)) < 1e-10 and c.converged


def test_crossing_reports_non_convergence():
    """Too few iterations: the last iterate is returned flagged, never presented as converged."""
    c = find_crossing(lambda s: s ** 3 - 2.0, 0.0, 4.0, max_iter=2)
    assert not c.converged


def test_crossing_rejects_an_empty_bracket():
    with pytest.raises(ValueError):
        find_crossing(lambda s: s, 1.0, 0.0)
