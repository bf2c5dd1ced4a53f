"""The corrections beyond the library: the model reads them, the fit finds their shape.

References: the model's own parameters for the table tests (a constant correction factor is a
scale of the same equations: same flight to 1e-6); numpy's piecewise-linear interpolation for the
hat basis; the independent simulator's hidden effects (tests/independent_sim.py: a thrust hump
and plates that stall, neither in the library) for the fitted shapes and the held-out gain.
"""
from __future__ import annotations

import sys
from pathlib import Path

import numpy as np
import pytest

sys.path.insert(0, str(Path(__file__).resolve().parent))
from independent_sim import BRAKE, BRAKE_SWEEP, Hidden, make_log, to_flightlog  # noqa: E402

ROOT = Path(__file__).resolve().parents[1]
ROCKET = ROOT / "models" / "roro1_airbrakes.toml"


@pytest.fixture(scope="module")
def model():
    from apogee_ctl.model.config import load_rocket
    from apogee_ctl.model.dynamics import FlightModel
    return FlightModel.from_config(load_rocket(ROCKET))


def _with_effects(tmp_path, text):
    from apogee_ctl.model.config import load_rocket
    from apogee_ctl.model.dynamics import FlightModel
    src = ROCKET.read_text().replace('file = "motors/', f'file = "{ROOT}/models/motors/')
    (tmp_path / "r.toml").write_text(src + "\n[effects]\n" + text + "\n")
    return FlightModel.from_config(load_rocket(tmp_path / "r.toml"))


def _p(model, **kw):
    p = np.array(model.p_default, float)
    for k, v in kw.items():
        p[model.param_names.index(k)] = v
    return p


@pytest.mark.parametrize("key, scale", [("thrust_correction = [[0.0, 1.05], [9.0, 1.05]]", {"thrust_scale": 1.05}),
                                        ("brake_correction = [[0.0, 0.8], [60.0, 0.8]]", {"brake_cd0_scale": 0.8})])
def test_correction_tables_are_read_by_the_model(model, tmp_path, key, scale):
    # reference: a constant factor on thrust is thrust_scale, on the plates' C_D0 brake_cd0_scale
    # (the same equations with the model's own parameter); apogee to 1e-6 on the same steps (each
    # rocket's own step choice may differ: two flights each within 4 mm of their own reference)
    from apogee_ctl.model.simulate import BrakeSchedule, simulate
    brake = BrakeSchedule((0.0, 6.0, 6.5), (0.0, 0.0, 40.0))
    ra = simulate(model, _p(model, **scale), brake=brake, compile=False, dt=0.01, dt_coast=0.05)
    rb = simulate(_with_effects(tmp_path, key), brake=brake, compile=False, dt=0.01, dt_coast=0.05)
    assert rb.apogee_agl_m == pytest.approx(ra.apogee_agl_m, rel=1e-6)


def test_written_table_flies_as_the_fitted_weights(model, tmp_path):
    # reference: the weights as model parameters; the table --write-model writes from them (rows at
    # the knots, linear between, held beyond) must fly the same flight; apogee to 1e-6
    from apogee_ctl.model.dynamics import correction_knots
    from apogee_ctl.model.simulate import BrakeSchedule, simulate
    w = (0.02, 0.15, -0.05, 0.01)
    kt = correction_knots(model.cfg, model.motor, "thrust")
    kb = np.degrees(correction_knots(model.cfg, model.motor, "brake"))
    wb = (-0.05, -0.2, -0.4, -0.5)
    p = _p(model, **{f"thrust_corr_{i}": v for i, v in enumerate(w)}, **{f"brake_corr_{i}": v for i, v in enumerate(wb)})
    brake = BrakeSchedule((0.0, 6.0, 6.5, 10.0, 10.5), (0.0, 0.0, 20.0, 20.0, 50.0))
    ra = simulate(model, p, brake=brake, compile=False)
    rows_t = ", ".join(f"[{k:.12g}, {1 + v:.12g}]" for k, v in zip(kt, w))
    rows_b = ", ".join(f"[{k:.12g}, {1 + v:.12g}]" for k, v in zip(kb, wb))
    rb = simulate(_with_effects(tmp_path, f"thrust_correction = [{rows_t}]\nbrake_correction = [{rows_b}]"), brake=brake, compile=False)
    assert rb.apogee_agl_m == pytest.approx(ra.apogee_agl_m, rel=1e-6)
    assert ra.apogee_agl_m != pytest.approx(simulate(model, brake=brake, compile=False).apogee_agl_m, rel=1e-3)


@pytest.mark.parametrize("name", ["drag", "thrust", "brake"])
def test_hat_matrix_is_piecewise_linear_interpolation(model, name):
    # reference: numpy.interp of the unit vectors on the knots (held beyond the ends); 1e-12
    from apogee_ctl.model.dynamics import correction_knots
    from apogee_ctl.identify.extend import hat_matrix
    k = np.asarray(correction_knots(model.cfg, model.motor, name))
    x = np.linspace(k[0] - 0.3 * (k[-1] - k[0]), k[-1] + 0.3 * (k[-1] - k[0]), 101)
    ref = np.column_stack([np.interp(x, k, np.eye(len(k))[j]) for j in range(len(k))])
    assert np.max(np.abs(hat_matrix(k, x) - ref)) < 1e-12


def test_bad_correction_table_is_one_line_error(tmp_path):
    # reference: the file's contract (rows [variable, factor], variable increasing, factor > 0)
    from apogee_ctl.errors import ModelError
    with pytest.raises(ModelError, match="effects.thrust_correction"):
        _with_effects(tmp_path, "thrust_correction = [[1.0, 1.1], [0.5, 1.1]]")
    with pytest.raises(ModelError, match="effects.brake_correction"):
        _with_effects(tmp_path, "brake_correction = [[0.0, 1.0], [60.0, -1.0]]")


def _extension_on(model, hidden, brake, name=None, seed=0):
    """The correction path alone on an independent-simulator log (the library sweep skipped)."""
    from apogee_ctl.identify import localise
    from apogee_ctl.identify.extend import extension
    from apogee_ctl.identify.fit import Evaluator, fit_effects, prepare
    from apogee_ctl.identify.relevance import fit_flight
    cols, tr = make_log(hidden, brake, seed=seed)
    data = prepare(model, to_flightlog(cols))
    nom = Evaluator(data, ())
    tau0 = fit_effects(data, ()).theta
    res0 = fit_flight(data, nom, tau0)
    fl = localise.floors(data, res0.apogee_agl_m)
    ph = localise.phases(data, res0.t_rail_exit_s)
    t_ap = data.t_apogee_measured
    masks = []
    for fr in (0.5, 0.6, 0.7):
        ts = data.t_offset + fr * (t_ap - data.t_offset)
        masks.append(({c: data.t[c] < ts for c in data.channels}, {c: data.t[c] >= ts for c in data.channels}))
    ext = extension(data, tau0, nom.predict(tau0), ph, fl, masks,
                    lambda ev, th: fit_flight(data, ev, th).apogee_agl_m, data.apogee_measured_m,
                    res0.apogee_agl_m - data.apogee_measured_m, None, name)
    return ext, tr


def test_thrust_hump_found_by_the_thrust_correction(model):
    # reference: the independent simulator's motor with a +25 % hump at 40 % of the burn (outside
    # the library: no scale, tilt or stretch of the curve has a hump). The thrust correction peaks
    # at the knot nearest the hump (35 % of the burn) at x1.10-1.35 (the truth there x1.21), stays
    # within 0.08 of 1 at the others, and the held-out apogee error is under 3 m (nominal -159 m)
    ext, tr = _extension_on(model, Hidden(thrust_hump=(0.25, 0.4, 0.12)), BRAKE, "thrust")
    f = np.asarray(ext["factor_at_knots"])
    assert int(np.argmax(f)) == 1 and 1.10 <= f[1] <= 1.35, f
    assert np.all(np.abs(f[[0, 2, 3]] - 1) < 0.08), f
    assert ext["accepted"], ext["summary"]
    assert abs(ext["heldout_apogee_error_m"]) < 3.0 < abs(ext["heldout_apogee_error_before_m"])
    assert "no library effect; a thrust correction" in ext["summary"]


def test_plate_stall_found_by_the_brake_correction(model):
    # reference: the independent simulator's plates whose drag stops growing past 30 deg (outside the
    # library: sin^n of a smooth min(theta, 30 deg)), flown through 15-60 deg twice (BRAKE_SWEEP); the
    # truth's factor on the sin^3 law at the knots, (sin(theta_eff) / sin(theta))^3, computed here:
    # 0.99 / 0.73 / 0.34 / 0.19 at 15 / 30 / 45 / 60 deg. The brake correction against angle falls
    # with angle, within 0.06 of the truth at 30-60 deg and 0.15 at 15 deg (where the two codes'
    # boundary-layer factors differ most against the plates' small drag), is accepted against the
    # nominal model, and predicts the held-out apogee within 3 m (nominal about -148 m)
    ext, _ = _extension_on(model, Hidden(plate_stall_deg=30.0), BRAKE_SWEEP, "brake")
    th = np.radians(ext["knots"])
    th_eff = th / (1 + (th / np.radians(30.0)) ** 6) ** (1 / 6)
    truth = (np.sin(th_eff) / np.sin(th)) ** 3
    f = np.asarray(ext["factor_at_knots"])
    assert np.all(np.diff(f) < 0), f
    assert np.all(np.abs(f[1:] - truth[1:]) < 0.06) and abs(f[0] - truth[0]) < 0.15, (f, truth)
    assert ext["accepted"], ext["summary"]
    assert abs(ext["heldout_apogee_error_m"]) < 3.0 and abs(ext["heldout_apogee_error_before_m"]) > 100.0
    assert "a brake correction against brake angle" in ext["summary"]


@pytest.mark.slow
@pytest.mark.parametrize("case", ["drag_bump", "drag_bump_07", "thrust_hump", "altitude_filter2"])
def test_the_residual_points_to_the_right_variable(model, case):
    # reference: the independent simulator's hidden effect, none in the library: a +30 % drag bump
    # at Mach 0.8 (the drag correction: largest at the Mach 0.8 knot, x1.15-1.45, the truth 1.30,
    # within 0.1 of 1 elsewhere; at Mach 0.7, between the model's knots: the layout between them,
    # largest at its Mach 0.7 knot), the thrust hump (the thrust correction), a second-order filter
    # of 2 x 0.3 s on the logged altitude (the altitude's response: its mean delay with the clock
    # offset 0.6 s +- 0.2); each accepted against the nominal model, every variable fitted
    hidden = {"drag_bump": Hidden(drag_bump=(0.3, 0.8, 0.08)), "drag_bump_07": Hidden(drag_bump=(0.3, 0.7, 0.08)),
              "thrust_hump": Hidden(thrust_hump=(0.25, 0.4, 0.12)),
              "altitude_filter2": Hidden(altitude_lag2_s=0.3)}[case]
    ext, tr = _extension_on(model, hidden, BRAKE)
    want = {"drag_bump": "drag", "drag_bump_07": "drag", "thrust_hump": "thrust",
            "altitude_filter2": "altitude_agl_response"}[case]
    assert ext["variable"] == want, ext["criterion_by_variable"]
    assert ext["accepted"], ext["summary"]
    f = np.asarray(ext["factor_at_knots"])
    if case.startswith("drag_bump"):
        m0 = 0.8 if case == "drag_bump" else 0.7
        k = int(np.argmin(np.abs(np.asarray(ext["knots"]) - m0)))   # the knot at the bump's Mach
        assert abs(ext["knots"][k] - m0) < 0.01, ext["knots"]
        others = [i for i in range(len(f)) if i != k]
        assert int(np.argmax(f)) == k and 1.15 <= f[k] <= 1.45 and np.all(np.abs(f[others] - 1) < 0.1), (ext["knots"], f)
    if case == "altitude_filter2":
        # model time = log time + clock offset: a log that lags reads the model at an earlier time
        delay = float(np.dot(ext["weights"], ext["knots"])) - ext["clock_offset_s"]
        assert delay == pytest.approx(0.6, abs=0.2), (ext["weights"], ext["clock_offset_s"])


@pytest.mark.slow
@pytest.mark.parametrize("case", ["drag_bump", "thrust_hump"])
def test_extension_halves_the_library_answer_heldout(model, case):
    # reference: the independent simulator's out-of-library effects through the whole tool; the
    # library's best answer is named first (a pair for the drag bump), then the correction must beat
    # it on held-out data by more than the floor: accepted, and its mean held-out |apogee error| at
    # most half the library answer's
    from bench_identify_foreign import run_case
    row = run_case(model, case, 0, say=lambda *a, **k: None)
    assert row["extension_accepted"], row["extension"]
    lib = row["extension_reference_abs_m"]
    assert lib is not None and abs(row["extension_heldout_m"]) <= 0.5 * lib, row
    # and the one-line answer says the correction, not the library's stand-in, explains the log
    assert row["answer"].startswith(("drag correction beyond the library", "thrust correction beyond the library")), row["answer"]


def test_clean_log_leaves_nothing_to_extend(model):
    # reference: the independent simulator with nothing hidden: its gap to our model is the floor's
    # (0.08 % of apogee), so no correction is accepted against the nominal model
    ext, _ = _extension_on(model, Hidden(), BRAKE, "drag")
    assert not ext["accepted"], ext["summary"]


def test_write_model_writes_the_correction_the_model_reads(model, tmp_path):
    # reference: the weights as the model's own parameters; --write-model's file must fly the same
    # flight (apogee to 1e-6) and say in its header what the correction is
    from types import SimpleNamespace

    from apogee_ctl.cli.identify import write_model
    from apogee_ctl.model.config import load_rocket
    from apogee_ctl.model.dynamics import FlightModel, correction_knots
    from apogee_ctl.model.simulate import simulate
    w = (0.0, 0.2, 0.03, 0.0)
    kt = correction_knots(model.cfg, model.motor, "thrust")
    ext = {"accepted": True, "variable": "thrust", "table": "thrust_correction", "knots": list(kt),
           "factor_at_knots": [1 + v for v in w], "summary": "no library effect; a thrust correction of this shape explains it"}
    res = SimpleNamespace(params={}, effects=(), cause="none", extension=ext)
    write_model(ROCKET, res, tmp_path / "x.toml")
    text = (tmp_path / "x.toml").read_text()
    assert "thrust correction of this shape" in text
    rb = simulate(FlightModel.from_config(load_rocket(tmp_path / "x.toml")), compile=False)
    ra = simulate(model, _p(model, **{f"thrust_corr_{i}": v for i, v in enumerate(w)}), compile=False)
    assert rb.apogee_agl_m == pytest.approx(ra.apogee_agl_m, rel=1e-6)
