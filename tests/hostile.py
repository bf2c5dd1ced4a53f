"""Hostile inputs for every sub-command, and the runner that classifies how each one ends.

A case is a command line built from hostile files (rocket, motor, log, schedule) written into a
folder by :func:`build_files`, with what a correct tool must do with it:

- ``"ok"``: exit 0 with finite figures;
- ``"reject"``: exit 2 or 3 with one line on stderr, or exit 0 with a ``warning:`` line on stderr
  (the input is valid-looking nonsense or out of the model's range: silence is the failure);
- ``"error"``: exit 2 or 3 with one line on stderr;
- ``"any"``: either of the above, as long as it is clean.

A case may also name words its output must hold (``must_say``: the quantity out of range, the
validity warning; missing is silent nonsense), words it must not hold (``must_not_say``: the
content of a file it could not parse) and files it must leave as they were (``untouched``: a
user's own files in an output folder).

:func:`run_case` runs ``apogee_ctl.cli.main`` in a forked child (the imports are paid once, a
hang is killed at the time limit) and returns one of the outcomes of :data:`OUTCOMES`.
``python tests/hostile.py [--all] [--out FILE]`` prints the table of outcomes by command.
"""
from __future__ import annotations

import json
import multiprocessing as mp
import os
import re
import stat
import sys
import time
import tomllib
from dataclasses import dataclass
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]
MODELS = ROOT / "models"
BASE = MODELS / "roro1_airbrakes.toml"
NDRT = MODELS / "ndrt_2020.toml"
NDRT_LOG = MODELS / "logs" / "ndrt_2020_flight_data.csv"
MOTOR = MODELS / "motors" / "AeroTech_M2100G.eng"

SECRET = "SECRET-7f3a"        #: marks every line of a file that must never be quoted in an error
OUTCOMES = ("traceback", "hang", "non-finite", "silent nonsense", "wrong outcome", "clean error", "ok")
_NONFINITE = re.compile(r"(?<![A-Za-z_])(nan|inf|infinity)(?![A-Za-z_])", re.IGNORECASE)


@dataclass(frozen=True)
class Case:
    """One hostile command line: ``argv`` may hold ``{name}`` fields filled from the files."""

    id: str
    argv: tuple
    expect: str = "any"          #: ok, reject, error or any
    timeout_s: float = 120.0
    quick: bool = False          #: part of the default (fast) test run
    outputs: tuple = ()          #: files written (checked for strict JSON / finite numbers)
    must_say: tuple = ()         #: words the output (stdout, stderr, the outputs) must hold: else silent
    must_not_say: tuple = ()     #: words no output may hold (a file's content quoted back)
    untouched: tuple = ()        #: files whose bytes must be the same after the run (a user's own)

    @property
    def command(self) -> str:
        return self.argv[0]


@dataclass
class Outcome:
    case: Case
    kind: str
    code: int | None
    stderr: str
    seconds: float
    detail: str = ""


# ------------------------------------------------------------------------------ files
def _toml_dump(data: dict) -> str:
    from apogee_ctl.cli.identify import dumps_toml
    return dumps_toml(data)


def _rocket(base: Path = BASE, **changes) -> dict:
    data = tomllib.loads(base.read_text())
    data["motor"]["file"] = str((base.parent / data["motor"]["file"]).resolve())
    for path, value in changes.items():
        keys = path.split("__")
        d = data
        for k in keys[:-1]:
            d = d.setdefault(k, {})
        if value is None:
            d.pop(keys[-1], None)
        else:
            d[keys[-1]] = value
    return data


def _eng_scaled(thrust_scale: float) -> str:
    out = []
    for line in MOTOR.read_text().splitlines():
        parts = line.split()
        if len(parts) == 2 and not line.startswith(";"):
            out.append(f"   {parts[0]} {float(parts[1]) * thrust_scale:.3f}")
        else:
            out.append(line)
    return "\n".join(out) + "\n"


def _margin_cm(margin_cal: float) -> float:
    """``mass.cm_m`` of the base rocket that gives a small-angle margin of ``margin_cal`` at lift-off."""
    from apogee_ctl.model.config import load_rocket
    from apogee_ctl.model.dynamics import FlightModel
    from dataclasses import replace
    cfg = load_rocket(BASE)

    def margin(cm):
        m = FlightModel.from_config(cfg.with_changes(mass=replace(cfg.mass, cm_m=cm)))
        return float(m.stability(0.0, 1e-4, 0.05, m.p_default)[0])
    a, b = cfg.mass.cm_m, cfg.mass.cm_m + 0.3       # the margin is linear in the dry centre of mass
    ma, mb = margin(a), margin(b)
    return a + (margin_cal - ma) * (b - a) / (mb - ma)


def build_files(folder: Path) -> dict:
    """Write the hostile files into ``folder``; returns their paths by name (as strings)."""
    folder = Path(folder)
    folder.mkdir(parents=True, exist_ok=True)
    f = {"base": str(BASE), "ndrt": str(NDRT), "ndrt_log": str(NDRT_LOG), "calisto": str(MODELS / "calisto.toml"),
         "dir": str(folder), "dispersion": str(MODELS / "dispersion_typical.toml")}

    def rocket(name, data):
        p = folder / f"{name}.toml"
        p.write_text(_toml_dump(data))
        f[name] = str(p)

    rocket("cg_behind", _rocket(mass__cm_m=2.55))
    rocket("fin_10m", _rocket(fins__span_m=10.0))
    rocket("big_plates", _rocket(air_brakes__count=2, air_brakes__width_m=1.0, air_brakes__height_m=1.0))
    rocket("nozzle_ahead", _rocket(motor__nozzle_position_m=0.097))
    hot = folder / "hot.eng"
    hot.write_text(_eng_scaled(6.0))
    f["hot_motor"] = str(hot)
    rocket("mach23", _rocket(motor__file=str(hot)))
    rocket("margin_m002", _rocket(mass__cm_m=round(_margin_cm(-0.02), 5)))
    rocket("diameter_1e6", _rocket(body__diameter_m=1e6))
    drag = folder / "drag_1e300.csv"
    drag.write_text("mach,cd\n0.0,1e300\n1.0,1e300\n3.0,1e300\n")
    rocket("cd_1e300", _rocket(aero__drag_table_power_off=str(drag), aero__drag_table_power_on=str(drag)))
    rocket("brake_cd0_1e300", _rocket(air_brakes__cd0=1e300))
    rocket("wind_500", _rocket(wind__u_mps=500.0))
    rocket("heavy", _rocket(mass__mass_kg=400.0))
    rocket("name_mathtext", _rocket(name="$\\frac{1}$"))
    rocket("name_newline", _rocket(name="RORO1\nAB = 1\n[evil]"))
    rocket("tiny_fins", _rocket(fins__span_m=0.01))
    (folder / "binary.toml").write_bytes(bytes(range(256)) * 4)
    f["binary"] = str(folder / "binary.toml")
    text = BASE.read_text().replace('description = "', 'description = "caf\xe9 ')
    (folder / "latin1.toml").write_bytes(text.encode("latin-1"))
    f["latin1"] = str(folder / "latin1.toml")
    (folder / "binary.eng").write_bytes(b"\x00\xff\xfe" * 300)
    rocket("binary_motor", _rocket(motor__file=str(folder / "binary.eng")))
    (folder / "latin1.eng").write_bytes(MOTOR.read_text().replace("Aerotech", "A\xe9rotech").encode("latin-1"))
    rocket("latin1_motor", _rocket(motor__file=str(folder / "latin1.eng")))
    # logs
    lines = NDRT_LOG.read_text().splitlines()
    head, rows = lines[0], lines[1:]
    f["log_10s"] = _write(folder / "log_10s.csv", [head] + [r for r in rows if float(r.split(",")[3]) <= 10.0])
    f["log_pad"] = _write(folder / "log_pad.csv", [head] + [r.replace(r.split(",")[4], "0.0") for r in rows[:40]])
    f["log_3rows"] = _write(folder / "log_3rows.csv", [head] + rows[:3])
    f["log_header_only"] = _write(folder / "log_header.csv", [head])
    (folder / "log_binary.csv").write_bytes(os.urandom(3000))
    f["log_binary"] = str(folder / "log_binary.csv")
    (folder / "log_latin1.csv").write_bytes(("# caf\xe9\n" + "\n".join(lines)).encode("latin-1"))
    f["log_latin1"] = str(folder / "log_latin1.csv")
    f["log_nan"] = _write(folder / "log_nan.csv", [head] + [",".join("nan" for _ in r.split(",")) for r in rows[:50]])
    # schedules
    f["sched_ok"] = _write(folder / "sched.csv", ["t_s,angle_deg", "0,0", "5,20", "10,40", "30,40"])
    (folder / "sched_binary.csv").write_bytes(b"\x89PNG\r\n\x1a\n" + os.urandom(500))
    f["sched_binary"] = str(folder / "sched_binary.csv")
    (folder / "sched_latin1.csv").write_bytes("t_s,angle_\xe9\n0,0\n5,20\n".encode("latin-1"))
    f["sched_latin1"] = str(folder / "sched_latin1.csv")
    f["sched_too_wide"] = _write(folder / "sched_wide.csv", ["0,0", "5,200"])
    f["sched_one"] = _write(folder / "sched_one.csv", ["0,10"])
    # the quantity out of range, not a consequence
    giga = folder / "giga.eng"
    giga.write_text(_eng_scaled(1e9 / 2100.0))
    rocket("thrust_1e9", _rocket(motor__file=str(giga)))
    bt = {"brake_cd_1e6": [(0, 0, 0), (0, 1, 0), (1, 0, 1e6), (1, 1, 1e6)],
          "brake_falls": [(0, 0, 0), (0, 1, 0), (0.5, 0, 0.4), (0.5, 1, 0.5), (1, 0, 0.2), (1, 1, 0.6)],
          "brake_zeroes": [(0, 0, 0), (0, 1, 0), (0.5, 0, 0.4), (0.5, 1, 0.5), (1, 0, 0.0), (1, 1, 0.0)],
          "brake_level5": [(0, 0, 0), (0, 1, 0), (1, 0, 0.3), (1, 1, 0.4), (5, 0, 0.5), (5, 1, 0.6)],
          "brake_no_effect": [(0, 0, 0), (0, 1, 0), (1, 0, 0), (1, 1, 0)]}
    for name, rows in bt.items():
        t = folder / f"{name}.csv"
        t.write_text("deployment_level,mach,cd\n" + "".join(f"{a},{b},{c}\n" for a, b, c in rows))
        rocket(name, _rocket(aero__brake_drag_table=str(t)))
    rocket("body_1e300", _rocket(body__length_m=1e300))
    # a file that is not what its role expects, every line marked: never quoted back
    secret = "".join(f"{SECRET}{i}:x:{i}:{i}:{SECRET}:/home/{SECRET}:/bin/sh\n" for i in range(6))
    for ext in ("", ".eng", ".csv"):
        (folder / f"secret{ext}").write_text(secret)
    f["secret"], f["secret_csv"] = str(folder / "secret"), str(folder / "secret.csv")
    for role in ("motor__file", "site__weather", "aero__drag_table_power_off", "aero__brake_drag_table",
                 "wind__profile", "effects__thrust_correction"):
        for ext in ("", ".csv"):
            ch = {role: str(folder / f"secret{ext}")}
            if role == "site__weather":
                ch.update(site__temperature_C=None, site__pressure_Pa=None)
            rocket(f"secret_{role.split('__')[1]}{ext.replace('.', '_')}", _rocket(**ch))
    # export-fc folders: a user's own, an earlier export, one with a stranger beside the manifest
    user = folder / "fc_user"
    user.mkdir(exist_ok=True)
    (user / "Makefile").write_text("all:\n\techo the team's own build\n")
    f["fc_user"], f["fc_user_makefile"] = str(user), str(user / "Makefile")
    earlier = folder / "fc_earlier"
    earlier.mkdir(exist_ok=True)
    (earlier / "export.json").write_text(json.dumps({"tool": "apogee-ctl export-fc", "rocket": "RORO1-AB",
                                                     "files": {}, "built": {}}))
    f["fc_earlier"] = str(earlier)
    stranger = folder / "fc_stranger"
    stranger.mkdir(exist_ok=True)
    (stranger / "export.json").write_text((earlier / "export.json").read_text())
    (stranger / "apc_fc.c").write_text("/* the team's patched state machine */\n")
    f["fc_stranger"], f["fc_stranger_c"] = str(stranger), str(stranger / "apc_fc.c")
    # output places
    (folder / "a_file").write_text("in the way\n")
    f["file_in_way"] = str(folder / "a_file" / "out")
    f["missing_dir"] = str(folder / "no" / "such" / "folder" / "out")
    ro = folder / "readonly"
    ro.mkdir(exist_ok=True)
    os.chmod(ro, stat.S_IRUSR | stat.S_IXUSR)
    f["readonly"] = str(ro / "out")
    f["readonly_dir"] = str(ro)
    f["out"] = str(folder / "out")
    return f


def _write(path: Path, lines) -> str:
    path.write_text("\n".join(lines) + "\n")
    return str(path)


# ------------------------------------------------------------------------------ cases
def _cmd(rocket: str, command: str) -> tuple:
    """The cheapest full run of ``command`` on rocket file ``{rocket}``."""
    r = "{" + rocket + "}"
    return {
        "simulate": ("simulate", r),
        "stability": ("stability", r, "--at", "1.0", "5.0"),
        "optimize": ("optimize", r, "--target", "3048", "--intervals", "6", "--retarget", "0"),
        "mpc": ("mpc", r, "--runs", "1", "--workers", "1", "--controllers", "mpc"),
        "montecarlo": ("montecarlo", r, "--runs", "2", "--workers", "1", "--no-progress", "--dispersion", "{dispersion}"),
        "compare": ("compare", r, "{ndrt_log}"),
        "identify": ("identify", r, "{ndrt_log}", "--effects", "drag_scale", "--no-progress"),
        "report": ("report", r, "--runs", "0", "--out", "{out}_report_" + rocket, "--no-progress"),
    }[command]


ROCKET_COMMANDS = ("simulate", "stability", "optimize", "mpc", "montecarlo", "compare", "identify", "report")
_HOSTILE_ROCKETS = {          # rocket -> (expectation, commands it is tried with)
    "cg_behind": ("reject", ROCKET_COMMANDS),
    "fin_10m": ("reject", ROCKET_COMMANDS),
    "big_plates": ("reject", ROCKET_COMMANDS),
    "nozzle_ahead": ("reject", ROCKET_COMMANDS),
    "mach23": ("reject", ROCKET_COMMANDS),
    "margin_m002": ("reject", ROCKET_COMMANDS),
    "diameter_1e6": ("reject", ROCKET_COMMANDS),
    "cd_1e300": ("reject", ("simulate", "stability", "optimize", "montecarlo", "compare", "report")),
    "brake_cd0_1e300": ("reject", ("simulate", "optimize", "mpc")),
    "wind_500": ("reject", ("simulate", "stability", "montecarlo", "compare", "report")),
    "heavy": ("error", ("simulate", "montecarlo", "report")),
    "binary": ("error", ROCKET_COMMANDS),
    "latin1": ("error", ROCKET_COMMANDS),
    "binary_motor": ("error", ("simulate", "stability", "report")),
    "latin1_motor": ("error", ("simulate", "stability", "report")),
    "name_mathtext": ("ok", ("simulate", "report")),
    "name_newline": ("ok", ("simulate", "report")),
}


def _cases() -> list[Case]:
    cases = []
    quick_rockets = {"binary", "latin1", "fin_10m", "cg_behind", "big_plates", "nozzle_ahead", "diameter_1e6"}
    for rocket, (expect, commands) in _HOSTILE_ROCKETS.items():
        for c in commands:
            quick = rocket in quick_rockets and c in ("simulate", "stability") or rocket in ("binary", "latin1")
            cases.append(Case(f"{c}-{rocket}", _cmd(rocket, c), expect, quick=quick))
    # plain text from the rocket file wherever drawn or written
    cases += [
        Case("simulate-plot-name_mathtext", ("simulate", "{name_mathtext}", "--plot", "{out}_plot_math"), "ok"),
        Case("simulate-plot-name_newline", ("simulate", "{name_newline}", "--plot", "{out}_plot_nl"), "ok"),
        Case("simulate-json-name_newline", ("simulate", "{name_newline}", "--json", "{out}_nl.json"), "ok",
             outputs=("{out}_nl.json",)),
        Case("identify-write_model-name_newline",
             ("identify", "{name_newline}", "{ndrt_log}", "--effects", "drag_scale", "--no-progress",
              "--write-model", "{out}_nl_model.toml"), "ok", outputs=("{out}_nl_model.toml",)),
        Case("simulate-json-fin_10m", ("simulate", "{fin_10m}", "--json", "{out}_fin.json"), "reject",
             outputs=("{out}_fin.json",)),
        Case("simulate-json-mach23", ("simulate", "{mach23}", "--json", "{out}_mach.json", "--allow-unstable"),
             "reject", outputs=("{out}_mach.json",)),
        Case("simulate-allow_unstable-margin", ("simulate", "{margin_m002}", "--allow-unstable"), "reject"),
    ]
    # bad output paths, before any work is done
    outputs = [
        ("simulate", ("simulate", "{base}"), ("--json", "--csv", "--plot")),
        ("optimize", ("optimize", "{base}", "--target", "3048", "--intervals", "6", "--retarget", "0"),
         ("--json", "--schedule-csv", "--plot")),
        ("stability", ("stability", "{base}", "--at", "2"), ("--json", "--plot")),
        ("compare", ("compare", "{ndrt}", "{ndrt_log}"), ("--json", "--plot")),
        ("montecarlo", ("montecarlo", "{base}", "--runs", "2", "--workers", "1", "--no-progress", "--dispersion", "{dispersion}"),
         ("--json", "--csv", "--plot")),
        ("mpc", ("mpc", "{base}", "--runs", "1", "--workers", "1", "--controllers", "mpc"), ("--json", "--plot")),
        ("identify", ("identify", "{ndrt}", "{ndrt_log}", "--effects", "drag_scale", "--no-progress"),
         ("--json", "--plot", "--write-model")),
        ("report", ("report", "{base}", "--runs", "0", "--no-progress"), ("--out",)),
        ("bench", ("bench", "--quick"), ("--json",)),
    ]
    for cmd, argv, opts in outputs:
        for opt in opts:
            for place in ("missing_dir", "file_in_way", "readonly"):
                # a missing output folder (--plot, --out) is created; a missing folder of a file is an error
                expect = "any" if place == "missing_dir" and opt in ("--plot", "--out") else "error"
                if place == "readonly" and os.geteuid() == 0:
                    expect = "any"       # root writes into a read-only folder: nothing to refuse
                cid = f"{cmd}-{opt[2:]}-{place}"
                target = ("{dir}/missing_" + cid + "/such/out") if place == "missing_dir" else "{" + place + "}_" + cid
                cases.append(Case(cid, argv + (opt, target), expect, timeout_s=60.0,
                                  quick=expect == "error" and cmd in ("simulate", "stability", "optimize", "report")))
    # logs
    for log, expect in (("log_10s", "reject"), ("log_pad", "reject"), ("log_3rows", "reject"),
                        ("log_header_only", "error"), ("log_binary", "error"), ("log_latin1", "error"),
                        ("log_nan", "error")):
        for cmd in ("compare", "identify"):
            rocket = "{ndrt}" if expect == "reject" else "{base}"     # unreadable logs: the cheap rocket
            argv = (cmd, rocket, "{" + log + "}") + (("--effects", "drag_scale", "--no-progress") if cmd == "identify" else ())
            cases.append(Case(f"{cmd}-{log}", argv, expect, quick=log in ("log_binary", "log_latin1", "log_header_only")))
    cases += [
        Case("compare-other_rocket_log", ("compare", "{base}", "{ndrt_log}"), "reject"),
        Case("identify-other_rocket_log", ("identify", "{base}", "{ndrt_log}", "--effects", "thrust_scale",
                                           "--no-progress"), "reject"),
        Case("compare-ok", ("compare", "{ndrt}", "{ndrt_log}"), "ok"),
        Case("simulate-ok", ("simulate", "{base}"), "ok", quick=True),
        Case("stability-ok", ("stability", "{base}", "--at", "2"), "ok"),
    ]
    # schedules
    for s, expect in (("sched_ok", "ok"), ("sched_binary", "error"), ("sched_latin1", "error"),
                      ("sched_too_wide", "error"), ("sched_one", "any")):
        for cmd in ("simulate", "montecarlo"):
            argv = ((cmd, "{base}", "--brake-schedule", "{" + s + "}")
                    + (("--runs", "2", "--workers", "1", "--no-progress", "--dispersion", "{dispersion}")
                       if cmd == "montecarlo" else ()))
            cases.append(Case(f"{cmd}-{s}", argv, expect, quick=s in ("sched_binary", "sched_latin1")))
    # options
    big = str(10 ** 12)
    opts = [
        ("montecarlo-runs-1e12", ("montecarlo", "{base}", "--runs", big, "--no-progress", "--dispersion", "{dispersion}")),
        ("mpc-runs-1e12", ("mpc", "{base}", "--runs", big)),
        ("report-runs-1e12", ("report", "{base}", "--runs", big, "--out", "{out}_r12", "--no-progress")),
        ("optimize-intervals-1e5", ("optimize", "{base}", "--target", "3048", "--intervals", "100000")),
        ("optimize-retarget-1e6", ("optimize", "{base}", "--target", "3048", "--retarget", "1000000")),
        ("mpc-workers-1e6", ("mpc", "{base}", "--runs", "2", "--workers", "1000000")),
        ("montecarlo-workers-1e6", ("montecarlo", "{base}", "--runs", "2", "--workers", "1000000", "--no-progress", "--dispersion", "{dispersion}")),
        ("stability-at-1e6-instants", ("stability", "{base}", "--at") + tuple(["1.0"] * 100000)),
        ("simulate-dt-tiny", ("simulate", "{base}", "--dt", "1e-9")),
        ("simulate-brake-angle-nan", ("simulate", "{base}", "--brake-angle", "nan", "--brake-at", "5")),
        ("simulate-brake-angle-inf", ("simulate", "{base}", "--brake-angle", "inf", "--brake-at", "5")),
        ("simulate-brake-at-nan", ("simulate", "{base}", "--brake-angle", "10", "--brake-at", "nan")),
        ("montecarlo-brake-angle-nan", ("montecarlo", "{base}", "--runs", "2", "--dispersion", "{dispersion}", "--brake-angle", "nan",
                                        "--brake-at", "5", "--no-progress")),
        ("optimize-target-nan", ("optimize", "{base}", "--target", "nan")),
        ("optimize-w-mid-nan", ("optimize", "{base}", "--target", "3048", "--w-mid", "nan")),
        ("optimize-w-rate-neg", ("optimize", "{base}", "--target", "3048", "--w-rate", "-1")),
        ("mpc-target-inf", ("mpc", "{base}", "--target", "inf")),
        ("mpc-seed-neg", ("mpc", "{base}", "--runs", "1", "--seed", "-5", "--workers", "1", "--controllers", "mpc")),
        ("stability-at-nan", ("stability", "{base}", "--at", "nan")),
        ("stability-fin_10m-noat", ("stability", "{fin_10m}")),
        ("stability-crossover-inf", ("stability", "{base}", "--crossover", "inf")),
        ("compare-dt-nan", ("compare", "{ndrt}", "{ndrt_log}", "--dt", "nan")),
        ("compare-columns-garbage", ("compare", "{base}", "{ndrt_log}", "--columns", "time=,,==")),
        ("identify-channels-garbage", ("identify", "{base}", "{ndrt_log}", "--channels", "nope", "--no-progress")),
        ("report-target-neg", ("report", "{base}", "--target", "-3")),
        ("montecarlo-missing-dispersion", ("montecarlo", "{base}", "--dispersion", "{missing_dir}")),
        ("montecarlo-binary-dispersion", ("montecarlo", "{base}", "--dispersion", "{binary}")),
        ("simulate-missing-rocket", ("simulate", "{missing_dir}")),
        ("simulate-rocket-is-dir", ("simulate", "{dir}")),
        ("bench-rocket-binary", ("bench", "--quick", "--rocket", "{binary}")),
    ]
    for cid, argv in opts:
        cases.append(Case(cid, argv, "error", timeout_s=60.0, quick=True))
    for addr in ("nonsense", "tcp://", "tcp://localhost:99999", "tcp://256.1.1.1:8786", "tcp://127.0.0.1:9",
                 "http://[::1"):
        for cmd in ("montecarlo", "mpc"):
            argv = (cmd, "{base}", "--runs", "2", "--scheduler", addr) + (("--no-progress", "--dispersion", "{dispersion}") if cmd == "montecarlo" else ())
            cases.append(Case(f"{cmd}-scheduler-{addr}", argv, "error", timeout_s=60.0,
                              quick=addr in ("nonsense", "tcp://localhost:99999")))
    cases += _cases_named_quantities() + _cases_foreign_files() + _cases_export_fc() + _cases_written_places()
    ids = [c.id for c in cases]
    assert len(ids) == len(set(ids)), "duplicate case ids"
    return cases


def _cases_named_quantities() -> list[Case]:
    """Absurd quantities answered by name (not by a consequence such as a tumble), brake tables that
    lower the drag on opening or list levels beyond 1, a 1e300 m body, a window without samples, a
    flight beyond the aerodynamics warned in the report."""
    cases = []
    named = {"thrust_1e9": ("thrust", "times the lift-off weight"), "brake_cd_1e6": ("brake_drag_table", "Cd up to"),
             "brake_falls": ("brake_drag_table", "the Cd falls"), "brake_zeroes": ("brake_drag_table", "the Cd falls"),
             "brake_level5": ("brake_drag_table", "level 5"), "brake_no_effect": ("brake_drag_table", "adds no drag"),
             "body_1e300": ("body.length_m", "at most 200 m")}
    for rocket, words in named.items():
        for cmd in ("simulate", "optimize", "mpc", "report"):
            cases.append(Case(f"{cmd}-{rocket}", _cmd(rocket, cmd), "error", timeout_s=60.0, quick=cmd == "simulate",
                              must_say=words, must_not_say=("tumble", "Traceback")))
    cases.append(Case("export_fc-thrust_1e9", ("export-fc", "{thrust_1e9}", "--out", "{out}_fc_giga", "--no-build"),
                      "error", timeout_s=60.0, quick=True, must_say=("thrust",), must_not_say=("tumble",)))
    cases.append(Case("compare-window-empty", ("compare", "{ndrt}", "{ndrt_log}", "--window", "500:600"), "error",
                      timeout_s=60.0, quick=True, must_say=("--window", "fewer than two samples")))
    cases.append(Case("report-json-mach23", ("report", "{mach23}", "--runs", "0", "--out", "{out}_rep_mach23",
                                             "--no-progress"), "reject", timeout_s=120.0,
                      outputs=("{out}_rep_mach23/report.json",), must_say=("mach_beyond_model",)))
    return cases


def _cases_foreign_files() -> list[Case]:
    """A marked file in every role a rocket file or the command line gives a file: one clean error,
    the file's content never in it."""
    cases = []
    for role in ("file", "weather", "drag_table_power_off", "brake_drag_table", "profile", "thrust_correction"):
        for ext in ("", "_csv"):
            cases.append(Case(f"simulate-secret_{role}{ext}", ("simulate", "{secret_" + role + ext + "}"), "error",
                              timeout_s=60.0, quick=True, must_not_say=(SECRET,)))
    for cid, argv in (("compare-secret_log", ("compare", "{base}", "{secret_csv}")),
                      ("compare-secret_log-columns", ("compare", "{base}", "{secret_csv}", "--columns",
                                                      "time=t:s,altitude_agl=h:m")),
                      ("identify-secret_log", ("identify", "{base}", "{secret}", "--no-progress")),
                      ("simulate-secret_schedule", ("simulate", "{base}", "--brake-schedule", "{secret_csv}")),
                      ("montecarlo-secret_dispersion", ("montecarlo", "{base}", "--dispersion", "{secret}",
                                                        "--runs", "2", "--no-progress")),
                      ("mpc-secret_preset", ("mpc", "{base}", "--preset", "{secret}", "--runs", "1"))):
        cases.append(Case(cid, argv, "error", timeout_s=60.0, quick=True, must_not_say=(SECRET,)))
    return cases


def _cases_export_fc() -> list[Case]:
    """``export-fc``: only into a new, empty or its own folder; the plausibility checks of simulate;
    a target in the rocket's envelope."""
    fc = ("--no-build",)
    return [
        Case("export_fc-user_folder", ("export-fc", "{base}", "--out", "{fc_user}") + fc, "error", timeout_s=60.0,
             quick=True, must_say=("did not write",), untouched=("{fc_user_makefile}",)),
        Case("export_fc-user_folder-force", ("export-fc", "{base}", "--out", "{fc_user}", "--force") + fc, "error",
             timeout_s=60.0, quick=True, untouched=("{fc_user_makefile}",)),
        Case("export_fc-out-empty", ("export-fc", "{base}", "--out", "") + fc, "error", timeout_s=60.0, quick=True,
             must_say=("--out",)),
        Case("export_fc-earlier-no_force", ("export-fc", "{base}", "--out", "{fc_earlier}") + fc, "error",
             timeout_s=60.0, quick=True, must_say=("--force",)),
        Case("export_fc-stranger-force", ("export-fc", "{base}", "--out", "{fc_stranger}", "--force") + fc, "error",
             timeout_s=60.0, quick=True, must_say=("apc_fc.c",), untouched=("{fc_stranger_c}",)),
        Case("export_fc-unstable", ("export-fc", "{cg_behind}", "--out", "{out}_fc_unstable") + fc, "error",
             timeout_s=60.0, quick=True, must_say=("unstable",)),
        Case("export_fc-margin_m002", ("export-fc", "{margin_m002}", "--out", "{out}_fc_m002") + fc, "error",
             timeout_s=60.0, must_say=("unstable",)),
        Case("export_fc-fin_10m", ("export-fc", "{fin_10m}", "--out", "{out}_fc_fin") + fc, "error", timeout_s=60.0,
             quick=True),
        Case("export_fc-target-1e9", ("export-fc", "{base}", "--out", "{out}_fc_1e9", "--target", "1e9") + fc, "error",
             timeout_s=90.0, quick=True, must_say=("envelope",)),
        Case("export_fc-target-10", ("export-fc", "{base}", "--out", "{out}_fc_10", "--target", "10") + fc, "error",
             timeout_s=90.0, must_say=("envelope",)),
        Case("export_fc-mach23", ("export-fc", "{mach23}", "--out", "{out}_fc_mach23") + fc, "reject", timeout_s=90.0,
             must_say=("Mach",)),
    ]


def _cases_written_places() -> list[Case]:
    """Output places that exist but take no data (a full device, procfs): refused before the work,
    for root too."""
    cases = []
    for cid, argv in (("simulate-json-dev_full", ("simulate", "{base}", "--json", "/dev/full")),
                      ("simulate-csv-proc", ("simulate", "{base}", "--csv", "/proc/apogee_ctl_flight.csv")),
                      ("identify-write_model-dev_full", ("identify", "{ndrt}", "{ndrt_log}", "--effects", "drag_scale",
                                                         "--no-progress", "--write-model", "/dev/full")),
                      ("identify-json-proc", ("identify", "{ndrt}", "{ndrt_log}", "--effects", "drag_scale",
                                              "--no-progress", "--json", "/proc/apogee_ctl_identify.json")),
                      ("montecarlo-json-dev_full", ("montecarlo", "{base}", "--runs", "2", "--workers", "1",
                                                    "--no-progress", "--dispersion", "{dispersion}", "--json",
                                                    "/dev/full")),
                      ("report-out-proc", ("report", "{base}", "--runs", "0", "--no-progress", "--out",
                                           "/proc/apogee_ctl_report")),
                      ("optimize-plot-proc", ("optimize", "{base}", "--target", "3048", "--plot",
                                              "/proc/apogee_ctl_plots"))):
        cases.append(Case(cid, argv, "error", timeout_s=30.0, quick=True, must_say=(argv[-1],)))
    return cases


CASES = _cases()


# ------------------------------------------------------------------------------ running
def _fill(argv, files):
    return [a.format(**files) if "{" in a and "}" in a and not a.startswith("$") else a for a in argv]


def _child(argv, out_path, err_path):
    os.setsid()                      # its own group: a hang is killed with every worker it started
    os.environ.setdefault("APOGEE_CTL_NO_COMPILE", "1")   # input handling under test, not the C code
    fo = os.open(out_path, os.O_WRONLY | os.O_CREAT | os.O_TRUNC)
    fe = os.open(err_path, os.O_WRONLY | os.O_CREAT | os.O_TRUNC)
    os.dup2(fo, 1)
    os.dup2(fe, 2)
    sys.stdout = os.fdopen(1, "w", buffering=1)
    sys.stderr = os.fdopen(2, "w", buffering=1)
    try:
        from apogee_ctl.cli import main
        code = main(argv)
    except SystemExit as exc:
        code = exc.code if isinstance(exc.code, int) else (0 if exc.code is None else 2)
    except BaseException:
        import traceback
        traceback.print_exc()
        code = 97
    sys.stdout.flush()
    sys.stderr.flush()
    os._exit(int(code or 0))


def _strict_json(path):
    def bad(token):
        raise ValueError(f"non-finite {token} in JSON")
    json.loads(Path(path).read_text(), parse_constant=bad)


_WARM = []


def warm():
    """Import what every command imports, once, before the forks (each child starts warm)."""
    if _WARM:
        return
    import matplotlib
    matplotlib.use("Agg")
    import matplotlib.pyplot  # noqa: F401
    from apogee_ctl import cli, report  # noqa: F401
    from apogee_ctl.control import optimize  # noqa: F401
    from apogee_ctl.logs import compare  # noqa: F401
    from apogee_ctl.studies import montecarlo  # noqa: F401
    from apogee_ctl.flight import study  # noqa: F401
    from apogee_ctl.identify import identify  # noqa: F401
    cli.build_parser()
    _WARM.append(True)


def run_case(case: Case, files: dict, workdir: Path) -> Outcome:
    """Run one case in a forked child; classify how it ended."""
    warm()
    argv = _fill(case.argv, files)
    for o in case.outputs:
        Path(_fill([o], files)[0]).unlink(missing_ok=True)
    kept = {u: Path(_fill([u], files)[0]).read_bytes() for u in case.untouched}
    stem = re.sub(r"[^A-Za-z0-9_.-]", "_", case.id)
    out_p, err_p = workdir / f"{stem}.out", workdir / f"{stem}.err"
    ctx = mp.get_context("fork")
    t0 = time.perf_counter()
    proc = ctx.Process(target=_child, args=(argv, str(out_p), str(err_p)))
    proc.start()
    proc.join(case.timeout_s)
    dt = time.perf_counter() - t0
    if proc.is_alive():
        for _ in range(5):            # again: a process forked while the group was being killed
            try:
                os.killpg(proc.pid, 9)
            except ProcessLookupError:
                break
            time.sleep(0.2)
        proc.join()
        return Outcome(case, "hang", None, err_p.read_text(errors="replace")[-300:], dt, f"> {case.timeout_s:.0f} s")
    code = proc.exitcode
    out = out_p.read_text(errors="replace") if out_p.exists() else ""
    err = err_p.read_text(errors="replace") if err_p.exists() else ""
    outcome = _classify(case, files, code, out, err, dt)
    if outcome.kind in ("traceback", "hang"):
        return outcome
    return _said(case, files, outcome, out + err, kept)


def _said(case, files, outcome, text, kept) -> Outcome:
    """The checks on what a run said and left: words it must and must not say, files it must not touch."""
    for u, data in kept.items():
        p = Path(_fill([u], files)[0])
        if not p.exists() or p.read_bytes() != data:
            return Outcome(case, "wrong outcome", outcome.code, outcome.stderr, outcome.seconds, f"{p.name} changed")
    for o in case.outputs:
        p = Path(_fill([o], files)[0])
        if p.is_file():
            text += p.read_text(errors="replace")
    bad = [w for w in case.must_not_say if w in text]
    if bad:
        return Outcome(case, "wrong outcome", outcome.code, outcome.stderr, outcome.seconds, f"said {bad[0]!r}")
    missing = [w for w in case.must_say if w not in text]
    if missing:
        return Outcome(case, "silent nonsense", outcome.code, outcome.stderr, outcome.seconds,
                       f"did not say {missing[0]!r}: {outcome.detail}")
    return outcome


def _classify(case, files, code, out, err, dt) -> Outcome:
    """How the run ended: its exit code, its error lines, the finiteness of what it wrote."""
    err_lines = [ln for ln in err.splitlines() if ln.startswith(("error:", "solver failed:", "interrupted", "apogee-ctl"))]
    if code == 97 or "Traceback (most recent call last)" in err or code is None or code < 0:
        last = [ln for ln in err.splitlines() if ln.strip()]
        return Outcome(case, "traceback", code, err[-2000:], dt, last[-1] if last else f"signal {-code if code else '?'}")
    if code in (2, 3):
        if len(err_lines) != 1:
            return Outcome(case, "traceback", code, err[-2000:], dt, f"{len(err_lines)} error lines")
        kind = "clean error" if case.expect in ("reject", "error", "any") else "wrong outcome"
        return Outcome(case, kind, code, err.strip()[-300:], dt, err_lines[0][:200])
    if code != 0:
        return Outcome(case, "traceback", code, err[-2000:], dt, f"exit {code}")
    m = _NONFINITE.search(out)
    if m:
        line = next(ln for ln in out.splitlines() if _NONFINITE.search(ln))
        return Outcome(case, "non-finite", code, err[-300:], dt, line.strip()[:200])
    for o in case.outputs:
        p = Path(_fill([o], files)[0])
        try:
            if p.suffix == ".json":
                _strict_json(p)
            elif p.suffix == ".toml":
                data = tomllib.loads(p.read_text())
                unknown = set(data) - {"name", "description", "body", "nose", "boattail", "fins", "mass", "motor",
                                       "launch_lug", "air_brakes", "ailerons", "aero", "site", "wind", "effects",
                                       "dispersion"}
                if unknown:
                    raise ValueError(f"sections {sorted(unknown)} appeared in the TOML")
        except (ValueError, OSError, tomllib.TOMLDecodeError) as exc:
            return Outcome(case, "non-finite", code, err[-300:], dt, f"{p.name}: {exc}")
    warned = (any(ln.startswith("warning:") for ln in err.splitlines())
              or (case.command == "report" and out.startswith(("UNSTABLE", "CHECK"))))   # the report's headline
    if case.expect == "error" or (case.expect == "reject" and not warned):
        return Outcome(case, "silent nonsense", code, err[-300:], dt, (out.strip().splitlines() or [""])[0][:200])
    return Outcome(case, "ok", code, err[-300:], dt, "warned" if warned else "")


def table(outcomes) -> str:
    """Counts of outcomes by command."""
    cmds = sorted({o.case.command for o in outcomes})
    head = f"{'command':<11}{'cases':>6}" + "".join(f"{k:>17}" for k in OUTCOMES)
    lines = [head]
    tot = {k: 0 for k in OUTCOMES}
    for c in cmds:
        sel = [o for o in outcomes if o.case.command == c]
        counts = {k: sum(o.kind == k for o in sel) for k in OUTCOMES}
        for k in OUTCOMES:
            tot[k] += counts[k]
        lines.append(f"{c:<11}{len(sel):>6}" + "".join(f"{counts[k]:>17}" for k in OUTCOMES))
    lines.append(f"{'total':<11}{len(outcomes):>6}" + "".join(f"{tot[k]:>17}" for k in OUTCOMES))
    return "\n".join(lines)


def main(argv=None):
    import argparse
    import tempfile
    ap = argparse.ArgumentParser()
    ap.add_argument("--all", action="store_true", help="every case (default: the quick ones)")
    ap.add_argument("--out", help="write the table and one line per case here")
    ap.add_argument("-k", default="", help="only cases whose id contains one of these (comma-separated)")
    a = ap.parse_args(argv)
    warm()
    tmp = Path(tempfile.mkdtemp(prefix="hostile_"))
    files = build_files(tmp / "files")
    work = tmp / "runs"
    work.mkdir()
    os.chdir(tmp)
    keys = a.k.split(",")
    sel = [c for c in CASES if (a.all or c.quick) and any(k in c.id for k in keys)]
    outcomes = []
    t0 = time.perf_counter()
    for c in sel:
        o = run_case(c, files, work)
        outcomes.append(o)
        print(f"{o.kind:<16} {o.seconds:6.1f}s {c.id:<45} {o.detail[:150]}", flush=True)
    text = table(outcomes) + f"\n\n{len(sel)} cases in {time.perf_counter() - t0:.0f} s\n\n" + "\n".join(
        f"{o.kind:<16} {o.seconds:6.1f}s exit {o.code}  {o.case.id:<45} {o.detail[:200]}" for o in outcomes)
    print(text)
    if a.out:
        Path(a.out).write_text(text + "\n")
    os.chmod(files["readonly_dir"], 0o700)


if __name__ == "__main__":
    sys.path.insert(0, str(ROOT))
    main()
