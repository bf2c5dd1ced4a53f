"""Compile CasADi functions to C once and reuse the shared library across runs.

The generated C source is hashed; the library lives in ``$APOGEE_CTL_CACHE`` (default
``~/.cache/apogee_ctl``). Without a C compiler the interpreted function is used and a note
says so once. Compile time is recorded in :data:`COMPILE_LOG` so benchmarks report it apart.
"""
from __future__ import annotations

import hashlib
import os
import shutil
import subprocess
import sys
import tempfile
import time
from pathlib import Path

import casadi as ca

COMPILE_LOG: list[tuple[str, float, bool]] = []  #: (name, seconds, cache hit)
_WARNED = []


def cache_dir() -> Path:
    """Folder of the compiled libraries."""
    return Path(os.environ.get("APOGEE_CTL_CACHE", Path.home() / ".cache" / "apogee_ctl"))


def compiled(fn: ca.Function) -> ca.Function:
    """``fn`` as a compiled external function (same inputs and outputs), cached by source hash.

    Falls back to ``fn`` itself when no compiler is available or compilation fails.
    """
    if os.environ.get("APOGEE_CTL_NO_COMPILE"):
        return fn
    cc = shutil.which(os.environ.get("CC", "gcc")) or shutil.which("cc")
    if cc is None:
        if not _WARNED:
            print("apogee_ctl: no C compiler found, running interpreted CasADi (slower)", file=sys.stderr)
            _WARNED.append(True)
        return fn
    t0 = time.perf_counter()
    with tempfile.TemporaryDirectory() as tmp:
        cname = f"{fn.name()}.c"
        cg = ca.CodeGenerator(cname, {"with_header": False})
        cg.add(fn)
        cg.generate(tmp + os.sep)
        src = Path(tmp, cname).read_bytes()
        digest = hashlib.sha256(src + ca.__version__.encode()).hexdigest()[:20]
        out = cache_dir() / f"{fn.name()}_{digest}.so"
        hit = out.exists()
        if not hit:
            out.parent.mkdir(parents=True, exist_ok=True)
            tmp_so = Path(tmp, "lib.so")
            res = subprocess.run([cc, *os.environ.get("APOGEE_CTL_CFLAGS", "-O3 -march=native").split(), "-fPIC", "-shared", str(Path(tmp, cname)), "-o", str(tmp_so)],
                                 capture_output=True, text=True)
            if res.returncode != 0:
                print(f"apogee_ctl: compiling {fn.name()} failed, running interpreted: {res.stderr.strip()[:200]}",
                      file=sys.stderr)
                return fn
            shutil.move(str(tmp_so), out)
    ext = ca.external(fn.name(), str(out))
    COMPILE_LOG.append((fn.name(), time.perf_counter() - t0, hit))
    return ext
