"""Plots of the brake optimisation: the schedule and its verifying flight, the reachable-apogee
envelope, and the marginal apogee per degree-second of braking."""
from __future__ import annotations

from pathlib import Path

import matplotlib.pyplot as plt
import numpy as np

from ._save import save

__all__ = ["plot_schedule", "plot_envelope", "plot_marginal"]


def plot_schedule(result, folder) -> list[Path]:
    """Brake angle (NLP grid and the schedule flown), altitude and Mach of the verifying 6-DoF
    flight of an :class:`~apogee_ctl.control.optimize.OptimizeResult`. Returns the paths written."""
    folder = Path(folder)
    folder.mkdir(parents=True, exist_ok=True)
    fl, plan = result.flight, result.plan
    fig, axes = plt.subplots(3, 1, figsize=(8, 9), sharex=True)
    axes[0].plot(fl.t, np.degrees(fl.series("brake_angle")), label="flown (6-DoF)")
    axes[0].plot(plan.times, np.degrees(plan.brake_angle_rad), "o", ms=4, label="NLP grid")
    axes[0].axvline(plan.t_unlock_s, color="grey", ls=":", label="Mach lockout ends")
    axes[0].set_ylabel("brake angle [deg]")
    axes[0].legend()
    axes[1].plot(fl.t, fl.series("altitude_agl"))
    axes[1].axhline(result.target_m, color="r", ls="--", lw=0.8, label=f"target {result.target_m:.0f} m")
    axes[1].set_ylabel("altitude AGL [m]")
    axes[1].legend()
    axes[2].plot(fl.t, fl.series("mach"))
    axes[2].set_ylabel("Mach [-]")
    axes[2].set_xlabel("time [s]")
    for ax in axes:
        ax.grid(True, alpha=0.3)
    fig.suptitle(f"target {result.target_m:.1f} m: verified {result.apogee_verified_m:.2f} m, "
                 f"NLP {result.apogee_predicted_m:.2f} m ({result.solver_status})")
    path = save(fig, folder / "brake_schedule.png", dpi=110)
    return [path]


def plot_envelope(env, folder, target_m: float | None = None) -> list[Path]:
    """Apogee against deployment time and angle of an :class:`~apogee_ctl.control.optimize.Envelope`."""
    folder = Path(folder)
    folder.mkdir(parents=True, exist_ok=True)
    fig, ax = plt.subplots(figsize=(8, 5.5))
    cs = ax.contourf(env.t_on_s, env.angle_deg, env.apogee_m.T, levels=20, cmap="viridis")
    fig.colorbar(cs, ax=ax, label="apogee AGL [m]")
    if target_m is not None and env.apogee_m.min() < target_m < env.apogee_m.max():
        c = ax.contour(env.t_on_s, env.angle_deg, env.apogee_m.T, levels=[target_m], colors="r")
        ax.clabel(c, fmt=f"{target_m:.0f} m")
    ax.set_xlabel("deployment time [s after ignition]")
    ax.set_ylabel("brake angle [deg]")
    ax.set_title(f"step deployment, full 6-DoF (unbraked {env.unbraked_apogee_m:.0f} m)")
    path = save(fig, folder / "apogee_envelope.png", dpi=110)
    return [path]


def plot_marginal(marg, folder) -> list[Path]:
    """Apogee removed per degree-second of braking along the flight (a
    :class:`~apogee_ctl.control.optimize.Marginal`)."""
    folder = Path(folder)
    folder.mkdir(parents=True, exist_ok=True)
    fig, ax = plt.subplots(figsize=(8, 4.5))
    ax.plot(marg.t_s, marg.m_per_deg_s, "o-", ms=3)
    ax.set_xlabel("time [s after ignition]")
    ax.set_ylabel("apogee removed [m / (deg s)]")
    ax.set_title(f"{marg.pulse_deg:g} deg x {marg.width_s:g} s pulses about a schedule with apogee "
                 f"{marg.base_apogee_m:.1f} m")
    ax.grid(True, alpha=0.3)
    path = save(fig, folder / "marginal_apogee.png", dpi=110)
    return [path]
