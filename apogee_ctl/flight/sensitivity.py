"""Where the metres go: each structural error of a preset alone, flown by the MPC and the PID.

Every row flies the same dispersed flights (the rocket's own spreads, drawn from one seed: each
quantity has its own stream, so adding one error leaves the other draws unchanged) with one
error of the preset added at its size; the first row has none (the ``nominal`` preset) and the
last has them all. A team reads which error costs metres, hence what to measure before flight.
"""
from __future__ import annotations

from dataclasses import dataclass, replace

from .presets import Preset, load_preset
from .study import StudyOptions, run_study

__all__ = ["SensitivityTable", "sensitivity"]

FIGURES = ("mean_abs_error_m", "p95_abs_error_m", "max_abs_error_m")


@dataclass(frozen=True)
class SensitivityTable:
    """Rows ``{"error", "about", "reachable", "runs", <controller>: {mean, p95, max [m]}}``."""

    preset: str
    runs: int
    seed: int
    controllers: tuple
    rows: tuple

    def to_dict(self) -> dict:
        """The JSON form."""
        return {"preset": self.preset, "runs": self.runs, "seed": self.seed, "rows": list(self.rows)}

    def lines(self) -> list[str]:
        """The table as text: p95 (and mean) |apogee error| per controller."""
        head = f"{'structural error':<20} {'reachable':>9}" + "".join(
            f" {c + ' p95 m':>10} {c + ' mean m':>11}" for c in self.controllers)
        out = [head]
        for r in self.rows:
            out.append(f"{r['error']:<20} {r['reachable']:>5}/{r['runs']:<3}" + "".join(
                f" {r[c]['p95_abs_error_m']:>10.2f} {r[c]['mean_abs_error_m']:>11.2f}" for c in self.controllers))
        return out


def sensitivity(rocket, preset: Preset | str = "realistic", runs: int = 40, seed: int = 0,
                opts: StudyOptions = StudyOptions(controllers=("mpc", "pid", "no_brakes")), workers=None,
                scheduler=None, on_row=None) -> SensitivityTable:
    """The sensitivity table of ``preset``'s errors on ``rocket`` (``runs`` flights per row);
    ``on_row(row)`` is called as each row is done."""
    preset = load_preset(preset) if isinstance(preset, str) else preset
    ctrls = tuple(c for c in opts.controllers if c in ("mpc", "pid"))
    if "no_brakes" not in opts.controllers:
        opts = replace(opts, controllers=opts.controllers + ("no_brakes",))
    cases = [("none", "", load_preset("nominal"))] + [(e.name, e.about, preset.only(e.name)) for e in preset.errors]
    cases.append((f"all ({preset.name})", preset.description, preset))
    rows = []
    for name, about, pre in cases:
        st = run_study(rocket, runs, seed, replace(opts, preset=pre), workers=workers, scheduler=scheduler)
        row = {"error": name, "about": about, "runs": int(len(st.P)), "reachable": int(st.reachable.sum())}
        for c in ctrls:
            f = st.error_figures(c)
            row[c] = {k: f[k] for k in FIGURES}
        rows.append(row)
        if on_row:
            on_row(row)
    return SensitivityTable(preset.name, int(runs), int(seed), ctrls, tuple(rows))
