"""The flight computer against a rocket that is not its model.

Truth everywhere is the full 6-DoF simulator flown with structural errors the flight computer
does not know (a drag curve of another shape towards transonic, another plate law, fins in the
plates' wake, a static port error, a slower barometer filter, sensor latency, servo backlash): it
keeps the nominal rocket file, the sensors' data sheet and its own commands.
"""
from __future__ import annotations

import math

import casadi as ca
import numpy as np

from apogee_ctl.control.estimator import ACCEL_ROW_MASK, NX, EkfSettings, accel_row, process_noise
from apogee_ctl.flight import ScheduleController, SensorOptions, ServoOptions, fly, make_controller

TARGET = 3048.0

#: A truth off the model at about two sigma of the realistic preset (models/presets/realistic.toml):
#: drag 16 % high towards Mach 1 and 8 % high near Mach 0.6, plates on sin^3.5 rising with Mach,
#: fins losing a fifth of their force in the plates' wake.
STRUCTURAL = {"drag_shape_2": 0.08, "drag_shape_3": 0.16, "brake_exponent_delta": 0.5, "brake_mach_k": 0.35,
              "brake_fin_loss": 0.2}
def _truth(model):
    p = np.array(model.p_default, float)
    for k, v in STRUCTURAL.items():
        p[model.param_names.index(k)] = v
    return p


def test_process_noise_walks_in_mach_and_brake_angle(roro1_ab):
    """Reference: the variances of :func:`process_noise` written out by hand for a step that
    moves the Mach number by ``dM`` (speed of sound from ``ambiance``-checked
    ``model.atmosphere``) and the brakes by ``dtheta``: ``q_drag = drag_q^2 dt + drag_mach_q^2 dM``,
    ``q_brake = brake_q^2 dt + brake_mach_q^2 dM + brake_angle_q^2 dtheta``; tolerance 1e-12
    relative. Floats and CasADi symbols give the same numbers."""
    m, s, dt = roro1_ab, EkfSettings(), 0.05
    x = np.array([1500.0, 30.0, 200.0, 1495.0, 1.0, 1.0, 0.0, 0.05, 0.0])
    xn = x.copy()
    xn[2] -= 2.0
    a0, a1 = (float(m.atmosphere.speed_of_sound(z)) for z in (x[0], xn[0]))
    dM = abs(math.hypot(xn[1], xn[2]) / a1 - math.hypot(x[1], x[2]) / a0)
    q = process_noise(m, s, x, xn, -0.02, dt)
    np.testing.assert_allclose(q[4], s.drag_q**2 * dt + s.drag_mach_q**2 * dM, rtol=1e-12)
    np.testing.assert_allclose(q[5], s.brake_q**2 * dt + s.brake_mach_q**2 * dM + s.brake_angle_q**2 * 0.02, rtol=1e-12)
    np.testing.assert_allclose(q[1], s.accel_q_mps2**2 * dt, rtol=1e-12)
    xs, xns, ds = ca.SX.sym("x", 9), ca.SX.sym("xn", 9), ca.SX.sym("d")
    f = ca.Function("q", [xs, xns, ds], [ca.vertcat(*process_noise(m, s, xs, xns, ds, dt))])
    np.testing.assert_allclose(np.array(f(x, xn, -0.02)).ravel(), np.array(q, float), rtol=1e-12, atol=1e-15)


def test_accelerometer_row_leaves_the_speed_to_the_barometer():
    """Reference: the row written out: with a baro sample the height, speed and lagged-height
    columns are zero and the rest unchanged; without one the row is whole (exact)."""
    h = np.arange(1.0, 1.0 + NX)
    np.testing.assert_array_equal(accel_row(h, 1.0), np.r_[0, 0, 0, 0, h[4:]])
    np.testing.assert_array_equal(accel_row(h, 0.0), h)
    assert ACCEL_ROW_MASK.shape == (NX,)


def test_speed_estimate_holds_on_a_drag_curve_of_another_shape(roro1_ab):
    """Reference: the true climb rate of a 6-DoF flight whose drag is 16 % above the model's
    towards Mach 1 (its plates and fins off the model too; the brakes kept shut through the
    flight computer; sensors as their data sheet, so that the drag curve's shape is the error).
    A filter that took the drag law's shape as exact, reading the speed off the accelerometer
    through it, was 3.5 m/s off on this flight (and 7 m/s within 0.4 s of burnout on a gusty
    flight of the realistic study); tolerance 1.5 m/s over the first 4 s of the coast."""
    m = roro1_ab
    fl = fly(m, _truth(m), ScheduleController("shut", lambda t: 0.0), TARGET, 20.0, seed=[5, 0])
    L = fl.log
    coast = np.isfinite(L["drag_est"])
    t0 = L["t"][coast][0]
    w = coast & (L["t"] <= t0 + 4.0)
    err = np.abs(L["vz_est"][w] - L["vz"][w])
    print(f"climb-rate error over the first 4 s of coast: max {err.max():.2f} m/s")
    assert err.max() < 1.5


#: A flight of the realistic study (seed 0, run 5) without its gusts: drag 16 % low with a shape
#: falling towards Mach 1, plates on sin^2.4 rising with Mach, 6 m/s of sheared wind, a 0.15 s
#: baro filter, a static port reading low, servo backlash.
FLIGHT = {"drag_scale": 0.843, "cn_scale": 0.954, "xcp_scale": 1.025, "thrust_scale": 0.990, "dry_mass_scale": 1.007,
          "wind_u": 1.93, "wind_v": 5.57, "brake_cd0_scale": 0.811, "rail_angle_delta": 0.0155, "thrust_tilt": 0.061,
          "drag_shape_0": -0.007, "drag_shape_1": -0.044, "drag_shape_2": 0.021, "drag_shape_3": -0.052,
          "brake_exponent_delta": -0.628, "brake_mach_k": 0.34, "brake_fin_loss": 0.013, "wind_shear_exp": 0.185,
          "motor_temp_delta": -3.06}
FLIGHT_SENSORS = SensorOptions(baro_wake_cp_per_deg=1.06e-4, static_port_cp_mach2=-0.007, baro_lag_s=0.152,
                               accel_lag_s=0.0148, latency_s=0.0029)
FLIGHT_SERVO = ServoOptions(backlash_deg=0.79, dead_band_deg=0.25, latency_s=0.0105, load_rate_loss=0.09)


def test_mpc_lands_near_the_target_on_a_rocket_that_is_not_its_model(roro1_ab):
    """Reference: the true 6-DoF apogee of :data:`FLIGHT` (525 m of unbraked apogee to remove);
    tolerance 5 m (the realistic study's p95 goal). The filter that read the speed off the drag
    law missed this flight by 7.7 m (PID 55.3 m). The PID baseline flies the same flight and
    sensor noise (printed; its miss is the comparison, not asserted)."""
    m = roro1_ab
    p = np.array(m.p_default, float)
    for k, v in FLIGHT.items():
        p[m.param_names.index(k)] = v
    errs = {}
    for name in ("mpc", "pid"):
        fl = fly(m, p, make_controller(name, m, TARGET), TARGET, 20.0, sensors=FLIGHT_SENSORS, servo=FLIGHT_SERVO,
                 computer_sensors=SensorOptions(), seed=[5, 1])
        errs[name] = fl.error_m
        assert math.isfinite(fl.error_m)
    print("apogee errors [m]:", {k: round(v, 2) for k, v in errs.items()})
    assert abs(errs["mpc"]) < 5.0
