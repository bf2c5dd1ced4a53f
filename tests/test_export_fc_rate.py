"""``export-fc --rate``: built for the rate, or refused with the range the problem supports.

Reference: the RK4 stability polynomial R(z) = 1 + z + z^2/2 + z^3/6 + z^4/24 on the coast
filter's barometer-lag state (dz/dt = -z / tau) at its shortest lag, tau = 0.02 s
(control.estimator.TAU_RANGE_S): at the lowest rate a step contracts it by |R| = 0.9
(fc_export.functions.LAG_CONTRACTION); at 16 Hz R(-3.125) = 1.39 (it grows: the estimate is
untrusted and the brakes never open), at 20 Hz R(-2.5) = 0.65.
"""
from __future__ import annotations

from conftest import MODELS

from apogee_ctl.cli import main
from apogee_ctl.control.estimator import TAU_RANGE_S
from apogee_ctl.fc_export.functions import LAG_CONTRACTION, WORST_STEP_S, rate_range_hz


def _gain(z):
    return abs(1 + z + z**2 / 2 + z**3 / 6 + z**4 / 24)


def test_the_supported_range_is_where_the_lag_step_contracts():
    lo, hi = rate_range_hz()
    assert abs(_gain(-1.0 / (lo * TAU_RANGE_S[0])) - LAG_CONTRACTION) < 1e-9
    assert _gain(-1.0 / (16.0 * TAU_RANGE_S[0])) > 1.3 and _gain(-1.0 / (20.0 * TAU_RANGE_S[0])) < 0.7
    assert 16.0 < lo < 20.0 and hi == 0.5 / WORST_STEP_S


def test_export_fc_refuses_a_rate_it_cannot_fly(tmp_path, capsys):
    """Exit 2, one line naming --rate and the range, nothing written (10 and 16 Hz: below the
    range; 1000 Hz: above it)."""
    lo, hi = rate_range_hz()
    for rate in ("10", "16", "1000"):
        out = tmp_path / f"fc{rate}"
        assert main(["export-fc", str(MODELS / "roro1_airbrakes.toml"), "--rate", rate, "--out", str(out), "--no-build"]) == 2
        err = capsys.readouterr().err.strip()
        assert len(err.splitlines()) == 1 and "--rate" in err and f"[{lo:.1f}, {hi:.0f}] Hz" in err and "Traceback" not in err
        assert not out.exists()
