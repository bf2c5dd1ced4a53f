"""Compile CasADi functions to C once and reuse the shared library across runs.

The generated C source is hashed; the library lives in ``$APOGEE_CTL_CACHE`` (default
``~/.cache/apogee_ctl``). Without a C compiler the interpreted function is used and a note
says so once. Compile time is recorded in :data:`COMPILE_LOG` so benchmarks report it apart.

A shared library is code run in this process, so the cache is guarded:

- the folder is created private to the user (0700); a folder that group or others can write, or
  that another user owns, is refused: the libraries go to a private temporary folder for this
  run instead, with a note;
- a library is compiled into a temporary file in the cache folder itself and moved into place
  with ``os.replace`` (atomic on one file system: a reader sees the old file or the whole new one);
- next to each library its SHA-256 is stored (``.sha256``); a library whose bytes do not match
  (truncated by a full disk, corrupted, replaced) is never loaded: it is compiled again.
"""
from __future__ import annotations

import ctypes
import hashlib
import os
import shutil
import signal
import stat
import subprocess
import sys
import tempfile
import time
import weakref
from pathlib import Path

import casadi as ca
import numpy as np

__all__ = ["COMPILE_LOG", "cache_dir", "compiled", "NativeCall", "native", "PerModel"]

COMPILE_LOG: list[tuple[str, float, bool]] = []  #: (name, seconds, cache hit)
_WARNED = []


def configured_cache_dir() -> Path:
    """The cache folder asked for (``$APOGEE_CTL_CACHE``, default ``~/.cache/apogee_ctl``)."""
    return Path(os.environ.get("APOGEE_CTL_CACHE", Path.home() / ".cache" / "apogee_ctl"))


_PRIVATE: dict[str, Path] = {}   #: refused cache folder -> the private temporary folder used instead


def unsafe_reason(folder: Path) -> str:
    """Why ``folder`` must not hold libraries this process loads ("" if it is safe)."""
    st = folder.stat()
    if hasattr(os, "getuid") and st.st_uid != os.getuid():
        return f"it belongs to user id {st.st_uid}, not to you"
    if st.st_mode & (stat.S_IWGRP | stat.S_IWOTH):
        return f"group or others can write to it (mode {stat.S_IMODE(st.st_mode):04o})"
    return ""


def cache_dir() -> Path:
    """Folder of the compiled libraries: the configured one, created 0700, if it is private to
    the user; else a private temporary folder for this process (and a note, once)."""
    want = configured_cache_dir()
    key = str(want)
    if key in _PRIVATE:
        return _PRIVATE[key]
    try:
        want.mkdir(mode=0o700, parents=True, exist_ok=True)
        reason = unsafe_reason(want)
    except OSError as exc:
        reason = f"it cannot be created ({exc.strerror})"
    if not reason:
        return want
    tmp = Path(tempfile.mkdtemp(prefix="apogee_ctl_cache_"))   # 0700 by construction
    print(f"apogee_ctl: not using the compile cache {want}: {reason}; compiling into {tmp} for this run",
          file=sys.stderr)
    _PRIVATE[key] = tmp
    return tmp


def _sha256(path: Path) -> str:
    return hashlib.sha256(path.read_bytes()).hexdigest()


def _verified(lib: Path) -> bool:
    """Whether ``lib`` exists and matches the hash stored next to it."""
    sig = lib.with_suffix(".sha256")
    try:
        return lib.is_file() and sig.read_text().strip() == _sha256(lib)
    except OSError:
        return False


def _install(built: Path, lib: Path) -> None:
    """Move ``built`` to ``lib`` atomically, hash first (a reader never sees a library without its
    matching hash: a half-written state fails verification and is rebuilt)."""
    sig = lib.with_suffix(".sha256")
    fd, tmp_sig = tempfile.mkstemp(dir=lib.parent, prefix=".sig_", suffix=".tmp")
    with os.fdopen(fd, "w") as fh:
        fh.write(_sha256(built) + "\n")
    os.replace(tmp_sig, sig)
    os.replace(built, lib)


def _compile(cc: str, source: Path, lib: Path) -> tuple[int, str]:
    """Run the compiler in its own process group: on Ctrl-C (or any error) the whole group (the
    driver and its ``cc1``) is killed, none is left running."""
    cmd = [cc, *os.environ.get("APOGEE_CTL_CFLAGS", "-O3 -march=native").split(), "-fPIC", "-shared", str(source),
           "-o", str(lib)]
    proc = subprocess.Popen(cmd, stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True, start_new_session=True)
    try:
        _, err = proc.communicate()
    except BaseException:
        try:
            os.killpg(proc.pid, signal.SIGKILL)
        except OSError:
            pass
        proc.wait()
        raise
    return proc.returncode, err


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
        folder = cache_dir()
        out = folder / f"{fn.name()}_{digest}.so"
        hit = _verified(out)
        if not hit:
            fd, tmp_name = tempfile.mkstemp(dir=folder, prefix=f".{fn.name()}_", suffix=".so.tmp")
            os.close(fd)
            tmp_so = Path(tmp_name)
            try:
                code, err = _compile(cc, Path(tmp, cname), tmp_so)
                if code != 0:
                    print(f"apogee_ctl: compiling {fn.name()} failed, running interpreted: {err.strip()[:200]}",
                          file=sys.stderr)
                    return fn
                _install(tmp_so, out)
            finally:
                tmp_so.unlink(missing_ok=True)
    try:
        ext = ca.external(fn.name(), str(out))
    except RuntimeError as exc:    # verified, yet not loadable (another CasADi build): interpreted
        print(f"apogee_ctl: cannot load {out.name}, running interpreted: {str(exc).splitlines()[0][:200]}",
              file=sys.stderr)
        return fn
    _LIBRARIES[id(ext)] = (str(out), fn.name())
    COMPILE_LOG.append((fn.name(), time.perf_counter() - t0, hit))
    return ext


_LIBRARIES: dict[int, tuple[str, str]] = {}  #: id(external Function) -> (library path, name)


class NativeCall:
    """Call a compiled CasADi function through ctypes with dense float64 NumPy inputs.

    The CasADi Python call costs ~40 us in conversions; this costs a few microseconds, which
    matters in a loop that calls one RK4 step at a time (a 100 Hz flight computer).
    Inputs and outputs are dense column vectors of the function's sizes.
    """

    def __init__(self, fn: ca.Function, path: str, name: str):
        lib = ctypes.CDLL(path)
        self._lib = lib
        f = getattr(lib, name)
        work = getattr(lib, f"{name}_work")
        ci = ctypes.c_longlong
        sz = [ci(), ci(), ci(), ci()]
        work(*[ctypes.byref(s) for s in sz])
        n_arg, n_res, n_iw, n_w = (int(s.value) for s in sz)
        self._in = [np.zeros(fn.size1_in(i) * fn.size2_in(i)) for i in range(fn.n_in())]
        self._out = [np.zeros(fn.size1_out(i) * fn.size2_out(i)) for i in range(fn.n_out())]
        dp = ctypes.POINTER(ctypes.c_double)
        self._arg = (dp * max(n_arg, 1))(*[a.ctypes.data_as(dp) for a in self._in])
        self._res = (dp * max(n_res, 1))(*[r.ctypes.data_as(dp) for r in self._out])
        self._iw = (ci * max(n_iw, 1))()
        self._w = (ctypes.c_double * max(n_w, 1))()
        f.restype = ctypes.c_int
        f.argtypes = [ctypes.c_void_p, ctypes.c_void_p, ctypes.c_void_p, ctypes.c_void_p, ctypes.c_int]
        self._f = f
        self._ptrs = (ctypes.addressof(self._arg), ctypes.addressof(self._res),
                      ctypes.addressof(self._iw), ctypes.addressof(self._w))

    def __call__(self, *inputs):
        """Evaluate; returns the first output (a NumPy copy)."""
        return self.all(*inputs)[0]

    def all(self, *inputs) -> list:
        """Evaluate; returns every output (NumPy copies)."""
        for buf, v in zip(self._in, inputs):
            buf[:] = v
        if self._f(*self._ptrs, 0) != 0:
            raise RuntimeError("compiled function returned an error")
        return [o.copy() for o in self._out]


def native(fn: ca.Function) -> NativeCall | None:
    """A :class:`NativeCall` of ``fn`` if it came from :func:`compiled`, else None."""
    entry = _LIBRARIES.get(id(fn))
    if entry is None:
        return None
    try:
        return NativeCall(fn, *entry)
    except (OSError, AttributeError):
        return None


class PerModel:
    """A consumer's own cache of what it built for each flight model, dropped with the model.

    The flight model is frozen and holds no cache: each consumer (the simulator's steppers, the
    MPC's roll-out, the EKF, the linearisation, the identification roll-out) keeps one
    ``PerModel`` at module level and asks it for its compiled functions. Entries are keyed by the
    model's identity (a ``FlightModel`` holds arrays, so it is not hashable) and removed by a
    ``weakref.finalize`` when the model is collected; a worker process builds its own.
    """

    def __init__(self, name: str):
        self.name = name
        self._entries: dict[int, tuple] = {}

    def get(self, model, key, build):
        """The object stored for ``(model, key)``, made by ``build()`` on first use.

        Parameters
        ----------
        model : FlightModel
            The model the object belongs to.
        key : hashable
            What the consumer built (e.g. a step size).
        build : callable
            ``build() -> object``, called once per model and key.

        Returns
        -------
        object
            The cached object.
        """
        entry = self._entries.get(id(model))
        if entry is None or entry[0]() is not model:
            entry = (weakref.ref(model), {})
            self._entries[id(model)] = entry
            weakref.finalize(model, self._drop, id(model), entry[0])
        store = entry[1]
        if key not in store:
            store[key] = build()
        return store[key]

    def _drop(self, ident, ref):
        entry = self._entries.get(ident)
        if entry is not None and entry[0] is ref:
            del self._entries[ident]

    def __len__(self) -> int:
        return len(self._entries)
