"""Benchmark figures of the generated C flight computer, each beside its Python baseline.

- one closed-loop NMPC flight at 20 Hz (RORO1 with air brakes, a dispersed flight with sensor
  noise): the Python flight computer in the Python loop against the whole loop in C, and the C
  flight computer's step time (median, max over the flight);
- the open-loop flight from the pad to apogee in one compiled call (``OpenFlight``) against
  :func:`~apogee_ctl.model.simulate.simulate` and against RocketPy when installed;
- a closed-loop study of dispersed flights with ``fc="c"`` on the local processes;
- the library's code size and static RAM (``size``) for both precisions, on this host and, when
  ``arm-none-eabi-gcc`` is installed, for a Cortex-M4F.
"""
from __future__ import annotations

import shutil
import statistics
import subprocess
import tempfile
from pathlib import Path

import numpy as np

from apogee_ctl.model.config import load_rocket
from apogee_ctl.constants import TARGET_APOGEE_AGL_M
from apogee_ctl.model.dynamics import FlightModel
from apogee_ctl.fc_export.loop import OpenFlight, fly_loop, study_library_path
from apogee_ctl.flight import StudyOptions, dispersed_samples, fly, make_controller, run_study
from apogee_ctl.model.shipped import models_dir
from apogee_ctl.model.simulate import simulate

__all__ = ["TARGET_M", "CORTEX_M4F", "library_sizes", "cortex_m4f_sizes", "fc_figures", "format_fc"]

TARGET_M = TARGET_APOGEE_AGL_M
CORTEX_M4F = "-Os -mcpu=cortex-m4 -mthumb -mfloat-abi=hard -mfpu=fpv4-sp-d16"


def _ms(ts) -> float:
    return 1e3 * statistics.median(ts)


def library_sizes(lib: Path, size: str = "size") -> dict:
    """``.text``, ``.data``, ``.bss`` [bytes] summed over a static library's objects."""
    res = subprocess.run([size, "-t", str(lib)], capture_output=True, text=True, check=True)
    text, data, bss = (int(v) for v in res.stdout.strip().splitlines()[-1].split()[:3])
    return {"text_B": text, "data_B": data, "bss_B": bss, "static_ram_B": data + bss}


def cortex_m4f_sizes(folder: Path) -> dict | None:
    """Sizes of the flight computer in ``folder`` cross-compiled for a Cortex-M4F (None without
    ``arm-none-eabi-gcc``)."""
    if shutil.which("arm-none-eabi-gcc") is None:
        return None
    with tempfile.TemporaryDirectory() as tmp:
        for f in ("apc_casadi.c", "apc_casadi.h", "apc_constants.h", "apc_fc.c", "apc_fc.h", "Makefile"):
            shutil.copy(folder / f, Path(tmp) / f)
        subprocess.run(["make", "-j2", "lib", "CC=arm-none-eabi-gcc", "AR=arm-none-eabi-ar", "PIC=", f"CFLAGS={CORTEX_M4F}"],
                       cwd=tmp, capture_output=True, text=True, check=True)
        out = library_sizes(Path(tmp) / "libapc_fc.a", "arm-none-eabi-size")
    out["cflags"] = CORTEX_M4F
    return out


def fc_figures(quick: bool = False, main_model=None, rocketpy_flight=None, pair=None, log=print) -> dict:
    """Measure the figures of the module docstring; ``rocketpy_flight`` (a callable flying
    RocketPy's Calisto) and ``pair`` (:func:`apogee_ctl.bench.bench.pair`) come from the bench."""
    out: dict = {}
    roro = models_dir() / "roro1_airbrakes.toml"
    model = FlightModel.from_config(load_rocket(roro))
    p = dispersed_samples(model, 8, 3)[1]
    log("C flight computer: building (cached after the first run) ...")
    for prec in ("float64", "float32"):
        folder = study_library_path(model, TARGET_M, 20.0, prec).parent
        out[f"host_{prec}"] = library_sizes(folder / "libapc_fc.a")
        if prec == "float32" and not quick:
            log("C flight computer: cross-compiling for a Cortex-M4F ...")
            try:
                out["cortex_m4f_float32"] = cortex_m4f_sizes(folder)
            except subprocess.CalledProcessError as exc:
                out["cortex_m4f_float32"] = {"error": exc.stderr[-300:]}
    log("closed-loop flights at 20 Hz: Python flight computer vs the whole loop in C ...")
    py_reps, c_reps = (1, 3) if quick else (3, 10)
    fly(model, p, make_controller("mpc", model, TARGET_M), TARGET_M, 20.0, seed=[3, 1])   # warm caches
    fly_loop(model, p, TARGET_M, 20.0, seed=[3, 1])
    tp, _, fp, tc, _, fc = pair(lambda: fly(model, p, make_controller("mpc", model, TARGET_M), TARGET_M, 20.0, seed=[3, 1]),
                                py_reps, lambda: fly_loop(model, p, TARGET_M, 20.0, seed=[3, 1]), c_reps)
    out["closed_loop_python_s_median"] = statistics.median(tp)
    out["closed_loop_c_s_median"] = statistics.median(tc)
    out["closed_loop_python_over_c"] = out["closed_loop_python_s_median"] / out["closed_loop_c_s_median"]
    out["closed_loop_apogee_python_m"], out["closed_loop_apogee_c_m"] = fp.apogee_agl_m, fc.apogee_agl_m
    out["c_step_ms_median"] = float(np.median(fc.step_ms))
    out["c_step_ms_max"] = float(np.max(fc.step_ms))
    out["python_step_ms_median"] = float(np.median(fp.step_ms))
    f32 = fly_loop(model, p, TARGET_M, 20.0, seed=[3, 1], precision="float32")
    out["c_float32_step_ms_median"] = float(np.median(f32.step_ms))
    out["c_float32_step_ms_max"] = float(np.max(f32.step_ms))
    out["closed_loop_apogee_c_float32_m"] = f32.apogee_agl_m

    log("open-loop flight in one compiled call ...")
    main = main_model or FlightModel.from_config(load_rocket(roro.parent / "calisto.toml"))
    of = OpenFlight(main)
    of()
    reps = 5 if quick else 50
    to, _, (ap, _), ts, _, res = pair(of, reps, lambda: simulate(main), max(1, reps // 5))
    out["open_loop_rocket"] = main.cfg.name
    out["open_loop_one_call_ms_median"] = _ms(to)
    out["open_loop_simulate_ms_median"] = _ms(ts)
    out["open_loop_simulate_over_one_call"] = _ms(ts) / _ms(to)
    out["open_loop_apogee_one_call_m"], out["open_loop_apogee_simulate_m"] = ap, res.apogee_agl_m
    out["rocketpy_over_open_loop_one_call"] = out["rocketpy_ms_median_beside_one_call"] = None
    if rocketpy_flight is not None:
        to, _, _, tr, _, _ = pair(of, 5 * (1 if quick else 5), rocketpy_flight, 1 if quick else 5)
        out["rocketpy_ms_median_beside_one_call"] = _ms(tr)
        out["open_loop_one_call_ms_median_beside_rocketpy"] = _ms(to)
        out["rocketpy_over_open_loop_one_call"] = _ms(tr) / _ms(to)

    runs = 8 if quick else 500
    log(f"closed-loop study, {runs} dispersed flights, MPC in C (whole loop), 2 processes ...")
    st = run_study(str(roro), runs, 0, StudyOptions(target=TARGET_M, controllers=("mpc", "no_brakes"), fc="c"), workers=2)
    d = st.to_dict()
    out["study_runs"] = runs
    out["study_c_s"] = st.wall_s
    out["study_mean_abs_error_m"] = d.get("mean_abs_error_m")
    out["study_failed"] = d["failed_flights"]
    return out


def format_fc(r: dict) -> list[str]:
    """Printed lines of :func:`fc_figures`."""
    if not r:
        return []
    lines = [f"closed loop 20 Hz (RORO1 + brakes): Python flight computer {r['closed_loop_python_s_median']:.3f} s, "
             f"whole loop in C {r['closed_loop_c_s_median']:.3f} s   ratio {r['closed_loop_python_over_c']:.1f}x   "
             f"apogee {r['closed_loop_apogee_python_m']:.3f} vs {r['closed_loop_apogee_c_m']:.3f} m",
             f"C flight computer step: median {r['c_step_ms_median']:.3f} ms, max {r['c_step_ms_max']:.2f} ms (float32 "
             f"{r['c_float32_step_ms_median']:.3f} / {r['c_float32_step_ms_max']:.2f} ms); Python "
             f"{r['python_step_ms_median']:.3f} ms",
             f"open loop {r['open_loop_rocket']} in one compiled call: {r['open_loop_one_call_ms_median']:.2f} ms, simulate "
             f"{r['open_loop_simulate_ms_median']:.2f} ms ({r['open_loop_simulate_over_one_call']:.1f}x)" + (
                 f", RocketPy {r['rocketpy_ms_median_beside_one_call']:.1f} ms ({r['rocketpy_over_open_loop_one_call']:.0f}x)"
                 if r.get("rocketpy_over_open_loop_one_call") else ""),
             f"closed-loop study {r['study_runs']} flights, MPC in C: {r['study_c_s']:.1f} s on 2 processes"]
    for k in ("host_float64", "host_float32", "cortex_m4f_float32"):
        s = r.get(k)
        if s and "text_B" in s:
            lines.append(f"library {k}: .text {s['text_B']} B, static RAM (.data+.bss) {s['static_ram_B']} B")
    return lines
