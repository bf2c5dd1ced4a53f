"""The exported C flight computer flown inside RocketPy's 6-DoF as its air-brake controller.

Truths that are not ours: RocketPy 1.x (its own 6-DoF equations, LSODA integrator, atmosphere,
gravity, drag interpolation, sensors) and the independent simulator (tests/independent_sim.py);
the C compiler for the structs the harness reads from the exported header. The flight
computer is ``apogee-ctl export-fc`` on models/roro1_airbrakes.toml, built with make and
loaded with ctypes (tests/rocketpy_fc_loop.py); the goal table over both loops is
tests/bench_fc_foreign.py.
"""
from __future__ import annotations

import ctypes
import math
import subprocess

import numpy as np
import pytest

pytest.importorskip("rocketpy")

from independent_sim import Atmosphere as IndependentAir  # noqa: E402
from independent_sim import Hidden, Rocket  # noqa: E402
from rocketpy_fc_loop import (ROCKET, ROCKET_FILE, Board, FlightComputerC, Instruments, Reading, _c_structs,  # noqa: E402
                              brake_table, export_library, fly_independent_fc, fly_rocketpy_fc, reversals)

pytestmark = pytest.mark.slow     # long: flown in full with `-m slow`

TARGET = 3048.0


@pytest.fixture(scope="module")
def fc(tmp_path_factory):
    """The flight computer as a user builds it (export-fc, make), loaded with ctypes."""
    return FlightComputerC(export_library(tmp_path_factory.mktemp("fc") / "export", target=TARGET))


@pytest.fixture(scope="module")
def nominal(fc):
    """One nominal RocketPy flight (seed 0) with the readings the instruments were made from."""
    trace = []
    return fly_rocketpy_fc(fc, seed=0, target=TARGET, trace=trace), trace


def _no_brakes(time, sampling_rate, state, state_history, observed_variables, air_brakes):
    air_brakes.deployment_level = 0.0


def test_the_truths_rocket_is_the_rocket_files():
    """Reference: models/roro1_airbrakes.toml: the truths' rocket read from it is the independent
    simulator's own description, and RocketPy's rocket built from it has the file's radius, nose,
    fins, motor position and plates (the brakes' reference area the body's cross-section)."""
    import rocketpy_sim as rs
    from apogee_ctl import load_rocket
    cfg = load_rocket(ROCKET_FILE)
    assert ROCKET == Rocket()
    rk, ab = rs.build_rocket(_no_brakes, 20.0, rocket=ROCKET)
    (nose, _), (fins, fins_at) = rk.aerodynamic_surfaces
    assert rk.radius == pytest.approx(cfg.body.diameter_m / 2) and rk.motor_position == cfg.motor.nozzle_position_m
    assert (nose.length, nose.kind) == (cfg.nose.length_m, cfg.nose.shape)
    f = cfg.fins
    assert (fins.n, fins.root_chord, fins.tip_chord, fins.span, fins.sweep_angle) == \
        (f.count, f.root_chord_m, f.tip_chord_m, f.span_m, f.sweep_deg)
    assert fins_at[2] == f.position_m
    assert ab.reference_area == pytest.approx(math.pi * cfg.body.diameter_m ** 2 / 4)
    b = cfg.air_brakes   # full deployment at low Mach: n A C_D0 f_bl / A_ref with f_bl = 0.90
    assert ab.drag_coefficient(1.0, 0.3) == pytest.approx(
        b.count * b.width_m * b.height_m * b.cd0 * 0.90 * math.sin(math.radians(b.max_angle_deg)) ** 3
        / ab.reference_area, rel=1e-9)


def test_a_files_brake_table_is_handed_to_rocketpy_as_data(tmp_path):
    """Reference: the rocket file's ``[aero] brake_drag_table`` rows: RocketPy's air brakes read
    them back at their points (its own interpolation of the data, to 1e-12), scaled by a hidden
    C_D error x0.8."""
    import rocketpy_sim as rs
    rows = [(0.0, 0.0, 0.0), (0.0, 1.0, 0.0), (0.5, 0.0, 0.3), (0.5, 1.0, 0.4), (1.0, 0.0, 0.6), (1.0, 1.0, 0.7)]
    text = ROCKET_FILE.read_text().replace('file = "motors/', f'file = "{ROCKET_FILE.parent}/motors/').replace(
        "[aero]\n", "[aero]\nbrake_drag_table = " + str([list(r) for r in rows]) + "\n", 1)
    path = tmp_path / "r.toml"
    path.write_text(text)
    table = brake_table(Hidden(brake_cd0_scale=0.8), path)
    assert table == [[lv, m, 0.8 * cd] for lv, m, cd in rows]
    _, ab = rs.build_rocket(_no_brakes, 20.0, brake_table=table)
    for lv, m, cd in rows[2:]:
        assert abs(ab.drag_coefficient(lv, m) - 0.8 * cd) < 1e-12


def test_the_structs_read_from_the_header_are_the_compilers(fc, tmp_path):
    """Reference: the C compiler's ``sizeof`` and ``offsetof`` of every field of ``apc_sample``
    and ``apc_status_t`` in the exported header; the ctypes structs must agree exactly."""
    folder = fc.path.parent
    lines = ['#include <stdio.h>', '#include <stddef.h>', '#include "apc_fc.h"', "int main(void) {"]
    for struct, ct in (("apc_sample", fc.Sample), ("apc_status_t", fc.Status)):
        lines.append(f'printf("{struct} %zu\\n", sizeof({struct}));')
        for name, _ in ct._fields_:
            lines.append(f'printf("{struct}.{name} %zu\\n", offsetof({struct}, {name}));')
    (tmp_path / "sizes.c").write_text("\n".join(lines + ["return 0; }", ""]))
    subprocess.run(["cc", "-I", str(folder), str(tmp_path / "sizes.c"), "-o", str(tmp_path / "sizes")], check=True)
    out = dict(ln.rsplit(" ", 1) for ln in subprocess.run([str(tmp_path / "sizes")], capture_output=True, text=True,
                                                          check=True).stdout.split("\n") if ln)
    for struct, ct in (("apc_sample", fc.Sample), ("apc_status_t", fc.Status)):
        assert int(out[struct]) == ctypes.sizeof(ct)
        for name, _ in ct._fields_:
            assert int(out[f"{struct}.{name}"]) == getattr(ct, name).offset, (struct, name)


def test_a_sample_field_the_instruments_do_not_fill_is_named(fc):
    """Reference: the header declares the sample; a field added there (as a static pressure
    would be) is read from it, and stepping without a value for it is an error naming it."""
    header = ("typedef struct {\n apc_real t_s; /* s */\n apc_real baro_m, static_x_pa;\n int flags[APC_NF];\n"
              " unsigned int code;\n} apc_sample;")
    structs, real = _c_structs(header, "typedef float apc_real;\n#define APC_NF 2  /* flags */\n")
    assert [n for n, _ in structs["apc_sample"]] == ["t_s", "baro_m", "static_x_pa", "flags", "code"]
    assert real is ctypes.c_float and structs["apc_sample"][3][1]._length_ == 2
    assert structs["apc_sample"][4][1] is ctypes.c_uint
    probe = FlightComputerC.__new__(FlightComputerC)
    probe.sample_fields, probe._sample = fc.sample_fields + ("static_x_pa",), fc.Sample()
    with pytest.raises(KeyError, match="static_x_pa"):
        probe.step({n: 0.0 for n in fc.sample_fields}, 0.05)


def test_rocketpys_instruments_read_its_own_forces_and_the_pad(nominal):
    """Reference: RocketPy's own flight of the brakes-shut rocket: until the brakes first open,
    the accelerometer's axial specific force equals RocketPy's post-processed (net thrust -
    axial aerodynamic force) / mass within 0.1 m/s^2 + 0.2 % (its sensor and its post-processing
    evaluate the same equations at different points); at ignition, at rest on the rail, it reads
    g sin(84 deg) with g at the pad (9.7486 m/s^2, the normal gravity of latitude 33 deg and
    RocketPy's differ by < 0.02 m/s^2), the pad pressure 86 kPa and the rail's 84 deg; RocketPy
    calls the controller every 1/20 s from ignition (to 1e-9 s)."""
    import rocketpy_sim as rs
    _, trace = nominal
    r0 = trace[0]
    g_pad = 9.80665 * (6.371e6 / (6.371e6 + 1400.0)) ** 2
    assert r0.t_s == 0.0 and r0.z_m == 0.0 and r0.brake_rad == 0.0
    assert abs(r0.accel_mps2 - g_pad * math.sin(math.radians(84.0))) < 0.02
    assert abs(r0.pressure_Pa - 86000.0) < 50.0          # the sensor sits ~0.1 m above the rail's foot
    assert abs(math.degrees(r0.elev_rad) - 84.0) < 1e-6
    t = np.array([r.t_s for r in trace])                  # RocketPy called its controller every 50 ms from ignition
    assert np.allclose(t, 0.05 * np.arange(len(t)), atol=1e-9)

    rk, _ = rs.build_rocket(_no_brakes, 20.0)
    fl = rs.launch(rk, rs.environment())
    opened = next(k for k, r in enumerate(trace) if r.brake_rad > 0)
    assert trace[opened].t_s > 3.6                        # the plates open after burnout (locked in boost)
    for r in trace[1:opened]:
        f = (fl.net_thrust(r.t_s) - fl.aerodynamic_drag(r.t_s)) / fl.rocket.total_mass(r.t_s)
        assert abs(r.accel_mps2 - f) < 0.1 + 0.002 * abs(f), (r.t_s, r.accel_mps2, f)


def test_the_c_flight_computer_hits_the_target_in_rocketpys_loop(nominal):
    """Reference: RocketPy's apogee of the nominal rocket with the C flight computer as its
    air-brake controller at 20 Hz (seed 0: 1 m baro and 0.3 m/s^2 accelerometer noise, 2 s on the
    pad); tolerance 3 m (0.1 % of the target: the goal is a p95 of 1.5 m, a seed's miss is
    within twice it; measured -0.7 m). RocketPy's brakes-shut apogee is ~300 m above the target
    (3350 m), so the brakes did the work: they opened past 20 deg."""
    flight, _ = nominal
    assert abs(flight.miss_m) < 3.0, flight
    assert math.degrees(flight.commands_rad.max()) > 20.0
    assert flight.status["fallbacks"] == 0 and flight.status["mode"] == 0
    assert flight.apogee_altimeter_m < flight.apogee_m    # the day (35 C at the pad) is warmer than the standard


def test_the_c_flight_computer_hits_the_target_in_the_independent_loop(fc):
    """Reference: the independent simulator's apogee with the same library and instruments
    (seed 0); tolerance 4 m (0.13 % of the target; measured -2.4 m: the 20 Hz launch detection
    costs 2-4 m in this truth, which starts the boost filter late)."""
    flight = fly_independent_fc(fc, seed=0, target=TARGET)
    assert abs(flight.miss_m) < 4.0, flight
    assert math.degrees(flight.commands_rad.max()) > 20.0


def test_the_file_air_barometer_reads_the_true_height_on_the_files_day():
    """Reference: the independent simulator's troposphere (its own hydrostatic law from the
    rocket file's 35 C, 86 kPa pad): a board converting its pressure with the rocket file's air,
    zeroed on the pad, reads the true height up to 4 km within z^2 / R_earth + 0.1 m (the file's
    air has gravity falling with height, the independent troposphere holds the pad's: their
    heights part by ~z^2 / R_earth, 2.6 m at 4 km); a standard-atmosphere altimeter zeroed on the pad reads 0 there and,
    on this hot day, ~9 % low aloft (the ratio of the standard's 278 K at 1.4 km to 308 K)."""
    air = IndependentAir(Rocket())
    p_pad = air.state(0.0)[2]
    file_board = Board(Instruments(baro="file", baro_sigma_Pa=0.0), 0, 20.0, p_pad)
    std_board = Board(Instruments(baro="standard", baro_sigma_Pa=0.0), 0, 20.0, p_pad)
    for z in (0.0, 500.0, 2000.0, 4000.0):
        r = Reading(0.0, z, air.state(z)[2], 0.0, 1.0, 0.0)
        assert abs(file_board.sample(r, 0.0)["baro_m"] - z) < z * z / 6.371e6 + 0.1, z
        h = std_board.sample(r, 0.0)["baro_m"]
        assert (abs(h) < 1e-6) if z == 0 else (0.88 < h / z < 0.93), (z, h)


def test_a_lagged_barometer_follows_a_step_as_a_first_order_filter():
    """Reference: the analytic first-order step response 1 - exp(-t/tau): 0.2 s lag, 20 Hz,
    after 4 samples (0.2 s) 63.2 % of a 100 Pa step (exact at the samples)."""
    b = Board(Instruments(baro="standard", baro_sigma_Pa=0.0, baro_lag_s=0.2), 0, 20.0, 86000.0)
    b.sample(Reading(0.0, 0.0, 86000.0, 0.0, 1.0, 0.0), 0.0)
    for k in range(4):
        s = b.sample(Reading(0.0, 0.0, 85900.0, 0.0, 1.0, 0.0), 0.05 * (k + 1))
    assert abs((86000.0 - s["pressure_pa"]) - 100.0 * (1 - math.exp(-1.0))) < 1e-9


def test_departures_a_loop_cannot_fly_are_refused():
    """Reference: the loops' own scope: brakes move as commanded (no actuator lag) and the
    sensors' departures belong to the instruments, so such a Hidden is an error, not ignored."""
    with pytest.raises(ValueError, match="brake_lag_s"):
        fly_rocketpy_fc(None, Hidden(brake_lag_s=0.1))
    with pytest.raises(ValueError, match="accel_bias"):
        fly_independent_fc(None, Hidden(accel_bias=0.3))
    with pytest.raises(ValueError, match="baro"):
        Instruments(baro="pressure")


def test_reversals_count_changes_of_direction():
    """Reference: hand count: up, up, down, hold, up = 2 reversals (a hold is no move)."""
    assert reversals([0.0, 0.1, 0.2, 0.1, 0.1, 0.3]) == 2


AIRFRAME = {"drag x1.08": Hidden(drag_scale=1.08), "drag x0.92": Hidden(drag_scale=0.92),
            "brake C_D x0.8": Hidden(brake_cd0_scale=0.8), "thrust x0.96": Hidden(thrust_scale=0.96),
            "mass x1.05": Hidden(mass_scale=1.05)}


@pytest.mark.slow
@pytest.mark.parametrize("case", list(AIRFRAME))
def test_airframe_errors_in_rocketpys_loop(fc, case):
    """Reference: RocketPy's apogee, the rocket flown with the case's airframe error the flight
    computer does not know, 3 noise seeds; tolerance the goal's 5 m on every seed (the EKF
    estimates drag and brake scales in the coast)."""
    err = np.array([fly_rocketpy_fc(fc, AIRFRAME[case], seed=k, target=TARGET).miss_m for k in range(3)])
    assert np.max(np.abs(err)) < 5.0, err
