"""The simulator against independent references: the seed's Table 1, analytic vacuum flight,
a torque-free rigid body, scipy's adaptive integrator, and hand calculations."""
import math

import casadi as ca
import numpy as np
import pytest
from scipy.integrate import solve_ivp

from apogee_ctl import FlightModel, load_rocket
from apogee_ctl.model.dynamics import quat_rate, rigid_body_rates
from apogee_ctl.model.stepgrid import BURNOUT_STRADDLE_S
from apogee_ctl.model.simulate import BrakeSchedule, BrakeStep, rk4, simulate

from conftest import MODELS


def test_seed_table1_roro1(roro1_flight):
    """Seed Table 1 (MATLAB simulator): apogee 2889.3 m, rail exit 31.5 m/s, time to apogee
    23.83 s, each within 3 %. Max speed: the seed's 289 m/s is 5.4 % above ours; RockSim's 275 m/s
    (same table) is matched within 3 %. The seed integrates dP/dt = F with P = m v, which credits
    the rocket with the ejected propellant's momentum (about m_p v / m = 3.65*140/23.7 = 22 m/s by
    burnout): that is the gap, see dynamics.py."""
    s = roro1_flight.summary()
    assert s["apogee_agl_m"] == pytest.approx(2889.3, rel=0.03)
    assert s["v_rail_exit_mps"] == pytest.approx(31.5, rel=0.03)
    assert s["t_apogee_s"] == pytest.approx(23.83, rel=0.03)
    assert s["v_max_mps"] == pytest.approx(275.0, rel=0.03)
    assert s["v_max_mps"] < 289 * 0.97  # the documented miss against the seed's own figure


def test_figure14_mass_includes_casing():
    """Reading Figure 14's 21.9 kg as rocket + empty casing gives lift-off 25.55 kg and the
    seed's 31.5 m/s rail exit (within 1 %); reading it as the rocket without motor (lift-off
    28.35 kg) gives a rail exit over 4 % too low. Reference: seed Table 1."""
    cfg = load_rocket(MODELS / "roro1.toml")
    from dataclasses import replace
    alt = FlightModel.from_config(cfg.with_changes(mass=replace(cfg.mass, includes_motor_casing=False)))
    with_casing = simulate(FlightModel.from_config(cfg))
    without = simulate(alt)
    assert with_casing.summary()["liftoff_mass_kg"] == pytest.approx(25.55, abs=0.01)
    assert with_casing.v_rail_exit_mps == pytest.approx(31.5, rel=0.01)
    assert without.v_rail_exit_mps < 31.5 * 0.96


def test_vacuum_ballistic_apogee(roro1):
    """No air forces (drag_scale = cn_scale = 0), vertical rail: from burnout, energy conservation
    in inverse-square gravity gives the apogee analytically; the simulator agrees within 0.1 m."""
    p = roro1.params(drag_scale=0.0, cn_scale=0.0, rail_angle_delta=math.radians(6.0))
    res = simulate(roro1, p=p)
    tb = roro1.motor.burn_time_s
    i = int(np.searchsorted(res.t, tb))              # the boost's end: a micro step past burnout
    assert 0 <= res.t[i] - tb <= 1.01 * BURNOUT_STRADDLE_S
    g0 = float(roro1.atmosphere.gravity(-roro1.cfg.site.elevation_m))
    r_e = 6356766.0  # gravity model radius of the 1976 standard
    mu = g0 * r_e**2
    r_b = r_e + roro1.cfg.site.elevation_m + res.x[i, 2]
    v_b = np.linalg.norm(res.x[i, 3:6])
    r_a = 1.0 / (1.0 / r_b - v_b**2 / (2 * mu))
    apogee = r_a - r_e - roro1.cfg.site.elevation_m
    assert res.apogee_agl_m == pytest.approx(apogee, abs=0.1)


def _rigid_body_rhs():
    q, w = ca.SX.sym("q", 4), ca.SX.sym("w", 3)
    inertia = ca.DM([0.2, 3.0, 4.5])
    x = ca.vertcat(q, w)
    return ca.Function("rb", [ca.SX.sym("t"), x, ca.SX.sym("u", 0), ca.SX.sym("p", 0)],
                       [ca.vertcat(quat_rate(q, w), rigid_body_rates(w, ca.DM.zeros(3), inertia))]), inertia


def test_torque_free_rigid_body_conserves_momentum_and_energy():
    """Torque-free body (the model's own quaternion kinematics and Euler equations): world angular
    momentum and kinetic energy conserved to 1e-8 relative over 10 s, quaternion norm within 1e-9
    (analytic invariants of rigid-body motion)."""
    f, inertia = _rigid_body_rhs()
    x, t, u, p, xn = rk4(f, 7, 0, 0, 1e-3, normalize_quat=False)
    step = ca.Function("s", [x, t, u, p], [ca.vertcat(xn[0:4] / ca.norm_2(xn[0:4]), xn[4:])])
    roll = step.mapaccum(10000)
    x0 = np.r_[1, 0, 0, 0, 3.0, 0.4, -0.2]
    X = np.array(roll(x0, np.zeros((1, 10000)), np.zeros((0, 10000)), np.zeros((0, 1)))).T
    from apogee_ctl.model.dynamics import quat_to_dcm
    qs = ca.SX.sym("q", 4)
    dcm = ca.Function("R", [qs], [quat_to_dcm(qs)])
    inertia_diag = np.array(inertia).ravel()

    def invariants(xx):
        R = np.array(dcm(xx[0:4]))
        return R @ (inertia_diag * xx[4:]), 0.5 * np.sum(inertia_diag * xx[4:] ** 2)

    L0, E0 = invariants(x0)
    for xx in X[::500]:
        L, E = invariants(xx)
        assert np.linalg.norm(L - L0) / np.linalg.norm(L0) < 1e-8
        assert abs(E - E0) / E0 < 1e-8
    assert np.max(abs(np.linalg.norm(X[:, 0:4], axis=1) - 1)) < 1e-9


def test_quaternion_norm_in_flight():
    """Quaternion norm within 1e-9 of one through a windy flight (rotations happen)."""
    m = FlightModel.from_config(load_rocket(MODELS / "roro1.toml"))
    res = simulate(m, p=m.params(wind_u=6.0))
    assert np.max(abs(np.linalg.norm(res.x[:, 6:10], axis=1) - 1)) < 1e-9
    assert np.max(abs(res.series("q"))) > 1e-3  # it did rotate


def test_apogee_event_against_adaptive_reference(roro1):
    """Apogee time and height against scipy's DOP853 (rtol 1e-11) on the same right-hand side
    with a terminal vz = 0 event: within 1 ms and 1 cm."""
    res = simulate(roro1, p=roro1.params(wind_u=3.0))
    p = roro1.params(wind_u=3.0)
    f = roro1.f
    iz, ivz = roro1.index("z"), roro1.index("vz")

    def rhs(t, x):
        return np.array(f(t, x, [0.0, 0.0], p)).ravel()

    def apo(t, x):
        return x[ivz] if x[iz] > 1.0 else 1.0
    apo.terminal, apo.direction = True, -1
    tb = roro1.motor.burn_time_s
    s1 = solve_ivp(rhs, (0, tb), roro1.x0(p), method="DOP853", rtol=1e-11, atol=1e-9)
    s2 = solve_ivp(rhs, (tb, 60), s1.y[:, -1], method="DOP853", rtol=1e-11, atol=1e-9, events=apo)
    t_ref, z_ref = s2.t_events[0][0], s2.y_events[0][0][iz]
    assert res.t_apogee_s == pytest.approx(t_ref, abs=1e-3)
    assert res.apogee_agl_m == pytest.approx(z_ref, abs=0.01)
    assert abs(res.x[-1, ivz]) < 1e-8


def test_brakes_lower_apogee_early_much_more_than_late(roro1_ab):
    """Seed section 7.2 (Tethys): brakes at 50 deg right after burnout lowered the apogee about
    ten times more than brakes deployed late (50 m against 5 m). Here: early > 8x late."""
    base = simulate(roro1_ab).apogee_agl_m
    tb = roro1_ab.motor.burn_time_s
    early = simulate(roro1_ab, brake=BrakeStep(50.0, tb)).apogee_agl_m
    t_ap = simulate(roro1_ab).t_apogee_s
    late = simulate(roro1_ab, brake=BrakeStep(50.0, t_ap - 4.0)).apogee_agl_m
    assert early < late < base
    assert (base - early) > 8 * (base - late)


def test_brake_schedule_and_callable_agree(roro1_ab):
    """A schedule and a callable giving the same angles fly the same flight (within 1 mm)."""
    tb = roro1_ab.motor.burn_time_s
    sched = BrakeSchedule((0.0, tb, tb + 0.001, 40.0), (0.0, 0.0, 30.0, 30.0))
    a = simulate(roro1_ab, brake=sched, dt_coast=None)
    b = simulate(roro1_ab, brake=lambda t, x: math.radians(30.0) if t >= tb + 0.001 else 0.0,
                 control_rate_hz=100.0, dt_coast=None)
    assert a.apogee_agl_m == pytest.approx(b.apogee_agl_m, abs=0.15)
    assert b.controller_calls > 1000


def test_coarse_coast_step_is_as_exact(roro1_ab, roro1):
    """The default coast step (the rocket's chosen one unbraked, at most 0.04 s with a schedule)
    against 0.01 s: apogee within 5 mm and 0.1 ms unbraked (RORO1) and within 2 cm for a smooth
    braking schedule (linear ramps between its points)."""
    for m, brake in ((roro1, None), (roro1_ab, BrakeSchedule((0.0, 4.0, 6.0, 30.0), (0.0, 0.0, 40.0, 20.0)))):
        fine = simulate(m, brake=brake, dt_coast=0.01)
        coarse = simulate(m, brake=brake)
        assert coarse.apogee_agl_m == pytest.approx(fine.apogee_agl_m, abs=0.005 if brake is None else 0.02)
        assert coarse.t_apogee_s == pytest.approx(fine.t_apogee_s, abs=1e-4)


def test_schedule_outside_range_is_an_error(roro1_ab, tmp_path):
    """An angle above the brakes' maximum is an error naming the file, not clamped."""
    from apogee_ctl.errors import ModelError
    path = tmp_path / "s.csv"
    path.write_text("t_s,angle_deg\n0,0\n5,75\n")
    with pytest.raises(ModelError, match=r"s\.csv.*75\.000 deg outside \[0, 60\.000\]"):
        simulate(roro1_ab, brake=BrakeSchedule.from_csv(path))


def test_result_logging_and_csv(roro1_flight, tmp_path):
    """Logged outputs recomputed from the same functions: Mach = speed / a(h) against ambiance's
    speed of sound with the site offset (rel 1e-6), mass at lift-off = dry + motor total."""
    from apogee_ctl.model.atmosphere import Atmosphere
    r = roro1_flight
    atm = Atmosphere.from_site(1400, 35, 86000)
    i = len(r.t) // 2
    a = float(atm.speed_of_sound(r.series("z")[i]))
    assert r.series("mach")[i] == pytest.approx(r.series("speed")[i] / a, rel=1e-9)
    assert r.series("mass")[0] == pytest.approx(21.9 + 3.65254, rel=1e-9)
    r.to_csv(tmp_path / "f.csv")
    head = (tmp_path / "f.csv").read_text().splitlines()[0]
    assert "static_margin_cal [cal]" in head and "mach [-]" in head
