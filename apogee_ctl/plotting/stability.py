"""Plots of the linear stability analysis: margins and pitch mode along a flight, Bode plots."""
from __future__ import annotations

from pathlib import Path

import control as ct
import matplotlib.pyplot as plt
import numpy as np

from ._save import save

__all__ = ["plot_stability_along", "plot_bode", "plot_roll_flight"]


def plot_stability_along(points, folder, name="stability.png") -> Path:
    """Static margin, natural frequency and damping ratio (linear and closed form) against time
    from a list of :class:`~apogee_ctl.control.linear.StabilityPoint`. Returns the path written."""
    folder = Path(folder)
    folder.mkdir(parents=True, exist_ok=True)
    t = np.array([p.t_s for p in points])
    fig, ax = plt.subplots(3, 1, figsize=(7, 9), sharex=True)
    ax[0].plot(t, [p.static_margin_cal for p in points], "o-", label="with body lift")
    ax[0].plot(t, [p.static_margin_cal_no_body_lift for p in points], "s--", label="no body lift")
    ax[0].set_ylabel("static margin [cal]")
    ax[1].plot(t, [p.wn_rad_s for p in points], "o-", label="linear model")
    ax[1].plot(t, [p.wn_closed_form_rad_s for p in points], "x--", label="closed form sqrt(C1/Iyy)")
    ax[1].set_ylabel("pitch natural frequency [rad/s]")
    ax[2].plot(t, [p.zeta for p in points], "o-", label="linear model")
    ax[2].plot(t, [p.zeta_rotational for p in points], "^:", label="linear, damping moment only")
    ax[2].plot(t, [p.zeta_closed_form for p in points], "x--", label="closed form (eqs. 20-21)")
    ax[2].axhspan(0.05, 0.3, color="g", alpha=0.1, label="Mandell 0.05-0.3")
    ax[2].set_ylabel("damping ratio [-]")
    ax[2].set_xlabel("time [s]")
    for a in ax:
        a.grid(True, alpha=0.3)
        a.legend(fontsize=8)
    path = save(fig, folder / name, dpi=90)
    return path


def _bode(systems, labels, title, path, omega):
    fig, (am, ap) = plt.subplots(2, 1, figsize=(7, 7), sharex=True)
    for sys, lab in zip(systems, labels):
        fr = ct.frequency_response(sys, omega)
        h = np.asarray(fr.complex).ravel()
        am.semilogx(omega, 20 * np.log10(np.abs(h)), label=lab)
        ap.semilogx(omega, np.degrees(np.unwrap(np.angle(h))), label=lab)
    am.set_ylabel("magnitude [dB]")
    ap.set_ylabel("phase [deg]")
    ap.set_xlabel("frequency [rad/s]")
    am.set_title(title)
    for a in (am, ap):
        a.grid(True, which="both", alpha=0.3)
    am.legend(fontsize=8)
    save(fig, path, dpi=90)
    return path


def plot_bode(lins, folder, omega=None) -> list[Path]:
    """Bode plots of pitch rate to gust angle and (if any aileron authority) roll rate to aileron
    at each :class:`~apogee_ctl.control.linear.Linearisation` of ``lins``. Returns the paths written."""
    folder = Path(folder)
    folder.mkdir(parents=True, exist_ok=True)
    omega = np.logspace(-1, 2.5, 400) if omega is None else omega
    labels = [f"t = {lin.op.t_s:.1f} s" for lin in lins]
    out = [_bode([lin.pitch[1, 0] for lin in lins], labels, "pitch rate q / gust angle [rad/s per rad]",
                 folder / "bode_pitch_gust.png", omega)]
    if any(abs(lin.roll.B[1, 0]) > 0 for lin in lins):
        out.append(_bode([lin.roll[1, 0] for lin in lins], labels, "roll rate p / aileron [rad/s per rad]",
                         folder / "bode_roll_aileron.png", omega))
    return out


def plot_roll_flight(result, folder, name="roll_control.png") -> Path:
    """Roll rate and aileron deflection of a closed-loop flight."""
    folder = Path(folder)
    folder.mkdir(parents=True, exist_ok=True)
    fig, ax = plt.subplots(2, 1, figsize=(7, 6), sharex=True)
    ax[0].plot(result.t, np.degrees(result.series("p")))
    ax[0].axhspan(-5, 5, color="g", alpha=0.1)
    ax[0].set_ylabel("roll rate [deg/s]")
    ax[1].plot(result.t, np.degrees(result.u[:, 1]))
    ax[1].set_ylabel("aileron [deg]")
    ax[1].set_xlabel("time [s]")
    for a in ax:
        a.grid(True, alpha=0.3)
    path = save(fig, folder / name, dpi=90)
    return path
