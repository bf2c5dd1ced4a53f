"""The compile cache: private, atomic, verified before loading, never a crash.

Reference: a cached library must give the interpreted CasADi function's values (the function is
``sin(x) * y``, checked against NumPy) after any damage to the cache.
"""
from __future__ import annotations

import math
import os
import stat

import casadi as ca
import pytest

from apogee_ctl.numerics import compiled

pytestmark = pytest.mark.skipif(compiled.shutil.which("gcc") is None and compiled.shutil.which("cc") is None,
                                reason="no C compiler")


def _fn():
    x, y = ca.SX.sym("x"), ca.SX.sym("y")
    return ca.Function("cache_probe", [x, y], [ca.sin(x) * y])


@pytest.fixture
def cache(tmp_path, monkeypatch):
    folder = tmp_path / "cache"
    monkeypatch.setenv("APOGEE_CTL_CACHE", str(folder))
    monkeypatch.setenv("APOGEE_CTL_CFLAGS", "-O0")
    monkeypatch.delenv("APOGEE_CTL_NO_COMPILE", raising=False)
    monkeypatch.setattr(compiled, "_PRIVATE", {})
    return folder


def _libs(folder):
    return sorted(folder.glob("cache_probe_*.so"))


def test_created_private_and_verified(cache):
    f = compiled.compiled(_fn())
    assert float(f(0.5, 2.0)) == pytest.approx(math.sin(0.5) * 2.0, rel=1e-15)
    assert stat.S_IMODE(cache.stat().st_mode) == 0o700
    (lib,) = _libs(cache)
    assert lib.with_suffix(".sha256").read_text().strip() == compiled._sha256(lib)
    assert not list(cache.glob("*.tmp")), "no temporary file left behind"
    assert compiled.COMPILE_LOG[-1][2] is False
    compiled.compiled(_fn())
    assert compiled.COMPILE_LOG[-1][2] is True, "a verified library is a cache hit"


@pytest.mark.parametrize("damage", ["truncate", "corrupt", "no_hash"])
def test_damaged_library_is_rebuilt(cache, damage):
    compiled.compiled(_fn())
    (lib,) = _libs(cache)
    data = lib.read_bytes()
    if damage == "truncate":
        lib.write_bytes(data[: len(data) // 3])
    elif damage == "corrupt":
        lib.write_bytes(data[:1000] + bytes(b ^ 0xFF for b in data[1000:2000]) + data[2000:])
    else:
        lib.with_suffix(".sha256").unlink()
    f = compiled.compiled(_fn())        # a crash (bus error) here is what the hash prevents
    assert compiled.COMPILE_LOG[-1][2] is False, "the damaged library was recompiled"
    assert float(f(1.0, 3.0)) == pytest.approx(math.sin(1.0) * 3.0, rel=1e-15)
    assert compiled._verified(lib)


def test_a_key_finds_the_library_without_building(cache):
    # reference: NumPy's sin(x) * y; the second call with the same key must not build the
    # expressions (the builder is not called) and loads the same verified library
    built = []

    def build():
        built.append(1)
        return _fn()
    f = compiled.compiled_by_key("cache_probe", b"probe key", build)
    g = compiled.compiled_by_key("cache_probe", b"probe key", build)
    assert built == [1]
    assert float(g(0.5, 2.0)) == pytest.approx(math.sin(0.5) * 2.0, rel=1e-15) == float(f(0.5, 2.0))
    (link,) = cache.glob("cache_probe_*.key")
    assert link.read_text().split("\n")[1] == _libs(cache)[0].name
    compiled.compiled_by_key("cache_probe", b"another key", build)
    assert built == [1, 1], "another key builds"


@pytest.mark.parametrize("damage", ["library", "link outside the cache", "link garbage"])
def test_a_damaged_key_or_library_is_built_again(cache, tmp_path, damage):
    # reference: NumPy's sin(x) * y; a key file that names a library outside the cache folder, or
    # garbage, or a library that fails its hash is never loaded: the expressions are built again
    built = []

    def build():
        built.append(1)
        return _fn()
    compiled.compiled_by_key("cache_probe", b"k", build)
    (link,) = cache.glob("cache_probe_*.key")
    if damage == "library":
        lib = _libs(cache)[0]
        lib.write_bytes(lib.read_bytes()[:100])
    elif damage == "link outside the cache":
        link.write_text(f"cache_probe\n../{_libs(cache)[0].name}\n")
    else:
        link.write_bytes(b"\xff\x00 not a key")
    f = compiled.compiled_by_key("cache_probe", b"k", build)
    assert built == [1, 1]
    assert float(f(1.0, 3.0)) == pytest.approx(math.sin(1.0) * 3.0, rel=1e-15)


def test_writable_by_others_is_refused(cache, capsys):
    cache.mkdir()
    os.chmod(cache, 0o777)
    f = compiled.compiled(_fn())
    assert float(f(0.5, 2.0)) == pytest.approx(math.sin(0.5) * 2.0, rel=1e-15)
    assert not _libs(cache), "nothing compiled into a folder others can write"
    err = capsys.readouterr().err
    assert "not using the compile cache" in err and "0777" in err
    private = compiled.cache_dir()
    assert private != cache and stat.S_IMODE(private.stat().st_mode) == 0o700


# ------------------------------------------------------------------------------ built C libraries
_FLY_OPEN = """
import json, sys
from apogee_ctl import FlightModel, load_rocket
from apogee_ctl.fc_export.loop import OpenFlight
m = FlightModel.from_config(load_rocket(sys.argv[1]))
print(json.dumps(OpenFlight(m, 0.04)(m.p_default, 0.3)[0]))
"""

_FLY_STUDY = """
import json, sys
from apogee_ctl import FlightModel, load_rocket
from apogee_ctl.fc_export.loop import fly_loop
m = FlightModel.from_config(load_rocket(sys.argv[1]))
print(json.dumps(fly_loop(m, m.p_default, 3048.0).apogee_agl_m))
"""


def _in_process(code, rocket, cache):
    """Run ``code`` in a fresh interpreter (a library damaged on disk is never mapped by the test
    itself): its printed apogee [m] and its standard error."""
    import json
    import subprocess
    import sys
    from pathlib import Path
    root = Path(__file__).resolve().parents[1]
    env = dict(os.environ, APOGEE_CTL_CACHE=str(cache), CFLAGS="-O0", APOGEE_CTL_CFLAGS="-O0", PYTHONPATH=str(root))
    res = subprocess.run([sys.executable, "-c", code, str(rocket)], capture_output=True, text=True, env=env,
                         cwd=root, timeout=600)
    assert res.returncode == 0, res.stderr[-2000:]
    return json.loads(res.stdout.strip().splitlines()[-1]), res.stderr


def _rocket():
    from pathlib import Path
    return Path(__file__).resolve().parents[1] / "models" / "roro1_airbrakes.toml"


def _one(cache, prefix):
    (folder,) = [f for f in cache.glob(f"{prefix}_*") if f.is_dir()]
    return folder


@pytest.mark.slow
def test_damaged_study_library_is_rebuilt_and_flies_right(tmp_path):
    """The closed-loop study library (flight computer, truth and loop in C) truncated, then swapped
    for another build (the truth-only library): the next process rebuilds it with a one-line note
    and flies the closed-loop flight it flew before the damage (reference: the same flight from
    the freshly built library, equal to 1 mm; today's failure is a bus error or foreign code)."""
    cache = tmp_path / "cache"
    before, err = _in_process(_FLY_STUDY, _rocket(), cache)
    lib = _one(cache, "fcloop_float64") / "libapc_study.so"
    with open(lib, "r+b") as fh:
        fh.truncate(lib.stat().st_size // 2)
    after, err = _in_process(_FLY_STUDY, _rocket(), cache)
    assert sum("libapc_study.so does not match its stored SHA-256" in line for line in err.splitlines()) == 1
    assert abs(after - before) < 1e-3
    _in_process(_FLY_OPEN, _rocket(), cache)
    lib.write_bytes((_one(cache, "truth") / "libapc_truth.so").read_bytes())
    after, err = _in_process(_FLY_STUDY, _rocket(), cache)
    assert sum("libapc_study.so does not match its stored SHA-256" in line for line in err.splitlines()) == 1
    assert abs(after - before) < 1e-3


def test_damaged_truth_library_is_rebuilt_and_flies_right(tmp_path):
    """The truth library (pad to apogee in one C call) truncated, then swapped for another build
    (another rocket's truth, whose apogee differs): each time the next process
    rebuilds it with a one-line note and flies the flight of the Python simulator (reference:
    :func:`apogee_ctl.model.simulate.simulate` with the same steps, brakes 0.3 rad after burnout,
    to 1 mm; a foreign or truncated library would crash or give another apogee)."""
    from apogee_ctl import FlightModel, load_rocket
    from apogee_ctl.model.simulate import simulate
    m = FlightModel.from_config(load_rocket(_rocket()))
    ref = simulate(m, brake=lambda t, x: 0.3 if t > m.motor.burn_time_s - 1e-6 else 0.0, control_rate_hz=25.0)
    cache = tmp_path / "cache"
    apogee, err = _in_process(_FLY_OPEN, _rocket(), cache)
    assert abs(apogee - ref.apogee_agl_m) < 1e-3 and "rebuilding" not in err
    lib = _one(cache, "truth") / "libapc_truth.so"
    with open(lib, "r+b") as fh:
        fh.truncate(lib.stat().st_size // 3)
    apogee, err = _in_process(_FLY_OPEN, _rocket(), cache)
    notes = [line for line in err.splitlines() if "rebuilding" in line]
    assert len(notes) == 1 and "does not match its stored SHA-256" in notes[0] and "libapc_truth.so" in notes[0]
    assert abs(apogee - ref.apogee_agl_m) < 1e-3
    # another build: another rocket's truth (the step sizes are inputs of one library per rocket)
    other = _in_process(_FLY_OPEN, _rocket().parent / "roro1.toml", cache)[0]
    assert abs(other - apogee) > 1e-6, "the swapped-in library must be a different build"
    (foreign,) = [f for f in cache.glob("truth_*") if f.is_dir() and f != lib.parent]
    lib.write_bytes((foreign / "libapc_truth.so").read_bytes())
    apogee, err = _in_process(_FLY_OPEN, _rocket(), cache)
    assert sum("does not match its stored SHA-256" in line for line in err.splitlines()) == 1
    assert abs(apogee - ref.apogee_agl_m) < 1e-3
    assert not [f for f in cache.iterdir() if f.name.startswith(".")], "no staging or old folder left"


_BUILDS = {
    "make": """
import sys
from apogee_ctl import FlightModel, load_rocket
from apogee_ctl.fc_export.loop import truth_library_path
truth_library_path(FlightModel.from_config(load_rocket(sys.argv[1])), 0.04)
""",
    "cc": """
import casadi as ca
from apogee_ctl.numerics.compiled import compiled
x = ca.SX.sym("x", 40)
y = x
for _ in range(60):
    y = ca.sin(y * 1.0001 + ca.vertcat(y[1:], y[0]))
compiled(ca.Function("sigterm_probe", [x], [y]))
""",
}


def _processes_under(paths) -> list[str]:
    """Command lines of the processes running in, or naming, one of ``paths``."""
    found = []
    for d in os.listdir("/proc"):
        if not d.isdigit() or int(d) == os.getpid():
            continue
        try:
            cmd = open(f"/proc/{d}/cmdline", "rb").read().replace(b"\0", b" ").decode(errors="replace")
            cwd = os.readlink(f"/proc/{d}/cwd")
        except OSError:
            continue
        if any(p in cmd or cwd.startswith(p) for p in paths) and "-c" not in cmd.split()[:2]:
            found.append(cmd)
    return found


@pytest.mark.skipif(not os.path.isdir("/proc"), reason="needs /proc to see the compiler processes")
@pytest.mark.parametrize("kind", ["make", "cc"])
def test_sigterm_during_a_build_kills_the_compiler_and_removes_its_folders(tmp_path, kind):
    """SIGTERM to a process while ``make``/``cc1`` (or ``cc`` for a CasADi function) builds a
    library: the process exits 143, and afterwards no compiler process runs in or names its
    folders and no temporary or staging folder is left (reference: /proc, the folders' listing)."""
    import subprocess
    import sys
    import time
    from pathlib import Path
    root = Path(__file__).resolve().parents[1]
    tmp, cache = tmp_path / "tmp", tmp_path / "cache"
    tmp.mkdir()
    env = dict(os.environ, APOGEE_CTL_CACHE=str(cache), TMPDIR=str(tmp), CFLAGS="-O2", APOGEE_CTL_CFLAGS="-O2",
               PYTHONPATH=str(root))
    proc = subprocess.Popen([sys.executable, "-c", _BUILDS[kind], str(_rocket())], env=env, cwd=root,
                            stdout=subprocess.PIPE, stderr=subprocess.PIPE)
    try:
        deadline = time.monotonic() + 300
        while not any("cc1" in c or "gcc" in c or " cc " in c for c in _processes_under([str(tmp), str(cache)])):
            assert proc.poll() is None, "the build ended before a compiler was seen: " + proc.stderr.read().decode()[-500:]
            assert time.monotonic() < deadline, "no compiler seen within 300 s"
            time.sleep(0.02)
        proc.terminate()
        assert proc.wait(timeout=60) == 143
    finally:
        if proc.poll() is None:
            proc.kill()
            proc.wait()
    time.sleep(0.2)
    assert _processes_under([str(tmp), str(cache)]) == [], "a compiler outlived its parent"
    assert list(tmp.iterdir()) == [], "a temporary folder was left behind"
    assert [p.name for p in cache.iterdir() if p.name.startswith(".")] == [], "a staging file was left behind"


def test_model_digest_names_what_the_model_is_made_of():
    # reference: the rocket file itself; the same file loaded twice gives one digest (the keyed
    # libraries are found again), a value changed (0.1 kg of dry mass, the drag scaled by 1 %)
    # gives another (a library built for one model is never loaded for the other)
    from dataclasses import replace

    from apogee_ctl.model.config import load_rocket
    from apogee_ctl.model.dynamics import FlightModel
    from apogee_ctl.model.shipped import shipped
    cfg = load_rocket(shipped("roro1_airbrakes.toml"))
    d0 = compiled.model_digest(FlightModel.from_config(cfg))
    assert compiled.model_digest(FlightModel.from_config(load_rocket(shipped("roro1_airbrakes.toml")))) == d0
    heavier = replace(cfg, mass=replace(cfg.mass, mass_kg=cfg.mass.mass_kg + 0.1))
    draggier = replace(cfg, effects=replace(cfg.effects, drag_scale=1.01))
    assert compiled.model_digest(FlightModel.from_config(heavier)) != d0
    assert compiled.model_digest(FlightModel.from_config(draggier)) != d0
