"""Plots of the descent: altitude and descent rate against time, and where the rocket lands."""
from __future__ import annotations

from pathlib import Path

import matplotlib.pyplot as plt
import numpy as np

from ._save import plain, save

__all__ = ["plot_descent", "plot_landing"]


def plot_descent(result, folder, title: str = "", ascent=None) -> list[Path]:
    """Altitude AGL [m] and descent rate [m/s] against time, each deployment marked (and the
    ascent's altitude when given); one PNG ``descent.png`` in ``folder``."""
    folder = Path(folder)
    folder.mkdir(parents=True, exist_ok=True)
    fig, (a1, a2) = plt.subplots(2, 1, figsize=(7, 6), sharex=True)
    if ascent is not None:
        a1.plot(ascent.t, ascent.x[:, 2], color="0.6", lw=1, label="ascent")
    a1.plot(result.t, result.s[:, 2], color="C0", label="descent")
    a2.plot(result.t, -result.s[:, 5], color="C0")
    for k, d in enumerate(result.deployments):
        if np.isfinite(d.t_s):
            for ax in (a1, a2):
                ax.axvline(d.t_s, color=f"C{k + 1}", ls="--", lw=1)
            a1.plot([d.t_s], [d.altitude_m], "o", color=f"C{k + 1}", label=f"{plain(d.name)} at {d.altitude_m:.0f} m")
    for ph in result.phases:
        if ph.device != "none":
            a2.annotate(f"{ph.rate_mps:.1f} m/s", ((ph.t_start_s + ph.t_end_s) / 2, ph.rate_mps),
                        textcoords="offset points", xytext=(0, 6), ha="center", fontsize=8)
    a1.set_ylabel("altitude AGL [m]")
    a1.legend(fontsize=8)
    a1.grid(True, alpha=0.3)
    a2.set_ylabel("descent rate [m/s]")
    a2.set_xlabel("time since ignition [s]")
    a2.grid(True, alpha=0.3)
    a1.set_title(plain(title) or f"descent: landing {result.t_landing_s:.1f} s, drift {result.drift_m:.0f} m")
    return [save(fig, folder / "descent.png", dpi=90)]


def plot_landing(east, north, ellipses, folder, rng=None, wind_to=None, title: str = "",
                 name: str = "landing.png") -> Path:
    """The landing points on a pad-centred map in metres, north up, with the ellipses (dicts of
    :func:`apogee_ctl.model.landing.landing_ellipse`), the range's edge and an arrow of the wind
    (``wind_to``: the (east, north) direction [m/s] the air moves towards, at the ground)."""
    from apogee_ctl.model.landing import ellipse_boundary
    folder = Path(folder)
    folder.mkdir(parents=True, exist_ok=True)
    fig, ax = plt.subplots(figsize=(6.5, 6.5))
    ax.scatter(east, north, s=6, color="C0", alpha=0.6, label=f"landing points ({len(east)})")
    for k, e in enumerate(ellipses):
        b = ellipse_boundary(e)
        ax.plot(b[:, 0], b[:, 1], color=f"C{k + 1}", lw=1.3, label=f"{100 * e['probability']:g} % ellipse")
    if rng is not None and rng.radius_m is not None:
        s = np.linspace(0, 2 * np.pi, 361)
        ax.plot(rng.radius_m * np.sin(s), rng.radius_m * np.cos(s), "k--", lw=1, label="range edge")
    elif rng is not None:
        poly = np.asarray(list(rng.polygon_m) + [rng.polygon_m[0]], float)
        ax.plot(poly[:, 0], poly[:, 1], "k--", lw=1, label="range edge")
    ax.plot([0], [0], "r^", ms=9, label="pad")
    if wind_to is not None and np.hypot(*wind_to) > 0.05:
        span = max(np.ptp(np.r_[east, 0.0]), np.ptp(np.r_[north, 0.0]), 100.0)
        w = np.asarray(wind_to, float) / np.hypot(*wind_to) * 0.15 * span
        ax.annotate("", xy=(w[0], w[1]), xytext=(0, 0), arrowprops={"arrowstyle": "->", "color": "C3", "lw": 2})
        ax.text(w[0], w[1], f" wind {np.hypot(*wind_to):.1f} m/s", color="C3", fontsize=8)
    ax.set_xlabel("east of the pad [m]")
    ax.set_ylabel("north of the pad [m]")
    ax.set_aspect("equal", adjustable="datalim")
    ax.grid(True, alpha=0.3)
    ax.legend(fontsize=8, loc="best")
    ax.set_title(plain(title) or "landing points")
    return save(fig, folder / name, dpi=90)
