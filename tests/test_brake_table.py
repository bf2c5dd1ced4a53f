"""Brake tables: the drag grows as the brakes open, at every Mach, and levels lie in [0, 1].

Reference: physics independent of our model: a plate opened further into the flow presents more
area and adds drag (Hoerner, flat plates normal to the flow); RocketPy's own example table
(models/data/calisto_air_brakes_cd.csv, the peer's data) satisfies it at every Mach, equal at
Mach 0 where every level's Cd is 0. A table that lowers or zeroes the drag on opening, or lists
level 5, is a file error unless the file says why (``brake_drag_decrease_reason``).
"""
from __future__ import annotations

import warnings
from pathlib import Path

import pytest

from apogee_ctl.errors import ModelError, ModelWarning
from apogee_ctl.model.config import Table, brake_table_decreases, check_brake_table, load_rocket

ROOT = Path(__file__).resolve().parents[1]
RP = ROOT / "models" / "data" / "calisto_air_brakes_cd.csv"


def _table(rows):
    return Table(("deployment_level", "mach", "cd"), tuple(rows), "t.csv")


def _rocket(tmp_path, rows, extra=""):
    base = (ROOT / "models" / "roro1_airbrakes.toml").read_text().replace(
        'file = "motors/', f'file = "{ROOT}/models/motors/')
    body = base.replace("[aero]\n", "[aero]\nbrake_drag_table = " + str([list(r) for r in rows]) + "\n" + extra, 1)
    p = tmp_path / "r.toml"
    p.write_text(body)
    return p


def test_rocketpy_table_increases_everywhere():
    """The peer's table (levels 0-1) has no place where opening lowers the drag."""
    rows = [tuple(float(c) for c in ln.split(",")) for ln in RP.read_text().splitlines()[1:] if ln.strip()]
    t = _table([r for r in rows if r[0] <= 1.0])
    assert brake_table_decreases(t) == []
    check_brake_table(t)


@pytest.mark.parametrize("rows, match", [
    ([(0, 0, 0), (0, 1, 0), (0.5, 0, 0.3), (0.5, 1, 0.4), (1, 0, 0.2), (1, 1, 0.5)],
     r"at Mach 0 the Cd falls from 0.3 at level 0.5 to 0.2 at level 1 \(1 such place\)"),
    ([(0, 0, 0), (0, 1, 0), (0.5, 0, 0.3), (0.5, 1, 0.4), (1, 0, 0.0), (1, 1, 0.0)],
     r"the Cd falls from 0.3 at level 0.5 to 0 at level 1 \(2 such places\)"),
    ([(0, 0, 0), (0, 1, 0), (5, 0, 0.3), (5, 1, 0.4)], r"level 5: expected a level in \[0, 1\]"),
    ([(0, 0, 0.1), (0, 1, 0.1), (1, 0, 0.1), (1, 1, 0.1)], r"adds no drag at any Mach"),
    # Mach grids differ by level: level 1 read at level 0's Mach 0.5 (linear between its points)
    ([(0, 0, 0.0), (0, 0.5, 0.6), (0, 1, 0.0), (1, 0, 0.3), (1, 1, 0.4)], r"at Mach 0.5 the Cd falls from 0.6"),
])
def test_bad_tables_refused(rows, match):
    """Each: one ModelError naming the table, the Mach and the levels."""
    with pytest.raises(ModelError, match=match):
        check_brake_table(_table(rows))


def test_reason_in_the_file_allows_a_decrease_with_a_warning(tmp_path):
    """A decrease the file explains (a measured stall) is read, with a warning naming the place; the
    same file without the reason is refused; a level beyond 1 stays refused even with a reason."""
    rows = [(0, 0, 0), (0, 1, 0), (0.5, 0, 0.3), (0.5, 1, 0.4), (1, 0, 0.25), (1, 1, 0.5)]
    with pytest.raises(ModelError, match="brake_drag_decrease_reason"):
        load_rocket(_rocket(tmp_path, rows))
    with pytest.warns(ModelWarning, match=r"falls as the brakes open in 1 place.*Mach 0, level 0.5 -> 1"):
        cfg = load_rocket(_rocket(tmp_path, rows, 'brake_drag_decrease_reason = "plates stall past 30 deg in '
                                                  'the tunnel"\n'))
    assert cfg.aero.brake_drag_decrease_reason.startswith("plates stall")
    with pytest.raises(ModelError, match=r"level 1.5: expected a level in \[0, 1\]"):
        load_rocket(_rocket(tmp_path, rows + [(1.5, 0, 0.6), (1.5, 1, 0.7)], 'brake_drag_decrease_reason = "x"\n'))
    with warnings.catch_warnings():
        warnings.simplefilter("error", ModelWarning)
        load_rocket(_rocket(tmp_path, [(0, 0, 0), (0, 1, 0), (1, 0, 0.3), (1, 1, 0.4)]))
