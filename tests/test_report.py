"""The flight-readiness report: sections, numbers shown = numbers in the JSON, warnings, unstable rocket."""
from __future__ import annotations

import base64
import json
import math
import re
from html.parser import HTMLParser
from pathlib import Path

import pytest

from apogee_ctl import FlightModel, load_rocket
from apogee_ctl.cli import main
from apogee_ctl.report import SECTIONS, build_report, fmt, write_report
from apogee_ctl.model.simulate import simulate

MODELS = Path(__file__).resolve().parents[1] / "models"
AB = MODELS / "roro1_airbrakes.toml"


def _variant(tmp_path, name, replace=(), extra=""):
    """The air-brake rocket's TOML with text replacements (motor path made absolute)."""
    text = AB.read_text().replace('file = "motors/', f'file = "{MODELS}/motors/')
    for a, b in replace:
        assert a in text
        text = text.replace(a, b)
    p = tmp_path / name
    p.write_text(text + extra)
    return p


class _Page(HTMLParser):
    """Collects the data-key spans, the visible text outside them, sections and images."""

    def __init__(self):
        super().__init__(convert_charrefs=True)
        self.spans, self.loose, self.sections, self.images, self.lines = [], [], {}, {}, []
        self._stack, self._key, self._buf, self._section, self._skip = [], None, [], None, 0

    def handle_starttag(self, tag, attrs):
        a = dict(attrs)
        if tag in ("style", "script", "title"):
            self._skip += 1
        if tag == "section" and "data-section" in a:
            self._section = a["data-section"]
            self.sections[self._section] = a["data-available"]
            self.images[self._section] = []
        if tag == "img":
            self.images[self._section].append(a["src"])
        if tag == "span" and "data-key" in a:
            assert self._key is None, "nested data-key spans"
            self._key, self._buf = a["data-key"], []
        self._stack.append(tag)

    def handle_endtag(self, tag):
        self._stack.pop()
        if tag in ("style", "script", "title"):
            self._skip -= 1
        if tag == "span" and self._key is not None:
            self.spans.append((self._key, "".join(self._buf)))
            self.lines.append("".join(self._buf))
            self._key = None

    def handle_data(self, data):
        if self._skip:
            return
        if self._key is not None:
            self._buf.append(data)
        else:
            self.loose.append(data)
            self.lines.append(data)


def _parse(html_text):
    page = _Page()
    page.feed(html_text)
    return page


@pytest.fixture(scope="module")
def small_report(tmp_path_factory):
    out = tmp_path_factory.mktemp("report")
    rep = build_report(AB, runs=3, seed=1, out_dir=out, monte_carlo="open_loop", workers=1)
    html_path, json_path = write_report(rep)
    return rep, html_path, json_path


def test_fmt_rules():
    """Reference: the formatting table of apogee_ctl.report (units from the key's suffix)."""
    assert fmt("apogee_agl_m", 3217.175) == "3217.2"
    assert fmt("t_apogee_s", 24.9147) == "24.91"
    assert fmt("static_margin_min_cal", 1.5996) == "1.60"
    assert fmt("zeta_min", 0.1) == "0.100"
    assert fmt("mach_max", 0.88777) == "0.888"
    assert fmt("wn_min_rad_s", 12.345) == "12.35"
    assert fmt("mc_reachable_pct", 66.6667) == "67"
    assert fmt("x_m", math.nan) == fmt("x_m", None) == "n/a"
    assert fmt("x_m", -0.01) == "0.0"      # no "-0.0"
    assert fmt("opt_feasible", True) == "yes" and fmt("mc_runs", 20) == "20" and fmt("rocket", "A1") == "A1"


def test_report_has_every_section_with_plots(small_report):
    """Reference: the documented section list; each section available and carrying at least one
    embedded PNG (base64 data URI that decodes to the PNG signature), no external resource."""
    rep, html_path, json_path = small_report
    text = html_path.read_text()
    page = _parse(text)
    assert list(page.sections) == list(SECTIONS)
    assert all(v == "true" for v in page.sections.values()), page.sections
    for name, imgs in page.images.items():
        assert imgs, f"section {name} has no plot"
        for src in imgs:
            assert src.startswith("data:image/png;base64,")
            assert base64.b64decode(src.split(",", 1)[1])[:8] == b"\x89PNG\r\n\x1a\n"
    assert not re.search(r"(src|href)=\"(https?:|//|file:)", text), "the page must not load anything"
    stab = rep.section("stability")
    assert {"static_margin_min_cal", "static_margin_no_body_lift_min_cal", "zeta_min", "zeta_max"} <= set(stab.keys)
    assert any("bode" in p.name for p in stab.plots)
    assert {p.name for p in rep.section("optimal").plots} == {"brake_schedule", "envelope"}
    assert rep.section("montecarlo").plots[0].name == "montecarlo_errors"


def test_every_number_in_html_equals_json(small_report):
    """Reference: report.json (figures) printed with apogee_ctl.report.fmt, exactly; and no digit
    in the visible text outside the data-key spans (so no number escapes the check)."""
    _, html_path, json_path = small_report
    doc = json.loads(json_path.read_text(), parse_constant=lambda c: pytest.fail(f"non-JSON constant {c}"))
    page = _parse(html_path.read_text())
    assert len(page.spans) > 60
    for key, shown in page.spans:
        assert key in doc["figures"], key
        assert shown == fmt(key, doc["figures"][key]), (key, shown, doc["figures"][key])
    loose = " ".join(page.loose)
    stray = re.findall(r"(?<![A-Za-z_\d.])\d[\d.]*", loose)
    assert not stray, f"numbers outside data-key spans: {stray[:10]}"
    assert {s["name"] for s in doc["sections"]} == set(SECTIONS)


def test_report_figures_match_independent_runs(small_report):
    """Reference: a fresh nominal simulate() of the same file (same code path, so exact to 1e-9 m)
    and the static margin at burnout from model.stability; the shipped rocket's burnout margin
    (~2.6 cal) is above 2 cal, so the overstable warning must be there."""
    rep, _, json_path = small_report
    doc = json.loads(json_path.read_text())
    model = FlightModel.from_config(load_rocket(AB))
    res = simulate(model)
    assert doc["figures"]["apogee_agl_m"] == pytest.approx(res.apogee_agl_m, abs=1e-9)
    assert doc["figures"]["v_rail_exit_mps"] == pytest.approx(res.v_rail_exit_mps, abs=1e-9)
    assert doc["figures"]["static_margin_burnout_cal"] > 2.0
    codes = [w["code"] for w in doc["warnings"]]
    assert "margin_high" in codes and "unstable" not in codes
    assert doc["stable"] is True and doc["headline"].startswith("CHECK")
    # the Monte Carlo's errors are the dispersed apogees minus the target
    mc = next(s for s in doc["sections"] if s["name"] == "montecarlo")
    ap = [a for a, r in zip(mc["data"]["apogee_m"]["no_brakes"], mc["data"]["reachable"]) if r]
    if ap:
        p95 = sorted(abs(a - 3048.0) for a in ap)
        assert doc["figures"]["mc_no_brakes_max_abs_error_m"] == pytest.approx(p95[-1], abs=1e-9)


def test_wind_and_target_rules_fire_on_the_reports_own_figures(small_report):
    """Reference: the rule-of-thumb limits, on the shipped rocket's report figures: a wind above a
    fifth of its rail exit speed and a target 800 m above its unbraked apogee each fire their rule,
    and the unchanged figures fire neither (the whole report with wind: the slow test below)."""
    from apogee_ctl.report.rules import evaluate
    rep = small_report[0]
    F = dict(rep.figures)
    codes = lambda G: [w.code for w in evaluate(G, rep.sections)[0]]   # noqa: E731
    assert "rail_wind" not in codes(F) and "target_above" not in codes(F)
    G = {**F, "wind_speed_rail_mps": 1.01 * F["v_rail_exit_mps"] / 5.0, "target_m": F["unbraked_apogee_m"] + 800.0}
    assert {"rail_wind", "target_above"} <= set(codes(G))


@pytest.mark.slow   # (a second full report, with wind; the rules alone on figures: the test above)
def test_warnings_for_wind_and_target(tmp_path):
    """Reference: the rule-of-thumb limits. A 9 m/s wind is more than a fifth of the ~33.8 m/s rail
    exit speed; a 4000 m target is above the unbraked ~3217 m apogee."""
    path = _variant(tmp_path, "windy.toml", extra="\n[wind]\nu_mps = 9.0\nv_mps = 0.0\n")
    rep = build_report(path, target_m=4000.0, runs=0, out_dir=tmp_path / "out")
    codes = [w.code for w in rep.warnings]
    assert "rail_wind" in codes and "target_above" in codes
    assert rep.figures["target_shortfall_m"] == pytest.approx(4000.0 - rep.figures["unbraked_apogee_m"])
    assert [s.name for s in rep.sections] == ["nominal", "stability", "optimal"]


def test_unstable_rocket_reports_it_first(tmp_path):
    """Reference: centre of mass moved aft of the centre of pressure (cm 2.30 m from the tip; x_cp
    ~1.93 m): static margin < 0; the flight diverges, so the sections say why they are missing."""
    path = _variant(tmp_path, "unstable.toml", replace=[("cm_m = 1.574", "cm_m = 2.30")])
    rep = build_report(path, runs=2, out_dir=tmp_path / "out", monte_carlo="open_loop")
    html_path, json_path = write_report(rep)
    assert rep.stable is False and rep.figures["static_margin_pad_cal"] < 0
    assert rep.summary_lines()[0].startswith("UNSTABLE")
    page = _parse(html_path.read_text())
    first = next(s.strip() for s in page.lines if s.strip())
    assert first.startswith("UNSTABLE")
    doc = json.loads(json_path.read_text())
    assert doc["headline"].startswith("UNSTABLE") and doc["stable"] is False
    for s in doc["sections"]:
        if not s["available"]:
            assert doc["figures"][s["name"] + "_reason"]
    assert page.sections["nominal"] == "false"
    assert page.images["stability"], "the static margin plot is drawn without a flight"


def test_cli_report(tmp_path, capsys):
    """Reference: the CLI contract (exit 0 and the headline first; bad option: one line, exit 2)."""
    out = tmp_path / "cli"
    assert main(["report", str(AB), "--runs", "0", "--out", str(out), "--no-progress"]) == 0
    lines = capsys.readouterr().out.splitlines()
    assert lines[0].startswith(("READY", "CHECK", "UNSTABLE")) and len(lines) < 30
    assert (out / "report.html").is_file() and (out / "report.json").is_file()
    assert main(["report", str(AB), "--target", "-5", "--out", str(out)]) == 2
    assert main(["report", str(tmp_path / "missing.toml"), "--out", str(out)]) == 2


@pytest.mark.slow
def test_closed_loop_report(tmp_path):
    """Reference: the closed-loop study's own controllers (MPC and baselines) are each shown with a
    p95 figure, and the numbers in the HTML equal the JSON's."""
    rep = build_report(AB, runs=2, out_dir=tmp_path, monte_carlo="closed_loop", workers=1)
    html_path, json_path = write_report(rep)
    assert rep.section("montecarlo").available, rep.figures.get("montecarlo_reason")
    assert "mc_mpc_p95_abs_error_m" in rep.figures
    assert "under the realistic preset" in rep.figures["mc_mode"]          # the default, and it says so
    doc = json.loads(json_path.read_text())
    for key, shown in _parse(html_path.read_text()).spans:
        assert shown == fmt(key, doc["figures"][key])


def test_open_loop_report_says_what_was_flown(small_report):
    """Reference: the report was asked for the open-loop study (``monte_carlo="open_loop"``), so its
    Monte Carlo section names the open-loop runs as chosen, not a closed-loop study that failed."""
    rep, _, _ = small_report
    mode = rep.figures["mc_mode"]
    assert mode.startswith("open loop, as chosen") and "not available" not in mode
    assert "optimal schedule of the nominal flight" in mode
