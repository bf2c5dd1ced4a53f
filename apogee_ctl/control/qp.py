"""The real-time iteration's QP (:mod:`apogee_ctl.control.mpc`): the structure of its constraint
rows, its iteration cap, the warm start of its active set from the last QP's multipliers, the
node angles at their active bounds, and the test that a plan at its bound needs no QP.

The Python controller (:class:`apogee_ctl.control.mpc.Nmpc`) and the generated C
(:func:`apogee_ctl.fc_export.functions.nmpc_rti_function`) use these same functions.
"""
from __future__ import annotations

import casadi as ca
import numpy as np

__all__ = ["QP_MAX_ITER", "QP_SEED_STEP_ITER", "QP_STEP_ITER", "WARM_ACTIVE_TOL", "at_active_bounds", "iteration_operations", "kkt_sparsity",
           "qp_constraint_sparsity", "rate_differences",
           "rate_row_bounds", "saturated", "shift_multipliers", "warm_active_set_function"]

#: Most QP iterations of one QP, over the steps it is spread over (``MpcSettings.qp_max_iter``). Cold or warm-started, 24 dispersed flights' 8687
#: QPs took 1 iteration at the median, 12 at the 99th percentile and 17 at most (a target fallen
#: out of reach below the shut brakes with a node of the plan still open: the QP moves the nodes
#: the warm start's floor lifted back to 0 one an iteration). A cap under a flight's need makes
#: each of its steps fall back to a plan ever staler (the brakes then opened at 29 deg on a
#: stale node and the apogee fell 10 m further), so the cap sits above that need [-].
QP_MAX_ITER = 20
#: Most QP iterations in one control step (``MpcSettings.qp_step_iter``): a QP that needs more
#: goes on the next step from where it stopped, the plan held meanwhile. Counted in operations
#: (tests/test_mpc_qp.py), a step without a QP (the filter, the roll-out with its Jacobian:
#: 34.3k + 199.6k) costs 9.3 QP iterations (25.2k each, :func:`iteration_operations`): at 8 the
#: largest step counts 1.86x the cheapest planning step. At 6, one realistic flight out of reach
#: (the model's brakes stronger than the truth's) spread every QP over three steps from a cold
#: start and its apogee rose 14.7 m; at 8 and 9 every one of 40 flew as with no step cap to 0.25 m [-].
QP_STEP_ITER = 8
#: Most QP iterations in one step of the first plan (``MpcSettings.qp_seed_step_iter``), made while
#: the brakes are locked out. At 8 (an unlocked step's) the locked steps' largest was 2.6-2.7x the
#: unlocked median of a target out of reach (a step with no QP); at 2 each QP of the first plan
#: (1-4 iterations) is spread over up to two steps, and with its plans checked from the third
#: iteration on the first plan is still made 0.35-2.2 s before the unlock on 80 C-loop flights
#: (seed 0, nominal and realistic; 0.65 s or more but on the one whose iterations do not converge,
#: 0.30 s before at 8; tests/bench_fc_steps.py for the ratio) [-].
QP_SEED_STEP_ITER = 2
#: A bound or row is active at the QP's start when its slack there is below this (:func:`warm_active_set_function`) [rad]
WARM_ACTIVE_TOL = 1e-6


def qp_constraint_sparsity(N: int, hard_terminal: bool) -> ca.Sparsity:
    """The structure of the real-time iteration's QP constraint rows over ``(dtheta_1..N, dT)``:
    the apogee's ``v_z = 0`` (dense), the rate rows ``-rate T / N <= theta_k - theta_k-1 <= rate T / N``
    (two angles; one row with both sides, the limit at the plan's time to apogee ``T`` before the
    step, so the row does not hold ``dT``), the hard terminal's ``z_N = target`` (dense). ``qrqp``
    factorises its KKT system (bounds and rows) each iteration: with the rate limit at the new
    ``T + dT`` each side was a row of its own (``+-(theta_k - theta_k-1) - rate dT / N``), 2 N + 1
    rows instead of N + 1, and an iteration cost about 3x as much (tests/bench_fc_steps.py).

    Parameters
    ----------
    N : int
        Intervals of the plan [-].
    hard_terminal : bool
        Whether the apogee is a constraint (a row more).

    Returns
    -------
    casadi.Sparsity
        ``(N + 1 + hard_terminal) x (N + 1)``.
    """
    rate = np.hstack([rate_differences(N), np.zeros((N, 1))]) != 0
    rows = [np.ones((1, N + 1), bool), rate] + ([np.ones((1, N + 1), bool)] if hard_terminal else [])
    return ca.sparsify(ca.DM(np.vstack(rows).astype(float))).sparsity()


def kkt_sparsity(sp_a: ca.Sparsity) -> ca.Sparsity:
    """The structure of the KKT matrix ``qrqp`` factorises each iteration: the dense Hessian, the
    constraint rows and their transpose, and the diagonal (a bound or row held active).

    Parameters
    ----------
    sp_a : casadi.Sparsity
        The constraint rows' structure (:func:`qp_constraint_sparsity`).

    Returns
    -------
    casadi.Sparsity
        ``(nx + na) x (nx + na)``.
    """
    nx, na = sp_a.size2(), sp_a.size1()
    A = np.array(ca.DM(sp_a, 1))
    K = np.block([[np.ones((nx, nx)), A.T], [A, np.zeros((na, na))]]) + np.eye(nx + na)
    return ca.sparsify(ca.DM(K)).sparsity()


def iteration_operations(sp_a: ca.Sparsity) -> int:
    """Floating-point operations of one ``qrqp`` iteration on these constraint rows, counted from
    the structure of its sparse QR factorisation (CasADi's own, ``Sparsity.qr_sparse``): each
    column's Householder reflections (4 operations a nonzero of each reflector its column of R
    meets) and its own reflector (3 a nonzero), two solves with the factors (4 a nonzero of V,
    2 of R) and the KKT matrix's assembly (1 a nonzero). An operation count, not a timing: the
    same on any host.

    Parameters
    ----------
    sp_a : casadi.Sparsity
        The constraint rows' structure (:func:`qp_constraint_sparsity`).

    Returns
    -------
    int
        Operations [-].
    """
    K = kkt_sparsity(sp_a)
    v, r, _, _ = K.qr_sparse()
    nv = np.diff(np.asarray(v.colind()))
    rows, cols = np.asarray(r.row()), np.asarray(r.colind())
    ops = 0
    for j in range(K.size2()):
        ks = rows[cols[j]:cols[j + 1]]
        ops += 4 * int(nv[ks[ks < j]].sum()) + 3 * int(nv[j])
    return int(ops + 2 * (4 * v.nnz() + 2 * r.nnz()) + K.nnz())


def rate_differences(N: int) -> np.ndarray:
    """The rate rows' matrix over the plan's nodes ``theta_1..N``: row ``k`` is ``theta_k - theta_k-1``
    (``theta_0``, the servo's angle now, enters through the row's bounds).

    Parameters
    ----------
    N : int
        Intervals of the plan [-].

    Returns
    -------
    numpy.ndarray
        ``N x N`` [-].
    """
    return np.eye(N) - np.eye(N, k=-1)


def rate_row_bounds(theta0, nodes, T, rate_rad_s, N: int):
    """The rate rows' bounds on the step ``d`` of the nodes: ``-rate T / N - dth <= D d <= rate T / N - dth``
    with ``dth`` the plan's own differences (``theta_1 - theta_0``, ``theta_k - theta_k-1``).

    Parameters
    ----------
    theta0 : float or casadi.MX
        The servo's angle now [rad].
    nodes : array_like or casadi.MX
        The plan's node angles ``theta_1..N`` [rad].
    T : float or casadi.MX
        The plan's time to apogee [s].
    rate_rad_s : float
        The servo's rate limit [rad/s].
    N : int
        Intervals of the plan [-].

    Returns
    -------
    tuple
        ``(lower, upper)``, each ``N`` [rad].
    """
    if isinstance(nodes, (ca.MX, ca.SX)):
        dth = ca.vertcat(nodes[0] - theta0, nodes[1:] - nodes[:-1])
    else:
        nodes = np.asarray(nodes, float)
        dth = np.r_[nodes[0] - theta0, np.diff(nodes)]
    lim = rate_rad_s * T / N
    return -lim - dth, lim - dth


def shift_multipliers(t_old, t_new, lam_x, lam_a):
    """The last QP's multipliers carried to a new plan's nodes, as the plan is (the warm start
    of the next QP's active set: ``qrqp`` starts with each bound or row whose multiplier is
    nonzero active, at its upper side when positive): each new node takes the multipliers of
    the old node nearest in time (its bound and its rate row), the time to apogee's bound
    and the apogee's rows theirs.

    Parameters
    ----------
    t_old, t_new : array_like
        The old and the new plan's node times ``t_0..t_N``, each on a uniform grid [s].
    lam_x : array_like
        The old QP's bound multipliers, nodes ``1..N`` then ``T`` [-].
    lam_a : array_like
        Its row multipliers: ``v_z(T) = 0``, the ``N`` rate rows, the hard terminal's if any [-].

    Returns
    -------
    tuple of numpy.ndarray
        ``(lam_x, lam_a)`` on the new nodes [-].
    """
    t_old, t_new = np.asarray(t_old, float), np.asarray(t_new, float)
    lam_x, lam_a = np.asarray(lam_x, float), np.asarray(lam_a, float)
    N = len(t_old) - 1
    h = (t_old[-1] - t_old[0]) / N
    j = np.clip(np.floor((t_new[1:] - t_old[0]) / h + 0.5).astype(int), 1, N) - 1   # old node of each new one
    lx = np.r_[lam_x[j], lam_x[N]]
    la = np.r_[lam_a[0], lam_a[1 + j], lam_a[1 + N:]]
    return lx, la


def warm_active_set_function(nz: int) -> ca.Function:
    """The warm start's active set: of the multipliers carried over (:func:`shift_multipliers`)
    only those whose bound or row the QP's start (``d = 0``, the shifted plan) meets on the
    multiplier's side (a slack within :data:`WARM_ACTIVE_TOL`) are kept, and the equality rows'.
    Measured (tests/bench_fc_steps.py): a bound carried over that the shifted plan no longer
    touches (a node lifted to the warm start's floor among them) cost ``qrqp`` more iterations
    to drop than the cold start's to find, and some QPs failed (no search direction) or cycled.

    Parameters
    ----------
    nz : int
        The QP's bounds then rows [-].

    Returns
    -------
    casadi.Function
        ``warm_active_set(lam, lbz, ubz) -> lam0``, over the bounds (nodes ``1..N``, ``T``)
        then the rows [-].
    """
    lam, lb, ub = (ca.SX.sym(n, nz) for n in ("lam", "lbz", "ubz"))
    keep = ca.logic_or(lb == ub, ca.logic_or(ca.logic_and(lam > 0, ub < WARM_ACTIVE_TOL),
                                             ca.logic_and(lam < 0, -lb < WARM_ACTIVE_TOL)))
    return ca.Function("warm_active_set", [lam, lb, ub], [lam * keep], ["lam", "lbz", "ubz"], ["lam0"])


def at_active_bounds(nodes, lam_nodes, theta_max_rad):
    """The QP's new node angles within the brakes' travel, a node whose bound is active (its
    multiplier nonzero: positive the travel's end, negative 0) exactly at it: ``theta + d`` with
    ``d`` the bound's distance ``theta_max - theta`` misses it by a rounding, and a plan a
    rounding under the travel is not seen at it (:func:`saturated`: the QP each step).

    Parameters
    ----------
    nodes : array_like or casadi.MX
        ``theta + d``, the QP's step taken [rad].
    lam_nodes : array_like or casadi.MX
        The QP's multipliers of the nodes' bounds [-].
    theta_max_rad : float
        The brakes' travel [rad].

    Returns
    -------
    numpy.ndarray or casadi.MX
        The node angles [rad].
    """
    if isinstance(nodes, (ca.MX, ca.SX)):
        up, lo = lam_nodes > 0, lam_nodes < 0
        return up * theta_max_rad + (1 - up) * (1 - lo) * ca.fmin(ca.fmax(nodes, 0.0), theta_max_rad)
    lam = np.asarray(lam_nodes, float)
    return np.where(lam > 0, theta_max_rad, np.where(lam < 0, 0.0, np.clip(np.asarray(nodes, float), 0.0, theta_max_rad)))


def saturated(nodes, apogee_m, target_m, theta_max_rad, floor_rad) -> bool:
    """Whether a warm-started plan is at the bound its miss asks for: every node at the brakes'
    travel with the apogee still above the target, or every node at or below the warm start's
    floor with the apogee below it (an unreachable target: no QP needed).

    Parameters
    ----------
    nodes : array_like
        The plan's node angles after the first [rad].
    apogee_m, target_m : float
        The plan's apogee and the target [m].
    theta_max_rad, floor_rad : float
        The brakes' travel and the warm start's floor [rad].

    Returns
    -------
    bool
    """
    nodes = np.asarray(nodes, float)
    return bool((np.all(nodes >= theta_max_rad) and apogee_m > target_m) or (np.all(nodes <= floor_rad) and apogee_m < target_m))
