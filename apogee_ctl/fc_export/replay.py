"""Replay recorded sensor samples through the float32 flight computer on an emulated Cortex-M4F.

:func:`record_samples` flies one SIL flight and keeps what the flight computer was given;
:func:`write_replay` writes a bare-metal program (no libc start-up, semihosting output) for QEMU's
``mps2-an386`` board (a Cortex-M4 with its FPU); :func:`run_replay` builds it with
``arm-none-eabi-gcc`` and runs it in ``qemu-system-arm``. The commands it prints are the board's
answer to the same inputs as the host's, bit for bit as float32.
"""
from __future__ import annotations

import shutil
import struct
import subprocess
from pathlib import Path

import numpy as np

from apogee_ctl.constants import TARGET_APOGEE_AGL_M
from . import sil
from .export import _template

__all__ = ["CORTEX_M4F", "record_samples", "write_replay", "run_replay"]

CORTEX_M4F = "-O2 -mcpu=cortex-m4 -mthumb -mfloat-abi=hard -mfpu=fpv4-sp-d16 -fsingle-precision-constant -ffp-contract=off"


def record_samples(model, p, target=TARGET_APOGEE_AGL_M, seed=0, faults=None) -> tuple[np.ndarray, np.ndarray]:
    """``(samples, commands)`` of a float32 SIL flight: rows ``t, baro, accel, elevation, dt, brake feedback`` and
    the host library's command for each (float32)."""
    rec = []
    orig = sil.FlightComputerLibrary.step

    def step(self, t, baro, accel, elev, dt, brake_fb=float("nan")):
        rec.append((t, baro, accel, elev, dt, brake_fb))
        return orig(self, t, baro, accel, elev, dt, brake_fb)

    sil.FlightComputerLibrary.step = step
    try:
        fl = sil.fly_c(model, p, target, seed=seed, precision="float32", faults=faults)
    finally:
        sil.FlightComputerLibrary.step = orig
    return np.array(rec, dtype=np.float32), fl.brake_angle_cmd_rad.astype(np.float32)


def write_replay(library_folder, samples: np.ndarray, out) -> Path:
    """The replay program's folder: the float32 library's sources, the samples, main.c, link.ld."""
    out = Path(out)
    out.mkdir(parents=True, exist_ok=True)
    for f in ("apc_casadi.c", "apc_casadi.h", "apc_constants.h", "apc_fc.c", "apc_fc.h"):
        shutil.copy(Path(library_folder) / f, out / f)
    for f in ("main.c", "link.ld"):
        (out / f).write_text(_template(f"replay_m4/{f}"))
    rows = ",\n".join("{" + ",".join("0x%08x" % struct.unpack("<I", struct.pack("<f", v))[0] for v in r) + "}"
                      for r in np.asarray(samples, np.float32))
    (out / "inputs.h").write_text(f"#define N_SAMPLES {len(samples)}\nstatic const unsigned int samples[N_SAMPLES][6] = {{\n"
                                  f"{rows}\n}};\n")
    return out


def run_replay(folder, timeout_s: float = 600.0) -> np.ndarray:
    """Build and run the replay in QEMU; the float32 commands it printed."""
    folder = Path(folder)
    subprocess.run(["arm-none-eabi-gcc", *CORTEX_M4F.split(), "-nostartfiles", "-T", "link.ld", "main.c", "apc_fc.c",
                    "apc_casadi.c", "-o", "fc.elf", "-Wl,--gc-sections", "-lm", "-lc", "-lnosys"],
                   cwd=folder, check=True, capture_output=True, text=True)
    res = subprocess.run(["qemu-system-arm", "-machine", "mps2-an386", "-cpu", "cortex-m4", "-nographic",
                          "-semihosting-config", "enable=on,target=native", "-kernel", "fc.elf"],
                         cwd=folder, capture_output=True, text=True, timeout=timeout_s, check=True)
    words = [w.strip() for w in (res.stdout + res.stderr).splitlines() if len(w.strip()) == 8]
    return np.array([struct.unpack(">f", bytes.fromhex(w))[0] for w in words], dtype=np.float32)
