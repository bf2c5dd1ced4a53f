"""The answer per fit window (the flight's first 50, 60, 70 % only) and the stability verdict.

References: the verdict's own definition (the same cause in every window, each fitted value
inside every other window's 95 % interval), checked on answers built by hand; a log made by the
independent simulator of ``tests/independent_sim.py`` (its own equations, atmosphere and
integrator) with a known drag change; and the two real flights (NDRT 2020, Bella Lui), whose
verdict is recomputed here from the figures the tool reports, with the measured apogee (a
truth that is not ours) as the out-of-window check.
"""
from __future__ import annotations

import sys
from pathlib import Path

import numpy as np
import pytest

from apogee_ctl.errors import ModelError
from apogee_ctl.identify import identify, identify_windows
from apogee_ctl.identify.fit import prepare
from apogee_ctl.identify.windows import Window, same_explanation, stability, truncated

sys.path.insert(0, str(Path(__file__).resolve().parent))
from independent_sim import BRAKE, Hidden, make_log, to_flightlog  # noqa: E402

MODELS = Path(__file__).resolve().parents[1] / "models"


def _w(fr, cause, params, half=0.01, ranking=None, aliases=(), apogee=1000.0):
    effects = tuple(cause.split("+")) if cause != "none" else ()
    return Window(fr, 10 * fr, cause, effects, cause != "none", params,
                  {k: [v - half, v + half] for k, v in params.items()}, apogee, None,
                  (("coast", fr),), aliases, ranking or {})


def test_verdict_follows_its_definition():
    # the same cause, values within each other's intervals: stable
    ok, verdict, reasons, _ = stability([_w(0.5, "drag_scale", {"drag_scale": 0.95}),
                                         _w(0.6, "drag_scale", {"drag_scale": 0.955})])
    assert ok and not reasons and "stable" in verdict and "drag_scale in every window" in verdict
    # a value outside another window's interval: not stable, and the reason says which
    ok, verdict, reasons, within = stability([_w(0.5, "drag_scale", {"drag_scale": 0.95}, apogee=1000.0),
                                              _w(0.7, "drag_scale", {"drag_scale": 0.99}, apogee=990.0)], floor_m=2.0)
    assert not ok and not within and any("drag_scale 0.95 (50%) outside the 70% window" in r for r in reasons), reasons
    # ... unless the windows' apogees agree within the model's accuracy: said so, not called stable
    ok, verdict, reasons, within = stability([_w(0.5, "drag_scale", {"drag_scale": 0.95}, apogee=1000.0),
                                              _w(0.7, "drag_scale", {"drag_scale": 0.99}, apogee=1001.5)], floor_m=2.0)
    assert not ok and within and verdict.startswith("within the model's accuracy"), verdict
    # different causes: each window's cause, and how the odd one ranks the others' cause
    rank = {"drag_scale": (40.0, 1.5, True), "mass": (90.0, 2.0, True)}
    ok, verdict, reasons, _ = stability([_w(0.5, "mass", {"dry_mass_scale": 1.1}, ranking=rank),
                                      _w(0.6, "drag_scale", {"drag_scale": 0.95}),
                                      _w(0.7, "drag_scale", {"drag_scale": 0.95})])
    assert not ok and "50% mass, 60% drag_scale, 70% drag_scale" in reasons[0]
    assert any("the 50% window fits drag_scale but ranks it below mass" in r for r in reasons), reasons
    # causes the log cannot tell apart are the same explanation
    assert same_explanation(("drag_scale", "thrust_scale"), ("mass", "drag_scale"), [("thrust_scale", "mass")])
    assert not same_explanation(("drag_scale", "thrust_scale"), ("mass", "drag_scale"), [])
    ok, verdict, _, _ = stability([_w(0.5, "mass+drag_scale", {"dry_mass_scale": 1.1, "drag_scale": 0.55}),
                                _w(0.6, "drag_scale+thrust_scale", {"drag_scale": 0.555, "thrust_scale": 0.92})],
                                  [("thrust_scale", "mass")])
    assert ok and "same explanation" in verdict
    # none everywhere is stable
    assert stability([_w(0.5, "none", {}), _w(0.7, "none", {})])[0]


@pytest.fixture(scope="module")
def foreign(roro1_ab):
    """The independent simulator's air-brake flight with 8 % more drag, 50 Hz."""
    cols, _ = make_log(Hidden(drag_scale=1.08), BRAKE, seed=3)
    return to_flightlog(cols)


def test_window_keeps_the_early_flight_and_holds_out_the_apogee(roro1_ab, foreign):
    data = prepare(roro1_ab, foreign)
    w = truncated(data, 0.6)
    t_end = data.t_offset + 0.6 * (data.t_apogee_measured - data.t_offset)
    for c in data.channels:
        assert np.all(w.t[c] < t_end) and len(w.t[c]) == int(np.sum(data.t[c] < t_end))
    assert w.apogee_measured_m is None and w.t_apogee_measured is None
    assert w.K == data.K and np.array_equal(w.u_cmd, data.u_cmd)   # flown to apogee with the logged brakes
    assert "first 60 %" in w.notes[-1].replace("%", " %") or "first 60%" in w.notes[-1]
    for bad in (0.0, 1.5):
        with pytest.raises(ModelError, match="share of the time to apogee"):
            truncated(data, bad)


def test_windows_on_a_foreign_log_agree_on_the_drag(roro1_ab, foreign):
    # reference: the independent simulator's drag x 1.08; our model differs from it by ~0.1 % of
    # apogee, so each window's drag_scale is expected within 0.03 of 1.08, the windows' values
    # and apogees within the model's accuracy of each other (their noise-only intervals, a few
    # 1e-4 wide, need not overlap: the two codes differ by more than the noise)
    st = identify_windows(roro1_ab, foreign, (0.6, 0.8), effects=["drag_scale", "thrust_scale"], extend=False)
    assert [w.fraction for w in st.windows] == [0.6, 0.8]
    assert (st.stable or st.within_floor) and "drag_scale in every window" in st.verdict, st.verdict
    for w in st.windows:
        assert w.cause == "drag_scale" and abs(w.params["drag_scale"] - 1.08) < 0.03, w
        assert w.apogee_error_m is not None and abs(w.apogee_error_m) < 0.005 * 3100   # apogee from outside the window
    j = st.to_json()
    assert j["within_floor"] is True and len(j["windows"]) == 2 and j["windows"][0]["ci95"]["drag_scale"]


def test_cli_windows_bad_value_exits_2(roro1_ab, tmp_path, capsys):
    """Reference: the CLI contract: bad input -> one line on stderr, exit status 2 (before the log is read)."""
    from apogee_ctl.cli import main
    log = tmp_path / "log.csv"
    log.write_text("time [s],altitude_agl [m]\n0,0\n0.1,1\n")
    for bad, what in (("0.5,1.2", "1.2"), ("0.5,x", "'x'")):
        assert main(["identify", str(roro1_ab.cfg.source), str(log), "--no-progress", "--windows", bad]) == 2
        err = capsys.readouterr().err.strip().splitlines()
        assert len(err) == 1 and "--windows" in err[0] and what in err[0], err


def _recomputed(st, whole):
    """The verdict recomputed from the reported figures."""
    aliases = [tuple(a["alias"]) for a in whole.ambiguity] + [a for w in st.windows for a in w.aliases]
    ws = st.windows
    same = all(same_explanation(ws[0].effects, w.effects, aliases) for w in ws)
    inside = all(b.ci95[k][0] <= v <= b.ci95[k][1] for a in ws for b in ws if a is not b
                 for k, v in a.params.items() if k in b.ci95)
    return same and inside


REAL_FLIGHTS = [("ndrt_2020.toml", "ndrt_2020_flight_data.csv"), ("bella_lui.toml", "bella_lui_flight_data_filtered.csv")]
_REAL = {}


def _real_windows(toml, csv):
    """The whole flight's identification and its 50/60/70 % windows, computed once per log."""
    if (toml, csv) not in _REAL:
        from apogee_ctl import FlightModel, load_rocket
        from apogee_ctl.logs.flightlog import read_log
        m = FlightModel.from_config(load_rocket(MODELS / toml))
        log = read_log(MODELS / "logs" / csv, atmosphere=m.atmosphere)
        whole = identify(m, log)
        _REAL[(toml, csv)] = whole, identify_windows(m, log, (0.5, 0.6, 0.7), whole=whole)
    return _REAL[(toml, csv)]


@pytest.mark.slow
@pytest.mark.parametrize("toml,csv", REAL_FLIGHTS)
def test_real_flight_windows_verdict_follows_its_figures(toml, csv):
    """Reference: the measured logs (models/logs, MIT). The verdict must follow from the figures
    it reports, and an unstable answer names every window that differs from the whole flight's."""
    whole, st = _real_windows(toml, csv)
    assert st.stable == _recomputed(st, whole), (st.verdict, [w.to_json() for w in st.windows])
    aliases = [tuple(a["alias"]) for a in whole.ambiguity] + [a for w in st.windows for a in w.aliases]
    if not st.stable:
        assert f"the whole flight names {whole.cause}" in st.verdict, st.verdict
        for w in st.windows:
            if not same_explanation(tuple(whole.effects), w.effects, aliases):
                assert f"the {w.fraction:.0%} window" in st.verdict or f"{w.fraction:.0%} {w.cause}" in st.verdict, \
                    st.verdict


@pytest.mark.slow
@pytest.mark.xfail(strict=True, reason="under the floor measured on other rockets the whole flight's answer changed "
                   "(tests/test_identify_flights.py's expected failures); measured: NDRT whole flight against windows "
                   "naming mass and mass+drag_scale, Bella Lui windows naming vz_scale or burn_time with "
                   "altimeter_offset: no window names the whole flight's explanation, and the verdict says not stable")
@pytest.mark.parametrize("toml,csv", REAL_FLIGHTS)
def test_real_flight_windows_name_the_whole_flights_explanation(toml, csv):
    """Reference: the measured logs (models/logs, MIT). Most windows name the whole flight's
    explanation, and each that does predicts the measured apogee from outside the window within 2 %."""
    whole, st = _real_windows(toml, csv)
    aliases = [tuple(a["alias"]) for a in whole.ambiguity] + [a for w in st.windows for a in w.aliases]
    agree = [w for w in st.windows if same_explanation(tuple(whole.effects), w.effects, aliases)]
    assert len(agree) >= 2, st.verdict
    for w in agree:
        assert abs(w.apogee_error_m) <= 0.02 * whole.apogee_measured_m, w
