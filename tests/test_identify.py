"""Identification: effects hidden in simulator-made logs are named, fitted and removed.

Independent reference throughout: the true flight is made by :func:`apogee_ctl.model.simulate.simulate`
(its own compiled RK4 loop) with the effect's parameters, sampled with white sensor noise of
known size; identification sees only the log. Tolerances are statistical (95 % intervals) or
stated per test.
"""
from __future__ import annotations

import math
import zlib

import numpy as np
import pytest

from apogee_ctl.errors import ModelError
from apogee_ctl.identify import REGISTRY, identify, synthetic_log
from apogee_ctl.identify.fit import Evaluator, noise_sigma, prepare
from apogee_ctl.identify.logs import Channel, FlightLog
from apogee_ctl.identify.tunnel import analyse_tunnel, apogee_gain, synthetic_tunnel
from apogee_ctl.model.simulate import BrakeSchedule, BrakeStep, simulate

#: brakes half out after burnout, then further: every phase of the flight is in the log
SCHEDULE = BrakeSchedule((0.0, 6.0, 6.5, 12.0, 12.5), (0.0, 0.0, 30.0, 30.0, 55.0))
DEFAULT = ("drag_mach", "brake_lag")   #: in the default run; the others with -m slow
NOISE_SEED = 7  #: one noise realisation for every hidden-effect log (coverage: test_interval_coverage)


def _rng(name):
    return np.random.default_rng(zlib.crc32(name.encode()))


@pytest.fixture(scope="module")
def clean(roro1_ab):
    """A log with no effect, and its preparation."""
    log, _ = synthetic_log(roro1_ab, {}, brake=SCHEDULE, seed=11)
    return log, prepare(roro1_ab, log)


def test_every_effect_is_neutral_at_its_neutral_value(roro1_ab, clean):
    """Reference: the nominal model's own predictions; at ``neutral`` every effect must give
    the same numbers (tolerance 1e-9 in each channel's unit; 1e-7 for an effect that may stretch
    the burn, whose rollout integrates the 0.9 s after the file's burnout in 8 RK4 substeps)."""
    _, data = clean
    nominal = Evaluator(data, (), clock=False).predict(np.zeros(0))
    for e in REGISTRY.values():
        ev = Evaluator(data, (e,), clock=False)
        pred = ev.predict(ev.neutral())
        tol = 1e-7 if e.extra.get("long_burn") else 1e-9
        for c in data.channels:
            assert np.max(np.abs(pred[c][0] - nominal[c][0])) < tol, (e.name, c)


def test_effects_section_of_a_model_file(roro1_ab, tmp_path):
    """Reference: the base model with ``drag_scale=1.05`` set by hand; a file's ``[effects]``
    section gives the same parameters and apogee, and the library's ``drag_scale`` effect at
    neutral reproduces that file's model (not the base one) exactly."""
    from pathlib import Path

    from apogee_ctl.model.config import load_rocket
    from apogee_ctl.model.dynamics import FlightModel
    src = Path(roro1_ab.cfg.source)
    f = tmp_path / "ext.toml"
    f.write_text(src.read_text().replace('file = "motors/', f'file = "{src.parent}/motors/') + "\n[effects]\ndrag_scale = 1.05\n")
    ext = FlightModel.from_config(load_rocket(f))
    assert np.allclose(ext.p_default, roro1_ab.params(drag_scale=1.05))
    assert simulate(ext).apogee_agl_m == pytest.approx(simulate(roro1_ab, roro1_ab.params(drag_scale=1.05)).apogee_agl_m, abs=1e-9)
    log, _ = synthetic_log(ext, {}, brake=SCHEDULE, seed=1)
    data = prepare(ext, log)
    ev = Evaluator(data, (REGISTRY["drag_scale"],), clock=False)
    assert np.allclose(ev.params(ev.neutral()), ext.p_default, rtol=0, atol=0)


def test_rollout_is_the_simulator_sample_for_sample(roro1_ab, clean):
    """Reference: :func:`simulate` with the logged command as the rollout holds it over each step
    of the grid (the log's 100 Hz samples read at the grid's times); the sensitivity rollout must
    give the same altitude and accelerometer at the log's samples (1e-4 m and 1e-3 m/s^2:
    round-off of two compilations of the same expressions, 1e-8 relative over the flight; the
    accelerometer's largest difference is one sample at the rail-exit switch)."""
    log, data = clean
    held = BrakeSchedule(tuple(data.t_grid[:-1]), tuple(np.degrees(data.u_cmd)))
    res = simulate(roro1_ab, brake=held, dt_coast=None)  # the rollout's 0.01 s grid, the input held per step
    pred = Evaluator(data, (), clock=False).predict(np.zeros(0))
    t = data.t["altitude_agl"]
    sel = t <= res.t[-2]          # the simulator's last point is the apogee inside a step
    for c in ("altitude_agl", "accel_axial"):
        tol = {"altitude_agl": 1e-4, "accel_axial": 1e-3}[c]
        assert np.max(np.abs(pred[c][0] - np.interp(t, res.t, res.series(c)))[sel]) < tol, c


def test_sensitivities_match_finite_differences(roro1_ab, clean):
    """Reference: central differences of the predictions (step 1e-5 of each parameter's scale);
    the CasADi forward sensitivities agree to 1e-3 of the largest derivative. (0.31 of the scale:
    no sample shifted by the clock lands on a step boundary, where the interpolated prediction's
    time derivative is one-sided; the grid's boundaries include the thrust curve's knots.)"""
    _, data = clean
    for name in ("drag_mach", "brake_lag", "wind"):
        ev = Evaluator(data, (REGISTRY[name],))
        th = ev.theta0() + 0.31 * ev.scale()
        r, J = ev.residuals(th)
        for j, h in enumerate(1e-5 * ev.scale()):
            d = np.zeros_like(th)
            d[j] = h
            fd = (ev.residuals(th + d)[0] - ev.residuals(th - d)[0]) / (2 * h)
            assert np.max(np.abs(fd - J[:, j])) < 1e-3 * np.max(np.abs(J[:, j])), (name, j)


def test_noise_estimate_from_second_differences():
    """Reference: the standard deviation of the white noise added to a smooth signal (0.5);
    the estimate is within 5 %."""
    t = np.linspace(0, 20, 2000)
    y = 1000 * np.sin(t / 10) + np.random.default_rng(0).normal(0, 0.5, t.size)
    assert noise_sigma(y) == pytest.approx(0.5, rel=0.05)


def _hidden(model, name):
    e = REGISTRY[name]
    theta = tuple(float(v) for v in e.sample(_rng(name)))   # magnitude seeded by the name
    chans = ("altitude_agl", "accel_axial", "gyro_x", "gyro_y", "gyro_z")
    chans += tuple(c for g in e.needs_any for c in g[:1] if not set(g) & set(chans))  # e.g. vz
    log, _ = synthetic_log(model, {name: theta}, brake=SCHEDULE, seed=NOISE_SEED, channels=chans)
    return theta, log, identify(model, log)


#: one noise seed for some 25 effects: each true value is checked against the 99.9 % interval (the
#: 95 % interval widened by 3.29 / 1.96), so that the family fails by chance in 2.5 % of seeds, not
#: 72 %; the 95 % interval's calibration is test_interval_coverage's, over 20 seeds
WIDEN_999 = 3.2905 / 1.96

#: the burn stretched at the same impulse, fitted on our own model's noisy log: the estimate sits
#: 2e-4 (5 standard errors) below the truth on every one of noise seeds 7-11, and 4e-6 from it on
#: a noise-free log: a bias the stated interval does not carry. From the accelerometer alone the
#: fit is unbiased (z 0.7, -0.6, 0.1 on seeds 7-9); the bias comes with the altitude, whose fit
#: alone stalls near the start (1.003) in 2 of 3 seeds: its objective in the burn time is not
#: smooth near the truth (measured; the mechanism is not found yet)
BURN_TIME_BIAS = pytest.mark.xfail(strict=True, reason="burn_time_scale biased by -2e-4 (5 standard errors) on noisy logs")


def _check_hidden(name, theta, r):
    e = REGISTRY[name]
    assert r.cause == name and r.significant, (r.cause, [(c.name, c.bic_gain) for c in r.candidates])
    for p, v in zip(e.params, theta):
        lo, hi = r.ci95[p]
        mid, half = 0.5 * (lo + hi), 0.5 * (hi - lo) * WIDEN_999
        assert mid - half <= v <= mid + half, (p, v, lo, hi)
    # the channel where the effect shows most, relative to its noise
    worst = max(r.rmse_before, key=lambda c: r.rmse_before[c] / r.noise[c])
    assert r.rmse_after[worst] <= 0.5 * r.rmse_before[worst], (worst, r.rmse_before[worst], r.rmse_after[worst])


@pytest.mark.parametrize("name", [n if n in DEFAULT else pytest.param(
    n, marks=[pytest.mark.slow] + ([BURN_TIME_BIAS] if n == "burn_time" else [])) for n in REGISTRY])
def test_hidden_effect_is_named_and_fitted(roro1_ab, name):
    """Reference: the effect and value the log was made with (hidden from ``identify``); the
    named cause must be it, its true value inside the 99.9 % interval, and the RMSE of the
    channel that shows it most (relative to noise) must drop by at least half."""
    theta, _, r = _hidden(roro1_ab, name)
    _check_hidden(name, theta, r)
    # (sensor-side effects leave the apogee as it was)
    assert abs(r.heldout_apogee_error_after_m) <= abs(r.heldout_apogee_error_before_m) + 0.5


@pytest.mark.slow
@pytest.mark.parametrize("name", ["drag_mach", "brake_lag"])
def test_interval_coverage(roro1_ab, name):
    """Reference: the 95 % interval's definition; over 20 noise realisations of one hidden
    effect, the true value falls inside the interval at least 16 times (binomial(20, 0.95):
    P(< 16) = 0.3 %), and the z-scores have a standard deviation within [0.7, 1.4]."""
    from apogee_ctl.identify.fit import fit_effects
    e = REGISTRY[name]
    theta = tuple(float(v) for v in e.sample(_rng(name)))
    z = []
    for seed in range(100, 120):
        log, _ = synthetic_log(roro1_ab, {name: theta}, brake=SCHEDULE, seed=seed)
        f = fit_effects(prepare(roro1_ab, log), (e,))
        z.append((f.theta[0] - theta[0]) / math.sqrt(f.cov[0, 0]))
    z = np.array(z)
    assert np.sum(np.abs(z) <= 1.96) >= 16, z
    assert 0.7 <= np.std(z) <= 1.4, z


def test_clean_log_gives_none(roro1_ab, clean):
    """Reference: a log made by the nominal model with sensor noise only; ``none``, and the
    nominal residuals are at the noise level (RMSE within 10 % of the noise added)."""
    log, _ = clean
    r = identify(roro1_ab, log)
    assert r.cause == "none" and not r.significant and r.oscillations == ()
    assert r.rmse_before["altitude_agl"] == pytest.approx(0.5, rel=0.1)
    assert r.rmse_before["accel_axial"] == pytest.approx(0.3, rel=0.1)
    # each channel's series carries the log channel's own unit (m, m/s^2, rad/s ...)
    assert {c: s["unit"] for c, s in r.series.items()} == {c: log[c].unit for c in r.series}
    assert r.series["accel_axial"]["unit"] == "m/s^2"


@pytest.mark.slow
def test_two_effects_are_both_found(roro1_ab):
    """Reference: a log with two hidden effects (drag 8 % high and a 0.25 s brake lag); both
    are named, both true values inside their 95 % intervals."""
    truth = {"drag_scale": (1.08,), "brake_lag": (0.25,)}
    log, _ = synthetic_log(roro1_ab, truth, brake=SCHEDULE, seed=5)
    # the log is our own model's (no model-form gap): the floor is the noise. With the default
    # floor (2 m altitude RMS on this flight) the 0.25 s lag left beside the drag is within the
    # model's accuracy, and the answer is one effect
    r = identify(roro1_ab, log, floor={"altitude_agl": 0.5, "accel_axial": 0.3,
                                       "gyro_x": 0.003, "gyro_y": 0.003, "gyro_z": 0.003})
    assert set(r.effects) == set(truth), r.cause
    for name, theta in truth.items():
        for p, v in zip(REGISTRY[name].params, theta):
            assert r.ci95[p][0] <= v <= r.ci95[p][1], (p, v, r.ci95[p])
    assert r.rmse_after["altitude_agl"] < 0.6


def test_bad_logs_are_clear_errors(roro1_ab):
    """Reference: the rules of :func:`prepare`: no usable channel, time not increasing,
    brake angles outside the brakes' range are one-line ModelErrors."""
    t = np.linspace(0, 10, 100)
    only_brake = FlightLog("bad.csv", {"brake_angle": Channel(t, 0 * t, "rad")}, 0.0, 0, ())
    with pytest.raises(ModelError, match="no usable channel"):
        prepare(roro1_ab, only_brake)
    back = FlightLog("bad.csv", {"altitude_agl": Channel(t[::-1].copy(), t, "m")}, 0.0, 0, ())
    with pytest.raises(ModelError, match="time not increasing"):
        prepare(roro1_ab, back)
    wild = FlightLog("bad.csv", {"altitude_agl": Channel(t, 10 * t, "m"),
                                 "brake_angle": Channel(t, np.full_like(t, math.radians(80)), "rad")}, 0.0, 0, ())
    with pytest.raises(ModelError, match="brake_angle"):
        prepare(roro1_ab, wild)


# ------------------------------------------------------------------------------ wind tunnel
def test_tunnel_hidden_angle_trend_is_found(roro1_ab):
    """Reference: a table made with the plate law and a hidden angle trend k = 0.4 (the
    ``brake_angle_k`` law), 0.3 % balance noise; the angle trend is significant, the missing
    effect named ``brake_angle_k`` with 0.4 inside its 95 % interval, and the leave-one-out
    brake-force RMSE at least halves."""
    cfg = roro1_ab.cfg
    a = analyse_tunnel(synthetic_tunnel(cfg, angle_k=0.4, seed=1), cfg)
    assert a.missing_effect == "brake_angle_k"
    assert a.trends_corrected[2].significant
    assert a.brake_angle_k_ci95[0] <= 0.4 <= a.brake_angle_k_ci95[1]
    assert a.loo_rmse_force_after_N <= 0.5 * a.loo_rmse_force_before_N
    gain = apogee_gain(roro1_ab, a, BrakeStep(30.0, 4.0))   # at 60 deg the laws agree
    assert abs(gain["difference_m"]) > 5.0


def test_tunnel_without_trend_names_nothing(roro1_ab):
    """Reference: the plate law exactly (k = 0) with noise; no angle trend, ``none``, and the
    boundary-layer-corrected C_D0 is the true 0.936 within 5 %."""
    cfg = roro1_ab.cfg
    a = analyse_tunnel(synthetic_tunnel(cfg, angle_k=0.0, seed=2), cfg)
    assert a.missing_effect == "none"
    assert a.cd0_mean_corrected == pytest.approx(0.936, rel=0.05)
    assert a.cd0_mean_raw < a.cd0_mean_corrected


# ------------------------------------------------------------------------------ command line
@pytest.mark.slow
def test_cli_identify_json_plots_and_model_that_simulates(roro1_ab, tmp_path):
    """Reference: the log's true effect (thrust 6 % high) and the written model simulated
    independently with the logged schedule: the JSON has its documented keys, the cause is named,
    and the written TOML, flown by :func:`simulate`, gives the reported extended apogee to 0.5 m."""
    import json

    from apogee_ctl.cli import main
    from apogee_ctl.model.config import load_rocket
    from apogee_ctl.model.dynamics import FlightModel
    from apogee_ctl.logs.flightlog import write_log
    log, _ = synthetic_log(roro1_ab, {"thrust_scale": (1.06,)}, brake=SCHEDULE, seed=3)
    write_log(tmp_path / "log.csv", log)
    rc = main(["identify", str(roro1_ab.cfg.source), str(tmp_path / "log.csv"), "--no-progress",
               "--effects", "thrust_scale,drag_scale,accel_bias", "--json", str(tmp_path / "out.json"),
               "--plot", str(tmp_path / "plots"), "--write-model", str(tmp_path / "ext.toml")])
    assert rc == 0
    out = json.loads((tmp_path / "out.json").read_text())
    for key in ("cause", "significant", "params", "ci95", "rmse_before", "rmse_after", "apogee_measured_m",
                "apogee_before_m", "apogee_after_m", "heldout_apogee_error_before_m",
                "heldout_apogee_error_after_m", "candidates"):
        assert key in out, key
    assert out["cause"] == "thrust_scale"
    assert all({"name", "params", "criterion_gain"} <= set(c) for c in out["candidates"])
    assert (tmp_path / "plots" / "residuals.png").is_file()
    assert (tmp_path / "plots" / "overlay.png").stat().st_size > 10_000   # log against model, residuals below
    ext = FlightModel.from_config(load_rocket(tmp_path / "ext.toml"))
    assert simulate(ext, brake=SCHEDULE).apogee_agl_m == pytest.approx(out["apogee_after_m"], abs=0.5)


def test_cli_identify_bad_log_exits_2(roro1_ab, tmp_path, capsys):
    """Reference: the CLI contract: bad input -> one line on stderr, exit status 2."""
    from apogee_ctl.cli import main
    bad = tmp_path / "bad.csv"
    bad.write_text("time [s],brake_angle [rad]\n0,0\n0.1,0\n0.2,0\n")
    assert main(["identify", str(roro1_ab.cfg.source), str(bad), "--no-progress"]) == 2
    err = capsys.readouterr().err.strip().splitlines()
    assert len(err) == 1 and "no usable channel" in err[0]


# ------------------------------------------------------------------------------ residual oscillations
def _oscillating_log(model, freq_of_t, amplitude=3.0, seed=21):
    """A clean log whose altitude carries a sinusoid of instantaneous frequency ``freq_of_t``
    [Hz] (a function of model time) from 1 s after burnout to 2 s before apogee."""
    from apogee_ctl.identify.logs import liftoff_time
    log, res = synthetic_log(model, {}, brake=SCHEDULE, seed=seed)
    t_lo = liftoff_time(res.t, res.x, model)
    ch = log["altitude_agl"]
    tm = ch.t + t_lo
    on = (tm > model.motor.burn_time_s + 1.0) & (tm < res.t_apogee_s - 2.0)
    f = np.array([freq_of_t(x) for x in tm])
    phase = 2 * np.pi * np.concatenate([[0.0], np.cumsum(0.5 * (f[1:] + f[:-1]) * np.diff(tm))])
    chans = dict(log.channels)
    chans["altitude_agl"] = Channel(ch.t, ch.values + amplitude * on * np.sin(phase), ch.unit)
    return FlightLog(log.source, chans, 0.0, 0, ()), res


def _oscillations(model, log, res):
    from apogee_ctl.identify.checks import residual_oscillations
    data = prepare(model, log)
    pred = Evaluator(data, (), clock=False).predict(np.zeros(0))
    return residual_oscillations(data, pred, simulate(model, brake=SCHEDULE, dt_coast=None))


def _pitch_hz(model, res):
    from apogee_ctl.control.linear import OperatingPoint, linearise
    ts = np.linspace(model.motor.burn_time_s, res.t_apogee_s - 1.0, 25)
    f = []
    for t in ts:
        wn, z = linearise(model, OperatingPoint.from_flight(res, t)).pitch_mode()
        f.append(wn * math.sqrt(1 - z * z) / (2 * math.pi))
    return lambda t: float(np.interp(t, ts, f))


def test_oscillation_at_the_pitch_frequency_is_named_pitch(roro1_ab):
    """Reference: a sinusoid of 3 m (6 noise sigmas) hidden in the altitude, its frequency
    following the model's damped pitch frequency along the flight (python-control's poles of the
    linearised pitch model); found in the altitude, named ``pitch``, its median frequency within
    10 % of the hidden one's over the span found."""
    res = simulate(roro1_ab, brake=SCHEDULE, dt_coast=None)
    fp = _pitch_hz(roro1_ab, res)
    log, res = _oscillating_log(roro1_ab, fp)
    osc = _oscillations(roro1_ab, log, res)
    assert len(osc) >= 1 and all(o.channel == "altitude_agl" for o in osc), osc
    o = max(osc, key=lambda o: o.t_to_s - o.t_from_s)
    assert o.mode == "pitch", o
    from apogee_ctl.identify.logs import liftoff_time
    mid = 0.5 * (o.t_from_s + o.t_to_s) + liftoff_time(res.t, res.x, roro1_ab)   # model time
    assert o.frequency_hz == pytest.approx(fp(mid), rel=0.1), (o.frequency_hz, fp(mid))


def test_oscillation_off_every_mode_is_an_instrument_artefact(roro1_ab):
    """Reference: a constant 1.5 Hz sinusoid of 3 m hidden in the altitude (above the model's
    pitch frequency through most of the coast, as NDRT 2020's altimeter shows); found near
    1.5 Hz (5 %) and named no mode; a clean log has no oscillation at all."""
    log, res = _oscillating_log(roro1_ab, lambda t: 1.5)
    osc = _oscillations(roro1_ab, log, res)
    assert osc and all(abs(o.frequency_hz / 1.5 - 1) < 0.05 for o in osc), osc
    assert any(o.mode == "none" for o in osc), osc
    clean, res = synthetic_log(roro1_ab, {}, brake=SCHEDULE, seed=22)
    assert _oscillations(roro1_ab, clean, res) == []


def test_a_new_effect_plugs_in_without_touching_the_fitting_code(roro1_ab):
    """Reference: the value hidden in the log. An effect registered here, in the test (a pitch
    gyro offset, sensor side), is a candidate of ``identify`` at once; hidden at 0.02 rad/s in a
    log (gyro noise 0.003 rad/s), it is named and its value lies in the 95 % interval."""
    from apogee_ctl.identify.effects import Effect, register
    e = Effect(name="gyro_y_bias", params=("gyro_y_bias",), units=("rad/s",), neutral=(0.0,), start=(0.0,),
               scale=(0.005,), bounds=((-0.5, 0.5),), doc="the pitch gyro reads an offset",
               sample=lambda rng: (0.02,), sensor=lambda th: {"gyro_y": (1.0, th[0])}, needs_any=(("gyro_y",),))
    register(e)
    try:
        log, _ = synthetic_log(roro1_ab, {"gyro_y_bias": (0.02,)}, brake=SCHEDULE, seed=3)
        r = identify(roro1_ab, log)
        assert r.cause == "gyro_y_bias", r.cause
        lo, hi = r.ci95["gyro_y_bias"]
        assert lo <= 0.02 <= hi
    finally:
        del REGISTRY["gyro_y_bias"]


@pytest.mark.slow
def test_a_pressure_log_is_fitted_once(roro1_ab, tmp_path):
    """Reference: the drag hidden in a barometer log (pressure, noise 5 Pa, and the
    accelerometer), written to CSV and read back. The reader adds an altitude computed from the
    pressure; identification fits the pressure only (the same measurement twice would double
    its weight, and the altitude's zero, taken from the noisy pad pressure, would pass for an
    altimeter offset). Named: drag_scale alone, the truth inside its interval."""
    from apogee_ctl.logs.flightlog import read_log, write_log
    log, _ = synthetic_log(roro1_ab, {"drag_scale": (1.07,)}, brake=SCHEDULE, channels=("pressure", "accel_axial"),
                           rate_hz=50.0, seed=3)
    back = read_log(write_log(tmp_path / "baro.csv", log), atmosphere=roro1_ab.atmosphere)
    assert back["altitude_agl"].derived_from == "pressure"
    r = identify(roro1_ab, back)
    assert r.cause == "drag_scale", r.cause
    assert r.ci95["drag_scale"][0] <= 1.07 <= r.ci95["drag_scale"][1]
    assert "altitude_agl" not in r.rmse_before and any("computed from pressure" in n for n in r.notes)


def test_correlated_noise_is_not_named_an_effect(roro1_ab):
    """Reference: a log of the nominal model whose altitude and accelerometer noise is
    correlated in time (first-order autoregressive, rho = 0.95, as a filtered log's; 0.5 m and
    0.3 m/s^2), which the second-difference noise estimate takes for five times less noise.
    Nothing may be named, and not because the held-out test caught it: no candidate is
    significant once its own residuals' correlation is counted."""
    log, _ = synthetic_log(roro1_ab, {}, brake=SCHEDULE, noise={c: 0.0 for c in
                           ("altitude_agl", "accel_axial", "gyro_x", "gyro_y", "gyro_z")}, seed=1)
    rng = np.random.default_rng(2)
    chans = dict(log.channels)
    for c, s in (("altitude_agl", 0.5), ("accel_axial", 0.3)):
        e = rng.normal(size=len(chans[c].t))
        x = np.empty_like(e)
        x[0] = e[0]
        for i in range(1, len(e)):
            x[i] = 0.95 * x[i - 1] + math.sqrt(1 - 0.95 ** 2) * e[i]
        chans[c] = Channel(chans[c].t, chans[c].values + s * x, chans[c].unit)
    for c in ("gyro_x", "gyro_y", "gyro_z"):
        chans[c] = Channel(chans[c].t, chans[c].values + rng.normal(0, 0.003, len(chans[c].t)), chans[c].unit)
    r = identify(roro1_ab, FlightLog("<AR(1) noise>", chans, 0.0, 0, ()))
    assert r.noise["altitude_agl"] < 0.25          # the white-noise estimate is fooled ...
    assert r.cause == "none" and not any(c.significant for c in r.candidates), \
        [(c.name, c.lr, c.inflation) for c in r.candidates if c.significant]
    assert not any("rejected" in n for n in r.notes)   # ... the selection is not


def test_parallel_sensitivities_by_their_angle():
    """Reference: plane geometry: two columns at an angle a have |cos| = |cos a|; of several
    columns the most parallel pair counts; a zero column is parallel to nothing."""
    from apogee_ctl.identify.checks import parallel
    a = np.radians(30.0)
    u = np.array([[1.0], [0.0], [0.0]])
    v = np.array([[np.cos(a), 0.0], [np.sin(a), 0.0], [0.0, 1.0]])
    assert parallel(u, v[:, :1]) == pytest.approx(np.cos(a), abs=1e-12)
    assert parallel(u, -v[:, :1]) == pytest.approx(np.cos(a), abs=1e-12)
    assert parallel(np.hstack([u, v[:, 1:]]), v[:, 1:]) == pytest.approx(1.0, abs=1e-12)
    assert parallel(np.zeros((3, 1)), v) == 0.0


@pytest.mark.slow
def test_wind_and_rail_angle_are_an_ambiguity_answer(roro1_ab, capsys):
    """Reference: a log made with a 5 m/s head wind along the rail's heading (hidden), logged as
    altitude and axial acceleration only: a wind and a rail elevation change the vertical
    flight alike (sensitivities parallel to |cos| > 0.999). The one-line answer must name both,
    not the fitted one alone, with the measurement that separates them (a horizontal position,
    GPS); the JSON's ambiguity set holds both members' own figures with their solver status (the
    true head wind inside the wind's own 95 % interval), and the text output
    says when a member's own fit did not converge rather than print its values."""
    from apogee_ctl.cli.identify import _print
    log, _ = synthetic_log(roro1_ab, {"wind": (0.0, -5.0)}, brake=SCHEDULE, rate_hz=50.0,
                           channels=("altitude_agl", "accel_axial"), seed=NOISE_SEED)
    r = identify(roro1_ab, log)
    assert r.cause in ("wind", "rail_angle"), r.cause
    sets = [a for a in r.ambiguity if set(a["alias"]) == {"wind", "rail_angle"}]
    assert sets and sets[0]["cos"] > 0.999, r.ambiguity
    a = sets[0]
    assert "GPS" in a["separated_by"]
    assert "wind" in r.answer and "rail_angle" in r.answer and "GPS" in r.answer, r.answer
    for m in ("wind", "rail_angle"):
        f = a["figures"][m]
        assert f["converged"] == f["status"].startswith("converged"), f
    # the hidden member's own figures: the head wind inside its 95 % interval (the cross wind, whose
    # effect is even in its speed, is a flat direction its fit may still be walking along)
    w = a["figures"]["wind"]
    assert w["ci95"]["wind_v"][0] <= -5.0 <= w["ci95"]["wind_v"][1], w
    _print(r)
    out = capsys.readouterr().out
    line = next(x for x in out.splitlines() if x.startswith("ambiguous"))
    for m, f in a["figures"].items():
        if not f["converged"]:
            assert f"{m}: its own fit did not converge" in line, line
