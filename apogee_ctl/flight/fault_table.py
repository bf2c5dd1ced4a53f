"""The fault table: each fault scenario flown on the same dispersed flights, and what the flights
report (the faults the flight computer saw, the modes it flew, what it could not use).

:data:`SCENARIOS` are the faults a team should fly before launch day: sample dropouts, baro spikes,
a jammed brake, a barometer in the brakes' wake (1 m high per degree of brake), and the death of
one sensor or both.
"""
from __future__ import annotations

from dataclasses import dataclass, replace

from .sensors import Faults
from .study import StudyOptions, run_study

__all__ = ["SCENARIOS", "FaultTable", "fault_table"]

#: Scenario name -> injected faults.
SCENARIOS = {
    "none": Faults(),
    "dropouts 50 %": Faults(dropout_prob=0.5),
    "baro spikes 5 %": Faults(spike_prob=0.05, spike_m=200.0),
    "brake stuck at 8 s": Faults(stuck_at_s=8.0),
    "baro brake bias 1 m/deg": Faults(baro_brake_bias_m_per_deg=1.0),
    "baro dead at 9 s": Faults(baro_dead_at_s=9.0),
    "accelerometer dead at 9 s": Faults(accel_dead_at_s=9.0),
    "baro dead at launch": Faults(baro_dead_at_s=0.0),
    "both dead at 9 s": Faults(baro_dead_at_s=9.0, accel_dead_at_s=9.0),
}


@dataclass(frozen=True)
class FaultTable:
    """Rows ``{"scenario", "controller", "mean_abs_error_m", "p95_abs_error_m", "max_abs_error_m",
    "account"}`` (the account: :func:`~apogee_ctl.flight.results.account_summary`)."""

    runs: int
    seed: int
    rows: tuple

    def to_dict(self) -> dict:
        """The JSON form."""
        return {"runs": self.runs, "seed": self.seed, "rows": list(self.rows)}

    def lines(self) -> list[str]:
        """The table as text."""
        out = [f"{'scenario':<27} {'ctrl':<4} {'mean m':>7} {'p95 m':>7}  modes flown / faults seen / counts"]
        for r in self.rows:
            a = r["account"]
            n = a["flights"]
            modes = ", ".join(f"{k} {v}/{n}" for k, v in a["modes_flown"].items())
            seen = ", ".join(f"{k} {v}/{n}" for k, v in a["faults_seen"].items() if not k.startswith("mode")) or "-"
            counts = ", ".join(f"{k} {v}" for k, v in a["counts"].items() if v) or "-"
            out.append(f"{r['scenario']:<27} {r['controller']:<4} {r['mean_abs_error_m']:>7.1f} {r['p95_abs_error_m']:>7.1f}"
                       f"  {modes} / {seen} / {counts}")
        return out


def fault_table(rocket, runs: int = 10, seed: int = 0, opts: StudyOptions = StudyOptions(controllers=("mpc", "pid", "no_brakes")),
                scenarios: dict = SCENARIOS, workers=None, scheduler=None, on_row=None) -> FaultTable:
    """Fly every scenario on the same ``runs`` dispersed flights; errors over the reachable ones;
    ``on_row(row)`` is called as each row is done."""
    if "no_brakes" not in opts.controllers:
        opts = replace(opts, controllers=opts.controllers + ("no_brakes",))
    rows = []
    for name, faults in scenarios.items():
        st = run_study(rocket, runs, seed, replace(opts, faults=faults), workers=workers, scheduler=scheduler)
        summary = st.to_dict()["faults"]
        for c in (c for c in opts.controllers if c in summary):
            f = st.error_figures(c)
            rows.append({"scenario": name, "controller": c, **{k: f[k] for k in ("mean_abs_error_m", "p95_abs_error_m",
                                                                                 "max_abs_error_m")},
                         "account": summary[c]})
            if on_row:
                on_row(rows[-1])
    return FaultTable(int(runs), int(seed), tuple(rows))
