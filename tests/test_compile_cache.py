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
