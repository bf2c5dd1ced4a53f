"""The sweep's shortcuts change no number: a rollout asked for twice, and CasADi called through
its buffers.

References: CasADi's own ``Function`` call on ``DM`` (the path the buffers replace), and the
rollout computed afresh (the cache bypassed).
"""
from __future__ import annotations

import casadi as ca
import numpy as np

from apogee_ctl.identify.rollout import _Buffered, sensitivity_rollout


def test_buffered_call_is_casadis_own_call():
    x, y, p = ca.SX.sym("x", 3), ca.SX.sym("y", 2, 4), ca.SX.sym("p", 2)
    f = ca.Function("f", [x, y, p], [ca.sin(x) * p[0], ca.mtimes(x[:2], ca.DM.ones(1, 3)), y * x[0] + p])
    fm = f.map(5)                      # a mapped function: a constant input is repeated, as a DM call does
    rng = np.random.default_rng(0)
    xa, ya, pa = rng.standard_normal((3, 5)), rng.standard_normal((2, 20)), rng.standard_normal(2)
    for fn, args in ((f, (xa[:, 0], ya[:, :4], pa)), (fm, (xa, ya, pa))):
        want = [np.array(v) for v in fn(*args)]
        got = _Buffered(fn)(*args)
        assert all(np.array_equal(w, g) for w, g in zip(want, got))


def test_a_repeated_rollout_is_the_same_and_read_only(roro1_ab):
    ro = sensitivity_rollout(roro1_ab, 0.01, 2)
    K = ro.n_steps(12.0)
    rng = np.random.default_rng(1)
    p = np.asarray(roro1_ab.p_default, float)
    dP = rng.standard_normal((roro1_ab.np_, 2)) * 1e-3
    U = np.zeros((roro1_ab.nu, K))
    U[0, 700:] = 0.5
    dU = rng.standard_normal((K, roro1_ab.nu, 2)) * 1e-3
    a = ro.run(p, dP, U, dU)
    assert ro.run(p.copy(), dP.copy(), U.copy(), dU.copy()) is a        # same inputs: kept
    fresh = ro._run([(p, dP, U, dU)], 1)[0]                             # the cache bypassed
    assert np.array_equal(a.y, fresh.y) and np.array_equal(a.dy, fresh.dy)
    assert not a.y.flags.writeable and not a.dy.flags.writeable
    b = ro.run(p, dP, U + 1e-3, dU)                                     # other inputs: computed
    assert b is not a and not np.array_equal(a.y, b.y)
