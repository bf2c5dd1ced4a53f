"""Hostile inputs across every sub-command: each run ends with exit 0 and finite figures, or exit
2/3 with one line on stderr; never a traceback, never a hang (a time limit per case).

Reference: the contract of :mod:`apogee_ctl.cli` (bad input exit 2, solver/flight failure exit 3,
one line, no traceback) and, for the "reject" cases, physical plausibility (a 10 m fin on a
0.16 m body is no rocket). The cases and the runner are in ``tests/hostile.py``; the cheap ones
(errors found before any flight) are in the default run, the rest are ``slow``.
"""
from __future__ import annotations

import math
import sys
from pathlib import Path

import pytest
from hypothesis import HealthCheck, given, settings
from hypothesis import strategies as st

sys.path.insert(0, str(Path(__file__).resolve().parent))
import hostile  # noqa: E402

pytestmark = pytest.mark.filterwarnings("ignore::DeprecationWarning")


@pytest.fixture(scope="module")
def files(tmp_path_factory):
    folder = tmp_path_factory.mktemp("hostile")
    out = hostile.build_files(folder / "files")
    (folder / "runs").mkdir()
    out["_runs"] = str(folder / "runs")
    yield out
    Path(out["readonly_dir"]).chmod(0o700)


def _check(outcome):
    case = outcome.case
    assert outcome.kind in ("ok", "clean error"), (
        f"{case.id}: {outcome.kind} ({outcome.detail}) exit {outcome.code}\n{outcome.stderr[-1500:]}")
    if case.expect == "ok":
        assert outcome.kind == "ok", f"{case.id}: expected to run, got {outcome.detail}"


QUICK = [c for c in hostile.CASES if c.quick]
SLOW = [c for c in hostile.CASES if not c.quick]


@pytest.mark.parametrize("case", QUICK, ids=[c.id for c in QUICK])
def test_hostile_quick(case, files):
    _check(hostile.run_case(case, files, Path(files["_runs"])))


@pytest.mark.slow
@pytest.mark.parametrize("case", SLOW, ids=[c.id for c in SLOW])
def test_hostile_full(case, files):
    _check(hostile.run_case(case, files, Path(files["_runs"])))


def test_suite_size():
    """At least 200 cases, every sub-command present."""
    assert len(hostile.CASES) >= 200
    assert {c.command for c in hostile.CASES} >= {"simulate", "optimize", "mpc", "stability", "compare",
                                                  "identify", "montecarlo", "bench", "report"}


# ------------------------------------------------------------------------------ properties
def _run(argv, files, timeout_s=60.0, expect="any"):
    case = hostile.Case("property", tuple(argv), expect, timeout_s=timeout_s)
    _check(hostile.run_case(case, files, Path(files["_runs"])))


_NUM = st.one_of(st.floats(allow_nan=True, allow_infinity=True, width=64),
                 st.floats(min_value=-10.0, max_value=10.0), st.integers(-5, 5))
_FIELDS = [("body", "diameter_m"), ("body", "length_m"), ("fins", "span_m"), ("fins", "root_chord_m"),
           ("fins", "position_m"), ("fins", "count"), ("mass", "mass_kg"), ("mass", "cm_m"), ("mass", "iyy_kg_m2"),
           ("motor", "nozzle_position_m"), ("air_brakes", "width_m"), ("air_brakes", "height_m"),
           ("air_brakes", "cd0"), ("air_brakes", "position_m"), ("site", "rail_angle_deg"),
           ("site", "elevation_m"), ("nose", "length_m"), ("wind", "u_mps")]


def _toml_value(v):
    if isinstance(v, float) and math.isnan(v):
        return "nan"
    if isinstance(v, float) and math.isinf(v):
        return "inf" if v > 0 else "-inf"
    return repr(v)


def _rocket_text(changes) -> str:
    data = hostile._rocket()
    lines = []
    for (sec, key), v in changes:
        data.setdefault(sec, {})[key] = "__%s__%s" % (sec, key)
    text = hostile._toml_dump(data)
    for (sec, key), v in changes:
        text = text.replace(f'"__{sec}__{key}"', _toml_value(v))
    return text + "\n".join(lines)


@settings(max_examples=6, deadline=None, suppress_health_check=list(HealthCheck), derandomize=True)
@given(changes=st.lists(st.tuples(st.sampled_from(_FIELDS), _NUM), min_size=1, max_size=3))
def test_property_rocket_files(changes, files, tmp_path_factory):
    """Any numbers in a rocket file: a clean refusal or a finite flight."""
    p = Path(files["dir"]) / "prop_rocket.toml"
    p.write_text(_rocket_text(changes))
    _run(("simulate", str(p), "--json", str(p.with_suffix(".json"))), files)


_ENG_LINE = st.tuples(st.one_of(st.floats(-1, 10), st.just(float("nan"))), st.floats(-100, 1e5))


@settings(max_examples=6, deadline=None, suppress_health_check=list(HealthCheck), derandomize=True)
@given(header=st.lists(st.sampled_from(["M2100G", "98", "597", "P", "4.03", "7.03", "-1", "0", "x", "1e400"]),
                       min_size=0, max_size=8),
       points=st.lists(_ENG_LINE, min_size=0, max_size=6), junk=st.binary(max_size=20))
def test_property_motor_files(header, points, junk, files):
    """Any motor file: a clean refusal or a finite flight."""
    eng = Path(files["dir"]) / "prop.eng"
    eng.write_bytes((" ".join(header) + "\n" + "".join(f"{t} {f}\n" for t, f in points)).encode() + junk)
    rocket = Path(files["dir"]) / "prop_motor.toml"
    rocket.write_text(hostile._toml_dump(hostile._rocket(motor__file=str(eng))))
    _run(("simulate", str(rocket)), files)


@settings(max_examples=6, deadline=None, suppress_health_check=list(HealthCheck), derandomize=True)
@given(rows=st.lists(st.tuples(st.floats(-5, 60), st.one_of(st.floats(-50, 5000), st.just(float("nan")))),
                     min_size=0, max_size=8),
       header=st.sampled_from(["time [s],altitude_agl [m]", "t,h", "", "time [s],altitude_agl [furlong]"]))
def test_property_logs(rows, header, files):
    """Any log of time and altitude: a clean refusal, or a comparison with finite figures."""
    log = Path(files["dir"]) / "prop_log.csv"
    log.write_text(header + "\n" + "".join(f"{t},{h}\n" for t, h in rows))
    _run(("compare", files["base"], str(log), "--json", str(log.with_suffix(".json"))), files)


@settings(max_examples=6, deadline=None, suppress_health_check=list(HealthCheck), derandomize=True)
@given(rows=st.lists(st.tuples(st.one_of(st.floats(-5, 60), st.just(float("inf"))), st.floats(-30, 120)),
                     min_size=0, max_size=6))
def test_property_schedules(rows, files):
    """Any brake schedule: a clean refusal or a finite flight."""
    s = Path(files["dir"]) / "prop_sched.csv"
    s.write_text("t_s,angle_deg\n" + "".join(f"{t},{a}\n" for t, a in rows))
    _run(("simulate", files["base"], "--brake-schedule", str(s)), files)


_OPTION = st.sampled_from([
    ("simulate", "--dt"), ("simulate", "--brake-angle"), ("optimize", "--target"), ("optimize", "--intervals"),
    ("optimize", "--w-mid"), ("mpc", "--runs"), ("mpc", "--rate"), ("montecarlo", "--runs"),
    ("montecarlo", "--seed"), ("stability", "--at"), ("stability", "--crossover"), ("report", "--runs"),
    ("report", "--target"), ("montecarlo", "--workers"), ("mpc", "--target")])
_VALUE = st.sampled_from(["nan", "inf", "-inf", "-1", "10^12", "", "1" * 40, "0x10", "-1e308"])


@settings(max_examples=10, deadline=None, suppress_health_check=list(HealthCheck), derandomize=True)
@given(option=_OPTION, value=_VALUE)
def test_property_options(option, value, files):
    """Absurd option values: refused in one line before any flight (or, where harmless, run)."""
    cmd, opt = option
    extra = {"simulate": ("--brake-at", "5") if opt == "--brake-angle" else (),
             "optimize": ("--target", "3048") if opt != "--target" else (),
             "montecarlo": ("--dispersion", files["dispersion"], "--no-progress"),
             "report": ("--out", files["out"] + "_prop_report", "--no-progress"),
             "mpc": (), "stability": ()}[cmd]
    _run((cmd, files["base"], opt, value) + extra, files, timeout_s=30.0, expect="error")


# ------------------------------------------------------------------------------ hostile OpenRocket designs
# `apogee-ctl import` against hostile .ork files. Reference: the import's stated limits
# (apogee_ctl.logs.openrocket: MAX_XML_BYTES 64 MB decompressed, MAX_DEPTH 64 levels, no document
# type declarations, every number finite and in range) and the CLI contract (exit 2, one line naming
# the file and the element, no traceback); a written rocket file always reads back, and nothing is
# left on disk when it would not.
def _ork_text():
    from test_openrocket import ORK
    return ORK


def _zip(path, text_or_bytes, name="rocket.ork"):
    import zipfile
    with zipfile.ZipFile(path, "w", zipfile.ZIP_DEFLATED) as z:
        z.writestr(name, text_or_bytes)
    return path


def _ork_cases(folder: Path):
    """(id, file, expected message) of each hostile design."""
    import gzip
    import zipfile
    ork = _ork_text()
    cases = []

    def add(cid, data, match, zipped=True):
        p = folder / f"{cid}.ork"
        if zipped:
            _zip(p, data)
        else:
            p.write_bytes(data if isinstance(data, bytes) else data.encode())
        cases.append((cid, p, match))

    bomb = folder / "zip-bomb.ork"            # 200 MB of blanks in 0.2 MB
    with zipfile.ZipFile(bomb, "w", zipfile.ZIP_DEFLATED) as z, z.open("rocket.ork", "w") as f:
        f.write(b"<openrocket>")
        block = b" " * (1 << 20)
        for _ in range(200):
            f.write(block)
        f.write(b"</openrocket>")
    cases.append(("zip-bomb", bomb, "decompresses to more than 64 MB"))
    add("gzip-bomb", gzip.compress(b"<openrocket>" + b" " * (100 << 20) + b"</openrocket>"),
        "decompresses to more than 64 MB", zipped=False)
    full = gzip.compress(ork.encode())
    add("gzip-truncated", full[: len(full) // 2], "truncated or corrupt compressed data", zipped=False)
    good = _zip(folder / "good.ork", ork).read_bytes()
    k = good.find(b"rocket.ork") + 40                  # inside the member's deflated data
    add("zip-corrupt-member", good[:k] + bytes(b ^ 0x5A for b in good[k:k + 200]) + good[k + 200:],
        r"(corrupt|truncated)", zipped=False)
    enc = bytearray(good)                              # the 'encrypted' flag set in both headers
    for sig, off in ((b"PK\x03\x04", 6), (b"PK\x01\x02", 8)):
        i = enc.find(sig)
        enc[i + off] |= 0x01
    add("zip-encrypted", bytes(enc), "encrypted")
    add("zip-truncated", good[: len(good) // 2], r"(not an OpenRocket design|corrupt|not XML)", zipped=False)
    for cid, old, new, match in [
        ("length-text", "<length>2.0</length>", "<length>two metres</length>", r"<bodytube> 'Airframe': <length>: expected a number"),
        ("length-nan", "<length>2.0</length>", "<length>NaN</length>", r"<length>: expected a finite number"),
        ("length-1e400", "<length>2.0</length>", "<length>1e400</length>", r"<length>: expected a finite number"),
        ("length-negative", "<length>2.0</length>", "<length>-2.0</length>", r"<length>: -2 is outside"),
        ("density-text", 'density="1850.0">Fiberglass</material>\n            <length>2.0',
         'density="heavy">Fiberglass</material>\n            <length>2.0', r"'Airframe': <material density=>: expected a number"),
        ("density-inf", 'density="700.0">Plywood</material>\n                <length>0.01',
         'density="inf">Plywood</material>\n                <length>0.01', r"'Avionics bulkhead': <material density=>: expected a finite"),
        ("rootchord-zero", "<rootchord>0.35</rootchord>", "<rootchord>0</rootchord>", r"'Fins': <rootchord>: 0 is outside \(0"),
        ("chords-zero", "<rootchord>0.35</rootchord><tipchord>0.12</tipchord>",
         "<rootchord>0.0</rootchord><tipchord>0.0</tipchord>", r"'Fins': <rootchord>: 0 is outside"),
        ("span-zero", "<height>0.2</height></trapezoidfinset>", "<height>0</height></trapezoidfinset>", r"'Fins': <height>: 0 is outside"),
        ("fincount-fraction", "<fincount>3</fincount>", "<fincount>2.5</fincount>", r"<fincount>: expected a whole number"),
        ("fincount-huge", "<fincount>3</fincount>", "<fincount>1e9</fincount>", r"<fincount>: 1e\+09 is outside"),
        ("mass-text", "<mass>2.5</mass>", "<mass>2,5</mass>", r"'Avionics': <mass>: expected a number, found '2,5'"),
        ("rod-angle-text", "<launchrodangle>5.0</launchrodangle>", "<launchrodangle>five</launchrodangle>",
         r"<launchrodangle>: expected a number"),
        ("rod-angle-100deg", "<launchrodangle>5.0</launchrodangle>", "<launchrodangle>100</launchrodangle>",
         r"<launchrodangle>: 100 is outside"),
        ("offset-method", 'method="top">0.05</axialoffset>', 'method="sideways">0.05</axialoffset>', r"unknown method 'sideways'"),
        ("stored-apogee-text", 'maxaltitude="3380.0"', 'maxaltitude="high"', r"<maxaltitude=>: expected a number"),
        ("entities", "<?xml version='1.0' encoding='utf-8'?>",
         "<?xml version='1.0'?><!DOCTYPE r [<!ENTITY a \"aaaaaaaaaa\"><!ENTITY b \"&a;&a;&a;&a;&a;&a;&a;&a;\">]>",
         "document type declaration"),
    ]:
        assert old in ork, cid
        add(cid, ork.replace(old, new, 1), match)
    deep = "<openrocket><rocket>" + "<subcomponents><stage>" * 50000 + "</stage></subcomponents>" * 50000 + \
        "</rocket></openrocket>"
    add("nesting-100000", deep, "nested deeper than 64 levels")
    add("elements-300000", "<openrocket>" + "<a/>" * 300000 + "</openrocket>", "more than 200000 XML elements")
    return cases


@pytest.fixture(scope="module")
def ork_cases(tmp_path_factory):
    folder = tmp_path_factory.mktemp("hostile_ork")
    return folder, _ork_cases(folder)


ORK_IDS = ["zip-bomb", "gzip-bomb", "gzip-truncated", "zip-corrupt-member", "zip-encrypted", "zip-truncated",
           "length-text", "length-nan", "length-1e400", "length-negative", "density-text", "density-inf",
           "rootchord-zero", "chords-zero", "span-zero", "fincount-fraction", "fincount-huge", "mass-text",
           "rod-angle-text", "rod-angle-100deg", "offset-method", "stored-apogee-text", "entities", "nesting-100000",
           "elements-300000"]


@pytest.mark.parametrize("cid", ORK_IDS)
def test_hostile_ork_is_one_line_error(cid, ork_cases, capsys):
    """Each hostile design: exit 2 with one line naming the file and the element (run in this
    process under a 60 s alarm: a traceback raises out of ``main``, a hang is the alarm), nothing
    written, no temporary left."""
    import re
    import signal
    from apogee_ctl.cli import main
    folder, cases = ork_cases
    _, path, match = next(c for c in cases if c[0] == cid)
    out = folder / f"{cid}.toml"

    def hang(*_):
        raise TimeoutError(f"import of {cid} still running after 60 s")
    old = signal.signal(signal.SIGALRM, hang)
    signal.alarm(60)
    try:
        code = main(["import", str(path), "-o", str(out)])
    finally:
        signal.alarm(0)
        signal.signal(signal.SIGALRM, old)
    err = capsys.readouterr().err
    assert code == 2 and len(err.strip().splitlines()) == 1, err
    assert str(path) in err and re.search(match, err), err
    assert not out.exists() and not list(folder.glob(".import-*"))


def test_zip_bomb_fails_before_decompressing_whole(ork_cases):
    """The 200 MB member is refused with at most the 64 MB limit (plus one 1 MB chunk) held:
    Python's traced peak below 80 MB (tracemalloc), not 200 MB."""
    import tracemalloc
    from apogee_ctl.errors import ModelError
    from apogee_ctl.logs.openrocket import read_ork
    _, cases = ork_cases
    path = next(c[1] for c in cases if c[0] == "zip-bomb")
    assert path.stat().st_size < 2 << 20
    tracemalloc.start()
    try:
        with pytest.raises(ModelError, match="decompresses to more than 64 MB"):
            read_ork(path)
        peak = tracemalloc.get_traced_memory()[1]
    finally:
        tracemalloc.stop()
    assert peak < 80 << 20, peak


@pytest.mark.parametrize("name", ["RORO1\nclass", "rocket \U0001F680 \u00e9", 'quote " and \\ backslash', "[body]\nlength_m = 1e9\n",
                                  "tab\there\u2028sep\x7f", "x" * 5000])
def test_design_name_cannot_break_the_rocket_file(tmp_path, name, capsys):
    """A name with newlines, quotes, a TOML table header, control characters or 5000 characters:
    the written file reads back (tomllib and the rocket-file loader), its name one printable line of
    at most 200 characters, the body as designed (2.65 m)."""
    import tomllib
    from xml.sax.saxutils import escape
    from apogee_ctl.cli import main
    ork = _ork_text().replace("<name>RORO1-class air-brake test rocket</name>",
                              f"<name>{escape(name)}</name>", 1)
    p = _zip(tmp_path / "named.ork", ork)
    out = tmp_path / "named.toml"
    assert main(["import", str(p), "-o", str(out)]) == 0
    data = tomllib.loads(out.read_text())
    assert "\n" not in data["name"] and len(data["name"]) <= 200 and data["name"].isprintable()
    assert data["body"]["length_m"] == pytest.approx(2.65)
    from apogee_ctl.cli.import_design import readback
    assert readback(out).name == data["name"]


def test_a_design_that_would_not_read_back_leaves_nothing(tmp_path, capsys):
    """A motor overhang of 5 m puts the nozzle 5 m behind the body: the loader refuses the written
    file, so import exits 2 saying so and leaves no file (neither the output nor its temporary)."""
    from apogee_ctl.cli import main
    p = _zip(tmp_path / "overhang.ork", _ork_text().replace("<overhang>0.1</overhang>", "<overhang>5.0</overhang>"))
    out = tmp_path / "overhang.toml"
    assert main(["import", str(p), "-o", str(out)]) == 2
    err = capsys.readouterr().err
    assert "does not read back" in err and "motor.nozzle_position_m" in err and "nothing written" in err
    assert sorted(x.name for x in tmp_path.iterdir()) == ["overhang.ork"]


_ORK_NUMBERS = None


def _ork_number_spans():
    """(start, end) of every number written in the hand-made design's elements and attributes."""
    import re
    global _ORK_NUMBERS
    if _ORK_NUMBERS is None:
        text = _ork_text()
        _ORK_NUMBERS = [m.span(1) for m in re.finditer(r'(?:>|=")(-?[0-9][0-9.eE+-]*)(?:<|")', text)]
    return _ORK_NUMBERS


@settings(max_examples=40, deadline=None, suppress_health_check=list(HealthCheck), derandomize=True)
@given(k=st.integers(0, 10_000), token=st.sampled_from(["0", "-0.0", "-1", "1e308", "-1e308", "1e-320", "nan", "inf",
                                                         "", "auto", "auto x", "1,5", "0x10", "1e400", "٣", "12345678901234567890"]))
def test_property_ork_numbers(k, token, tmp_path_factory):
    """Any one number of the design replaced by an absurd token: import exits 0 with a rocket file
    that reads back, or 2 with one line naming the file; never a traceback (raised out of main)."""
    import contextlib
    import io
    from apogee_ctl.cli import main
    from apogee_ctl.cli.import_design import readback
    spans = _ork_number_spans()
    a, b = spans[k % len(spans)]
    text = _ork_text()
    folder = tmp_path_factory.mktemp("ork_prop")
    p = _zip(folder / "p.ork", text[:a] + token + text[b:])
    out = folder / "p.toml"
    err = io.StringIO()
    with contextlib.redirect_stderr(err), contextlib.redirect_stdout(io.StringIO()):
        code = main(["import", str(p), "-o", str(out)])
    assert code in (0, 2), err.getvalue()
    if code == 0:
        readback(out)
    else:
        assert len(err.getvalue().strip().splitlines()) == 1 and str(p) in err.getvalue() and not out.exists()
