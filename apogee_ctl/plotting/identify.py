"""Plots of an identification: the log against the nominal and the extended model in each
channel's units (metres for altitude; a pressure channel in Pa and, beside it, in metres as the
standard atmosphere reads it), residuals below, from shortly before lift-off; the residuals per
channel; the wind-tunnel C_D0 against Reynolds number and angle."""
from __future__ import annotations

from pathlib import Path

import matplotlib.pyplot as plt

import numpy as np

from apogee_ctl.model.signals import CHANNELS
from ._save import save
from .compare import PRE_LIFTOFF_S, mark_events, standard_height

__all__ = ["plot_overlay", "plot_residuals", "plot_identification", "plot_tunnel", "plot_instruments"]


def _events(res):
    """Marks from what the identification holds: the measured apogee and the held-out splits."""
    out = [(f"split {t:.1f} s", t) for t in res.t_split_s]
    if "altitude_agl" in res.series:
        s = res.series["altitude_agl"]
        out.append(("apogee", float(s["t"][int(np.argmax(s["measured"]))])))
    return out


def plot_overlay(res):
    """Measured against the nominal and the extended model per channel (a pressure channel
    also as its standard-atmosphere altitude [m]), the residuals below. Returns the figure."""
    cols = []
    for c in res.series:
        cols.append((c, False))
        if c == "pressure":
            cols.append((c, True))
    fig, axes = plt.subplots(2, len(cols), figsize=(5.2 * len(cols), 7), squeeze=False,
                             gridspec_kw={"height_ratios": [3, 1]})
    ev = _events(res)
    for k, (c, as_height) in enumerate(cols):
        s = res.series[c]
        t = np.asarray(s["t"], float)
        conv = (lambda v: standard_height(v) - float(standard_height(s["measured"][0]))) if as_height else (lambda v: np.asarray(v))
        unit = "m" if as_height else CHANNELS.get(c, "")
        ax, axr = axes[0, k], axes[1, k]
        ax.plot(t, conv(s["measured"]), ".", ms=2, color="0.35", label="measured")
        ax.plot(t, conv(s["before"]), "-", color="tab:red", lw=1.0, label="nominal model")
        ax.plot(t, conv(s["after"]), "-", color="tab:blue", lw=1.0, label=f"{res.cause}")
        ax.set_ylabel(f"{'pressure as standard-atmosphere altitude' if as_height else c} [{unit}]")
        for a in (ax, axr):
            a.set_xlim(-PRE_LIFTOFF_S, t[-1] * 1.03)
            a.grid(alpha=0.3)
        mark_events(ax, ev)
        mark_events(axr, ev, labels=False)
        ax.legend(loc="best", fontsize=8)
        axr.plot(t, conv(s["before"]) - conv(s["measured"]), lw=0.7, color="tab:red")
        axr.plot(t, conv(s["after"]) - conv(s["measured"]), lw=0.7, color="tab:blue")
        axr.set_ylabel(f"model - log [{unit}]")
        axr.set_xlabel("time since lift-off [s]")
    fig.suptitle(f"{res.source}: log against the model (cause: {res.cause})", fontsize=10)
    return fig


def plot_residuals(res, channels=None, ax_list=None):
    """Residual (model - log) against time since lift-off, nominal and extended model, one
    axis per channel (default: all). Returns the figure."""
    chans = list(channels or res.series)
    if ax_list is None:
        fig, ax_list = plt.subplots(len(chans), 1, figsize=(10, 2.4 * len(chans)), sharex=True, squeeze=False)
        ax_list = ax_list[:, 0]
    else:
        fig = ax_list[0].figure
    for ax, c in zip(ax_list, chans):
        s = res.series[c]
        ax.plot(s["t"], s["before"] - s["measured"], lw=0.7, color="tab:red",
                label=f"nominal (RMSE {res.rmse_before[c]:.3g})")
        ax.plot(s["t"], s["after"] - s["measured"], lw=0.7, color="tab:blue",
                label=f"{res.cause} (RMSE {res.rmse_after[c]:.3g})")
        for ts in res.t_split_s:
            ax.axvline(ts, color="0.5", ls=":", lw=0.8)
        ax.set_ylabel(f"{c} [{CHANNELS.get(c, '')}]")
        ax.legend(loc="best", fontsize=8)
        ax.grid(alpha=0.3)
    ax_list[-1].set_xlabel("time since lift-off [s]  (dotted: held-out split)")
    ax_list[-1].set_xlim(-PRE_LIFTOFF_S, None)
    fig.suptitle(f"model - log: {res.source}", fontsize=10)
    fig.tight_layout()
    return fig


def plot_localisation(res):
    """Nominal and extended-model residual RMS by phase of the flight, one bar group per channel,
    with the model's accuracy (the floor) drawn across. Returns the figure."""
    loc, fl = res.localisation, res.floor.get("rms", {})
    chans = list(fl)
    fig, axes = plt.subplots(1, len(chans), figsize=(5 * len(chans), 3.6), squeeze=False)
    phases = list(loc["phase_rms_before"])
    for ax, c in zip(axes[0], chans):
        b = [loc["phase_rms_before"][p].get(c, 0.0) for p in phases]
        a = [loc["phase_rms_after"].get(p, {}).get(c, 0.0) for p in phases]
        x = range(len(phases))
        ax.bar([i - 0.2 for i in x], b, 0.4, color="tab:red", label="nominal")
        ax.bar([i + 0.2 for i in x], a, 0.4, color="tab:blue", label=res.cause)
        ax.axhline(fl[c], color="k", ls="--", lw=0.8, label="floor (model accuracy)")
        ax.set_xticks(list(x), phases, rotation=30, ha="right", fontsize=8)
        ax.set_ylabel(f"{c} residual RMS [{CHANNELS.get(c, '')}]")
        ax.set_yscale("log")
        ax.legend(fontsize=8)
    sig = ", ".join(f"{k} {v['share']:.2f}" for k, v in list(loc["signature"].items())[:4])
    fig.suptitle(f"where the residual departs ({res.source}); signature: {sig}", fontsize=9)
    fig.tight_layout()
    return fig


def plot_extension(ext, truth=None):
    """The correction beyond the library against its variable, with its 95 % band (and, when
    given, a known truth ``(x, factor)`` to compare its shape with). Returns the figure."""
    import numpy as np
    fig, ax = plt.subplots(figsize=(6, 3.6))
    m, f, b = np.asarray(ext["grid"]), np.asarray(ext["factor"]), np.asarray(ext["band95"])
    ax.fill_between(m, f - b, f + b, color="tab:blue", alpha=0.25, label="95 % band")
    ax.plot(m, f, color="tab:blue", label="identified")
    ax.plot(ext["knots"], ext["factor_at_knots"], "o", color="tab:blue")
    if truth is not None:
        ax.plot(truth[0], truth[1], "--", color="tab:red", label="truth")
    ax.axhline(ext.get("baseline", 1.0), color="0.4", lw=0.8)
    ax.set_xlabel(ext["against"])
    ax.set_ylabel(f"{ext['quantity']}")
    ax.set_title(("accepted: " if ext["accepted"] else "not accepted: ") + ext["summary"][:90], fontsize=8)
    ax.legend(fontsize=8)
    ax.grid(alpha=0.3)
    fig.tight_layout()
    return fig


def plot_identification(res, folder) -> list[Path]:
    """Write ``overlay.png`` (log against model, residuals below), ``residuals.png`` (all
    channels), ``residual_<channel>.png``, ``localisation.png`` and, when a correction beyond the
    library was fitted, ``extension.png`` into ``folder``."""
    folder = Path(folder)
    folder.mkdir(parents=True, exist_ok=True)
    out = [save(plot_overlay(res), folder / "overlay.png", dpi=110)]
    fig = plot_residuals(res)
    out.append(save(fig, folder / "residuals.png", dpi=110, tight=False))
    for c in res.series:
        fig, ax = plt.subplots(figsize=(10, 3))
        plot_residuals(res, [c], [ax])
        out.append(save(fig, folder / f"residual_{c}.png", dpi=110, tight=False))
    if res.localisation:
        out.append(save(plot_localisation(res), folder / "localisation.png", dpi=110, tight=False))
    if res.extension.get("grid"):
        out.append(save(plot_extension(res.extension), folder / "extension.png", dpi=110, tight=False))
    if getattr(res, "instruments_series", None):
        out.append(save(plot_instruments(res), folder / "instruments.png", dpi=110, tight=False))
    return out


def plot_instruments(res):
    """The instruments stage: the measured height against the height the accelerometer implies
    (kinematics only, after the fitted instrument errors), the difference below, and each
    estimate's 95 % interval against its negligible band. Returns the figure."""
    s, ins = res.instruments_series, res.instruments
    fig, axes = plt.subplots(3, 1, figsize=(10, 9), gridspec_kw={"height_ratios": [3, 1, 2]})
    axes[0].plot(s["t"], s["height"], ".", ms=2, label=f"measured ({s['channel']})")
    axes[0].plot(s["t"], s["reconstructed"], "-", lw=1, label="accelerometer integrated (kinematics)")
    axes[0].set_ylabel("height [m]")
    axes[0].legend(loc="best")
    axes[0].set_title("instruments: " + ins.get("summary", ""), fontsize=9)
    axes[1].plot(s["t"], np.asarray(s["reconstructed"]) - np.asarray(s["height"]), ".", ms=2)
    axes[1].set_ylabel("difference [m]")
    axes[1].set_xlabel("time [s of the log]")
    est = [e for e in ins.get("estimates", []) if e.get("speed_error_mps") is not None
           and e["speed_ci95"][0] == e["speed_ci95"][0]]
    ax = axes[2]
    for i, e in enumerate(est):
        lo, hi = e["speed_ci95"]
        colour = {"named": "C3", "negligible": "C2", "undecided": "C1"}.get(e["verdict"], "C7")
        ax.plot([lo, hi], [i, i], "-", color=colour, lw=3)
        ax.plot([e["speed_error_mps"]], [i], "o", color=colour)
    band = 1.0 if not est else max(abs(e["band"] * (e["speed_error_mps"] / e["value"])) if e["value"] else 0.0
                                   for e in est)
    ax.axvspan(-band, band, color="0.85", label="negligible band")
    ax.set_yticks(range(len(est)), [f"{e['name']} ({e['verdict']})" for e in est])
    ax.set_xlabel("flight computer's speed error by apogee [m/s], 95 % interval")
    ax.legend(loc="best")
    return fig


def plot_tunnel(analysis, path=None):
    """C_D0 of every brake run against Re_x, raw (eq. 73) and boundary-layer corrected, coloured
    by angle (seed Figure 39). Returns the figure (saved to ``path`` if given)."""
    fig, axes = plt.subplots(1, 2, figsize=(11, 4), sharey=True)
    for ax, y, title in ((axes[0], analysis.cd0_raw, "without boundary-layer correction"),
                         (axes[1], analysis.cd0_corrected, "with boundary-layer correction")):
        for a in sorted(set(analysis.angle_deg)):
            m = analysis.angle_deg == a
            ax.plot(analysis.reynolds_x[m] / 1e6, y[m], "o-", label=f"{a:g} deg")
        ax.set_title(title, fontsize=10)
        ax.set_xlabel("Re_x at the brakes [1e6]")
        ax.grid(alpha=0.3)
    axes[0].set_ylabel("C_D0 = C_D_theta / sin^3 theta")
    axes[1].legend()
    fig.tight_layout()
    if path is not None:
        fig.savefig(path, dpi=110)
    return fig
