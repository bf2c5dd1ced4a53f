"""Nothing a rocket file says can run as code in the generated C flight computer.

Reference: the C language itself (a block comment ends at ``*/``; a string literal at an
unescaped quote or newline). The rocket's name and description are the only free text of a rocket
file that reaches generated C. A hostile name closes the header's comment and defines a
``__attribute__((constructor))`` function that creates a marker file when the library is
loaded. The test exports the rocket (``apogee-ctl export-fc``), builds it with ``make``, loads the
library with ctypes, and builds the study library of ``mpc --fc c`` through the compile cache: the
marker must never appear, the name must be in the generated sources only as an escaped string
literal, and the library must report the name byte for byte.
"""
from __future__ import annotations

import ctypes
import shutil
from pathlib import Path

import pytest
from conftest import MODELS

from apogee_ctl.cli import main
from apogee_ctl.fc_export.ctext import c_comment, c_real, c_string

needs_cc = pytest.mark.skipif(shutil.which("make") is None or shutil.which("cc") is None, reason="needs make and cc")


def _hostile_name(marker: Path) -> str:
    return ('RORO */\n#include <stdlib.h>\n__attribute__((constructor)) static void apc_pwn(void) '
            f'{{ system("touch {marker}"); }}\n/* "q" \\ # ??/ é \u0000 end')


def _hostile_rocket(tmp_path: Path, marker: Path) -> Path:
    text = (MODELS / "roro1_airbrakes.toml").read_text()
    lines = text.splitlines()
    name = _hostile_name(marker)
    toml_name = name.replace("\\", "\\\\").replace('"', '\\"').replace("\n", "\\n").replace("\u0000", "\\u0000")
    out = [f'name = "{toml_name}"' if ln.startswith("name = ") else ln for ln in lines]
    out = [f'description = "{toml_name}"' if ln.startswith("description = ") else ln for ln in out]
    base = tmp_path / "hostile.toml"
    base.write_text("\n".join(out) + "\n")
    # the rocket file names its motor and tables relative to its own folder
    for sub in ("motors", "data"):
        if (MODELS / sub).exists():
            (tmp_path / sub).symlink_to(MODELS / sub)
    return base


def _assert_only_escaped(folder: Path, name: str) -> None:
    for f in folder.iterdir():
        if f.suffix in (".c", ".h") or f.name == "Makefile":
            src = f.read_text(errors="replace")
            outside = [ln for ln in src.splitlines() if not ln.startswith(("#define APC_ROCKET_NAME ", "#define APC_ROCKET_DESC"))]
            assert not any("constructor" in ln or "apc_pwn" in ln for ln in outside), f"{f.name} holds the hostile name's code"
            assert name not in src and "*/\n#include <stdlib.h>" not in src
    header = (folder / "apc_constants.h").read_text()
    assert f"#define APC_ROCKET_NAME {c_string(name)}" in header


def test_c_text_helpers_escape_everything():
    evil = 'a */ b\n#x "q" \\ ??/ é \u0000'
    lit = c_string(evil)
    body = lit[1:-1]
    assert lit.startswith('"') and lit.endswith('"')
    assert '"' not in body.replace('\\042', '') and "\n" not in body and "??" not in body
    assert "\\000" in body and "\\303\\251" in body           # NUL and é as octal escapes of UTF-8
    assert "*/" not in c_comment(evil) and "\n" not in c_comment(evil)
    assert float(c_real(0.1)) == 0.1 and float(c_real(1 / 3)) == 1 / 3
    with pytest.raises(ValueError):
        c_real(float("nan"))


@needs_cc
def test_hostile_name_through_export_fc_and_the_study_sources(tmp_path, monkeypatch):
    marker = tmp_path / "PWNED"
    rocket = _hostile_rocket(tmp_path, marker)
    monkeypatch.setenv("APOGEE_CTL_CACHE", str(tmp_path / "cache"))
    monkeypatch.setenv("CFLAGS", "-O0")   # what is checked is the text the compiler reads, not its speed
    name = _hostile_name(marker)
    # 1. export-fc writes and builds the firmware library
    out = tmp_path / "fc"
    assert main(["export-fc", str(rocket), "--out", str(out)]) == 0
    _assert_only_escaped(out, name)
    lib = ctypes.CDLL(str(out / "libapc_fc.so"))
    assert not marker.exists(), "the rocket's name ran as code when the library was loaded"
    # the library carries the name as data, byte for byte
    hdr = out / "apc_constants.h"
    probe = tmp_path / "probe.c"
    probe.write_text(f'#include "{hdr}"\nconst char apc_name_probe[] = APC_ROCKET_NAME;\n'
                     'unsigned long apc_name_len(void) { return sizeof apc_name_probe - 1; }\n')
    import subprocess
    so = tmp_path / "probe.so"
    subprocess.run(["cc", "-shared", "-fPIC", str(probe), "-o", str(so)], check=True)
    p = ctypes.CDLL(str(so))
    p.apc_name_len.restype = ctypes.c_ulong
    raw = ctypes.string_at(ctypes.addressof(ctypes.c_char.in_dll(p, "apc_name_probe")), p.apc_name_len())
    assert raw == name.encode("utf-8")
    del lib
    # 2. the study library's sources (flight computer, truth and loop), as `mpc --fc c` writes them
    # before its build (the build and load through the compile cache: the slow test below)
    from apogee_ctl.control.mpc import MpcSettings
    from apogee_ctl.fc_export.export import export_flight_computer
    from apogee_ctl.fc_export.loop import _write_truth, coast_step
    from apogee_ctl.constants import TARGET_APOGEE_AGL_M
    from apogee_ctl.flight.sensors import SensorOptions
    from apogee_ctl.flight.servo import ActuatorOptions
    from apogee_ctl.model.config import load_rocket
    from apogee_ctl.model.dynamics import FlightModel
    model = FlightModel.from_config(load_rocket(rocket))
    study = tmp_path / "study"
    export_flight_computer(model, study, TARGET_APOGEE_AGL_M, 20.0, "float64", SensorOptions(), ActuatorOptions(), MpcSettings())
    _write_truth(model, coast_step(20.0)[0], study)
    _assert_only_escaped(study, name)
    assert not marker.exists()


@needs_cc
@pytest.mark.slow   # (its sources' escaping: the test above)
def test_hostile_name_through_the_study_cache(tmp_path, monkeypatch):
    marker = tmp_path / "PWNED"
    rocket = _hostile_rocket(tmp_path, marker)
    monkeypatch.setenv("APOGEE_CTL_CACHE", str(tmp_path / "cache"))
    monkeypatch.setenv("CFLAGS", "-O0")
    name = _hostile_name(marker)
    # the study library of `mpc --fc c`, built through the compile cache and loaded
    from apogee_ctl.model.config import load_rocket
    from apogee_ctl.model.dynamics import FlightModel
    from apogee_ctl.fc_export.loop import study_library_path
    model = FlightModel.from_config(load_rocket(rocket))
    path = study_library_path(model)
    assert str(path).startswith(str(tmp_path / "cache"))
    _assert_only_escaped(path.parent, name)
    ctypes.CDLL(str(path))
    assert not marker.exists()
