"""The flight computer's numerical pieces as CasADi Functions, ready for C code generation.

Each is built from the very functions the Python flight computer calls (the coast EKF of
:mod:`apogee_ctl.control.estimator`, the NMPC roll-out of :mod:`apogee_ctl.control.mpc`, the atmosphere's speed
of sound), taken symbolic (uncompiled) so that CasADi can write them out as C:

``apc_ekf_predict(x, P, theta, dt, accel, w_accel, dtheta, walk) -> (x_next, P_next)``
    one RK4 step of the coast reduction (with the barometer's lag and port states; the speeds
    following the accelerometer when ``w_accel`` is 1) and ``F P F' + Q`` (``Q`` growing with the
    Mach number and brake angle the step moved through);
``apc_ekf_update(x, P, theta, y, valid) -> (x, P, rejected, used)``
    the three scalar measurement updates (Joseph form) with the innovation gate and the lag's
    clamp, a sample marked invalid (a dropout) skipped; ``used`` per measurement; ``valid[3]`` 1
    with a barometer sample or a short gap in it (the accelerometer's row masked);
``apc_baro_variance(v_z, speed) -> r``
    the boost filter's speed-dependent baro noise (:func:`apogee_ctl.control.estimator.baro_variance`);
``apc_nmpc_qp``, ``apc_qp`` (``apc_qp_seed``), ``apc_nmpc_step``
    one Gauss-Newton SQP iteration of the shrinking-horizon plan to the geometric ``target``
    [m] (the flight computer converts a target on the altimeter's scale in its estimated air),
    in three calls (:func:`nmpc_rti_functions`): roll-out and Jacobian and the QP's matrices;
    the QP solved by ``qrqp`` generated as C too, at most ``MpcSettings.qp_step_iter``
    iterations a step (``qp_seed_step_iter`` in a step of the first plan: the same QP as
    ``apc_qp_seed``) (a QP not done by then returns nonzero with its iterate and multipliers,
    and the next step goes on from them, up to ``MpcSettings.qp_max_iter`` in all), its active
    set (with ``MpcSettings.qp_warm_start``) warm-started from the last QP's multipliers the
    caller shifted to the new nodes (:func:`apogee_ctl.control.qp.shift_multipliers`, kept where the
    shifted plan touches their bound: :func:`apogee_ctl.control.qp.warm_active_set_function`);
    and the step taken (the caller rejects a non-finite one);
``apc_roll(pv, theta_nodes, T) -> (z_N, v_z,N, jac)``
    the roll-out itself (the first plan's convergence test and the apogee predictor);
``apc_sound_speed(z) -> a``
    for the on-board Mach lockout;
``apc_specific_thrust(t) -> a``
    the nominal motor's thrust over the rocket's mass (the boost through an accelerometer gap);
``apc_ignition(accel, accel_rest, gap, sin_elev) -> (tau, z, v_z, var_z, var_vz)``
    the launch sample's time since the ignition, dated on the nominal thrust's rise, and the climb
    on the rail since (:func:`apogee_ctl.control.estimator.ignition_function`, the accelerometer's
    noise of the filters' settings);
``apc_air_predict(x, P, accel, accel_change, sin_elev, dt) -> (x, P)``, ``apc_air_update(x, P, h_ref, valid, accel, sin_elev, t_s) -> (x, P, used)``
    the air filter's two steps (:mod:`apogee_ctl.control.air`: the day's temperature offset from
    the climb against the pressure fall);
``apc_air_height(ratio, dT) -> h``, ``apc_site_height(ratio) -> h_ref``
    a pressure ratio's geometric height in the estimated air and its height in the file's air;
``apc_altimeter_ratio(h_alt) -> ratio``
    the pressure ratio a standard altimeter zeroed at the file's pad pressure reads ``h_alt`` at;
``apc_target_ratio(p_pad) -> ratio``
    the pressure ratio of the target on a standard altimeter zeroed at ``p_pad``;
``apc_plate_law(theta) -> (u, du)``
    the plates' drag law and its slope (the command's play, :func:`apogee_ctl.control.mpc.command_play`).
"""
from __future__ import annotations

import os
from contextlib import contextmanager

import casadi as ca

from apogee_ctl.model.dynamics import FlightModel
from apogee_ctl.control.estimator import (NX, TAU_RANGE_S, EkfSettings, accel_row, baro_variance, ekf_functions,
                                          ignition_function, process_noise, specific_thrust_function)
from apogee_ctl.control.mpc import T_BOUNDS_S, MpcSettings, _ocp_functions, plate_law_function
from apogee_ctl.control.qp import (QP_SEED_STEP_ITER, QP_STEP_ITER, at_active_bounds, qp_constraint_sparsity, rate_differences, rate_row_bounds,
                                   warm_active_set_function)
from apogee_ctl.control.air import AirSettings, air_functions, altimeter_air, altimeter_target_ratio
from apogee_ctl.model.atmosphere import site_air

__all__ = ["QP_TOL", "WORST_STEP_S", "LAG_CONTRACTION", "rate_range_hz", "ekf_predict_function", "ekf_update_function",
           "baro_variance_function", "nmpc_rti_functions", "air_conversion_functions", "flight_computer_functions",
           "work_sizes"]

#: Tolerances of the QP solver in each precision (float32 cannot reach the float64 defaults); the
#: iteration caps are the controller's (``MpcSettings``), the same in both.
QP_TOL = {"float64": {"constr_viol_tol": 1e-8, "dual_inf_tol": 1e-8},
          "float32": {"constr_viol_tol": 1e-3, "dual_inf_tol": 1e-3}}


@contextmanager
def _symbolic():
    """Build the model's functions uncompiled (a compiled external cannot be generated again)."""
    old = os.environ.get("APOGEE_CTL_NO_COMPILE")
    os.environ["APOGEE_CTL_NO_COMPILE"] = "1"
    try:
        yield
    finally:
        if old is None:
            del os.environ["APOGEE_CTL_NO_COMPILE"]
        else:
            os.environ["APOGEE_CTL_NO_COMPILE"] = old


def ekf_predict_function(predict: ca.Function, es: EkfSettings, model: FlightModel) -> ca.Function:
    """``(x, P, theta, dt, accel, w_accel, dtheta, walk) -> (x_next, P_next)`` around the estimator's
    ``predict`` and :func:`~apogee_ctl.control.estimator.process_noise` (``model``'s atmosphere)."""
    x, P = ca.MX.sym("x", NX), ca.MX.sym("P", NX, NX)
    th, dt, acc, w, dth, walk = (ca.MX.sym(n) for n in ("theta", "dt", "accel", "w_accel", "dtheta", "walk"))
    xn, F = predict(x, th, dt, acc, w)
    Q = ca.diag(ca.vertcat(*process_noise(model, es, x, xn, dth, dt, walk)))
    return ca.Function("apc_ekf_predict", [x, P, th, dt, acc, w, dth, walk], [xn, F @ P @ F.T + Q],
                       ["x", "P", "theta", "dt", "accel", "w_accel", "dtheta", "walk"], ["x_next", "P_next"])


def ekf_update_function(measure: ca.Function, es: EkfSettings) -> ca.Function:
    """``(x, P, theta, y, valid) -> (x, P, rejected, used)``: the sequential scalar updates of
    :meth:`apogee_ctl.control.estimator.CoastEkf.update` (the measurement re-linearised after each);
    ``valid``: the three samples' and, fourth, a barometer sample or a short gap (:func:`accel_row`)."""
    x0, P0 = ca.MX.sym("x", NX), ca.MX.sym("P", NX, NX)
    th, y, valid = ca.MX.sym("theta"), ca.MX.sym("y", 3), ca.MX.sym("valid", 4)
    v = ca.sqrt(x0[1] ** 2 + x0[2] ** 2)
    r = [baro_variance(es, 0.0, v), es.accel_sigma_mps2**2, es.path_sigma_rad**2 + (8.0 / ca.fmax(v, 10.0)) ** 2]
    x, P, rejected, used = x0, P0, 0, []
    yh, H = measure(x, th)
    for i in range(3):
        h = accel_row(H[i, :].T, valid[3]) if i == 1 else H[i, :].T
        innov = y[i] - yh[i]
        S = ca.dot(h, P @ h) + r[i]
        gated = innov**2 > es.gate_sigma**2 * S
        take = ca.logic_and(valid[i], ca.logic_not(gated))
        rejected = rejected + ca.logic_and(valid[i], gated)
        used.append(take)
        K = P @ h / S
        I_KH = ca.MX.eye(NX) - K @ h.T
        xk = x + K * innov
        xk = ca.vertcat(xk[:7], ca.fmin(ca.fmax(xk[7], TAU_RANGE_S[0]), TAU_RANGE_S[1]), xk[8:])
        x = ca.if_else(take, xk, x)
        P = ca.if_else(take, I_KH @ P @ I_KH.T + r[i] * (K @ K.T), P)
        if i < 2:
            yh, H = measure(x, th)
    return ca.Function("apc_ekf_update", [x0, P0, th, y, valid], [x, P, rejected, ca.vertcat(*used)],
                       ["x", "P", "theta", "y", "valid"], ["x_post", "P_post", "rejected", "used"])


def baro_variance_function(es: EkfSettings) -> ca.Function:
    """``(v_z, speed) -> r``: :func:`apogee_ctl.control.estimator.baro_variance` of the filters' settings."""
    vz, sp = ca.SX.sym("v_z"), ca.SX.sym("speed")
    return ca.Function("apc_baro_variance", [vz, sp], [baro_variance(es, vz, sp)], ["v_z", "speed"], ["r"])


def nmpc_rti_functions(residuals: ca.Function, N: int, problem,
                       precision: str = "float64", max_iter: int = QP_STEP_ITER,
                       warm_start: bool = False, seed_max_iter: int = QP_SEED_STEP_ITER) -> list:
    """One Gauss-Newton SQP iteration of :meth:`apogee_ctl.control.mpc.Nmpc._gauss_newton` as three
    Functions the flight computer calls in turn:

    ``apc_nmpc_qp(pv, theta, T, target, lam_x0, lam_a0, z_N, vz_N, jac) -> (h, g, a, lba, uba, lbx, ubx, lam_x_warm, lam_a_warm)``
        from the roll-out the caller made (``apc_roll``'s outputs: one roll-out a step, whether
        the step then needs a QP or not), the problem's residuals (the controller's own
        function), the chain rule through the apogee and the QP's matrices; the shifted multipliers of the last QP as the
        warm start, kept where the shifted plan touches their bound (with ``warm_start``; else
        zeros: every QP cold);
    ``apc_qp(h, g, a, lba, uba, lbx, ubx, x0, lam_x0, lam_a0, q, p) -> (x, cost, lam_a, lam_x)``
        the QP solved by ``qrqp`` (the conic itself written out as C), at most ``max_iter``
        iterations (``MpcSettings.qp_step_iter``) in either precision (its tolerances
        :data:`QP_TOL`); nonzero when it has not converged, its iterate and multipliers written
        all the same (the next step goes on from them: ``x0``, ``lam_x0``, ``lam_a0``);
    ``apc_qp_seed``, the same arguments
        the same QP at most ``seed_max_iter`` iterations (``MpcSettings.qp_seed_step_iter``: a
        step of the first plan);
    ``apc_nmpc_step(theta, T, z_N, jz, d, lam_x) -> (theta_next, T_next, z_next)``
        the step taken: the nodes at their active bounds exactly, ``T`` in its range, the apogee
        linearised.
    """
    pv, th, T, target = ca.MX.sym("pv", 6), ca.MX.sym("theta", N), ca.MX.sym("T"), ca.MX.sym("target")
    sp_a = qp_constraint_sparsity(N, problem.hard_terminal)
    na = sp_a.size1()
    lam_x0, lam_a0 = ca.MX.sym("lam_x0", N + 1), ca.MX.sym("lam_a0", na)
    zN, vzN, jac = ca.MX.sym("z_N"), ca.MX.sym("vz_N"), ca.MX.sym("jac", 1, 2 * N + 2)
    theta0 = pv[3]
    jz, jv = jac[0, :N + 1].T, jac[0, N + 1:].T
    r, dr, dr_dz = residuals(theta0, th, T, zN, target)
    Jr = dr + dr_dz @ jz.T
    Hm = 2 * Jr.T @ Jr + 1e-6 * ca.DM.eye(N + 1)
    g = 2 * Jr.T @ r
    rate_lo, rate_hi = rate_row_bounds(theta0, th, T, problem.rate_rad_s, N)
    Ds = ca.sparsify(ca.DM(rate_differences(N)))           # the rate rows' structure (qp_constraint_sparsity)
    rows = [jv.T, ca.horzcat(Ds, ca.DM(N, 1))]
    lba = [-vzN, rate_lo]
    uba = [-vzN, rate_hi]
    if problem.hard_terminal:
        rows.append(jz.T)
        lba.append(target - zN)
        uba.append(target - zN)
    A = ca.project(ca.vertcat(*rows), sp_a)
    t_lo, t_hi = T_BOUNDS_S
    lbx = ca.vertcat(-th, t_lo - T)
    ubx = ca.vertcat(problem.theta_max_rad - th, t_hi - T)
    if precision == "float32":
        # the same minimiser with the objective scaled to O(1): float32 cannot meet a dual
        # tolerance on gradients of 1e5 (the float64 build keeps the Python controller's QP)
        sc = 1.0 / (Hm[0, 0] + 1.0)
        Hm, g = sc * Hm, sc * g
    Hm = ca.densify(Hm)
    lba, uba = ca.vertcat(*lba), ca.vertcat(*uba)
    if warm_start:
        lam0 = warm_active_set_function(N + 1 + na)(ca.vertcat(lam_x0, lam_a0), ca.vertcat(lbx, lba), ca.vertcat(ubx, uba))
    else:                                   # every QP cold: no bound or row active at its start
        lam0 = ca.MX.zeros(N + 1 + na)
    data = ca.Function("apc_nmpc_qp", [pv, th, T, target, lam_x0, lam_a0, zN, vzN, jac],
                       [Hm, g, A, lba, uba, lbx, ubx, lam0[:N + 1], lam0[N + 1:]],
                       ["pv", "theta", "T", "target", "lam_x0", "lam_a0", "z_N", "vz_N", "jac"],
                       ["h", "g", "a", "lba", "uba", "lbx", "ubx", "lam_x_warm", "lam_a_warm"])
    qp_sp = {"h": ca.Sparsity.dense(N + 1, N + 1), "a": sp_a}
    qp_opts = {"print_iter": False, "print_header": False, "error_on_fail": False, **QP_TOL[precision]}
    qp = ca.conic("apc_qp", "qrqp", qp_sp, {**qp_opts, "max_iter": int(max_iter)})
    qp_seed = ca.conic("apc_qp_seed", "qrqp", qp_sp, {**qp_opts, "max_iter": int(seed_max_iter)})
    th_s, T_s, z_s, jz_s = ca.MX.sym("theta", N), ca.MX.sym("T"), ca.MX.sym("z_N"), ca.MX.sym("jz", N + 1)
    d_s, lx_s = ca.MX.sym("d", N + 1), ca.MX.sym("lam_x", N + 1)
    step = ca.Function("apc_nmpc_step", [th_s, T_s, z_s, jz_s, d_s, lx_s],
                       [at_active_bounds(th_s + d_s[:N], lx_s[:N], problem.theta_max_rad),
                        ca.fmin(ca.fmax(T_s + d_s[N], t_lo), t_hi), z_s + ca.dot(jz_s, d_s)],
                       ["theta", "T", "z_N", "jz", "d", "lam_x"], ["theta_next", "T_next", "z_next"])
    return [data, qp, qp_seed, step]


def air_conversion_functions(sym, air: AirSettings, es: EkfSettings, target_m: float) -> list:
    """The air filter's steps and the barometer's and target's conversions (see the module docstring)."""
    fns = air_functions(sym, air, es.baro_sigma_m, es.baro_lag_s)
    site = site_air(sym.atmosphere)
    r, h, p = ca.SX.sym("ratio"), ca.SX.sym("h_alt"), ca.SX.sym("p_pad")
    return [fns["predict"], fns["update"], fns["height"],
            ca.Function("apc_site_height", [r], [site.height_of_pressure_ratio(r)], ["ratio"], ["h_ref"]),
            ca.Function("apc_altimeter_ratio", [h], [altimeter_air(site).pressure_ratio(h)], ["h_alt"], ["ratio"]),
            ca.Function("apc_target_ratio", [p], [altimeter_target_ratio(p, target_m)], ["p_pad"], ["ratio"])]


def flight_computer_functions(model, es: EkfSettings, target: float, rate_max: float,
                              settings: MpcSettings = MpcSettings(), precision: str = "float64",
                              air: AirSettings = AirSettings()) -> list:
    """Every Function the generated flight computer calls (see the module docstring); ``target``
    [m] on the rocket file's target scale."""
    with _symbolic():
        sym = FlightModel.from_config(model.cfg)          # a fresh model: its caches stay symbolic
        ekf = ekf_functions(sym)
        problem = settings.problem(sym, rate_max)
        ocp = _ocp_functions(sym, settings.n_intervals, settings.substeps, problem)
        roll = ocp["roll"]
    z = ca.SX.sym("z")
    sound = ca.Function("apc_sound_speed", [z], [sym.atmosphere.speed_of_sound(z)], ["z"], ["a"])
    t = ca.SX.sym("t")
    thrust = ca.Function("apc_specific_thrust", [t], [specific_thrust_function(sym)(t)], ["t"], ["a"])
    ign = ignition_function(sym)
    ign_in = ign.sx_in()[:4]
    ignition = ca.Function("apc_ignition", ign_in, ign(*ign_in, es.accel_sigma_mps2), ign.name_in()[:4], ign.name_out())
    ins = roll.mx_in()
    roll_out = ca.Function("apc_roll", ins, roll.call(ins), ["pv", "theta", "T"], ["zN", "vzN", "jac"])
    law = plate_law_function()
    plate = ca.Function("apc_plate_law", law.sx_in(), law.call(law.sx_in()), ["theta"], ["u", "du"])
    return [ekf_predict_function(ekf["predict"], es, sym), ekf_update_function(ekf["measure"], es),
            *nmpc_rti_functions(ocp["residuals"], settings.n_intervals, problem, precision,
                                settings.qp_step_cap(), settings.qp_warm_start, settings.qp_step_cap(True)),
            roll_out, sound, baro_variance_function(es), thrust, ignition, plate, *air_conversion_functions(sym, air, es, target)]


#: The worst-case step the flight computer is held to [s]: a control period holds two. A step is
#: at most the coast filter, one roll-out with its Jacobian and ``MpcSettings.qp_step_iter`` QP
#: iterations (a QP that needs more goes on the next step): counted in operations 1.86x a step
#: without a QP (tests/test_mpc_qp.py); measured (each step the least thread CPU time of 15 runs
#: from its state, tests/bench_fc_steps.py, this shared 2-core machine at a load of 1.3): 0.44 ms
#: at most over its cases (1.36 ms before the step's cap and the 17-row QP).
WORST_STEP_S = 2e-3
#: The barometer lag's RK4 step must contract at least this much per step at the filter's
#: shortest lag (TAU_RANGE_S[0]) [-]: |R(-dt/tau)| <= this, R the RK4 stability polynomial.
LAG_CONTRACTION = 0.9


def rate_range_hz() -> tuple[float, float]:
    """The control rates the flight computer's problem supports, ``(low, high)`` [Hz].

    Low: the coast filter's barometer-lag state, stepped by RK4 at the shortest lag it allows
    (:data:`~apogee_ctl.control.estimator.TAU_RANGE_S`), must contract by
    :data:`LAG_CONTRACTION` a step (slower, it is unstable: at 16 Hz the estimate's spread grows
    until it is untrusted and the brakes never open). High: two worst-case steps
    (:data:`WORST_STEP_S`) in a period.

    Returns
    -------
    tuple of float
        Lowest and highest control rate [Hz].
    """
    def gain(z):
        return abs(1 + z + z**2 / 2 + z**3 / 6 + z**4 / 24)
    lo, hi = 0.0, 2.785                              # |R| on the real axis: 1 at 0, 1 again at -2.785
    for _ in range(60):                              # the largest dt / tau with |R| <= LAG_CONTRACTION
        mid = 0.5 * (lo + hi)
        lo, hi = (mid, hi) if gain(-mid) <= LAG_CONTRACTION or mid < 1.0 else (lo, mid)
    return 1.0 / (lo * TAU_RANGE_S[0]), 0.5 / WORST_STEP_S


def work_sizes(functions) -> dict:
    """The largest argument, result and work arrays any of ``functions`` needs."""
    return {"arg": max(f.sz_arg() for f in functions), "res": max(f.sz_res() for f in functions),
            "iw": max(f.sz_iw() for f in functions), "w": max(f.sz_w() for f in functions)}

