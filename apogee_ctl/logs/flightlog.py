"""Measured flight logs: named columns with units, several time bases, liftoff detection.

:func:`read_log` turns a CSV log into a :class:`FlightLog` of :class:`Channel` objects in SI units
with time since liftoff, to be compared with a simulated :class:`~apogee_ctl.model.simulate.FlightResult`.

Canonical channels (:data:`CHANNELS`): ``altitude_agl`` [m], ``vz`` [m/s], ``accel_axial``
[m/s^2] (specific force along the body axis, +g on the pad), ``pressure`` [Pa], ``gyro_x``,
``gyro_y``, ``gyro_z`` [rad/s], ``brake_angle`` [rad].

Column SPEC (``columns=``): comma-separated ``channel=Column:unit`` items, e.g.
``"time=t:s,altitude_agl=Altitude:ft,accel_axial=Accel:g"``. ``time``, ``time2``, ``time3`` ...
name time columns; a channel belongs to the time column written before it (or name it
explicitly: ``accel_axial@time2=Accel:g``). Without a SPEC the reader knows the NDRT 2020 and
Bella Lui files and headers like ``name [unit]`` / ``name (unit)`` (our own :func:`write_log`).

Liftoff, per time base: from ``accel_axial`` (the last sample at the pad level before the
specific force exceeds 2 g for good), else from ``altitude_agl`` (the last sample within 0.2 m (or 2 sigma
of its noise) of the pad level before the altitude rises 10 m). A static ``pressure`` channel without an altitude
channel gives ``altitude_agl`` through ``atmosphere.height_from_pressure``, relative to the
median pressure on the pad.

Malformed logs raise :class:`~apogee_ctl.errors.ModelError` naming the file and column or line:
a missing column, an unknown unit, a non-number, time decreasing. Rows with a missing or NaN
value are dropped, counted in ``dropped_nan_rows`` and named in ``notes``.

What field logs get wrong, and what the reader does about it (each said in ``notes``):

- Repeated time stamps (a logger writing two rows in one clock tick): policy ``duplicates``,
  one of :data:`DUPLICATE_POLICIES`: ``first`` (default) keeps the first row of each stamp,
  ``drop`` removes every row of a repeated stamp, ``mean`` averages them, ``error`` refuses the
  log. The count dropped or merged is noted.
- Units that cannot be right: a time declared ``ms`` that spans under a second (a flight to
  apogee takes several), a time declared ``s`` spanning hours at a sample interval of seconds, a
  pad pressure outside 20-110 kPa, an accelerometer declared ``g`` that reads ~9.8 g on the pad
  (or ``m/s^2`` reading ~1 m/s^2): a one-line error saying what the unit probably is.
- An accelerometer with gravity removed (reads ~0 instead of ~+1 g on the pad): detected from
  the pad samples and corrected by adding 1 g, with a note.
- After apogee (ejection charges, descent): every channel is cut at the apogee of the altitude
  channel (``keep_descent=False``, the default), with the count masked in a note; the flight
  model ends at apogee.

:meth:`FlightLog.window` keeps a part of the flight (``--window T0:T1`` of the commands).
"""
from __future__ import annotations

import csv
import math
import re
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np

from apogee_ctl.model.atmosphere import Atmosphere
from apogee_ctl.errors import ModelError
from apogee_ctl.model.signals import CHANNELS

__all__ = ["G0", "UNITS", "LIFTOFF_ACCEL_G", "LIFTOFF_RISE_M", "LIFTOFF_QUIET_M", "DUPLICATE_POLICIES",
           "MIN_FLIGHT_S", "MAX_LOG_S", "PAD_PRESSURE_PA", "GRAVITY_REMOVED_G", "Channel", "FlightLog", "parse_spec",
           "parse_window", "read_log", "write_log"]
from apogee_ctl.model.tables import open_text

G0 = 9.80665  #: standard gravity [m/s^2], the "g" unit


UNITS = {  # unit -> (SI unit, factor)
    "s": ("s", 1.0), "ms": ("s", 1e-3),
    "m": ("m", 1.0), "ft": ("m", 0.3048),
    "m/s": ("m/s", 1.0), "ft/s": ("m/s", 0.3048),
    "m/s^2": ("m/s^2", 1.0), "m/s2": ("m/s^2", 1.0), "g": ("m/s^2", G0),
    "pa": ("Pa", 1.0), "hpa": ("Pa", 100.0),
    "rad": ("rad", 1.0), "deg": ("rad", math.pi / 180),
    "rad/s": ("rad/s", 1.0), "deg/s": ("rad/s", math.pi / 180),
}
"""Units accepted (case-insensitive), with the SI unit they convert to and the factor."""
_UNIT_ALIASES = {"gs": "g", "ft-agl": "ft", "m-agl": "m", "m/s²": "m/s^2", "sec": "s"}

_KNOWN_FILES = (  # (name, headers that identify it, SPEC)
    ("NDRT 2020 Raven altimeter",
     ("Time-Axial Accel (Gs)", "Axial Accel (Gs)", "Time (s)", "Altitude (Ft-AGL)"),
     "time=Time (s):s,altitude_agl=Altitude (Ft-AGL):ft,time2=Time-Axial Accel (Gs):s,"
     "accel_axial=Axial Accel (Gs):g"),
    ("EPFL Bella Lui filtered log",
     ("time aprox (s)", "z (m)", "v (m/s)"),
     "time=time aprox (s):s,altitude_agl=z (m):m,vz=v (m/s):m/s"),
)
_HEADER_NAMES = {  # generic header name -> channel
    "time": "time", "t": "time", "altitude_agl": "altitude_agl", "altitude": "altitude_agl",
    "vz": "vz", "accel_axial": "accel_axial", "pressure": "pressure", "gyro_x": "gyro_x",
    "gyro_y": "gyro_y", "gyro_z": "gyro_z", "brake_angle": "brake_angle",
}
_AT_ZERO = "# apogee_ctl flight log: t = 0 at liftoff"
LIFTOFF_ACCEL_G = 2.0  #: specific force that means "the motor is pushing it up" [g]
LIFTOFF_RISE_M = 10.0  #: altitude rise that means "it has left the pad" [m]
LIFTOFF_QUIET_M = 0.2  #: altitude above the pad level still counted as "on the pad" [m] (or 2 sigma)
DUPLICATE_POLICIES = ("first", "drop", "mean", "error")
"""What to do with rows whose time stamp repeats the previous one (see the module docstring)."""
MIN_FLIGHT_S = 1.0  #: a log shorter than this cannot hold a flight to apogee [s]
MAX_LOG_S = 3000.0  #: a log longer than this, sampled at >= 1 s, is not a flight in seconds [s]
PAD_PRESSURE_PA = (20000.0, 110000.0)  #: plausible static pressure on a launch pad [Pa]
GRAVITY_REMOVED_G = 0.25  #: |pad reading| below this many g: the logger removed gravity


@dataclass(frozen=True)
class Channel:
    """One measured signal: ``t`` [s] since liftoff, ``values`` in SI ``unit``."""

    t: np.ndarray
    values: np.ndarray
    unit: str
    derived_from: str | None = None  #: the channel this one was computed from (altitude from pressure)


@dataclass(frozen=True)
class FlightLog:
    """A measured flight: channels by canonical name.

    ``liftoff_time_s`` is the liftoff in the file's own (first) time base [s];
    ``dropped_nan_rows`` counts the rows dropped for a missing/NaN value (see ``notes``).
    """

    source: str
    channels: dict
    liftoff_time_s: float
    dropped_nan_rows: int = 0
    notes: tuple = field(default_factory=tuple)

    def has(self, name: str) -> bool:
        """Whether the log holds channel ``name``."""
        return name in self.channels

    def __getitem__(self, name: str) -> Channel:
        if name not in self.channels:
            raise KeyError(f"{self.source}: no channel {name!r} (have: {', '.join(self.channels)})")
        return self.channels[name]

    def window(self, t0: float, t1: float) -> "FlightLog":
        """The log restricted to ``t0 <= t <= t1`` [s since liftoff], with a note; either end may
        be open (``-inf`` or ``inf``: the log's own start or end).

        Raises
        ------
        ModelError
            An empty or reversed window, or one that leaves a channel fewer than two samples.
        """
        if math.isnan(t0) or math.isnan(t1) or not t1 > t0 or t0 == math.inf or t1 == -math.inf:
            raise ModelError(self.source, "--window", f"expected T0:T1 with T1 > T0, found {t0:g}:{t1:g}")
        out = {}
        for name, ch in self.channels.items():
            sel = (ch.t >= t0) & (ch.t <= t1)
            if sel.sum() < 2:
                raise ModelError(self.source, "--window", f"{t0:g}:{t1:g} s leaves channel {name} "
                                                          f"{int(sel.sum())} sample(s) (it spans "
                                                          f"{ch.t[0]:.2f} to {ch.t[-1]:.2f} s)")
            out[name] = Channel(ch.t[sel], ch.values[sel], ch.unit, ch.derived_from)
        start = "the log's start" if t0 == -math.inf else f"{t0:g}"
        end = "the log's end" if t1 == math.inf else f"{t1:g} s"
        note = f"window {start} to {end} after liftoff kept"
        return FlightLog(self.source, out, self.liftoff_time_s, self.dropped_nan_rows, self.notes + (note,))


@dataclass(frozen=True)
class _Item:
    channel: str
    column: str
    unit: str
    base: str


def _unit(unit: str, src: str, where: str) -> tuple[str, float]:
    key = unit.strip().lower()
    key = _UNIT_ALIASES.get(key, key)
    if key not in UNITS:
        raise ModelError(src, where, f"unknown unit {unit!r} (known: {', '.join(sorted(UNITS))})")
    return UNITS[key]


def parse_spec(spec: str, src: str = "--columns") -> list[_Item]:
    """Parse a column SPEC into items (channel, column, unit, time base); see the module doc."""
    items, base = [], None
    for raw in (s.strip() for s in spec.split(",")):
        if not raw:
            continue
        if "=" not in raw or ":" not in raw.split("=", 1)[1]:
            raise ModelError(src, raw, "expected channel=Column:unit")
        lhs, rhs = raw.split("=", 1)
        column, unit = (s.strip() for s in rhs.rsplit(":", 1))
        lhs = lhs.strip()
        chan, _, explicit = lhs.partition("@")
        if re.fullmatch(r"time\d*", chan):
            if explicit:
                raise ModelError(src, raw, "a time column has no time base")
            base = chan
            items.append(_Item(chan, column, unit, chan))
            continue
        if chan not in CHANNELS:
            raise ModelError(src, chan, f"unknown channel (known: time, time2, ..., {', '.join(CHANNELS)})")
        b = explicit or base
        if b is None:
            raise ModelError(src, raw, "no time column before this channel (start with time=COLUMN:s)")
        items.append(_Item(chan, column, unit, b))
    bases = {i.channel for i in items if i.channel.startswith("time")}
    for i in items:
        if i.base not in bases:
            raise ModelError(src, i.channel, f"time base {i.base!r} not given")
    if not bases:
        raise ModelError(src, "time", "no time column (time=COLUMN:s)")
    return items


def _split_header(name: str):
    m = re.fullmatch(r"\s*(.*?)\s*[\[(]\s*([^\])]*?)\s*[\])]\s*", name)
    return (m.group(1), m.group(2)) if m else (name.strip(), None)


def _spec_from_header(header: list[str], src: str) -> tuple[str, list[str]]:
    """SPEC for a known file, or from ``name [unit]`` headers; also the notes."""
    hs = set(header)
    for label, needed, spec in _KNOWN_FILES:
        if all(h in hs for h in needed):
            return spec, [f"recognised as {label}"]
    parts, ignored, ntime = [], [], 0
    for h in header:
        name, unit = _split_header(h)
        key = name.lower()
        chan = _HEADER_NAMES.get(key) or (key if re.fullmatch(r"time\d+", key) else None)
        if chan is not None and unit is None:
            want = "s" if chan.startswith("time") else CHANNELS[chan]
            raise ModelError(src, f"column {h.strip()!r}", f"no unit: expected '{name} [{want}]' (or a column SPEC "
                                                          f"such as {chan}={h.strip()}:{want})")
        if chan is None:
            ignored.append(h)
            continue
        if chan.startswith("time"):
            ntime += 1
            chan = "time" if ntime == 1 else f"time{ntime}"
        parts.append(f"{chan}={h}:{unit}")
    if not parts or not parts[0].startswith("time"):
        raise ModelError(src, "header", "no time column recognised (a 'time [s]' column first, "
                                        "or give a column SPEC such as time=t:s,altitude_agl=Alt:ft)")
    notes = [f"columns ignored: {', '.join(ignored)}"] if ignored else []
    return ",".join(parts), notes


def _read_rows(path: Path):
    src = str(path)
    if not path.is_file():
        raise ModelError(src, "file", "flight log not found")
    at_zero = False
    rows = []
    with open_text(path, "flight log CSV") as fh:
        for n, r in enumerate(csv.reader(fh), start=1):
            if r and r[0].lstrip().startswith("#"):
                at_zero = at_zero or r[0].strip() == _AT_ZERO
                continue
            if not any(c.strip() for c in r):
                continue
            rows.append((n, [c.strip() for c in r]))
    if not rows:
        raise ModelError(src, "header", "empty file")
    return rows[0][1], rows[1:], at_zero


def _number(cell: str, src: str, column: str, line: int) -> float:
    if cell == "" or cell.lower() in ("nan", "na", "null"):
        return math.nan
    try:
        return float(cell)
    except ValueError:
        raise ModelError(src, f"column {column!r} line {line}", f"expected a number, found {len(cell)} characters "
                         "that are not one") from None


def _liftoff_accel(t, a):
    """Last pad sample before the specific force exceeds LIFTOFF_ACCEL_G for good [s], or None."""
    above = a > LIFTOFF_ACCEL_G * G0
    k = np.flatnonzero(above[:-5] & above[1:-4] & above[2:-3] & above[3:-2] & above[4:-1])
    if k.size == 0:
        return None
    i = k[0]
    pad = np.median(a[:i]) if i > 0 else G0
    quiet = np.flatnonzero(a[:i] <= pad + 0.25 * G0)
    return float(t[quiet[-1]]) if quiet.size else float(t[0])


def _liftoff_altitude(t, h):
    """Last sample within 0.2 m (2 sigma) of the pad level before the altitude rises 10 m [s], or None."""
    rise = np.flatnonzero(h > h[0] + LIFTOFF_RISE_M)
    if rise.size == 0:
        return None
    i = rise[0]
    still = h[: max(1, int(np.flatnonzero(h > h[0] + 1.0)[0]))]   # before it is 1 m above the start
    pad = float(np.median(still))
    noise = 1.4826 * float(np.median(np.abs(still - pad)))
    quiet = np.flatnonzero(h[:i] <= pad + max(LIFTOFF_QUIET_M, 2.0 * noise))
    return float(t[quiet[-1]]) if quiet.size else float(t[0])


def parse_window(text: str) -> tuple[float, float]:
    """``"T0:T1"`` [s since liftoff] -> (T0, T1); either side may be empty (open)."""
    a, sep, b = (text or "").partition(":")
    try:
        t0 = float(a) if a.strip() else -math.inf
        t1 = float(b) if b.strip() else math.inf
    except ValueError:
        t0 = t1 = math.nan
    if not sep or math.isnan(t0) or math.isnan(t1) or not t1 > t0:
        raise ModelError("command line", "--window", f"expected T0:T1 in s since liftoff with T1 > T0, found {text!r}")
    return t0, t1


def _duplicates(t, arr, lines, policy, src, column, base):
    """Apply the repeated-time-stamp ``policy``; return (arr, lines, note or None)."""
    dt = np.diff(arr[:, 0])
    if np.any(dt < 0):
        k = int(np.flatnonzero(dt < 0)[0])
        raise ModelError(src, f"column {column!r} line {lines[k + 1]}",
                         f"time decreasing (unsorted): {t[k + 1]:g} s after {t[k]:g} s")
    rep = np.flatnonzero(dt == 0) + 1          # rows repeating the stamp of the row before
    if rep.size == 0:
        return arr, lines, None
    shown = ", ".join(str(v) for v in lines[rep][:5]) + (" ..." if rep.size > 5 else "")
    if policy == "error":
        k = rep[0]
        raise ModelError(src, f"column {column!r} line {lines[k]}",
                         f"time repeated: {t[k]:g} s after {t[k - 1]:g} s ({rep.size} repeated row(s); "
                         "--duplicates first|drop|mean reads such a log)")
    first = np.ones(len(arr), bool)
    first[rep] = False
    group = np.cumsum(first) - 1               # stamp index of every row
    if policy == "first":
        return arr[first], lines[first], (f"time base {base!r}: {rep.size} row(s) repeating a time stamp "
                                          f"dropped, the first of each kept (lines {shown})")
    if policy == "drop":
        counts = np.bincount(group)
        keep = counts[group] == 1
        return arr[keep], lines[keep], (f"time base {base!r}: {int((~keep).sum())} row(s) at "
                                        f"{int((counts > 1).sum())} repeated time stamp(s) dropped (lines {shown})")
    if policy == "mean":
        n = np.bincount(group).astype(float)
        out = np.stack([np.bincount(group, weights=arr[:, j]) / n for j in range(arr.shape[1])], axis=1)
        return out, lines[first], (f"time base {base!r}: {rep.size} row(s) repeating a time stamp "
                                   f"averaged into the first (lines {shown})")
    raise ModelError("command line", "--duplicates", f"expected one of {', '.join(DUPLICATE_POLICIES)}, found {policy!r}")


def _check_time_unit(t, unit, src, column):
    """A time span or sample interval that cannot be right for the declared unit: a ModelError."""
    span = float(t[-1] - t[0])
    step = float(np.median(np.diff(t))) if len(t) > 1 else 0.0
    key = _UNIT_ALIASES.get(unit.strip().lower(), unit.strip().lower())
    if key == "ms" and span < MIN_FLIGHT_S:
        raise ModelError(src, f"column {column!r}", f"time declared ms but spans {span:.3g} s "
                                                    f"(a sample every {step * 1e3:.3g} ms): seconds?")
    if key == "s" and span > MAX_LOG_S and step >= 1.0:
        raise ModelError(src, f"column {column!r}", f"time declared s but spans {span / 3600:.3g} h "
                                                    f"at a sample every {step:.3g} s: milliseconds?")


def _pad_reading(a):
    """Median of the accelerometer on the pad [SI], or None when the log shows no pad.

    The pad is the samples before the reading first departs from its start by more than half
    its start value (or 5 noise sigmas, or 0.2 m/s^2); it counts only when a boost rising above
    twice the pad reading follows (a log starting in the boost has no pad).
    """
    if len(a) < 10:
        return None
    a0 = float(np.median(a[:5]))
    noise = 1.4826 * float(np.median(np.abs(np.diff(a[:20])))) / math.sqrt(2.0)
    k = np.flatnonzero(np.abs(a - a0) > max(0.5 * abs(a0), 5.0 * noise, 0.2))
    if k.size == 0 or k[0] < 5:
        return None
    pad = float(np.median(a[: k[0]]))
    return pad if float(np.max(a[k[0]:])) > pad + max(abs(pad), 0.2) else None


def _check_accel(a, unit, src, column, base, notes):
    """Unit plausibility of an accelerometer from its pad reading; gravity added back if removed."""
    pad = _pad_reading(a)
    if pad is None:
        return a
    key = _UNIT_ALIASES.get(unit.strip().lower(), unit.strip().lower())
    if key == "g" and abs(pad / G0 - G0) < 0.25 * G0:
        raise ModelError(src, f"column {column!r}", f"accelerometer declared g but reads {pad / G0:.3g} g "
                                                    "on the pad: m/s^2?")
    if key != "g" and abs(pad - 1.0) < 0.15 and np.max(a) < 3.0 * G0:
        raise ModelError(src, f"column {column!r}", f"accelerometer declared {unit} but reads {pad:.3g} "
                                                    f"m/s^2 on the pad and peaks at {np.max(a):.3g}: g?")
    if abs(pad) < GRAVITY_REMOVED_G * G0:
        notes.append(f"accel_axial of time base {base!r} reads {pad / G0:+.3f} g on the pad instead of +1 g: "
                     "gravity removed by the logger, 1 g added back")
        return a + G0
    return a


def _check_pressure(p, src, column):
    pad = float(np.median(p[: max(1, min(len(p), 20))]))
    lo, hi = PAD_PRESSURE_PA
    if not lo <= pad <= hi:
        guess = "hPa?" if lo <= pad * 100 <= hi else "Pa?" if lo <= pad / 100 <= hi else             "kPa?" if lo <= pad * 1000 <= hi else "not a static pressure?"
        raise ModelError(src, f"column {column!r}", f"pressure reads {pad:.6g} Pa on the pad, outside "
                                                    f"{lo / 1000:g}-{hi / 1000:g} kPa: {guess}")


def _mask_descent(channels, src, notes):
    """Cut every channel at the altitude channel's apogee (ejection and descent are no data for
    a rail-to-apogee model); a note counts what was masked."""
    if "altitude_agl" not in channels:
        return channels
    h = channels["altitude_agl"]
    asc = h.t >= 0
    if asc.sum() < 5:
        return channels
    v = np.where(asc, h.values, -np.inf)
    # a 5-sample running median keeps a single ejection spike from passing for the apogee
    pad = np.pad(v, 2, mode="edge")
    med = np.median(np.stack([pad[i:i + len(v)] for i in range(5)]), axis=0)
    j = int(np.argmax(np.where(asc, med, -np.inf)))
    lo = max(0, j - 2)
    i = lo + int(np.argmax(v[lo:j + 3]))        # the highest raw sample next to the filtered peak
    t_ap = float(h.t[i])
    if i >= len(v) - 3:
        return channels
    out, n = {}, 0
    for name, ch in channels.items():
        keep = ch.t <= t_ap
        n += int((~keep).sum())
        out[name] = Channel(ch.t[keep], ch.values[keep], ch.unit, ch.derived_from) if keep.sum() >= 2 else ch
    if n:
        notes.append(f"{n} sample(s) after apogee (t > {t_ap:.2f} s after liftoff: ejection, descent) masked")
    return out


def read_log(path, columns: str | None = None, atmosphere=None, duplicates: str = "first",
             keep_descent: bool = False) -> FlightLog:
    """Read a measured flight log (CSV).

    Parameters
    ----------
    path : str or Path
        The CSV file: one header row, then numbers; ``#`` lines are comments.
    columns : str, optional
        Column SPEC (see the module docstring); None: a known file or ``name [unit]`` headers.
    atmosphere : Atmosphere-like, optional
        Site atmosphere for pressure -> altitude (``height_from_pressure``); None: the 1976
        standard atmosphere at sea level (noted).
    duplicates : str
        Policy for repeated time stamps, one of :data:`DUPLICATE_POLICIES` (default ``first``).
    keep_descent : bool
        Keep the samples after apogee (default: masked, see the module docstring).

    Returns
    -------
    FlightLog
        Channels in SI units, time [s] since liftoff.

    Raises
    ------
    ModelError
        Missing file or column, unknown unit or channel, a non-number, unsorted time, a repeated
        time with ``duplicates="error"``, a unit that cannot be right.
    """
    if duplicates not in DUPLICATE_POLICIES:
        raise ModelError("command line", "--duplicates", f"expected one of {', '.join(DUPLICATE_POLICIES)}, "
                                                         f"found {duplicates!r}")
    path = Path(path)
    src = str(path)
    header, rows, at_zero = _read_rows(path)
    notes: list[str] = []
    spec_src = "--columns"
    if columns is None:
        columns, n0 = _spec_from_header(header, src)
        notes += n0
        spec_src = src
    items = parse_spec(columns, spec_src)
    for it in items:
        if it.column not in header:
            raise ModelError(src, it.column, f"column missing (the header's {len(header)} columns do not include it)")
        if header.count(it.column) > 1:
            raise ModelError(src, it.column, "column name appears more than once in the header")
    dropped = 0
    channels: dict[str, Channel] = {}
    first_liftoff = None
    for base in dict.fromkeys(i.base for i in items):
        group = [i for i in items if i.base == base]
        conv = [_unit(i.unit, src, f"column {i.column!r}") for i in group]
        for i, (si, _) in zip(group, conv):
            want = "s" if i.channel.startswith("time") else CHANNELS[i.channel]
            if si != want:
                raise ModelError(src, f"column {i.column!r}", f"unit {i.unit!r} is not a unit of {i.channel} [{want}]")
        idx = [header.index(i.column) for i in group]
        data, lines = [], []
        for n, r in rows:
            cells = [r[j] if j < len(r) else "" for j in idx]
            if all(c == "" for c in cells):
                continue  # this time base has no sample on this row (columns of unequal length)
            data.append([_number(c, src, i.column, n) for c, i in zip(cells, group)])
            lines.append(n)
        arr = np.array(data, dtype=float).reshape(-1, len(group))
        lines = np.array(lines)
        bad = ~np.all(np.isfinite(arr), axis=1)
        if bad.any():
            dropped += int(bad.sum())
            shown = ", ".join(str(v) for v in lines[bad][:5]) + (" ..." if bad.sum() > 5 else "")
            notes.append(f"{int(bad.sum())} row(s) with a missing or NaN value dropped from time base "
                         f"{base!r} (lines {shown})")
            arr, lines = arr[~bad], lines[~bad]
        if len(arr) < 2:
            raise ModelError(src, f"column {group[0].column!r}", "fewer than two valid samples")
        arr = arr * np.array([f for _, f in conv])
        arr, lines, note = _duplicates(arr[:, 0], arr, lines, duplicates, src, group[0].column, base)
        if note:
            notes.append(note)
        if len(arr) < 2:
            raise ModelError(src, f"column {group[0].column!r}", "fewer than two distinct time stamps")
        t = arr[:, 0]
        _check_time_unit(t, group[0].unit, src, group[0].column)
        vals = {i.channel: arr[:, j] for j, i in enumerate(group) if j > 0}
        for j, i in enumerate(group):
            if i.channel == "accel_axial":
                vals["accel_axial"] = _check_accel(vals["accel_axial"], i.unit, src, i.column, base, notes)
            elif i.channel == "pressure":
                _check_pressure(vals["pressure"], src, i.column)
        derived = set()
        if "pressure" in vals and "altitude_agl" not in vals:
            atm = atmosphere
            if atm is None:
                atm = Atmosphere.standard(0.0)
                notes.append("pressure -> altitude through the 1976 standard atmosphere (no site given)")
            h = np.asarray(atm.height_from_pressure(vals["pressure"]), dtype=float)
            vals["altitude_agl"] = h - _pad_level(t, h, vals.get("accel_axial"))
            derived.add("altitude_agl")
            notes.append(f"altitude_agl of time base {base!r} from pressure, relative to the pad pressure")
        if at_zero:
            t0, how = 0.0, "t = 0 at liftoff (written so)"
        elif "accel_axial" in vals and (t0 := _liftoff_accel(t, vals["accel_axial"])) is not None:
            how = "from accel_axial"
        elif "altitude_agl" in vals and (t0 := _liftoff_altitude(t, vals["altitude_agl"])) is not None:
            how = "from altitude_agl"
        else:
            t0, how = float(t[0]), "not detected (no liftoff in accel_axial/altitude_agl): t = 0 at the first sample"
        notes.append(f"liftoff of time base {base!r} at {t0:g} s in the file's time, {how}")
        first_liftoff = t0 if first_liftoff is None else first_liftoff
        for name, v in vals.items():
            if name in channels:
                raise ModelError(src, name, "channel given twice")
            channels[name] = Channel(t=t - t0, values=v, unit=CHANNELS[name],
                                     derived_from="pressure" if name in derived else None)
    if len({i.base for i in items}) > 1:
        notes.append("several time bases: each aligned on its own liftoff")
    if not keep_descent:
        channels = _mask_descent(channels, src, notes)
    return FlightLog(source=src, channels=channels, liftoff_time_s=float(first_liftoff),
                     dropped_nan_rows=dropped, notes=tuple(notes))


def _pad_level(t, h, accel):
    """Median of ``h`` before liftoff (from the altitude itself; the pad pressure's height)."""
    t0 = _liftoff_altitude(t, h - h[0])
    sel = t <= (t0 if t0 is not None else t[0])
    return float(np.median(h[sel])) if sel.any() else float(h[0])


def write_log(path, log: FlightLog) -> Path:
    """Write ``log`` as CSV that :func:`read_log` reads back (t = 0 at liftoff, SI units).

    Channels sharing a time vector share a ``time [s]`` column (``time2 [s]`` ... for others);
    shorter groups leave their cells empty.
    """
    path = Path(path)
    groups: list[tuple[np.ndarray, list[str]]] = []
    for name, ch in log.channels.items():
        for t, names in groups:
            if t.shape == ch.t.shape and np.array_equal(t, ch.t):
                names.append(name)
                break
        else:
            groups.append((np.asarray(ch.t, dtype=float), [name]))
    header, cols = [], []
    for k, (t, names) in enumerate(groups):
        header.append("time [s]" if k == 0 else f"time{k + 1} [s]")
        cols.append(t)
        for n in names:
            header.append(f"{n} [{log.channels[n].unit}]")
            cols.append(np.asarray(log.channels[n].values, dtype=float))
    n_rows = max(len(c) for c in cols)
    with open(path, "w", newline="") as fh:
        fh.write(_AT_ZERO + "\n")
        fh.write(f"# source: {log.source}\n")
        w = csv.writer(fh)
        w.writerow(header)
        for i in range(n_rows):
            w.writerow([f"{c[i]:.10g}" if i < len(c) else "" for c in cols])
    return path
