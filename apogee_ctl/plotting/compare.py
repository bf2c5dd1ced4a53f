"""Plots of a simulated flight overlaid on a measured one (:class:`apogee_ctl.logs.compare.Comparison`).

Each measured channel in its own units (metres for altitude, with a pressure channel's
standard-atmosphere reading beside it; the pressure itself in Pa), the model over it, the residual
below; the time axis starts :data:`PRE_LIFTOFF_S` before lift-off; the flight's events (rail exit,
burnout, each brake step, max Mach, apogee) are marked on every panel.
"""
from __future__ import annotations

from pathlib import Path

import matplotlib.pyplot as plt
import numpy as np

from apogee_ctl.model.atmosphere import Atmosphere
from ._save import plain, save

__all__ = ["PRE_LIFTOFF_S", "mark_events", "standard_height", "plot_comparison"]

PRE_LIFTOFF_S = 1.0  #: pad time shown before lift-off [s]
_PANELS = (("altitude_agl", "altitude AGL [m]"), ("pressure", "static pressure [Pa]"),
           ("vz", "vertical speed [m/s]"), ("accel_axial", "axial specific force [m/s^2]"))


def mark_events(ax, events, labels=True):
    """Vertical lines at ``events`` [(label, t)], labelled at the top of ``ax``."""
    for k, (label, t) in enumerate(events):
        ax.axvline(t, color="0.55", ls=":", lw=0.8)
        if labels:
            ax.annotate(label, (t, 1.0), xycoords=("data", "axes fraction"), rotation=90, fontsize=7,
                        va="top", ha="right", color="0.3")


def standard_height(p):
    """Height [m] at which the 1976 standard atmosphere (sea level) has pressure ``p`` [Pa]:
    what a barometric altimeter without a site setting reads."""
    return np.asarray(Atmosphere.standard(0.0).height_from_pressure(np.asarray(p, float)), float)


def plot_comparison(comp, folder) -> list[Path]:
    """One PNG ``compare.png`` in ``folder``: measured against simulated per channel, residuals
    below, events marked, from shortly before lift-off to apogee."""
    folder = Path(folder)
    folder.mkdir(parents=True, exist_ok=True)
    panels = [(n, lab) for n, lab in _PANELS if comp.log.has(n)]
    fig, axes = plt.subplots(2, len(panels), figsize=(5.2 * len(panels), 7.5), squeeze=False,
                             gridspec_kw={"height_ratios": [3, 1]})
    events = comp.events()
    res = comp.result
    for k, (name, label) in enumerate(panels):
        ax, axr = axes[0, k], axes[1, k]
        ch = comp.log[name]
        if name == "pressure":
            ts, h = comp.sim_series("altitude_agl")
            ys = np.asarray(res.model.atmosphere.pressure(h), float)
        else:
            ts, ys = comp.sim_series(name)
        t_end = max(ts[-1], comp.t_apogee_measured_s) * 1.05
        sel = (ch.t >= -PRE_LIFTOFF_S) & (ch.t <= t_end)
        src = " (from pressure)" if ch.derived_from else ""
        ax.plot(ch.t[sel], ch.values[sel], ".", ms=2, color="0.35", label="measured" + src)
        ax.plot(ts, ys, "-", color="C0", lw=1.5, label="simulated")
        ax.set_ylabel(label)
        ax.grid(True, alpha=0.3)
        if name == "altitude_agl":
            ax.plot([comp.t_apogee_measured_s], [comp.apogee_measured_m], "v", color="0.2")
            ax.plot([comp.t_apogee_sim_s], [comp.apogee_sim_m], "v", color="C0")
        if name == "altitude_agl" and comp.log.has("pressure"):   # the barometer's standard reading
            pc = comp.log["pressure"]
            ps = (pc.t >= -PRE_LIFTOFF_S) & (pc.t <= t_end)
            pad = float(np.median(pc.values[pc.t <= 0])) if np.any(pc.t <= 0) else float(pc.values[0])
            ax.plot(pc.t[ps], standard_height(pc.values[ps]) - float(standard_height(pad)), "-", lw=0.8,
                    color="C2", label="pressure, standard-atmosphere reading")
        ax.set_xlim(-PRE_LIFTOFF_S, t_end)
        mark_events(ax, events)
        ax.legend(loc="center right", fontsize=8)
        on = (ch.t >= 0) & (ch.t <= min(ts[-1], ch.t[-1]))
        if on.sum() > 1:
            axr.plot(ch.t[on], np.interp(ch.t[on], ts, ys) - ch.values[on], color="C3", lw=0.8)
        r = comp.residuals.get(name)
        axr.set_ylabel("sim - meas" + (f"\nRMS {r.rms:.3g} {r.unit}" if r else f" [{ch.unit}]"))
        axr.set_xlabel("time since liftoff [s]")
        axr.grid(True, alpha=0.3)
        axr.set_xlim(ax.get_xlim())
        mark_events(axr, events, labels=False)
    fig.suptitle(f"{plain(comp.rocket)} (brakes: {plain(comp.brakes)}): apogee simulated {comp.apogee_sim_m:.1f} m vs measured "
                 f"{comp.apogee_measured_m:.1f} m ({comp.apogee_error_pct:+.2f} %)")
    path = save(fig, folder / "compare.png", dpi=110)
    return [path]

