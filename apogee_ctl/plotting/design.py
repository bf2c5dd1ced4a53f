"""Plots of the design search: each dispersed flight's brake envelope against the target band,
and the reachable share against the plates' drag area."""
from __future__ import annotations

from pathlib import Path

import matplotlib.pyplot as plt
import numpy as np

from ._save import plain, save

__all__ = ["plot_design"]


def plot_design(result, folder) -> list[Path]:
    """The envelope of every dispersed flight (unbraked and full-brake apogee) with the target and
    its margins, and the share of reachable flights against the brake scale, of a
    :class:`~apogee_ctl.design.search.DesignResult`. Returns the paths written."""
    folder = Path(folder)
    folder.mkdir(parents=True, exist_ok=True)
    o = result.options
    U, B = np.asarray(result.unbraked_m, dtype=float), np.asarray(result.full_brakes_m, dtype=float)
    ok = np.isfinite(U) & np.isfinite(B)
    reach = ok & (U >= o.target + o.margins.top_m) & (B <= o.target - o.margins.bottom_m)
    fig, (a, b) = plt.subplots(1, 2, figsize=(11, 4.5))
    order = np.argsort(np.where(ok, U, np.inf))
    idx = np.arange(len(U))
    a.vlines(idx[:ok.sum()], B[order][:ok.sum()], U[order][:ok.sum()],
             colors=np.where(reach[order][:ok.sum()], "tab:blue", "tab:red"), lw=1)
    for y, ls in ((o.target, "-"), (o.target + o.margins.top_m, ":"), (o.target - o.margins.bottom_m, ":")):
        a.axhline(y, color="k", ls=ls, lw=0.8)
    a.set_xlabel("dispersed flight (by unbraked apogee)")
    a.set_ylabel("apogee AGL [m]: full brakes to shut")
    a.set_title(f"{100 * result.now.share:.1f} % reachable (red: not), {int((~ok).sum())} failed")
    k, s = zip(*result.share_curve)
    b.semilogx(k, 100 * np.asarray(s), "o-")
    b.axhline(100 * o.reachable, color="r", ls="--", lw=0.8, label=f"requested {100 * o.reachable:g} %")
    b.axvline(1.0, color="grey", ls=":", lw=0.8, label="the plates as designed")
    if result.recommended is not None:
        b.plot([result.recommended.brake_scale], [100 * result.recommended.share], "*", ms=12, label="recommended (verified)")
    b.set_xlabel("plates' drag area / as designed [-]")
    b.set_ylabel("reachable flights [%]")
    b.legend()
    for ax in (a, b):
        ax.grid(True, alpha=0.3)
    fig.suptitle(f"{plain(result.rocket)}: target {o.target:g} m under the {plain(getattr(o.preset, 'name', o.preset))} preset")
    return [save(fig, folder / "design.png")]
