"""The flight's step grid and the steps chosen from the rocket's own error.

References: the grid's definition (every thrust-curve knot a boundary, no step longer than asked,
equal steps between knots); for the apogee, the same model flown at 200x shorter boost steps and
25x shorter coast steps (the integration's converged solution: the step error is the quantity
under test) and scipy's DOP853 at rtol = atol = 1e-10 on ``model.f`` (an independent integrator
with its own error control), tolerance 1 cm on every shipped rocket; for the split at the rail's
end, the rail exit of the tight flight (1e-5 s, 1e-4 m/s); for the C truth, the Python
simulator to 0.1 mm (the same compiled steps on the same grid).
"""
from __future__ import annotations

import numpy as np
import pytest

from apogee_ctl.model.config import load_rocket
from apogee_ctl.model.dispersion import TYPICAL_DISPERSION, draw_samples, parse_dispersion
from apogee_ctl.model.dynamics import FlightModel
from apogee_ctl.model.shipped import shipped_rockets
from apogee_ctl.model.simulate import open_loop_steps, simulate, step_choice_of, stepper
from apogee_ctl.model.stepchoice import APOGEE_TOL_M
from apogee_ctl.model.stepgrid import knot_steps, refine

TIGHT = (0.0002, 0.005)      #: boost and coast steps of the tight reference [s]
SHIPPED = [r.name for r in shipped_rockets()]


def test_knot_steps_cut_at_every_knot():
    """Every knot inside the burn is a boundary, no step is longer than asked, the steps between
    two knots are equal, and the grid ends exactly at burnout."""
    knots = [0.0, 0.01, 0.02, 0.05, 0.3, 0.31, 0.5]
    b = knot_steps(knots, 0.5, 0.1)
    assert b[0] == 0.0 and b[-1] == 0.5
    assert all(np.min(np.abs(b - k)) == 0.0 for k in knots)
    h = np.diff(b)
    assert h.max() <= 0.1 + 1e-15 and h.min() > 0
    between = h[(b[:-1] >= 0.05) & (b[1:] <= 0.3)]       # 0.05 to 0.3: three equal steps
    assert len(between) == 3 and np.ptp(between) < 1e-15


def test_a_dense_curve_does_not_make_a_step_per_row():
    """100,000 rows in 3.9 s at 0.04 s steps: knots closer than 5 % of the step are passed over
    (at most 3.9 / 0.002 boundaries), and no step is longer than 0.04 s."""
    b = knot_steps(np.linspace(0.0, 3.9, 100_000), 3.9, 0.04)
    assert len(b) <= 3.9 / 0.002 + 1 and np.diff(b).max() <= 0.04 + 1e-15


def test_refine_cuts_only_inside_the_window():
    """A window of 1 ms steps between 0.1 and 0.2 s: steps there at most 1 ms, the others as they were."""
    b = refine(knot_steps([], 1.0, 0.1), [(0.1, 0.2, 0.001)])
    h, mid = np.diff(b), 0.5 * (b[:-1] + b[1:])
    assert h[(mid > 0.1) & (mid < 0.2)].max() <= 0.001 + 1e-15
    assert np.allclose(h[(mid < 0.1) | (mid > 0.2)], 0.1)


@pytest.fixture(scope="module")
def calisto():
    return FlightModel.from_config(load_rocket(next(r.path for r in shipped_rockets() if r.name == "calisto")))


@pytest.fixture(scope="module", params=SHIPPED)
def shipped_model(request):
    return FlightModel.from_config(load_rocket(next(r.path for r in shipped_rockets() if r.name == request.param)))


def test_apogee_within_a_centimetre_of_a_tight_reference(shipped_model):
    """Every shipped rocket's nominal flight at its chosen steps: apogee within 1 cm of the same
    model at TIGHT steps, and of DOP853 (rtol 1e-10) within 1 cm; the choice's own record within
    its tolerance; the steps per phase printed (``-s``)."""
    from apogee_ctl.bench.bench import solve_ivp_flight
    m = shipped_model
    c = step_choice_of(m)
    res = simulate(m)
    ref = simulate(m, dt=TIGHT[0], dt_coast=TIGHT[1])
    ivp = solve_ivp_flight(m, rtol=1e-10, atol=1e-10, method="DOP853")
    print(f"{m.cfg.name}: steps {c.dt_boost_s} / {c.dt_coast_s} s, {c.boost_steps} boost + {c.coast_steps} coast "
          f"(x{c.coast_substeps}); apogee {1e3 * (res.apogee_agl_m - ref.apogee_agl_m):+.2f} mm from the tight "
          f"flight, {1e3 * (res.apogee_agl_m - ivp['apogee_agl_m']):+.2f} mm from DOP853")
    assert abs(c.apogee_error_m) <= APOGEE_TOL_M
    assert res.apogee_agl_m == pytest.approx(ref.apogee_agl_m, abs=0.01)
    assert res.apogee_agl_m == pytest.approx(ivp["apogee_agl_m"], abs=0.01)
    assert len(res.t) - 2 == c.boost_steps + c.coast_steps


def test_dispersed_flights_within_a_centimetre(roro1_ab):
    """Eight dispersed flights (the typical spreads, winds to 5 m/s) of the air-brake rocket at its
    chosen steps: apogee within 1.5 cm of the tight flight each (the nominal flight chose the
    steps; a wind's weathercocking and the drag table's kinks cost the coast some millimetres, as
    much at the 0.04 s coast step as at the chosen one)."""
    P = draw_samples(roro1_ab.cfg, parse_dispersion(TYPICAL_DISPERSION, "test"), 8, 7)[1]
    for p in P:
        err = simulate(roro1_ab, p).apogee_agl_m - simulate(roro1_ab, p, dt=TIGHT[0], dt_coast=TIGHT[1]).apogee_agl_m
        assert abs(err) <= 0.015, err


def test_the_step_leaving_the_rail_is_split_there(roro1_ab):
    """A dispersed flight with wind at the chosen (coarse) boost step leaves the rail at the tight
    flight's time and speed (1e-5 s, 1e-4 m/s; unsplit, a 10 ms step misses the speed by
    millimetres per second): the step that leaves is split where it leaves."""
    p = draw_samples(roro1_ab.cfg, parse_dispersion(TYPICAL_DISPERSION, "test"), 2, 3)[1][1]
    a, b = simulate(roro1_ab, p), simulate(roro1_ab, p, dt=TIGHT[0], dt_coast=TIGHT[1])
    assert stepper(roro1_ab, open_loop_steps(roro1_ab)[0]).grid.boost_steps.max() >= 0.02
    assert a.t_rail_exit_s == pytest.approx(b.t_rail_exit_s, abs=1e-5)
    assert a.v_rail_exit_mps == pytest.approx(b.v_rail_exit_mps, abs=1e-4)


def test_the_c_truth_flies_the_simulators_grid(calisto):
    """The generated C truth's flight in one call (the chosen steps) equals the simulator's apogee
    to 0.1 mm and its time to 1 us, nominal and dispersed (the same steps on the same grid; the C
    truth steps the coast without the substeps a flight's fastest mode may ask at burnout, which
    moves the apogee by micrometres)."""
    from apogee_ctl.fc_export.loop import OpenFlight
    of = OpenFlight(calisto)
    P = draw_samples(calisto.cfg, parse_dispersion(TYPICAL_DISPERSION, "test"), 3, 5)[1]
    for p in [calisto.p_default, *P]:
        ap, t_ap = of(p)
        r = simulate(calisto, p)
        assert ap == pytest.approx(r.apogee_agl_m, abs=1e-4) and t_ap == pytest.approx(r.t_apogee_s, abs=1e-6)


def test_the_c_loop_over_flights_equals_flight_by_flight(calisto):
    """Flights flown together in the C truth's loop (``OpenFlight.many``) are the one-call flights
    of the same rows, bit for bit, on one thread and on two (each thread its own work arrays), a
    stretched burn among them (its own grid); one of them against the simulator to 0.1 mm (as the
    one-call flight above); a flight that cannot leave the pad is a NaN with its cause, the others
    unharmed; a row of the wrong width is refused."""
    from apogee_ctl.errors import ModelError
    from apogee_ctl.fc_export.loop import OpenFlight
    of = OpenFlight(calisto)
    P = draw_samples(calisto.cfg, parse_dispersion(TYPICAL_DISPERSION, "test"), 12, 8)[1]
    names = list(calisto.param_names)
    P[3, names.index("burn_time_scale")] = 1.04
    P[7, names.index("thrust_scale")] = 0.01                 # never leaves the pad
    one = [of(p)[0] if i != 7 else np.nan for i, p in enumerate(P)]
    r1, r2 = of.many(P, threads=1), of.many(P, threads=2)
    np.testing.assert_array_equal(r1.apogee_agl_m, one)
    np.testing.assert_array_equal(r2.apogee_agl_m, one)
    np.testing.assert_array_equal(r1.t_apogee_s, r2.t_apogee_s)
    assert r1.failures() == {7: "the rocket does not leave the pad"}
    assert r1.apogee_agl_m[3] == pytest.approx(simulate(calisto, P[3]).apogee_agl_m, abs=1e-4)
    with pytest.raises(ModelError, match="parameters a row"):
        of.many(P[:, :-1])
