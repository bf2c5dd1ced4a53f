"""Design for reachability: what each flight needs of the design, and the smallest change.

References:
- the seed's plate law (eq. 45): a plate's drag and lift are its area times a coefficient whose
  boundary-layer term depends on the plate's height only, so a plate ``k`` times wider is exactly
  ``brake_cd0_scale`` times ``k``: the search's brake scale is checked against a rocket file whose
  plates are ``k`` times wider, flown as a new rocket (tolerance 1 mm);
- closed form of the search on a known needs table: when flight ``i`` needs brake scale
  ``k_i = 1 + i/100`` (100 flights), the smallest scale that makes 99 % reachable is ``k_98 = 1.98``
  (found on the search's grid, whose steps are 1.75 %);
- the ballast proxy (the airframe's mass scaled) against a written rocket file with the ballast as a
  point mass at the centre of mass (inertia unchanged): the apogee within 0.5 m;
- each root: flown again at the found brake scale / ballast, the full-brake / unbraked apogee is at
  the target's margin within the search's tolerance (1 m, plus the scale's step).
"""
from __future__ import annotations

import math
from dataclasses import replace

import numpy as np
import pytest
from conftest import MODELS

from apogee_ctl import load_rocket
from apogee_ctl.cli import main
from apogee_ctl.design.envelope import FlightNeeds, Margins, design_params, flight_envelope, flight_needs
from apogee_ctl.design.search import DesignOptions, _best, search, share_of, write_rocket
from apogee_ctl.flight.study import dispersed_samples
from apogee_ctl.model.dynamics import FlightModel
from apogee_ctl.model.signals import PARAMS

TARGET = 3048.0
_NAMES = [s.name for s in PARAMS]


@pytest.fixture(scope="module")
def ab():
    return FlightModel.from_config(load_rocket(MODELS / "roro1_airbrakes.toml"))


@pytest.fixture(scope="module")
def draws(ab):
    P = dispersed_samples(ab, 3, 5, "realistic")
    P[:, _NAMES.index("turbulence")] = 0.0
    return P


def test_brake_scale_is_a_wider_plate(ab, draws):
    k = 1.3
    wide = FlightModel.from_config(ab.cfg.with_changes(air_brakes=replace(ab.cfg.air_brakes, width_m=ab.cfg.air_brakes.width_m * k)))
    for p in draws[:2]:
        a = flight_envelope(ab, p, 0.0, k)
        b = flight_envelope(wide, p, 0.0, 1.0)
        assert abs(a.full_brakes_m - b.full_brakes_m) < 1e-3 and abs(a.unbraked_m - b.unbraked_m) < 1e-3


def test_ballast_parameters_against_a_written_rocket(ab, draws, tmp_path):
    """The model's ballast point mass against the rocket file written with it merged into [mass]
    (parallel axes): the same flight to 1 mm, and nose ballast moves the centre of mass forward."""
    from apogee_ctl.design.envelope import ballast_position_m
    from apogee_ctl.design.search import Change
    ballast, at = 1.5, ballast_position_m(ab)
    c = Change("M2100G", str(ab.cfg.motor_path()), ballast, at, 1.0, ab.cfg.air_brakes.width_m, ab.cfg.air_brakes.height_m,
               *([math.nan] * 11))
    written = write_rocket(ab.cfg, c, tmp_path / "ballast.toml", "1.5 kg of nose ballast")
    assert abs(written.mass.mass_kg - (ab.cfg.mass.mass_kg + ballast)) < 1e-9
    assert written.mass.cm_m < ab.cfg.mass.cm_m - 0.05                    # forward: more static margin
    heavy = FlightModel.from_config(written)
    p = draws[0]
    param = flight_envelope(ab, p, ballast, 1.0)
    exact = flight_envelope(heavy, p, 0.0, 1.0)
    assert abs(param.unbraked_m - exact.unbraked_m) < 1e-3 and abs(param.full_brakes_m - exact.full_brakes_m) < 1e-3
    assert exact.unbraked_m < flight_envelope(ab, p).unbraked_m - 50      # 1.5 kg costs the apogee


def test_each_flight_root_lands_on_its_margin(ab, draws):
    m = Margins(10.0, 10.0)
    p = draws[1]
    need = flight_needs(ab, p, TARGET, m, ballasts_kg=(0.0,))
    assert need.error == "" and np.isfinite(need.brake_scale[0]) and np.isfinite(need.ballast_max_kg)
    at_k = flight_envelope(ab, p, 0.0, need.brake_scale[0])
    assert abs(at_k.full_brakes_m - (TARGET - m.bottom_m)) < 3.0
    at_b = flight_envelope(ab, p, need.ballast_max_kg, 1.0)
    assert abs(at_b.unbraked_m - (TARGET + m.top_m)) < 1.5
    # the proxy of both is what design_params says
    q = design_params(ab, p, 2.0, 1.5)
    assert q[_NAMES.index("brake_cd0_scale")] == pytest.approx(p[_NAMES.index("brake_cd0_scale")] * 1.5)


def test_search_reads_the_smallest_scale_off_a_known_table():
    needs = [FlightNeeds(3300.0, 3000.0, math.inf, (1.0 + i / 100,), (0.0,), 3e4, 0.003) for i in range(100)]
    assert share_of(needs, 0.0, 1.98)[0] == pytest.approx(0.99)
    assert share_of(needs, 0.0, 1.97)[0] == pytest.approx(0.98)
    b, k, _, s = _best(needs, DesignOptions(reachable=0.99, vary=("plate_width",)), 0.0, 0.0)
    assert b == 0.0 and 1.98 <= k <= 1.98 * 1.0176 and s >= 0.99


@pytest.mark.slow   # (the report's design section below finds the same plates on 30 flights)
def test_small_plates_get_a_recommendation_that_holds(tmp_path):
    """A rocket whose plates are 40 % as wide: the search finds the wider plates, and its verified
    share (every flight flown again with them) reaches the request."""
    cfg = load_rocket(MODELS / "roro1_airbrakes.toml")
    small = cfg.with_changes(air_brakes=replace(cfg.air_brakes, width_m=0.4 * cfg.air_brakes.width_m))
    res = search(small, DesignOptions(runs=40, reachable=0.9, preset="nominal", vary=("plate_width",)), workers=1)
    assert res.now.share < 0.9 and res.now.brakes_too_weak > 0.1
    r = res.recommended
    assert r is not None and r.share >= 0.9 and r.plate_width_m > small.air_brakes.width_m * 1.3
    assert "wide" in res.sentence() and "verified" in res.sentence()


@pytest.mark.slow
def test_cli_design_writes_json_and_a_rocket_that_flies(tmp_path, capsys):
    out = tmp_path / "d.json"
    rocket = tmp_path / "rec.toml"
    cfg = load_rocket(MODELS / "roro1_airbrakes.toml")
    small = tmp_path / "small.toml"
    text = (MODELS / "roro1_airbrakes.toml").read_text().replace("width_m = 0.11", "width_m = 0.05")
    small.write_text(text.replace('file = "motors/', f'file = "{MODELS}/motors/'))
    assert cfg.air_brakes.width_m == 0.11
    rc = main(["design", str(small), "--runs", "24", "--reachable", "0.9", "--preset", "nominal", "--vary", "plate_width",
               "--workers", "1", "--json", str(out), "--write-model", str(rocket)])
    text_out = capsys.readouterr().out
    assert rc == 0 and "recommended" in text_out
    import json
    d = json.loads(out.read_text())
    assert d["recommended"]["share"] >= 0.9 and d["now"]["share"] < 0.9
    back = load_rocket(rocket)
    assert back.air_brakes.width_m == pytest.approx(d["recommended"]["plate_width_m"])
    assert main(["simulate", str(rocket)]) == 0


def test_cli_design_bad_options_exit_2(capsys):
    assert main(["design", str(MODELS / "roro1_airbrakes.toml"), "--vary", "fins"]) == 2
    assert "--vary" in capsys.readouterr().err
    assert main(["design", str(MODELS / "roro1.toml"), "--runs", "20"]) == 2
    assert "air_brakes" in capsys.readouterr().err


def test_report_design_section_recommends_or_says_why():
    """The readiness report's design section: on the shipped rocket (30 of its dispersed flights:
    short of 99 % as designed) it says by how much, what limits it and the change (verified to reach
    99 % on those flights, or "none" with the reason); on a rocket whose plates are too small it
    recommends the wider plates that reach the share, in plain words, and its rule fires."""
    from apogee_ctl.report.design import design_section
    from apogee_ctl.report.rules import RULES, evaluate
    cfg = load_rocket(MODELS / "roro1_airbrakes.toml")
    sec, F = design_section(cfg, TARGET, 0, "realistic", workers=1, runs=30, requested=0.99)
    assert sec.available and F["design_share_pct"] < 99.0
    assert (F["design_recommendation"] == "none of the motor, fins, plates and ballast"
            or F["design_recommended_share_pct"] >= 99.0), F
    assert "short with the brakes shut" in F["design_answer"] and "above it with full brakes" in F["design_answer"]
    small = cfg.with_changes(air_brakes=replace(cfg.air_brakes, width_m=0.4 * cfg.air_brakes.width_m))
    sec, F = design_section(small, TARGET, 0, "nominal", workers=1, runs=30, requested=0.9)
    assert sec.available and F["design_share_pct"] < 90.0
    assert F["design_recommendation"].startswith("plates") and "wide" in F["design_recommendation"]
    assert F["design_recommended_share_pct"] >= 90.0
    F.update({k: 2.0 for k in ("static_margin_pad_cal", "static_margin_burnout_cal", "static_margin_min_cal",
                               "static_margin_no_body_lift_min_cal", "static_margin_pad_no_body_lift_cal")})
    warnings, _, _ = evaluate(F, [sec], rules=[r for r in RULES if r.when == "design"])
    assert any(w.code == "design_short" and "{design_advice}" in w.text for w in warnings)
    assert F["design_advice"].startswith("Recommended: plates")


@pytest.mark.slow
def test_study_without_the_no_brakes_baseline_keeps_the_truths_band():
    """Reference: each task's own unbraked flight on the truth. A closed-loop study under a preset
    with gusts whose controllers leave out ``no_brakes`` takes the band's upper edge from the tasks
    (it flew the gust-free model before and failed: "this flight model has no gust field")."""
    from apogee_ctl.flight.presets import load_preset
    from apogee_ctl.flight.study import StudyOptions, run_study
    cfg = load_rocket(MODELS / "roro1_airbrakes.toml")
    opts = StudyOptions(preset=load_preset("realistic"), controllers=("timer",))
    one = run_study(cfg, 2, 0, opts, workers=1)
    both = run_study(cfg, 2, 0, replace(opts, controllers=("timer", "no_brakes")), workers=1)
    assert np.all(np.isfinite(one.unbraked_m)) and np.allclose(one.unbraked_m, both.unbraked_m, atol=1e-6)


def test_motor_swap_and_plate_height_use_the_models_own_parts():
    """References: the motors' files (lift-off mass = the file's minus the old motor's total mass
    plus the new one's, to 1e-9 kg, the casing the [mass] table included swapped for the new one),
    and the plate law of the model (eq. 45 through aero.brake_plate_cd): a plate made taller for
    1.5 times the drag area has 1.5 times the file's height x coefficient, to 1e-9."""
    import math as m

    from apogee_ctl.design.search import _plates, with_motor
    from apogee_ctl.model import aero
    from apogee_ctl.model.dynamics import build_motor, mass_properties
    cfg = load_rocket(MODELS / "roro1_airbrakes.toml")
    old = build_motor(cfg)
    new_cfg = with_motor(cfg, MODELS / "motors" / "AeroTech_M2400T.eng")
    new = build_motor(new_cfg)
    lift_old = float(mass_properties(cfg, old, 0.0).mass)
    lift_new = float(mass_properties(new_cfg, new, 0.0).mass)
    assert abs(lift_new - (lift_old - old.eng.total_mass_kg + new.eng.total_mass_kg)) < 1e-9
    assert new.eng.name.startswith("M2400")
    delta = 0.004
    w, h = _plates(cfg, 1.5, ("plate_height",), delta)
    ab = cfg.air_brakes

    def area(x):
        return x * float(aero.brake_plate_cd(1.0, 0.5 * m.pi, delta, x))
    # the boundary layer takes a fixed strip off each plate: the added height is all in the flow
    assert w == ab.width_m and abs(area(h) - 1.5 * area(ab.height_m)) < 1e-9 and h < 1.5 * ab.height_m


# ------------------------------------------------------------------------------ failures and the joint search
@pytest.fixture(scope="module")
def realistic_500(ab):
    """The closed-loop study's 500 draws of seed 0 under the realistic preset (without gusts)."""
    P = dispersed_samples(ab, 500, 0, "realistic")
    P[:, _NAMES.index("turbulence")] = 0.0
    return P


def test_a_diverged_flight_is_a_failure_not_an_apogee(ab, realistic_500):
    """Reference: physical bounds (no rocket flies at 5 km/s or turns at 1000 rad/s). Draw 119 of
    the realistic preset (seed 0) came back with an apogee of 606 m and a dynamic pressure of
    9e16 Pa (4e8 m/s); it is now a SolverError that names the tumble (angle of attack far beyond
    the model's 10 deg), and a tenth of the step fails the same way (not the integrator)."""
    from apogee_ctl.errors import SolverError
    from apogee_ctl.model.simulate import simulate
    with pytest.raises(SolverError, match="diverged numerically.*tumbles"):
        simulate(ab, p=realistic_500[119])
    assert simulate(ab, p=realistic_500[0]).apogee_agl_m > 3000.0


def test_failed_draws_are_tumbles_of_a_marginal_airframe(ab, realistic_500):
    """References: the model's own static margin (centre of pressure from Barrowman with body lift,
    centre of mass from the mass table) and the aerodynamic model's range (10 deg). The draws that
    fail on the shipped rocket leave the rail with less than 0.35 cal of margin (1.5 nominal: their
    centre of pressure 10-15 % forward) and tumble at the simulator's step and at a tenth of it; a
    draw that flies is "ok"."""
    from apogee_ctl.design.envelope import failure_cause
    for i in (87, 329, 463):           # in 7 m/s, 5 m/s of wind; 463 tumbles once the plates take fin force
        c = failure_cause(ab, realistic_500[i])
        assert c.cause == "tumble" and c.static_margin_cal < 0.35 and 25.0 < c.v_rail_mps < 40.0, (i, c)
    assert failure_cause(ab, realistic_500[0]).cause == "ok"


def _tables(n_ok=98, needs=(0.5, 1.0)):
    """A needs table whose answer is known in closed form: ``n_ok`` flights clear the target by
    100 + i m with brakes that drop them 400 m, and failed flights that need ``needs`` cal more
    static margin; the nominal airframe gains 1 cal and loses 50 m per kg of ballast."""
    from apogee_ctl.design.joint import _MotorTables, _Nominal
    n = n_ok + len(needs)
    U = np.r_[TARGET + 10.0 + 100.0 + np.arange(n_ok), np.full(len(needs), TARGET + 300.0)]
    D = np.full(n, 400.0)
    failed = np.r_[np.zeros(n_ok, bool), np.ones(len(needs), bool)]
    need = np.r_[np.full(n_ok, -np.inf), needs]
    sb = np.r_[np.full(n_ok, np.nan), np.asarray(needs)]
    nom = _Nominal(0.15, np.array([0.0, 2.0]), np.array([3400.0, 3300.0]), np.array([1.0, 2.8]), np.array([400.0, 700.0]),
                   np.array([400.0, 400.0]), np.array([1.5, 3.5]), 0.0, 0.5)
    cfg = load_rocket(MODELS / "roro1_airbrakes.toml")
    return _MotorTables(cfg, "M2100G", str(cfg.motor_path()), np.zeros((n, 1)), U, D, failed, need, sb, {0.15: nom}, nom,
                        True, 0.003, 3e4, ())


def test_joint_prediction_on_a_known_table():
    """Closed form: 98 flights reachable, two that fail unless given 0.5 and 1.0 cal more margin
    (1 cal per kg of forward ballast): 98 % as designed, 99 % from 0.5 kg (the first kept flying;
    its envelope where it flew, moved by the nominal's 50 m/kg), 100 % from 1.0 kg; 0.45 kg is not
    enough. The cheapest candidate the grid (0.1 kg steps) finds for 99 % is 0.5 kg, plates as they are."""
    from apogee_ctl.design.joint import _candidates, predict
    t = _tables()
    opts = DesignOptions(reachable=0.99, vary=("ballast", "plate_width"))
    at = 0.15
    assert predict(t, 0.15, 0.0, at, 1.0, opts) == pytest.approx((0.98, 0.0, 0.0, 0.02))
    assert predict(t, 0.15, 0.45, at, 1.0, opts)[0] == pytest.approx(0.98)
    assert predict(t, 0.15, 0.5, at, 1.0, opts) == pytest.approx((0.99, 0.0, 0.0, 0.01))
    assert predict(t, 0.15, 1.0, at, 1.0, opts)[0] == pytest.approx(1.0)
    best = _candidates(t, opts, at)[0]
    assert best.design.ballast_kg == pytest.approx(0.5) and best.design.brake_scale <= 1.0 and best.share >= 0.99


def test_joint_prediction_weak_brakes_need_the_plate_scale():
    """Closed form: 100 flights clearing target + 10 m by 100 + i m, brakes that drop each 400 m
    (as the nominal's): all reachable. On an airframe whose nominal is 400 m higher, flight i needs
    a drop of 520 + i m to get 10 m below the target; the nominal's drop is 400 m at plate scale 1
    (all flights above with full brakes) and 700 m at 2.8, so at 2.8 exactly the flights with
    520 + i <= 700 are reachable."""
    from apogee_ctl.design.joint import _Nominal, predict
    t = _tables(n_ok=100, needs=())
    opts = DesignOptions(reachable=0.99, vary=("plate_width",))
    assert predict(t, 0.15, 0.0, 0.15, 1.0, opts)[0] == pytest.approx(1.0)
    t.nominal[0.15] = _Nominal(0.15, np.array([0.0, 2.0]), np.array([3800.0, 3700.0]), np.array([1.0, 2.8]),
                               np.array([400.0, 700.0]), np.array([400.0, 400.0]), np.array([1.5, 3.5]), 0.0, 0.5)
    drops = 520.0 + np.arange(100)
    assert predict(t, 0.15, 0.0, 0.15, 2.8, opts)[0] == pytest.approx(float(np.mean(drops <= 700.0)))
    assert predict(t, 0.15, 0.0, 0.15, 1.0, opts)[2] == pytest.approx(1.0)


def test_joint_design_written_with_its_fins_plates_and_ballast(tmp_path):
    """References: the motor file's masses and closed-form masses: a design on the M1845 with fins
    15 % longer in span, plates 2.5 times the drag area and 0.3 kg of forward ballast is written
    with the fins' span, the plates wider up to 80 % of the circumference then taller, and a lift-off
    mass that is the file's, minus the M2100G's loaded mass, plus the M1845's, plus fins
    (3 x area change x 6 mm x 1850 kg/m^3), plates (3 x area change x 8.1 kg/m^2) and ballast, to 1e-9 kg;
    the fins' larger span moves the model's centre of pressure aft (more static margin)."""
    from apogee_ctl.design.joint import Design, design_change
    from apogee_ctl.design.search import write_rocket
    from apogee_ctl.model.dynamics import build_motor, mass_properties
    cfg = load_rocket(MODELS / "roro1_airbrakes.toml")
    d = Design("M1845", str(MODELS / "motors" / "AeroTech_M1845NT.eng"), 1.15 * cfg.fins.span_m, 0.3, 0.1525, 2.5)
    opts = DesignOptions()
    c = design_change(cfg, d, opts, 0.004)
    back = write_rocket(cfg, c, tmp_path / "joint.toml", "joint design")
    ab, nb, f = cfg.air_brakes, back.air_brakes, cfg.fins
    assert back.fins.span_m == pytest.approx(1.15 * f.span_m, abs=1e-12)
    assert nb.width_m == pytest.approx(0.8 * math.pi * cfg.body.diameter_m / 3) and nb.height_m > ab.height_m
    fins_kg = 3 * 0.5 * (f.root_chord_m + f.tip_chord_m) * 0.15 * f.span_m * f.thickness_m * 1850.0
    plates_kg = 8.1 * 3 * (nb.width_m * nb.height_m - ab.width_m * ab.height_m)
    old, new = build_motor(cfg), build_motor(back)
    lift = lambda c_, m_: float(mass_properties(c_, m_, 0.0).mass)   # noqa: E731
    expect = lift(cfg, old) - old.eng.total_mass_kg + new.eng.total_mass_kg + fins_kg + plates_kg + 0.3
    assert abs(lift(back, new) - expect) < 1e-9
    from apogee_ctl.design.search import with_fins
    m0, m1 = FlightModel.from_config(cfg), FlightModel.from_config(with_fins(cfg, 1.15 * f.span_m))
    sm = [float(m.stability(0.5, 1e-4, 0.1, m.p_default)[0]) for m in (m0, m1)]
    assert sm[1] > sm[0] + 0.4


@pytest.mark.slow
def test_joint_search_recommends_a_verified_design_for_small_plates():
    """The joint search end to end on a rocket whose plates are 40 % as wide (20 flights, nominal
    preset): plates alone are what it lacks, so the recommendation keeps the motor, has larger
    plates, and its share, every flight flown again on the written rocket (fins, plates and their
    masses merged), reaches the request; the motor table holds the file's motor, verified."""
    from apogee_ctl.design.joint import joint_search
    cfg = load_rocket(MODELS / "roro1_airbrakes.toml")
    small = cfg.with_changes(air_brakes=replace(cfg.air_brakes, width_m=0.4 * cfg.air_brakes.width_m))
    res = joint_search(small, DesignOptions(runs=20, reachable=0.9, preset="nominal",
                                            vary=("fin_span", "ballast", "plate_width")), workers=1)
    assert res.now.share < 0.9 and res.now.brakes_too_weak > 0.1
    r = res.recommended
    assert r is not None and r.verified and r.share >= 0.9 and r.motor == res.now.motor
    assert r.plate_width_m * r.plate_height_m > 1.3 * small.air_brakes.width_m * small.air_brakes.height_m
    assert "verified" in res.sentence() and res.motors[0].verified


# ------------------------------------------------------------------------------ the search's fast paths
def test_opening_outputs_from_two_samples_equal_the_whole_series(ab, draws):
    """Reference: ``np.interp`` over the whole output series of the flight (the model's outputs at
    every sample). The dynamic pressure and Reynolds number at the brakes' opening, computed from
    the outputs of the two samples around it only, are the same numbers (tolerance: exact)."""
    from apogee_ctl.design.envelope import _outputs_at, _unbraked
    from apogee_ctl.flight.baselines import deployment_time
    for p in draws[:2]:
        r = _unbraked(ab, p, 0.0, None)
        t0 = deployment_time(ab, r)
        for t in (t0, 0.5 * (r.t[40] + r.t[41])):          # on a sample and between two
            want = tuple(float(np.interp(t, r.t, r.series(n))) for n in ("dynamic_pressure", "reynolds"))
            assert _outputs_at(ab, r, t, ("dynamic_pressure", "reynolds")) == want


def test_uncompiled_envelope_equals_the_compiled_one(ab, draws):
    """Reference: the compiled steps (the C compiler's code of the same CasADi expressions). A new
    airframe's envelopes are flown on CasADi's virtual machine: the same apogees within 1e-6 m and
    the same opening's dynamic pressure within 1e-6 Pa."""
    for p in draws[:1]:
        c = flight_envelope(ab, p, 0.3, 1.4, compile=True)
        v = flight_envelope(ab, p, 0.3, 1.4, compile=False)
        assert not c.error and not v.error
        assert abs(c.unbraked_m - v.unbraked_m) < 1e-6 and abs(c.full_brakes_m - v.full_brakes_m) < 1e-6
        assert abs(c.q_open_pa - v.q_open_pa) < 1e-6


def test_nominal_tables_fly_the_envelopes_grid(ab):
    """Reference: the envelope of the nominal draw (:func:`flight_envelope`, the steps every
    dispersed flight of the search flies). The joint search's nominal table of the same airframe
    gives the same unbraked apogee and full-brake drop (tolerance: exact): the shifts it applies to
    the dispersed envelopes are measured on their own grid."""
    from apogee_ctl.design.joint import _nominal, forward_ballast_m
    cfg = ab.cfg
    at = forward_ballast_m(cfg)
    nom = _nominal(cfg, (0.0,), at, (1.0,), DesignOptions(), cfg)
    env = flight_envelope(ab, ab.p_default, 0.0, 1.0, ballast_at_m=at, compile=False)
    assert nom.unbraked[0] == env.unbraked_m and nom.drop_b[0] == env.unbraked_m - env.full_brakes_m


def test_share_read_at_once_equals_each_flights_reading():
    """Reference: the share's definition read flight by flight (a flight is short above its largest
    ballast, too weak below its smallest brake scale, linear in the ballast between the table's two
    ballasts, the other scale when one is out of reach). The table read for all brake scales at
    once gives the same shares (tolerance: exact), and the cheapest design on the grid is the one a
    scan of the grid finds."""
    rng = np.random.default_rng(3)
    needs = []
    for i in range(300):
        ks = tuple(float(v) if v < 2.4 else math.inf for v in rng.uniform(0.4, 2.6, 2))
        needs.append(FlightNeeds(3300.0, 2900.0, float(rng.uniform(-0.5, 2.0)), ks, (0.0, 0.9), 3e4, 0.02))
    needs += [FlightNeeds(math.nan, math.nan, -math.inf, (math.inf, math.inf), (0.0, 0.9), math.nan, math.nan, "x")] * 3

    def by_flight(b, k):
        ok = [x for x in needs if not x.error]
        short = sum(1 for x in ok if b > x.ballast_max_kg)
        weak = 0
        for x in ok:
            if b > x.ballast_max_kg:
                continue
            k0, k1 = x.brake_scale
            if not (math.isfinite(k0) and math.isfinite(k1)):
                ki = k0 if not math.isfinite(k0) else float(np.interp(b, x.ballasts_kg, [k0, k1]))
            else:
                ki = k0 + (k1 - k0) * (b - 0.0) / (0.9 - 0.0)
            weak += k < ki
        n = len(needs)
        return 1.0 - 3 / n - short / n - weak / n, short / n, weak / n, 3 / n
    for b in (-0.2, 0.0, 0.45, 1.3):
        for k in (0.5, 1.0, 1.7, 2.5, 9.0):
            assert share_of(needs, b, k) == by_flight(b, k)
    opts = DesignOptions(reachable=0.6, vary=("plate_width", "ballast"))
    best = _best(needs, opts, 0.0, 1.0)
    assert best is not None and share_of(needs, best[0], best[1])[0] >= 0.6
    assert share_of(needs, best[0], best[1] / 1.02)[0] < 0.6      # one grid step smaller falls short
