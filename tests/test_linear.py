"""Linearised pitch and roll: the linear models against the nonlinear 6-DoF, against the
seed's closed form, and the aileron roll controller in the nonlinear loop."""
from __future__ import annotations

import dataclasses
import json
import math
from pathlib import Path

import numpy as np
import pytest

from apogee_ctl.cli import main
from apogee_ctl.model.config import load_rocket
from apogee_ctl.model.dynamics import FlightModel
from apogee_ctl.errors import ModelError
from apogee_ctl.control.linear import (OperatingPoint, closed_form_pitch, fit_pitch_mode, kick_response, linearise,
    stability_along, stability_at)
from apogee_ctl.control.roll_control import design_roll_controller, margins_along
from apogee_ctl.model.simulate import simulate

MODELS = Path(__file__).resolve().parents[1] / "models"
#: early-coast instants of the RORO1 flight: speed falls by < 10 % per pitch period there
KICK_INSTANTS_S = (5.0, 8.0, 11.0)


@pytest.fixture(scope="module")
def rocket():
    model = FlightModel.from_config(load_rocket(MODELS / "roro1.toml"))
    return model, simulate(model)


@pytest.fixture(scope="module")
def rocket_ail():
    model = FlightModel.from_config(load_rocket(MODELS / "roro1_ailerons.toml"))
    res = simulate(model)
    return model, res, design_roll_controller(model, res)


def coast_instants(res, n=8):
    """Burnout to 3 s before apogee: the small-angle regime (alpha < 2 deg). In the last 3 s the
    nominal angle of attack grows to 8 deg and the small-angle closed form departs (measured:
    wn 17 % above the linear model 0.5 s before apogee)."""
    return np.linspace(res.model.motor.burn_time_s + 0.1, res.t_apogee_s - 3.0, n)


# ------------------------------------------------------------------------------ singular points
def test_pad_and_rail_give_clear_errors(rocket):
    """Reference: on the pad the airspeed is zero (aerodynamics singular); on the rail the rail
    lock holds the rotation. Both must be a one-line ModelError naming the cause."""
    model, res = rocket
    pad = OperatingPoint(0.0, model.x0(), np.zeros(2), model.p_default)
    with pytest.raises(ModelError, match="airspeed .* singular"):
        linearise(model, pad)
    with pytest.raises(ModelError, match="rail"):
        linearise(model, OperatingPoint.from_flight(res, 0.5 * res.t_rail_exit_s))
    assert main(["stability", str(MODELS / "roro1.toml"), "--at", "0"]) == 2


# ------------------------------------------------------------------------------ structure
def test_reduced_model_has_no_spurious_pole(rocket):
    """Reference: axial symmetry. The 9-state model (3-parameter attitude error, no quaternion
    norm direction) holds the pitch pair twice (pitch and yaw planes, to 1 %), the roll pole
    equals the roll model's L_p, and no pole has a positive real part above the slow
    gravity-turn modes (|Re| < 0.2 1/s). The gust column equals the alpha column (exact)."""
    model, res = rocket
    lin = linearise(model, OperatingPoint.from_flight(res, 8.0))
    poles = np.linalg.eigvals(lin.full.A)
    pitch = np.linalg.eigvals(lin.pitch.A)
    pc = pitch[np.imag(pitch) > 0][0]
    near = np.abs(poles - pc) / abs(pc) < 0.01
    assert near.sum() == 2
    assert np.min(np.abs(poles - lin.roll.A[1, 1])) < 1e-9 * abs(lin.roll.A[1, 1]) + 1e-12
    assert np.all(np.real(poles) < 0.2)
    # a gust angle moves the air only: the aerodynamics see alpha + gust, so B = A[:, alpha]
    np.testing.assert_allclose(lin.pitch.B[:, 0], lin.pitch.A[:, 0], rtol=1e-9)
    assert list(lin.pitch.state_labels) == ["alpha", "q"] and list(lin.pitch.input_labels) == ["gust_angle"]
    assert list(lin.roll.state_labels) == ["phi", "p"] and list(lin.roll.input_labels) == ["aileron", "fin_cant"]


def test_plunge_term_is_the_normal_force(rocket):
    """Reference: seed eq. 4 (normal force q A C_Na alpha) on the mass: the linear model's
    alpha -> alpha_dot entry equals -q A_ref C_Na / (m V) to 5 % (this is the term Mandell's
    closed-form damping ratio leaves out). At 5-18 s, where the nominal alpha < 0.2 deg (later
    the angle of attack grows and the slope is no longer the small-angle one)."""
    model, res = rocket
    for t in (5.0, 10.0, 15.0, 18.0):
        op = OperatingPoint.from_flight(res, t)
        lin = linearise(model, op)
        y = dict(zip(model.output_names, np.array(model.y(op.t_s, op.x, op.u, op.p)).ravel()))
        cna = float(model.stability(op.t_s, 1e-4, y["mach"], op.p)[2])
        expect = -y["dynamic_pressure"] * model.geo.aref * cna / (y["mass"] * y["speed"])
        assert lin.pitch.A[0, 0] == pytest.approx(expect, rel=0.05)


# ------------------------------------------------------------------------------ nonlinear kick
@pytest.mark.parametrize("t_kick", KICK_INSTANTS_S)
def test_kick_decays_as_the_linear_model_predicts(rocket, t_kick):
    """Reference: the nonlinear 6-DoF (same RK4 as the simulator) flown on from the flight's
    state with q + 0.02 rad/s, minus the unkicked run, over two periods of the pitch mode. A
    damped sinusoid fitted (least squares) to the angle of attack and to the pitch rate (mean of
    the two decay rates, which cancels the slow change of dynamic pressure, see
    :func:`fit_pitch_mode`) gives wn and zeta within 10 % of the linear model at the window's
    middle. The window is in the early coast, where speed changes by < 10 % per period."""
    model, res = rocket
    wn0, z0 = linearise(model, OperatingPoint.from_flight(res, t_kick)).pitch_mode()
    dur = 2 * 2 * math.pi / wn0
    t, da, dq = kick_response(model, res, t_kick, 0.02, dur)
    wn_fit, z_fit = fit_pitch_mode(t, da, dq, wn0, z0)
    wn_lin, z_lin = linearise(model, OperatingPoint.from_flight(res, t_kick + dur / 2)).pitch_mode()
    print(f"t={t_kick}: fit wn={wn_fit:.3f} zeta={z_fit:.4f}; linear wn={wn_lin:.3f} zeta={z_lin:.4f}")
    assert wn_fit == pytest.approx(wn_lin, rel=0.10)
    assert z_fit == pytest.approx(z_lin, rel=0.10)


# ------------------------------------------------------------------------------ closed form
def test_closed_form_against_linear_and_mandell_range(rocket):
    """Reference: the seed's closed form (eqs. 20-21 about x_cm, C1 = q A C_Na (x_cp - x_cm),
    Mandell's wn = sqrt(C1/Iyy), zeta = C2 / (2 sqrt(C1 Iyy))) along the coast:
    wn within 10 % of the linear model; zeta within 10 % of the linear model's damping-moment
    part -A_qq/(2 wn) (Mandell's assumption); the whole linear zeta within 10 % of the closed form
    with the short-period plunge term q A C_Na/(m V) added (Mandell's form is ~30 % lower: it
    leaves that term out); the linear zeta and the closed form both in Mandell's 0.05-0.3."""
    model, res = rocket
    for sp in stability_along(model, res, coast_instants(res)):
        assert sp.wn_closed_form_rad_s == pytest.approx(sp.wn_rad_s, rel=0.10)
        assert sp.zeta_closed_form == pytest.approx(sp.zeta_rotational, rel=0.10)
        # the whole linear damping ratio against the closed form with the plunge term
        assert sp.zeta_closed_form_plunge == pytest.approx(sp.zeta, rel=0.10)
        assert 0.05 <= sp.zeta <= 0.3 and 0.05 <= sp.zeta_closed_form <= 0.3
        assert sp.zeta > sp.zeta_closed_form   # the plunge term only adds damping


@pytest.mark.slow   # (a second rocket to compile; the closed form and Mandell's range below check the same terms)
def test_larger_fins_raise_corrective_moment_and_lower_damping(rocket):
    """Reference: seed Figure 45 (fins enlarged after the first flight: corrective moment about
    doubled, damping ratio lower). Fin span +50 mm on RORO1, each rocket on its own flight, at
    coast instants: C1 at least 1.5x, and both the linear and the closed-form zeta lower."""
    model, res = rocket
    cfg = model.cfg
    big = FlightModel.from_config(cfg.with_changes(fins=dataclasses.replace(cfg.fins, span_m=cfg.fins.span_m + 0.05)))
    rb = simulate(big)
    for t in (5.0, 10.0, 15.0):
        a = stability_at(model, OperatingPoint.from_flight(res, t))
        b = stability_at(big, OperatingPoint.from_flight(rb, t))
        print(f"t={t}: C1 {a.c1_Nm_per_rad:.0f} -> {b.c1_Nm_per_rad:.0f} N m/rad, zeta {a.zeta:.4f} -> {b.zeta:.4f}, "
              f"closed form {a.zeta_closed_form:.4f} -> {b.zeta_closed_form:.4f}")
        assert b.c1_Nm_per_rad > 1.5 * a.c1_Nm_per_rad and b.wn_rad_s > a.wn_rad_s
        assert b.zeta < a.zeta and b.zeta_closed_form < a.zeta_closed_form


def test_closed_form_at_given_conditions(rocket):
    """Reference: from_conditions builds straight flight at a speed and altitude; the closed form
    and the linear wn agree there too (10 %), and C1 scales with V^2 at fixed altitude (2 %)."""
    model, _ = rocket
    c = [closed_form_pitch(model, OperatingPoint.from_conditions(model, v, 1500.0, 10.0)) for v in (100.0, 200.0)]
    assert c[1].c1_Nm_per_rad / c[0].c1_Nm_per_rad == pytest.approx(4.0, rel=0.02 * 4)
    lin = linearise(model, OperatingPoint.from_conditions(model, 150.0, 1500.0, 10.0))
    cf = closed_form_pitch(model, lin.op)
    assert cf.wn_rad_s == pytest.approx(lin.pitch_mode()[0], rel=0.10)


# ------------------------------------------------------------------------------ roll control
def test_roll_margins_at_every_schedule_point(rocket_ail):
    """Reference: python-control stability_margins of PI x plant x Pade(10 ms delay). Nominal
    effectiveness: GM >= 6 dB and PM >= 45 deg at every schedule point; the effectiveness x3 and
    /3: closed loop stable at every point."""
    model, res, ctrl = rocket_ail
    for m in margins_along(ctrl, res):
        assert m.gain_margin_db >= 6.0 and m.phase_margin_deg >= 45.0 and m.stable
    for scale in (3.0, 1 / 3):
        assert all(m.stable and m.gain_margin_db > 0 for m in margins_along(ctrl, res, effectiveness_scale=scale))


@pytest.mark.parametrize("eff", [1.0, 3.0, 1 / 3])
def test_roll_controller_in_the_nonlinear_flight(rocket_ail, eff):
    """Reference: the nonlinear 6-DoF with fin cant +0.5 deg and the aileron PI at 100 Hz
    (simulate(aileron=...)). Without control the roll rate exceeds 100 deg/s; with it
    |p| < 5 deg/s from 1 s after rail exit to apogee (boost and coast) at the design
    effectiveness; with the effectiveness off by x3 or /3 the loop stays stable (|p| < 5 deg/s
    through the coast, aileron inside its limit)."""
    model, res, ctrl = rocket_ail
    p = model.params(fin_cant=math.radians(0.5), aileron_eff_scale=eff)
    r = simulate(model, p=p, aileron=ctrl.controller())
    rate = np.degrees(np.abs(r.series("p")))
    after = r.t >= r.t_rail_exit_s + 1.0
    coast = r.t >= model.motor.burn_time_s
    print(f"eff x{eff:.3g}: max |p| after 1 s {rate[after].max():.2f} deg/s, coast {rate[coast].max():.2f} deg/s, "
          f"max aileron {math.degrees(np.abs(r.u[:, 1]).max()):.2f} deg")
    if eff == 1.0:
        assert rate[after].max() < 5.0
        assert np.degrees(np.abs(simulate(model, p=p).series("p"))).max() > 100.0
    assert rate[coast].max() < 5.0
    assert np.abs(r.u[:, 1]).max() < model.aileron_max


def test_roll_design_needs_ailerons(rocket):
    """Reference: RORO1 has no [ailerons]: the design is refused with a ModelError."""
    model, res = rocket
    with pytest.raises(ModelError, match="ailerons"):
        design_roll_controller(model, res)


# ------------------------------------------------------------------------------ CLI
@pytest.mark.slow
def test_cli_stability_json(tmp_path):
    """Reference: the documented JSON fields, per instant; margins null without ailerons."""
    out = tmp_path / "s.json"
    assert main(["stability", str(MODELS / "roro1_ailerons.toml"), "--at", "5", "12", "--json", str(out),
                 "--plot", str(tmp_path)]) == 0
    rec = json.loads(out.read_text())["instants"]
    keys = {"t_s", "static_margin_cal", "static_margin_cal_no_body_lift", "wn_rad_s", "zeta", "zeta_closed_form",
            "gain_margin_db", "phase_margin_deg"}
    assert len(rec) == 2 and keys <= set(rec[0])
    assert rec[0]["gain_margin_db"] >= 6 and rec[0]["phase_margin_deg"] >= 45
    assert (tmp_path / "bode_roll_aileron.png").is_file() and (tmp_path / "stability.png").is_file()
    out2 = tmp_path / "r.json"
    assert main(["stability", str(MODELS / "roro1.toml"), "--at", "8", "--json", str(out2)]) == 0
    assert json.loads(out2.read_text())["instants"][0]["gain_margin_db"] is None
