"""Tabulated inputs reach compiled code as data: a thrust curve's rows are a lookup table, not code.

References: the exact integral of a piecewise-linear curve from SciPy's adaptive quadrature
(``scipy.integrate.quad`` with the knots as break points, to 1e-9 relative) and NumPy's
``np.interp`` for the curve itself (to 1e-12); the flight of a curve resampled onto many more
rows through its own knots (the same piecewise-linear thrust, so the same flight) must reach the
apogee of the file's curve to 1 mm.
"""
from __future__ import annotations

import dataclasses

import casadi as ca
import numpy as np
import pytest
from scipy.integrate import quad

from apogee_ctl import FlightModel, load_rocket
from apogee_ctl.model.dynamics import build_motor
from apogee_ctl.model.motor import Motor
from apogee_ctl.model.simulate import simulate
from apogee_ctl.numerics._math import integral_clamped, interp_clamped
from conftest import MODELS


def _curve(n, seed=0):
    rng = np.random.default_rng(seed)
    t = np.concatenate([[0.0], np.cumsum(rng.uniform(0.5, 1.5, n - 1))])
    t *= 3.0 / t[-1]
    f = 1000.0 + 300.0 * np.sin(3 * t) + rng.uniform(-50, 50, n)
    f[-1] = 0.0
    return t, f


def _functions(n):
    t, f = _curve(n)
    cum = np.concatenate([[0.0], np.cumsum(0.5 * (f[1:] + f[:-1]) * np.diff(t))])
    x = ca.SX.sym("t")
    fn = ca.Function("lookups", [x], [interp_clamped(x, t, f), integral_clamped(x, t, f, cum)])
    return t, f, fn


def test_lookup_code_does_not_grow_with_rows():
    """The compiled lookup of a 20,000-row curve has as many instructions as a 20-row one's
    (the rows are data); its values are the curve (np.interp, 1e-12) and its exact integral
    (trapezoid + scipy quad, 1e-9 relative), held at the ends."""
    sizes = {}
    for n in (20, 20_000):
        t, f, fn = _functions(n)
        sizes[n] = fn.n_instructions()
        for v in np.concatenate([[-1.0, 0.0, 3.0, 4.0], np.random.default_rng(1).uniform(0, 3, 40), t[[1, n // 2]]]):
            y, integral = (float(a) for a in fn(v))
            assert y == pytest.approx(np.interp(v, t, f), abs=1e-12 * 1300)
            ref = _piecewise_integral(t, f, min(max(v, 0.0), 3.0))
            assert integral == pytest.approx(ref, rel=1e-9, abs=1e-9)
    assert sizes[20] == sizes[20_000]


def _piecewise_integral(t, f, hi):
    """The integral of ``np.interp(s, t, f)`` from 0 to ``hi``: NumPy's trapezoid rule over the
    whole segments (exact for linear segments) and scipy ``quad`` over the partial one (a
    reference independent of the lookup's formula)."""
    k = np.searchsorted(t, hi, side="right") - 1
    whole = np.trapezoid(f[: k + 1], t[: k + 1]) if k > 0 else 0.0
    if k >= t.size - 1:
        return whole
    return whole + quad(lambda s: np.interp(s, t, f), t[k], hi)[0]


def test_motor_mass_and_thrust_are_lookups():
    """Motor.thrust and Motor.propellant_mass for a symbol are table lookups: the same instruction
    count for the shipped curve and for the curve resampled onto 5,000 rows; propellant left at
    burnout 0 and at ignition the file's mass (1e-12 kg)."""
    cfg = load_rocket(MODELS / "calisto.toml")
    motor = build_motor(cfg)
    long = _resampled(motor, 5000)
    x = ca.SX.sym("t")
    counts = []
    for m in (motor, long):
        fn = ca.Function("m", [x], [m.thrust(x), m.propellant_mass(x)])
        counts.append(fn.n_instructions())
        assert float(fn(m.burn_time_s)[1]) == pytest.approx(0.0, abs=1e-12)
        assert float(fn(0.0)[1]) == pytest.approx(m.propellant_mass_kg, abs=1e-12)
        assert float(fn(1.234)[0]) == pytest.approx(float(np.interp(1.234, m.eng.time_s, m.eng.thrust_N)), rel=1e-12)
    assert counts[0] == counts[1]


def _resampled(motor, n):
    t, f = np.asarray(motor.eng.time_s), np.asarray(motor.eng.thrust_N)
    tt = np.union1d(t, np.linspace(t[0], t[-1], n - t.size + 2))
    eng = dataclasses.replace(motor.eng, time_s=tuple(tt), thrust_N=tuple(np.interp(tt, t, f)))
    return Motor(eng, motor.grain, motor.thrust_scale)


@pytest.mark.slow   # (long arrays as data, same numbers: the test below)
def test_long_curve_flies_the_file_curves_apogee(tmp_path):
    """Calisto with its motor's curve resampled onto 20,000 rows through the file's knots (the same
    thrust) reaches the apogee of the file's curve to 1 mm and burns out at the same time."""
    cfg = load_rocket(MODELS / "calisto.toml")
    motor = build_motor(cfg)
    long = _resampled(motor, 20_000)
    path = tmp_path / "long.eng"
    rows = "".join(f"{a:.12f} {b:.12f}\n" for a, b in zip(long.eng.time_s, long.eng.thrust_N))
    path.write_text(f"; resampled\nLong {motor.eng.diameter_m * 1e3:.1f} 757 0 {motor.eng.propellant_mass_kg} "
                    f"{motor.eng.total_mass_kg} X\n{rows}")
    cfg_long = dataclasses.replace(cfg, motor=dataclasses.replace(cfg.motor, file=str(path)))
    ref, res = simulate(FlightModel.from_config(cfg)), simulate(FlightModel.from_config(cfg_long))
    assert len(FlightModel.from_config(cfg_long).motor.eng.time_s) >= 20_000
    assert abs(res.apogee_agl_m - ref.apogee_agl_m) < 1e-3
    assert abs(res.t_apogee_s - ref.t_apogee_s) < 1e-6


def test_long_arrays_leave_the_c_source_and_give_the_same_numbers(tmp_path):
    """Reference: the same generated function compiled from CasADi's own source. A 20,000-row
    table's numbers move into binary files the assembler includes (the compiler never parses
    them), and the library computes the same values bit for bit at 1001 points."""
    import shutil
    import subprocess
    import sys

    import casadi as ca
    import numpy as np
    import pytest

    from apogee_ctl.numerics.compiled import tables_as_data
    if not sys.platform.startswith("linux") or shutil.which("gcc") is None:
        pytest.skip("needs gcc on an ELF platform")
    x = ca.SX.sym("x")
    xs = np.linspace(0.0, 1.0, 20000)
    f = ca.interpolant("F", "linear", [xs.tolist()], np.sin(7.3 * xs).tolist())
    g = ca.Function("g", [x], [f(x) * 2 + f(x * 0.5)])
    cg = ca.CodeGenerator("g.c", {"with_header": False})
    cg.add(g)
    cg.generate(str(tmp_path) + "/")
    shutil.copy(tmp_path / "g.c", tmp_path / "plain.c")
    assert tables_as_data(tmp_path / "g.c") == 2
    assert (tmp_path / "g.c").stat().st_size < 0.05 * (tmp_path / "plain.c").stat().st_size
    libs = {}
    for c in ("g.c", "plain.c"):
        so = tmp_path / (c + ".so")
        subprocess.run(["gcc", "-O2", "-fPIC", "-shared", str(tmp_path / c), "-o", str(so)], check=True, capture_output=True)
        libs[c] = ca.external("g", str(so))
    for t in np.linspace(-0.1, 1.1, 1001):
        assert float(libs["g.c"](t)) == float(libs["plain.c"](t))
