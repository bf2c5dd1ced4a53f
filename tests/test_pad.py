"""The pad as a calibration and a check of the inputs' units, in Python and in the generated C.

References: the rest reading of an accelerometer on a rail at elevation e, ``g sin(e)`` along the
body axis (statics; the model's own ``g(0)``), a barometer zeroed on the pad reading 0 at rest, and
the units a firmware engineer may get wrong (g for m/s^2, gravity removed, a height above sea
level, degrees for radians, milliseconds for seconds), each as the value it reads on a RORO1 pad
(84 deg rail, 1400 m site). Each trap must set its own bit of the configuration error, keep the
brakes shut and never detect a launch it cannot fly; the C flight computer must give the same
codes and texts (``apc_status()->config_error``, ``apc_config_text``) as the Python one.
"""
from __future__ import annotations

import math
import re
import shutil
from pathlib import Path

import numpy as np
import pytest

from apogee_ctl.control.pad import CONFIG_ERRORS, PadSettings, config_text, pad_pressure_error
from apogee_ctl.flight.computer import FlightComputer
from apogee_ctl.flight.sensors import Sample

DT = 0.05
PAD_N = 60                     #: 3 s at rest at 20 Hz
needs_cc = pytest.mark.skipif(shutil.which("make") is None or shutil.which("cc") is None, reason="needs make and cc")
HEADER = Path(__file__).resolve().parents[1] / "apogee_ctl" / "fc_export" / "c" / "apc_fc.h"


def _rest(model):
    g0 = float(model.atmosphere.gravity(0.0))
    rail = math.radians(model.cfg.site.rail_angle_deg)
    return g0, rail, g0 * math.sin(rail)


def _pad_stream(model, seed=0, bias=0.3, baro_offset=0.0, accel=lambda a: a, baro=lambda b: b,
                elev=lambda e: e, dt=DT, n=PAD_N):
    """Pad samples (t, baro, accel, elev, dt) with noise 1 m, 0.3 m/s^2, 0.3 deg, then 20 boost-like
    samples at 5 g (the ignition)."""
    g0, rail, rest = _rest(model)
    rng = np.random.default_rng(seed)
    out = []
    for k in range(n):
        out.append((-(n - k) * DT, baro(baro_offset + rng.normal(0, 1.0)), accel(rest + bias + rng.normal(0, 0.3)),
                    elev(rail + rng.normal(0, math.radians(0.3))), dt))
    for k in range(20):
        out.append((k * DT, baro(baro_offset + 0.5 * 40 * (k * DT) ** 2), accel(5 * g0 + bias), elev(rail), dt))
    return out


def _fly_python(model, stream, feedback=None):
    fc = FlightComputer(model)
    locked = []
    for i, (t, b, a, e, dt) in enumerate(stream):
        fc.make_step(Sample(t, dt, b, a, e, np.zeros(3)), None if feedback is None else feedback(i))
        locked.append(fc.locked)
    return fc, locked


def test_the_pad_calibrates_the_accelerometer_bias_and_the_barometer_zero(roro1_ab):
    """Reference: the rest reading g sin(84 deg) and a true bias of 0.3 m/s^2, a barometer reading
    12 m at rest. Learnt from 3 s of samples (noise 0.3 m/s^2, 1 m; the means weighted over 2 s):
    the bias within 0.1 m/s^2 (3 sigma of a 2 s mean), the zero within 0.7 m; no configuration
    error; the launch found at the first 5 g sample, the boost filter's height starting at 0."""
    fc, locked = _fly_python(roro1_ab, _pad_stream(roro1_ab, bias=0.3, baro_offset=12.0))
    rep = fc.pad.report()
    assert rep["calibrated"] and fc.config_error == 0 and rep["config_text"] == "ok"
    assert abs(rep["accel_bias_mps2"] - 0.3) < 0.1
    assert abs(rep["baro_zero_m"] - 12.0) < 0.7
    assert 0.15 < rep["accel_sigma_mps2"] < 0.45 and 0.5 < rep["baro_sigma_m"] < 1.5
    assert fc.phase == "boost" and abs(fc.t_launch) <= DT
    assert abs(fc.boost.x[0]) < 20.0 and all(locked)


def test_too_short_a_pad_flies_uncalibrated_and_says_so(roro1_ab):
    """Reference: the rule of PadCalibration.launch: fewer than ``min_s`` (1 s) of rest samples
    give no calibration (bias 0, zero 0) and no error: a flight started at the ignition."""
    fc, _ = _fly_python(roro1_ab, _pad_stream(roro1_ab, n=10))
    assert not fc.pad.calibrated and fc.config_error == 0 and fc.pad.bias_mps2 == 0.0 and fc.phase == "boost"


#: trap -> (the stream's changes, the brake feedback of step i (None: no servo feedback), the bit)
TRAPS = {
    "accelerometer in g": ({"accel": lambda a: a / 9.80665}, None, 1),
    "accelerometer with gravity removed": ({"accel": lambda a: a - 9.8}, None, 1),
    "barometer above sea level": ({"baro": lambda b: b + 1400.0}, None, 2),
    "elevation in degrees": ({"elev": math.degrees}, None, 4),
    "brake feedback in degrees": ({}, lambda i: 0.0 if i < PAD_N + 5 else 8.0, 8),
    "dt in milliseconds": ({"dt": 50.0}, None, 16),
}


@pytest.mark.parametrize("trap", list(TRAPS))
def test_each_unit_trap_is_refused_and_keeps_the_brakes_shut(roro1_ab, trap):
    """Reference: the values each mistake reads on the pad (module docstring). Each sets its own
    bit (and only it), the brakes stay locked at every step, and an accelerometer in g never
    detects the launch (5 g reads 49 m/s^2: under 2 g)."""
    changes, feedback, bit = TRAPS[trap]
    fc, locked = _fly_python(roro1_ab, _pad_stream(roro1_ab, **changes), feedback)
    assert fc.config_error == bit, config_text(fc.config_error)
    assert config_text(bit) == CONFIG_ERRORS[bit][1]
    assert all(locked)
    if trap == "accelerometer in g":
        assert fc.phase == "pad"


def test_a_pressure_far_from_the_files_pad_pressure_is_refused():
    """Reference: 86 kPa at a 1400 m pad; the same in hPa (860), kPa (86), the standard sea level
    (101.3 kPa, 18 % off) are refused, 5 % off accepted (10 % tolerance); NaN is not checked."""
    pad = 86000.0
    assert pad_pressure_error(pad * 1.05, pad) == 0 and pad_pressure_error(float("nan"), pad) == 0
    for wrong in (860.0, 86.0, 101325.0):
        assert pad_pressure_error(wrong, pad) == 32
    assert PadSettings().pressure_rel_tol == 0.1


def test_the_header_states_the_same_codes_and_texts_as_python():
    """Reference: control.pad.CONFIG_ERRORS; the header's enum apc_config_error has one entry per bit."""
    enum = dict((int(v), n) for n, v in re.findall(r"(APC_CFG_\w+) = (\d+)", HEADER.read_text()))
    assert sorted(enum) == sorted(CONFIG_ERRORS)
    for bit, (name, _) in CONFIG_ERRORS.items():
        assert enum[bit] == "APC_CFG_" + name.upper()


def test_a_missing_elevation_is_counted_and_the_barometer_kept(roro1_ab):
    """Reference: the 6-DoF truth of one dispersed flight with the attitude reference giving NaN
    throughout. Each sample without an elevation is counted (every one of the flight's calls,
    the pad's included), the barometer stays alive (the rail's elevation, then the filter's own
    flight path, stand in) and the flight ends within 5 m of the target."""
    import dataclasses

    import apogee_ctl.flight.sensors as sensors
    from apogee_ctl.flight import dispersed_samples, fly, make_controller
    p = dispersed_samples(roro1_ab, 8, 3)[1]
    orig = sensors.Sensors.make_step
    mp = pytest.MonkeyPatch()
    mp.setattr(sensors.Sensors, "make_step", lambda self, *a: dataclasses.replace(orig(self, *a), elevation_rad=math.nan))
    try:
        fl = fly(roro1_ab, p, make_controller("mpc", roro1_ab, 3048.0), 3048.0, 20.0, seed=[3, 1])
    finally:
        mp.undo()
    from apogee_ctl.flight.loop import PAD_S, pad_times
    calls = len(fl.log["t"]) + len(pad_times(PAD_S, 20.0))
    assert fl.account["counts"]["elevation_missing"] == calls
    assert fl.account["sensors"]["baro"] == "ok" and not fl.account["faults_seen"]
    assert abs(fl.error_m) < 5.0


@needs_cc
@pytest.mark.parametrize("trap", list(TRAPS))
def test_the_c_flight_computer_refuses_each_trap_as_python_does(roro1_ab, trap):
    """Reference: the Python flight computer on the same samples: the same configuration error,
    the same text from apc_config_text, the brakes locked (command 0) at every step; and on a
    clean pad the same calibration (bias and zero to 1e-9)."""
    from apogee_ctl.fc_export.sil import load_library
    lib = load_library(roro1_ab)
    changes, feedback, bit = TRAPS[trap]
    for stream, want in ((_pad_stream(roro1_ab, **changes), bit), (_pad_stream(roro1_ab, baro_offset=12.0), 0)):
        fc, _ = _fly_python(roro1_ab, stream, feedback if want else None)
        lib.init()
        cmds = []
        for i, (t, b, a, e, dt) in enumerate(stream):
            fb = feedback(i) if (feedback and want) else math.nan
            cmds.append(lib.step(t, b, a, e, dt, fb))
            assert lib.status.locked == 1
        assert lib.status.config_error == fc.config_error == want
        assert lib.config_text() == config_text(want) and max(cmds) == 0.0
        if want == 0:
            assert lib.status.pad_calibrated == 1
            assert abs(lib.status.accel_bias_mps2 - fc.pad.bias_mps2) < 1e-9
            assert abs(lib.status.baro_zero_m - fc.pad.baro_zero_m) < 1e-9
    assert lib.lib.apc_pad_pressure_error(860.0, 86000.0) == 32 == pad_pressure_error(860.0, 86000.0)


def _launch_stream(model, phase_s, gap_lost=0):
    """A clean pad (as :func:`_pad_stream`), then samples of the nominal specific thrust from an
    ignition ``phase_s`` after the last pad sample's time plus ``gap_lost`` lost periods (the
    first ``gap_lost`` samples after the pad missing), the rail's weight holding it below."""
    from apogee_ctl.control.estimator import specific_thrust
    thrust = specific_thrust(model)
    g0, rail, rest = _rest(model)
    pad = _pad_stream(model, bias=0.0)[:PAD_N]
    t_ign = pad[-1][0] + phase_s
    out = list(pad)
    for k in range(1, 21):
        t = pad[-1][0] + k * DT
        a = max(float(thrust(t - t_ign)), rest) if t > t_ign else rest
        out.append((t, 0.0, a if k > gap_lost else math.nan, rail, DT))
    return out, t_ign


@pytest.mark.parametrize("phase_s, gap_lost", [(0.002, 0), (0.03, 0), (0.049, 0), (0.03, 2)])
def test_the_ignition_is_dated_on_the_thrust_rise(roro1_ab, phase_s, gap_lost):
    """Reference: samples of the nominal specific thrust (the motor file's curve over the
    rocket's mass, held by the rail at g sin(84 deg) until it exceeds it) from a known ignition;
    the first sample above 2 g dates it to 1 ms (the curve inverted; the noiseless pad's
    calibration) whether the ignition is early or late in the period or samples were lost after
    it, and the boost filter starts from the climb on the rail since: within 5 % of the
    trapezoid of (a_T - g sin(e)) sin(e) on a 0.1 ms grid."""
    from apogee_ctl.control.estimator import specific_thrust
    stream, t_ign = _launch_stream(roro1_ab, phase_s, gap_lost)
    fc = FlightComputer(roro1_ab)
    g0, rail, rest = _rest(roro1_ab)
    for t, b, a, e, dt in stream:
        fc.make_step(Sample(t, dt, b, a, e, np.zeros(3)))
        if fc.phase == "boost":
            t_launch_sample = t
            break
    assert abs(fc.t_launch - t_ign) < 1e-3, (fc.t_launch, t_ign)
    thrust = specific_thrust(roro1_ab)
    tt = np.arange(0.0, t_launch_sample - t_ign, 1e-4)
    acc = np.maximum(np.array([float(thrust(x)) for x in tt]) - rest, 0.0) * math.sin(rail)
    v = float(np.sum(0.5 * (acc[1:] + acc[:-1]) * np.diff(tt)))
    assert abs(fc.boost.x[1] - v) < 0.05 * v + 0.01, (fc.boost.x[1], v)


@needs_cc
@pytest.mark.parametrize("phase_s, gap_lost", [(0.002, 0), (0.03, 2)])
def test_the_c_flight_computer_dates_the_ignition_as_python_does(roro1_ab, phase_s, gap_lost):
    """Reference: the Python flight computer on the same samples (the nominal thrust's rise after
    a clean pad, samples lost after the ignition): the same dated ignition and the same boost
    filter's state at every step to 1e-9."""
    from apogee_ctl.fc_export.sil import load_library
    lib = load_library(roro1_ab)
    stream, _ = _launch_stream(roro1_ab, phase_s, gap_lost)
    fc = FlightComputer(roro1_ab)
    lib.init()
    for t, b, a, e, dt in stream:
        fc.make_step(Sample(t, dt, b, a, e, np.zeros(3)))
        lib.step(t, b, a, e, dt)
        assert np.max(np.abs(np.array(lib.status.boost_x[:]) - fc.boost.x)) < 1e-9, t
    assert fc.phase == "boost" and abs(lib.status.t_launch_s - fc.t_launch) < 1e-9
