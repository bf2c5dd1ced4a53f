"""Aerodynamics against the seed's own equations worked by hand, and against independent
properties (ambiance for the air, Barrowman's closed forms for simple shapes)."""
import math

import casadi as ca
import numpy as np
import pytest
from ambiance import Atmosphere as Ambiance

from apogee_ctl import FlightModel, load_rocket
from apogee_ctl.model import aero
from apogee_ctl.model.geometry import Geometry

from conftest import MODELS


def _cfg(shape="ogive"):
    cfg = load_rocket(MODELS / "roro1.toml")
    from dataclasses import replace
    return cfg.with_changes(nose=replace(cfg.nose, shape=shape))


def test_nose_centre_of_pressure_closed_forms():
    """Barrowman: X_cp = 2/3 l for a cone (exact), 0.466 l for the ogive (seed eq. 16, +-0.005 l);
    ogive planform centroid 5/8 l (seed eq. 18, +-0.01 l)."""
    cone = Geometry.from_config(_cfg("cone")).parts[0]
    ogive = Geometry.from_config(_cfg("ogive")).parts[0]
    ln = 0.61
    assert cone.x_cp == pytest.approx(2 / 3 * ln, rel=1e-5)
    assert ogive.x_cp == pytest.approx(0.466 * ln, abs=0.005 * ln)
    assert ogive.planform_x == pytest.approx(5 / 8 * ln, abs=0.01 * ln)


def test_fin_normal_force_slope_by_hand():
    """Eqs. 10-14 for RORO1's fins worked by hand at Mach 0.3 (beta = sqrt(1 - M^2))."""
    geo = Geometry.from_config(_cfg())
    s, cr, ct, d = 0.15, 0.26, 0.08, 0.158
    aref = math.pi * d**2 / 4
    afin = (cr + ct) / 2 * s
    xt = s * math.tan(math.radians(45))
    gam = math.atan((xt + ct / 2 - cr / 2) / s)
    beta = math.sqrt(1 - 0.09)
    cna1 = 2 * math.pi * s**2 / aref / (1 + math.sqrt(1 + (beta * s**2 / (afin * math.cos(gam))) ** 2))
    ktb = 1 + d / (2 * s + d)
    assert float(aero.fin_cn_alpha(geo, 0.3)) == pytest.approx(ktb * 3 / 2 * cna1, rel=1e-12)


def test_body_lift_moves_cp_forward_with_alpha(roro1):
    """Seed Figure 20 / eq. 9: body lift vanishes at zero angle of attack (both margins equal to
    1e-3 cal) and lowers the margin as alpha grows (at 8 deg by more than 0.3 cal for RORO1)."""
    p = roro1.p_default
    sm0 = [float(v) for v in roro1.stability(5.0, 1e-6, 0.3, p)[:2]]
    sm8 = [float(v) for v in roro1.stability(5.0, math.radians(8), 0.3, p)[:2]]
    assert sm0[0] == pytest.approx(sm0[1], abs=1e-3)
    assert sm8[0] < sm8[1] - 0.3
    assert 1.0 < sm0[0] < 3.0  # the seed's recommended band is 1-2 at lift-off; burnout is higher


def _air(h_agl):
    """Site air from ambiance (independent of our atmosphere), standard site at 1400 m."""
    a = Ambiance(1400.0 + h_agl)
    return float(a.density[0]), float(a.dynamic_viscosity[0]), float(a.speed_of_sound[0])


@pytest.mark.parametrize("theta_deg,speed", [(20.0, 80.0), (45.0, 150.0), (60.0, 250.0)])
def test_air_brake_force_by_hand(theta_deg, speed):
    """Eqs. 43-45 by hand: three plates, F = n q A C_D0 (1 - 0.25 delta/h) sin^3 theta with
    delta = 0.37 x Re_x^-0.2 (flat plate, turbulent), air from ambiance; the model's axial force
    difference (brakes at theta minus shut) matches to 1e-5 relative (ambiance vs our atmosphere differ by 2e-6) in axial flight at 1000 m."""
    cfg = load_rocket(MODELS / "roro1_airbrakes.toml")
    from dataclasses import replace
    cfg = cfg.with_changes(site=replace(cfg.site, temperature_C=None, pressure_Pa=None))
    m = FlightModel.from_config(cfg)
    ab = cfg.air_brakes
    h = 1000.0
    rho, mu, a = _air(h)
    x = m.x0()
    x[2] = h + 10.0
    x[2] = h
    # axial flight along the body axis: velocity = speed * body x (world)
    q = x[6:10]
    w, v = q[0], q[1:]
    ex = np.array([1 - 2 * (v[1] ** 2 + v[2] ** 2), 2 * (v[0] * v[1] + w * v[2]), 2 * (v[0] * v[2] - w * v[1])])
    x[3:6] = speed * ex
    x[0:3] = ex * 100.0 + np.array([0, 0, h - ex[2] * 100.0])  # off the rail (travel 100 m)
    t = 10.0
    def out(th):
        return dict(zip(m.output_names, np.array(m.y(t, x, [math.radians(th), 0], m.p_default)).ravel()))
    dF = out(theta_deg)["drag_force"] - out(0.0)["drag_force"]
    re_x = rho * speed * ab.position_m / mu
    delta = 0.37 * ab.position_m / re_x**0.2
    hand = ab.count * 0.5 * rho * speed**2 * ab.width_m * ab.height_m * ab.cd0 * (1 - 0.25 * delta / ab.height_m) \
        * math.sin(math.radians(theta_deg)) ** 3
    assert dF == pytest.approx(hand, rel=1e-5)


def test_skin_friction_branches():
    """Eqs. 29-30: laminar Blasius 1.328/sqrt(Re) below Re_c = 1e5; above, Mandell's transition
    form, continuous at Re_c (to 1e-12) and tending to 0.074 Re^-0.2 at high Re (1 %)."""
    assert float(aero.skin_friction(1e4)) == pytest.approx(1.328 / 100, rel=1e-12)
    lo, hi = float(aero.skin_friction(1e5)), float(aero.skin_friction(1e5 * (1 + 1e-12)))
    assert lo == pytest.approx(hi, abs=1e-12)
    assert float(aero.skin_friction(1e9)) == pytest.approx(0.074 / 1e9**0.2, rel=0.01)


def test_symbolic_equals_float():
    """Every aero function gives the same value for floats and CasADi symbols."""
    geo = Geometry.from_config(_cfg())
    m = ca.SX.sym("m")
    f = ca.Function("f", [m], [aero.fin_cn_alpha(geo, m), aero.beta(m), aero.drag_zero_alpha(geo, 1e7 * (1 + m), 1e6)])
    for mach in (0.1, 0.5, 0.85):
        sym = [float(v) for v in f(mach)]
        flt = [float(aero.fin_cn_alpha(geo, mach)), float(aero.beta(mach)),
               float(aero.drag_zero_alpha(geo, 1e7 * (1 + mach), 1e6))]
        assert sym == pytest.approx(flt, rel=1e-12)


def test_compressibility_is_subsonic_prandtl_glauert():
    """Eq. 38 with the subsonic sqrt(1 - M^2) (the seed prints the supersonic form)."""
    assert float(aero.beta(0.6)) == pytest.approx(0.8, rel=1e-12)


def test_brake_normal_force_vector_sum(roro1_ab):
    """Seed section 3.5.1: at zero angle of attack the plates' lift cancels (no pitching moment,
    |dq/dt| < 1e-9); at 3 deg the vector sum is a normal force at the plates, aft of the centre of
    mass here, so it adds a restoring moment (d(dq/dt) of the sign that reduces alpha)."""
    m = roro1_ab
    x = m.x0()
    qv = x[6:10]
    w, v = qv[0], qv[1:]
    ex = np.array([1 - 2 * (v[1] ** 2 + v[2] ** 2), 2 * (v[0] * v[1] + w * v[2]), 2 * (v[0] * v[2] - w * v[1])])
    ez = np.array([2 * (v[0] * v[2] + w * v[1]), 2 * (v[1] * v[2] - w * v[0]), 1 - 2 * (v[0] ** 2 + v[1] ** 2)])
    x[0:3] = ex * 100.0
    t = 10.0
    def wdot(vel, th):
        return np.array(m.f(t, np.r_[x[0:3], vel, x[6:]], [math.radians(th), 0], m.p_default)).ravel()[10:13]
    axial = 200.0 * ex
    assert np.max(abs(wdot(axial, 40.0))) < 1e-9
    a = math.radians(3.0)
    tilted = 200.0 * (math.cos(a) * ex + math.sin(a) * ez)   # air comes from -z body: alpha in the x-z plane
    base, braked = wdot(tilted, 0.0), wdot(tilted, 40.0)
    assert base[1] * (braked[1] - base[1]) > 0     # the brakes add to the (restoring) moment
    assert abs(braked[1] - base[1]) > 1e-3
