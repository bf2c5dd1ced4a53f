"""Writing a rocket file: the TOML text of a rocket file's data, its file references made absolute,
a comment line. The tools that write a changed rocket (identification's extended model, the
design search's recommended rocket) write it through here, and read it back with
:func:`~apogee_ctl.model.config.load_rocket` before they leave it on disk."""
from __future__ import annotations

import json
from pathlib import Path

__all__ = ["dumps_toml", "absolute_paths", "toml_comment"]

#: (section, key) of the file references a rocket file holds (relative to its own folder)
FILE_KEYS = (("motor", "file"), ("aero", "drag_table_power_off"), ("aero", "drag_table_power_on"),
             ("aero", "brake_drag_table"), ("wind", "profile"), ("site", "weather"))


def _value(v):
    if isinstance(v, bool):
        return "true" if v else "false"
    if isinstance(v, (int, float)):
        return repr(float(v)) if isinstance(v, float) else str(v)
    if isinstance(v, str):      # TOML escapes: control characters and DEL as \uXXXX, the rest as it is
        return '"' + "".join(f"\\u{ord(c):04x}" if ord(c) < 32 or ord(c) == 127 else
                             "\\" + c if c in '"\\' else
                             "\ufffd" if 0xD800 <= ord(c) <= 0xDFFF else c for c in v) + '"'
    if isinstance(v, list):
        return "[" + ", ".join(_value(x) for x in v) + "]"
    raise TypeError(f"cannot write {type(v).__name__} to TOML")


def dumps_toml(data: dict, prefix: str = "") -> str:
    """TOML text of nested dicts of numbers, strings, booleans and lists (what rocket files hold);
    a list of dicts is an array of tables (``[[name]]``).

    Parameters
    ----------
    data : dict
        The file's data (as ``tomllib`` reads it).
    prefix : str
        Dotted name of the table ``data`` is (for nested tables).

    Returns
    -------
    str
    """
    lines, subs, arrays = [], [], []
    for k, v in data.items():
        if isinstance(v, dict):
            subs.append((k, v))
        elif isinstance(v, list) and v and all(isinstance(x, dict) for x in v):
            arrays.append((k, v))
        else:
            lines.append(f"{k} = {_value(v)}")
    out = "\n".join(lines) + ("\n" if lines else "")
    for k, v in subs:
        name = f"{prefix}.{k}" if prefix else k
        out += f"\n[{name}]\n" + dumps_toml(v, name)
    for k, rows in arrays:
        name = f"{prefix}.{k}" if prefix else k
        for row in rows:
            out += f"\n[[{name}]]\n" + dumps_toml(row, name)
    return out


def absolute_paths(data: dict, base: Path) -> None:
    """Make the file references of a rocket file's data absolute (``base``: the file's folder), so
    that they stay valid from wherever the data is written.

    Parameters
    ----------
    data : dict
        The file's data, changed in place.
    base : Path
        The folder the references were relative to.
    """
    for sec, key in FILE_KEYS:
        v = data.get(sec, {}).get(key) if isinstance(data.get(sec), dict) else None
        if isinstance(v, str) and not Path(v).is_absolute():
            data[sec][key] = str((Path(base) / v).resolve())


def toml_comment(text) -> str:
    """``text`` for one TOML comment line: control characters (newlines) escaped.

    Parameters
    ----------
    text : object

    Returns
    -------
    str
    """
    return json.dumps(str(text))[1:-1]
