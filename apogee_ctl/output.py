"""Where results go: output paths checked before any work, and the one JSON writer.

:func:`check_output_paths` looks at every output option of a parsed command line (files:
``--json``, ``--csv``, ``--parquet``, ``--schedule-csv``, ``--write-model``; folders: ``--plot``,
``--out``) and raises a one-line :class:`~apogee_ctl.errors.ModelError` when the file could not be
written (missing folder, a file in the way, no write permission, a read-only file system, a device
that takes no data), found by trying: the file is opened for writing (created and removed when
new, appended to with nothing when it exists), a file is created in the folder; so a long study
never dies at its last line. :func:`write_json` is the only way a result becomes JSON: non-finite numbers are
written as ``null`` and the dump is strict (``allow_nan=False``), so no ``NaN``/``Infinity`` ever
leaves the tool.
"""
from __future__ import annotations

import json
import os
import tempfile
from pathlib import Path

from .errors import ModelError
from .jsonsafe import json_safe

__all__ = ["FILE_OPTIONS", "FOLDER_OPTIONS", "FILE_OUT_COMMANDS", "check_file_target", "check_folder_target",
           "check_output_paths", "dumps_json", "write_json"]

FILE_OPTIONS = ("json", "csv", "parquet", "schedule_csv", "write_model")
FOLDER_OPTIONS = ("plot", "out")
FILE_OUT_COMMANDS = ("import",)   #: commands whose ``--out`` is a file, not a folder


def _option(name: str) -> str:
    return "--" + name.replace("_", "-")


def _reason(exc: OSError) -> str:
    return exc.strerror or type(exc).__name__


def _probe_file(path: Path) -> None:
    """Open ``path`` for writing as the result will be written, and write nothing to it: an
    existing file is opened for appending (its content untouched), a new one is created and
    removed again. A device that accepts no data (``/dev/full``) fails the empty write; a FIFO
    without a reader fails the non-blocking open instead of hanging."""
    existed = path.exists()
    flags = os.O_WRONLY | os.O_APPEND | os.O_NONBLOCK | (0 if existed else os.O_CREAT | os.O_EXCL)
    fd = os.open(path, flags, 0o644)
    try:
        os.write(fd, b"")
    finally:
        os.close(fd)
        if not existed:
            path.unlink(missing_ok=True)


def check_file_target(path, option: str) -> None:
    """Raise :class:`ModelError` unless a file can be written at ``path``, found by opening it for
    writing (an existing file is left as it was, a new one removed): permission bits alone say
    nothing for root, a read-only file system or a full device."""
    p = Path(path)
    if str(path) == "":
        raise ModelError(option, "''", "expected a file name, got an empty one")
    if p.is_dir():
        raise ModelError(option, str(path), "is a folder: expected a file name")
    parent = p.parent if str(p.parent) else Path(".")
    if not parent.exists():
        raise ModelError(option, str(path), f"folder {str(parent)!r} does not exist")
    if not parent.is_dir():
        raise ModelError(option, str(path), f"{str(parent)!r} is a file, not a folder")
    try:
        _probe_file(p)
    except OSError as exc:
        raise ModelError(option, str(path), f"cannot be written ({_reason(exc)})") from None
    if p.is_file():
        try:
            if os.statvfs(parent).f_bavail == 0:
                raise ModelError(option, str(path), "no space left on its file system")
        except OSError:
            pass


def _probe_folder(folder: Path) -> None:
    """Create and remove a file in ``folder``."""
    fd, name = tempfile.mkstemp(prefix=".apogee_ctl_probe_", dir=folder)
    os.close(fd)
    os.unlink(name)


def check_folder_target(path, option: str) -> None:
    """Raise :class:`ModelError` unless ``path`` is, or can be created as, a writable folder (found
    by creating a file in it, or in its nearest existing ancestor, and removing it)."""
    p = Path(path)
    if str(path) == "":
        raise ModelError(option, "''", "expected a folder name, got an empty one")
    if p.exists():
        if not p.is_dir():
            raise ModelError(option, str(path), "is a file: expected a folder")
        try:
            _probe_folder(p)
        except OSError as exc:
            raise ModelError(option, str(path), f"cannot write into this folder ({_reason(exc)})") from None
        return
    q = p
    while not q.exists():           # the nearest existing ancestor is where the folder is made
        if q.parent == q:
            break
        q = q.parent
    if not q.is_dir():
        raise ModelError(option, str(path), f"{str(q)!r} is a file, not a folder")
    try:
        _probe_folder(q)
    except OSError as exc:
        raise ModelError(option, str(path), f"cannot create a folder in {str(q)!r} ({_reason(exc)})") from None


def check_output_paths(args) -> None:
    """Check every output option present on ``args`` (an ``argparse.Namespace``)."""
    file_out = getattr(args, "command", None) in FILE_OUT_COMMANDS
    for name in FILE_OPTIONS + (("out",) if file_out else ()):
        v = getattr(args, name, None)
        if isinstance(v, str):
            check_file_target(v, _option(name))
    for name in FOLDER_OPTIONS:
        if name == "out" and file_out:
            continue
        v = getattr(args, name, None)
        if isinstance(v, str):
            check_folder_target(v, _option(name))


def dumps_json(obj, default=None) -> str:
    """Strict JSON text of ``obj``: non-finite numbers become ``null``."""
    return json.dumps(json_safe(obj), indent=2, allow_nan=False, default=default)


def write_json(path, obj, default=None) -> None:
    """Write ``obj`` as strict JSON to ``path`` (non-finite numbers as ``null``)."""
    Path(path).write_text(dumps_json(obj, default) + "\n")
