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
  (truncated by a full disk, corrupted, replaced) is never loaded: it is compiled again;
- the key of a library is the hash of what determines its code (the generated source, or the
  inputs that generate it) and of the compiler command (``CC``, the flags, the compiler's version):
  another compiler or other flags build another library.

The C flight computer's and the closed-loop study's libraries (built by ``make`` from a generated
folder) go through the same cache (:func:`cached_build`): a folder per key, the libraries' hashes
in its ``MANIFEST.sha256``, built in a private staging folder and moved into place in one rename.

A compiler (``cc``, or ``make`` and all it starts) runs in its own process group and is killed with
its parent: on Ctrl-C, on SIGTERM (turned into ``SystemExit`` while it runs) or on any error the
whole group is killed and the temporary folders are removed (:func:`run_compiler`).
"""
from __future__ import annotations

import ctypes
import hashlib
import os
import re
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

__all__ = ["COMPILE_LOG", "cache_dir", "compiled", "compiled_by_key", "model_digest", "sources_digest", "NativeCall",
           "native", "PerModel", "compiler_identity", "run_compiler", "cached_build"]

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


def _cflags() -> list[str]:
    return os.environ.get("APOGEE_CTL_CFLAGS", "-O3 -march=native").split()


_VERSIONS: dict[str, str] = {}


def compiler_identity(cc: str, flags: list[str] | tuple = ()) -> bytes:
    """What the compiler command contributes to a library's key: the compiler's path, its flags and
    the first line of its ``--version`` (asked once per process and compiler).

    Parameters
    ----------
    cc : str
        The compiler (a path or a name on ``PATH``).
    flags : sequence of str
        The flags it is called with.

    Returns
    -------
    bytes
        Text to hash into the key.
    """
    path = shutil.which(cc) or cc
    if path not in _VERSIONS:
        try:
            out = subprocess.run([path, "--version"], capture_output=True, text=True, timeout=30).stdout
        except (OSError, subprocess.SubprocessError):
            out = ""
        _VERSIONS[path] = (out.splitlines() or ["unknown version"])[0]
    return repr((path, list(flags), _VERSIONS[path])).encode()


def _on_sigterm(signum, frame):
    raise SystemExit(128 + signum)


def run_compiler(cmd: list[str], cwd: Path | None = None) -> tuple[int, str]:
    """Run a compiler (``cc``, or ``make`` and the compilers it starts) in its own process group.

    On Ctrl-C, on SIGTERM (which raises ``SystemExit(143)`` in the main thread while the compiler
    runs, so that every ``finally`` above runs and removes its temporary folder) or on any error,
    the whole group is killed and reaped: no ``cc1`` is left running.

    Parameters
    ----------
    cmd : list of str
        The command.
    cwd : Path, optional
        Folder to run it in.

    Returns
    -------
    tuple
        ``(return code, standard error text)``.
    """
    import threading
    previous = None
    if threading.current_thread() is threading.main_thread():
        previous = signal.signal(signal.SIGTERM, _on_sigterm)
    scratch = tempfile.mkdtemp(prefix="apogee_ctl_cc_")    # the compilers' own temporaries (TMPDIR)
    try:
        proc = subprocess.Popen(cmd, cwd=cwd, stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True,
                                start_new_session=True, env=dict(os.environ, TMPDIR=scratch))
        try:
            _, err = proc.communicate()
        except BaseException:
            _end_group(proc)
            raise
        return proc.returncode, err
    finally:
        shutil.rmtree(scratch, ignore_errors=True)
        if previous is not None:
            signal.signal(signal.SIGTERM, previous)


def _end_group(proc: subprocess.Popen) -> None:
    """Terminate the process group of ``proc`` (SIGTERM, then SIGKILL after 2 s) and reap it."""
    for sig, wait_s in ((signal.SIGTERM, 2.0), (signal.SIGKILL, None)):
        try:
            os.killpg(proc.pid, sig)
        except OSError:
            break
        try:
            proc.wait(timeout=wait_s)
            if sig == signal.SIGTERM:
                time.sleep(0.05)     # the group's other members (cc1) end on the same signal
        except subprocess.TimeoutExpired:
            continue
    proc.wait()


def _compile(cc: str, source: Path, lib: Path) -> tuple[int, str]:
    return run_compiler([cc, *_cflags(), "-fPIC", "-shared", str(source), "-o", str(lib)])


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
        digest = hashlib.sha256(src + ca.__version__.encode() + compiler_identity(cc, _cflags())).hexdigest()[:20]
        folder = cache_dir()
        out = folder / f"{fn.name()}_{digest}.so"
        hit = _verified(out)
        if not hit:
            fd, tmp_name = tempfile.mkstemp(dir=folder, prefix=f".{fn.name()}_", suffix=".so.tmp")
            os.close(fd)
            tmp_so = Path(tmp_name)
            try:
                tables_as_data(Path(tmp, cname))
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


_SOURCES: list = []


def sources_digest() -> bytes:
    """Hash of the package's sources and C templates, once per process: what a generated library
    depends on besides its inputs (a key made of the inputs alone must name the code too)."""
    if not _SOURCES:
        h = hashlib.sha256()
        pkg = Path(__file__).resolve().parent.parent
        for f in sorted(pkg.rglob("*.py")) + sorted((pkg / "fc_export" / "c").rglob("*.[ch]")):
            if "plotting" not in f.parts:
                h.update(f.read_bytes())
        _SOURCES.append(h.digest())
    return _SOURCES[0]


def model_digest(model) -> bytes:
    """Hash of what a flight model's generated code is made of: its rocket file's values
    (``model.cfg``), its motor's thrust curve and masses (the file names the motor, not its
    content) and its CasADi functions themselves, serialised (tables and all).

    Parameters
    ----------
    model : FlightModel
        The rocket.

    Returns
    -------
    bytes
        SHA-256 digest.
    """
    h = hashlib.sha256(repr(model.cfg).encode())
    eng = model.motor.eng
    h.update(np.asarray(eng.time_s, dtype=float).tobytes() + np.asarray(eng.thrust_N, dtype=float).tobytes())
    h.update(repr((eng.propellant_mass_kg, eng.total_mass_kg, model.motor.grain, model.motor.thrust_scale)).encode())
    for fn in (model.f, model.f_coast, model.y, model.x0_fn):
        s = fn.serialize()
        h.update(s.encode() if isinstance(s, str) else bytes(s))
    return h.digest()


_LINK_TEXT = re.compile(r"^([A-Za-z0-9_]+)\n([A-Za-z0-9_]+_[0-9a-f]{20}\.so)\n?$")


def compiled_by_key(name: str, key: bytes, build) -> ca.Function:
    """:func:`compiled` of ``build()``, found by ``key`` without building it when it was before.

    Building a function's expressions (derivatives, common subexpressions) and generating its C
    source can cost more than loading the library: a key of what the expressions are made of
    (:func:`sources_digest`, :func:`model_digest` and the builder's own options) names the
    library in a small file beside it (``NAME_KEY.key``: the function's name and the library's
    file name); the library itself is verified by its hash as always (:func:`compiled`).

    Parameters
    ----------
    name : str
        The function's name (letters, digits and ``_``).
    key : bytes
        Everything the function's expressions depend on.
    build : callable
        ``build() -> ca.Function``, called when no library is known by the key.

    Returns
    -------
    casadi.Function
        The compiled function (or ``build()`` itself where :func:`compiled` would give it).
    """
    if os.environ.get("APOGEE_CTL_NO_COMPILE"):
        return build()
    cc = shutil.which(os.environ.get("CC", "gcc")) or shutil.which("cc")
    if cc is None:
        return compiled(build())
    t0 = time.perf_counter()
    digest = hashlib.sha256(key + ca.__version__.encode() + compiler_identity(cc, _cflags())).hexdigest()[:20]
    folder = cache_dir()
    link = folder / f"{name}_{digest}.key"
    try:
        m = _LINK_TEXT.match(link.read_text())
    except (OSError, UnicodeDecodeError):
        m = None
    if m is not None and _verified(folder / m.group(2)):
        try:
            ext = ca.external(m.group(1), str(folder / m.group(2)))
        except RuntimeError:
            ext = None
        if ext is not None:
            _LIBRARIES[id(ext)] = (str(folder / m.group(2)), m.group(1))
            COMPILE_LOG.append((m.group(1), time.perf_counter() - t0, True))
            return ext
    fn = build()
    ext = compiled(fn)
    lib = _LIBRARIES.get(id(ext))
    if lib is not None and Path(lib[0]).parent == folder:
        fd, tmp = tempfile.mkstemp(dir=folder, prefix=f".{name}_", suffix=".key.tmp")
        with os.fdopen(fd, "w") as fh:
            fh.write(f"{lib[1]}\n{Path(lib[0]).name}\n")
        os.replace(tmp, link)
    return ext


#: constant arrays of at least this many numbers leave the generated C source for a binary file
#: that the assembler copies in (``.incbin``): the compiler never parses a long table's numbers, so
#: compile time does not grow with its rows (ELF platforms; elsewhere the source is left as written)
DATA_MIN_VALUES = 2048
_TABLE = re.compile(r"static const casadi_real (casadi_c\d+)\[(\d+)\] = \s*\{([^}]*)\};")


def tables_as_data(source: Path) -> int:
    """Move the long constant arrays of a generated C file into binary files beside it, read by
    the assembler: the numbers are those CasADi printed with 17 significant digits (each reads
    back to the same double), written as little-endian IEEE doubles.

    Parameters
    ----------
    source : Path
        A generated C file (rewritten in place).

    Returns
    -------
    int
        How many arrays were moved [-].
    """
    if not sys.platform.startswith("linux") or sys.byteorder != "little" or '"' in str(source.parent):
        return 0
    text = source.read_text()
    moved = []

    def out(m):
        n = int(m.group(2))
        if n < DATA_MIN_VALUES:
            return m.group(0)
        try:
            vals = np.array(m.group(3).split(","), dtype=float).astype("<f8")
        except ValueError:             # a symbol or macro among the numbers: left in the source
            return m.group(0)
        if vals.size != n:
            return m.group(0)
        name = f"apc_{hashlib.sha256(vals.tobytes()).hexdigest()[:16]}_{m.group(1)}"
        path = source.parent / f"{name}.bin"
        vals.tofile(path)
        moved.append(name)
        return (f'__asm__(".section .rodata\\n.balign 8\\n.type {name}, @object\\n.size {name}, {8 * n}\\n'
                f'{name}:\\n.incbin \\"{path}\\"\\n.previous");\n'
                f'extern const casadi_real {name}[{n}] __attribute__((visibility("hidden")));\n'
                f"#undef {m.group(1)}\n#define {m.group(1)} {name}")
    new = _TABLE.sub(out, text)
    if moved:
        source.write_text(new)
    return len(moved)


MANIFEST = "MANIFEST.sha256"   #: in a cached build folder: ``<sha256>  <library>`` per line
_CHECKED: dict[str, tuple] = {}   #: build folder -> (inode, size, mtime) of each library when last verified


def _stamp(lib: Path) -> tuple:
    st = lib.stat()
    return st.st_ino, st.st_size, st.st_mtime_ns


def _folder_verified(folder: Path, libraries) -> str:
    """"" if every library of ``folder`` matches its manifest hash, else why not."""
    try:
        lines = (folder / MANIFEST).read_text().splitlines()
    except OSError:
        return "it has no manifest of hashes"
    stored = {lib.strip(): digest for digest, lib in (line.split(None, 1) for line in lines if line.strip())}
    stamps = []
    for name in libraries:
        lib = folder / name
        if name not in stored:
            return f"{name} is not in its manifest"
        try:
            if _sha256(lib) != stored[name].strip():
                return f"{name} does not match its stored SHA-256 (truncated, corrupted or replaced)"
            stamps.append(_stamp(lib))
        except OSError:
            return f"{name} is missing"
    _CHECKED[str(folder)] = tuple(stamps)
    return ""


def cached_build(name: str, key: bytes, write_and_build, libraries, cc: str = "cc", flags=()) -> Path:
    """The cache folder of a library built from a generated folder (``make``): verified, else built.

    The folder is ``<cache>/<name>_<digest>``, the digest hashing ``key`` (what determines the
    generated sources) and the compiler command (:func:`compiler_identity`). A folder whose
    libraries do not match the hashes of its ``MANIFEST.sha256`` is never used: it is built again,
    with a one-line note. A build happens in a private staging folder next to it, hashed, then moved
    into place in one rename (a concurrent builder of the same key wins harmlessly); the staging
    folder is removed whatever happens (an error, Ctrl-C, SIGTERM).

    Parameters
    ----------
    name : str
        Prefix of the folder's name (what the library is).
    key : bytes
        Hash input that determines the generated sources.
    write_and_build : callable
        ``write_and_build(folder)``: generate the sources into ``folder`` and build them there.
    libraries : sequence of str
        File names of the built libraries in the folder, hashed and checked before every use.
    cc : str
        The C compiler ``make`` uses (``$CC`` when set).
    flags : sequence of str
        Its flags (``$CFLAGS`` when set), both part of the key.

    Returns
    -------
    Path
        The verified folder.
    """
    cc = os.environ.get("CC", cc)
    flags = os.environ.get("CFLAGS", " ".join(flags)).split()
    digest = hashlib.sha256(key + ca.__version__.encode() + compiler_identity(cc, flags)).hexdigest()[:20]
    folder = cache_dir()
    final = folder / f"{name}_{digest}"
    t0 = time.perf_counter()
    if final.is_dir():
        known = _CHECKED.get(str(final))
        try:
            if known is not None and tuple(_stamp(final / n) for n in libraries) == known:
                return final          # verified in this process and untouched since
        except OSError:
            pass
        why = _folder_verified(final, libraries)
        if not why:
            COMPILE_LOG.append((name, time.perf_counter() - t0, True))
            return final
        print(f"apogee_ctl: cached library {final.name}: {why}; rebuilding it", file=sys.stderr)
        _CHECKED.pop(str(final), None)
        trash = Path(tempfile.mkdtemp(dir=folder, prefix=f".old_{name}_"))
        try:
            os.replace(final, trash / "old")
        except OSError:
            pass
        shutil.rmtree(trash, ignore_errors=True)
    staging = Path(tempfile.mkdtemp(dir=folder, prefix=f".{name}_"))
    try:
        src = staging / "src"
        src.mkdir()
        write_and_build(src)
        (src / MANIFEST).write_text("".join(f"{_sha256(src / n)}  {n}\n" for n in libraries))
        try:
            os.rename(src, final)
        except OSError:          # another process placed the same build first: use it if it checks
            if _folder_verified(final, libraries):
                raise
    finally:
        shutil.rmtree(staging, ignore_errors=True)
    if _folder_verified(final, libraries):
        raise RuntimeError(f"the library built in {final} does not match the hash just stored")
    COMPILE_LOG.append((name, time.perf_counter() - t0, False))
    return final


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
