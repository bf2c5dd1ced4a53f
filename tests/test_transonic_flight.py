"""The imported RORO1-class design (models/designs/roro1_class.ork: a boat-tail, past Mach 1)
flown on the component drag build-up, against a point-mass simulator written for this test
(scipy's adaptive RK45, air and gravity from ambiance) and against the seed's build-up; and every
component drag law finite, with finite derivatives, from Mach 0 to 2.

The design's roll damping over its roll inertia makes the roll rate a mode of ~-115 1/s at
burnout: outside RK4's stability region at the 0.04 s coast step (-2.785 on the real axis), where
round-off in the roll rate grew 3.5x a step until the attitude spun up (1242.6 m at 5.18 s).
"""
import math
from dataclasses import replace

import casadi as ca
import numpy as np
import pytest
from ambiance import Atmosphere as Ambiance
from scipy.integrate import solve_ivp

from apogee_ctl import FlightModel, load_rocket
from apogee_ctl.model import aero
from apogee_ctl.cli import main
from apogee_ctl.model.config import FIN_PROFILES
from apogee_ctl.model.dynamics import build_motor, drag_parts, mass_properties
from apogee_ctl.model.geometry import Geometry
from apogee_ctl.model.simulate import coast_substeps, simulate

from conftest import MODELS

pytestmark = pytest.mark.slow     # long: an imported design compiled and flown three ways (`-m slow`)


@pytest.fixture(scope="module")
def imported(tmp_path_factory):
    """The shipped design through ``apogee-ctl import`` (the README's example)."""
    out = tmp_path_factory.mktemp("ork") / "roro1_class.toml"
    assert main(["import", str(MODELS / "designs" / "roro1_class.ork"), "-o", str(out)]) == 0
    return load_rocket(out)


@pytest.fixture(scope="module")
def flights(imported):
    """The component build-up at the default coast step (0.04 s) and at 0.01 s, the seed's."""
    comp = FlightModel.from_config(imported)
    seed = FlightModel.from_config(imported.with_changes(aero=replace(imported.aero, drag_buildup="seed")))
    return {"component": simulate(comp, compile=False), "component_fine": simulate(comp, compile=False, dt_coast=0.01),
            "seed": simulate(seed, compile=False)}


def point_mass_apogee(model: FlightModel) -> float:
    """Apogee [m AGL] of a point mass with the model's thrust, mass and zero-angle C_D(M, Re)
    (the component build-up's laws): guided along the rail for its length, then thrust and drag
    along the velocity (a stable rocket's gravity turn) in still air; density, viscosity, speed of
    sound and gravity from ambiance (ISA, inverse-square gravity; tabulated every metre) at the
    site's elevation; scipy's RK45 to 1e-9 relative, cut at rail exit and burnout; apogee where
    v_z = 0."""
    cfg, geo, motor = model.cfg, model.geo, model.motor
    elev = math.radians(cfg.site.rail_angle_deg)
    e_rail = np.array([math.cos(elev), math.sin(elev)])
    tb = motor.burn_time_s
    heights = np.arange(0.0, 6000.0, 1.0)
    air = Ambiance(cfg.site.elevation_m + heights)
    table = [air.density, air.dynamic_viscosity, air.speed_of_sound, air.grav_accel]
    sym = ca.SX.sym("s", 3)                              # speed [m/s], kinematic viscosity, speed of sound
    cd = {burning: ca.Function("cd", [sym], [sum(drag_parts(cfg, geo, motor, sym[0] * geo.length / sym[1],
                                                            sym[0] * geo.fin_mean_chord / sym[1], sym[0] / sym[2],
                                                            burning).values())])
          for burning in (True, False)}

    ts = ca.SX.sym("t")
    motor_fn = ca.Function("motor", [ts], [ca.vertcat(motor.thrust(ts), mass_properties(cfg, motor, ts).mass)])

    def accel(t, height, speed):
        rho, mu, a, g = (np.interp(height, heights, col) for col in table)
        c = float(cd[t < tb]([speed, mu / rho, a]))
        thrust, mass = np.array(motor_fn(t)).ravel()
        return (thrust - 0.5 * rho * speed**2 * geo.aref * c) / mass, g

    def on_rail(t, y):
        along, g = accel(t, y[0] * e_rail[1], y[1])
        a = along - g * e_rail[1]
        return [y[1], max(a, 0.0) if y[1] <= 0 else a]

    def free(t, y):
        vel = y[2:]
        speed = float(np.hypot(*vel))
        along, g = accel(t, y[1], speed)
        return [vel[0], vel[1], along * vel[0] / speed, along * vel[1] / speed - g]

    def left_rail(t, y):
        return y[0] - model.rail_length
    left_rail.terminal = True

    def top(t, y):
        return y[3]
    top.terminal, top.direction = True, -1

    tol = dict(rtol=1e-9, atol=1e-6)
    r = solve_ivp(on_rail, (0.0, tb), [0.0, 0.0], events=left_rail, **tol)
    t1, (s, v) = r.t[-1], r.y[:, -1]
    r = solve_ivp(free, (t1, tb), np.r_[s * e_rail, v * e_rail], **tol)
    r = solve_ivp(free, (tb, 100.0), r.y[:, -1], events=top, **tol)
    return float(r.y_events[0][0][1])


def test_imported_design_flies_past_mach_1(flights, imported):
    """The 6-DOF flight against the point mass (0.5 %: the 6-DOF adds the weathercocking at rail
    exit and the drag at angle of attack, a few 0.1 %), the coast at 0.04 s equal to 0.01 s
    (1 m), the seed's build-up within 10 % (the two build-ups differ past Mach 0.9: the seed's
    1/beta on the whole C_D, the boat-tail's smaller base here), the attitude steady (angle of
    attack below 1 deg from 0.2 s after the rail while faster than 50 m/s; it grows near apogee
    as the path turns over)."""
    comp, fine, seed = flights["component"], flights["component_fine"], flights["seed"]
    ref = point_mass_apogee(comp.model)
    mach = comp.series("mach").max()
    steady = (comp.t > comp.t_rail_exit_s + 0.2) & (comp.series("speed") > 50.0)
    alpha = np.degrees(comp.series("alpha")[steady]).max()
    print(f"roro1_class: component {comp.apogee_agl_m:.1f} m at {comp.t_apogee_s:.2f} s (0.01 s coast "
          f"{fine.apogee_agl_m:.1f} m), point mass {ref:.1f} m ({100 * (comp.apogee_agl_m / ref - 1):+.2f} %), "
          f"seed build-up {seed.apogee_agl_m:.1f} m; Mach {mach:.2f}, alpha max {alpha:.3f} deg")
    assert mach > 1.05
    assert comp.apogee_agl_m == pytest.approx(ref, rel=5e-3)
    assert comp.apogee_agl_m == pytest.approx(fine.apogee_agl_m, abs=1.0)
    assert comp.apogee_agl_m == pytest.approx(seed.apogee_agl_m, rel=0.10)
    assert alpha < 1.0


def test_coast_step_is_cut_for_the_roll_mode(flights):
    """At burnout the roll rate's mode (-(rho/2) v N (2 pi/beta) sum(c xi dxi) / I_xx, eqs. 22-24)
    is the fastest; 0.04 s needs substeps, 0.01 s does not (RK4's real-axis limit 2.785)."""
    comp = flights["component"]
    m = comp.model
    i = int(np.searchsorted(comp.t, m.motor.burn_time_s))
    n = coast_substeps(m, comp.x[i], float(comp.t[i]), np.zeros(m.nu), comp.p, 0.04)
    assert n > 1
    assert coast_substeps(m, comp.x[i], float(comp.t[i]), np.zeros(m.nu), comp.p, 0.01) == 1


@pytest.mark.parametrize("design", ["boattail", "transition"])
def test_component_laws_finite_to_mach_2(imported, design):
    """Each component law (every fin profile) and the seed's compressibility factor finite with a
    finite CasADi derivative d/dM from Mach 0 to 2 (the build-up is subsonic; past its range it
    must stay a number), at Reynolds numbers of 3e7 and 1e7, burning or not; continuous (no jump
    over a step of 1e-3 in Mach larger than 1 % of the part's largest value plus 1e-4).
    Designs: the imported boat-tail, NDRT 2020's mid-body transition."""
    cfg = imported if design == "boattail" else load_rocket(MODELS / "ndrt_2020.toml")
    geo, motor = Geometry.from_config(cfg), build_motor(cfg)
    mach, re = ca.SX.sym("mach"), ca.SX.sym("re")
    machs = np.linspace(0.0, 2.0, 2001)
    for profile in FIN_PROFILES:
        prof = cfg.with_changes(aero=replace(cfg.aero, fin_profile=profile))
        for burning in (True, False):
            parts = drag_parts(prof, geo, motor, re, re * geo.fin_mean_chord / geo.length, mach, burning)
            parts["seed compressibility"] = aero.beta(mach)
            for name, expr in parts.items():
                f = ca.Function("f", [mach, re], [expr, ca.jacobian(expr, mach)]).map(len(machs))
                for r in (3e7, 1e7):
                    val, der = (np.array(v).ravel() for v in f(machs[None, :], r))
                    assert np.all(np.isfinite(val)) and np.all(np.isfinite(der)), (name, profile, r)
                    assert np.abs(np.diff(val)).max() < 0.01 * np.abs(val).max() + 1e-4, (name, profile, r)
