"""The wind-tunnel path (seed section 6.1): brake C_D0 from tunnel runs, its trends, the missing effect.

Every run is measured on the balance with the support structure in place:

- ``structure`` runs: the structure alone;
- ``rocket`` runs: rocket + structure;
- ``brakes`` runs: rocket + structure + brakes at ``brake_angle_deg``.

The brakes' drag is the brake run less the rocket run at the same speed (interpolated in
``drag / V^2`` when speeds differ); per plate and on its own area, ``C_D_theta = F / (q n A)``,
and by eq. 73 ``C_D0 = C_D_theta / sin^3 theta``, or with the boundary-layer correction of eq. 43
``C_D0 = C_D_theta / (sin^3 theta (1 - 0.25 delta / h))``, ``delta`` by
:func:`apogee_ctl.model.aero.boundary_layer_thickness` at the plate's distance from the tip. Trends of
C_D0 with Reynolds number and with angle are the coefficients of one linear regression, each with
its t-test. An angle trend is the model's ``brake_angle_k``
(``C_D0 (1 + k (theta/theta_max - 1/2))``); the extended law is fitted and its gain reported as the
brake-drag RMSE before and after, in leave-one-out prediction, and in apogee.
"""
from __future__ import annotations

import csv
import math
from dataclasses import dataclass
from pathlib import Path

import numpy as np
from scipy import stats

from apogee_ctl.model import aero
from apogee_ctl.model.atmosphere import Atmosphere
from apogee_ctl.model.config import RocketConfig
from apogee_ctl.errors import ModelError
from apogee_ctl.model.simulate import simulate

__all__ = ["CONFIGS", "P_TREND", "TunnelRun", "read_tunnel_csv", "write_tunnel_csv", "Trend", "TunnelAnalysis",
           "analyse_tunnel", "synthetic_tunnel", "extended_params", "apogee_gain"]

CONFIGS = ("structure", "rocket", "brakes")
P_TREND = 0.01  #: a trend is significant below this two-sided p-value


@dataclass(frozen=True)
class TunnelRun:
    """One tunnel data point: configuration, speed [m/s], brake angle [deg] (brake runs), drag [N]."""

    config: str
    speed_mps: float
    brake_angle_deg: float
    drag_N: float


def read_tunnel_csv(path) -> tuple[TunnelRun, ...]:
    """Read ``config, speed_mps, brake_angle_deg, drag_N`` rows (header required).

    Parameters
    ----------
    path : str or pathlib.Path
        The CSV file.

    Returns
    -------
    tuple of TunnelRun
        The runs.

    Raises
    ------
    ModelError
        Missing file or column, unknown configuration, non-numeric or non-positive values.
    """
    path = str(path)
    if not Path(path).is_file():
        raise ModelError(path, "file", "wind-tunnel table not found")
    need = ("config", "speed_mps", "brake_angle_deg", "drag_N")
    runs = []
    with open(path, newline="") as fh:
        rows = [r for r in csv.reader(fh) if r and not r[0].strip().startswith("#")]
    if not rows:
        raise ModelError(path, "file", "empty table")
    head = [c.strip() for c in rows[0]]
    miss = [c for c in need if c not in head]
    if miss:
        raise ModelError(path, "line 1", f"missing column(s) {', '.join(miss)} (expected {', '.join(need)})")
    idx = [head.index(c) for c in need]
    for n, r in enumerate(rows[1:], start=2):
        cfg = r[idx[0]].strip()
        if cfg not in CONFIGS:
            raise ModelError(path, f"line {n}", f"config {cfg!r}: expected one of {', '.join(CONFIGS)}")
        try:
            v, a, d = (float(r[i]) if r[i].strip() else math.nan for i in idx[1:])
        except (ValueError, IndexError):
            raise ModelError(path, f"line {n}", "expected numbers for speed_mps, brake_angle_deg, drag_N") from None
        if not (v > 0 and math.isfinite(d)):
            raise ModelError(path, f"line {n}", "expected speed_mps > 0 and a finite drag_N")
        if cfg == "brakes" and not (0 < a <= 90):
            raise ModelError(path, f"line {n}", "brake runs need brake_angle_deg in (0, 90]")
        runs.append(TunnelRun(cfg, v, a, d))
    return tuple(runs)


def write_tunnel_csv(path, runs):
    """Write runs as :func:`read_tunnel_csv` reads them.

    Parameters
    ----------
    path : str or pathlib.Path
        The CSV file written.
    runs : sequence of TunnelRun
        The runs.
    """
    with open(path, "w", newline="") as fh:
        w = csv.writer(fh)
        w.writerow(["config", "speed_mps", "brake_angle_deg", "drag_N"])
        for r in runs:
            w.writerow([r.config, f"{r.speed_mps:.4f}", "" if math.isnan(r.brake_angle_deg) else f"{r.brake_angle_deg:.4f}",
                        f"{r.drag_N:.6f}"])


@dataclass(frozen=True)
class Trend:
    """A regression coefficient with its standard error, t statistic and two-sided p-value."""

    name: str
    coef: float
    se: float
    t: float
    p_value: float
    significant: bool


@dataclass(frozen=True)
class TunnelAnalysis:
    """Result of :func:`analyse_tunnel` (per brake run arrays, trends, the extended law)."""

    speed_mps: np.ndarray
    angle_deg: np.ndarray
    reynolds_x: np.ndarray
    cd_theta: np.ndarray
    cd0_raw: np.ndarray
    cd0_corrected: np.ndarray
    cd0_mean_raw: float
    cd0_mean_corrected: float
    trends_raw: tuple
    trends_corrected: tuple
    missing_effect: str
    brake_cd0: float
    brake_angle_k: float
    brake_angle_k_ci95: tuple
    rmse_force_before_N: float
    rmse_force_after_N: float
    loo_rmse_force_before_N: float
    loo_rmse_force_after_N: float

    def to_json(self) -> dict:
        """Plain-data form.

        Returns
        -------
        dict
            Plain data.
        """
        def tr(ts):
            return {t.name: {"coef": t.coef, "se": t.se, "t": t.t, "p_value": t.p_value,
                             "significant": t.significant} for t in ts}
        return {"cd0_mean_raw": self.cd0_mean_raw, "cd0_mean_corrected": self.cd0_mean_corrected,
                "trends_raw": tr(self.trends_raw), "trends_corrected": tr(self.trends_corrected),
                "missing_effect": self.missing_effect, "brake_cd0": self.brake_cd0,
                "brake_angle_k": self.brake_angle_k, "brake_angle_k_ci95": list(self.brake_angle_k_ci95),
                "rmse_force_before_N": self.rmse_force_before_N, "rmse_force_after_N": self.rmse_force_after_N,
                "loo_rmse_force_before_N": self.loo_rmse_force_before_N,
                "loo_rmse_force_after_N": self.loo_rmse_force_after_N}


def _air(temperature_C, pressure_Pa):
    a = Atmosphere(0.0, temperature_C + 273.15, pressure_Pa).air(0.0)
    return float(a.density), float(a.viscosity)


def _plate_law(theta, delta, height):
    """:func:`apogee_ctl.model.aero.brake_plate_cd` per unit C_D0 at each run (arrays) [-]."""
    return np.array([float(aero.brake_plate_cd(1.0, a, d, height)) for a, d in zip(theta, delta)])


def _regress(y, X, names):
    beta, *_ = np.linalg.lstsq(X, y, rcond=None)
    res = y - X @ beta
    dof = len(y) - X.shape[1]
    if dof <= 0:
        raise ModelError("wind-tunnel table", "brake runs", f"{len(y)} brake runs cannot test {X.shape[1]} coefficients")
    s2 = float(res @ res) / dof
    cov = s2 * np.linalg.inv(X.T @ X)
    se = np.sqrt(np.diag(cov))
    out = []
    for n, b, e in zip(names, beta, se):
        t = b / e if e > 0 else math.inf
        p = float(2 * stats.t.sf(abs(t), dof))
        out.append(Trend(n, float(b), float(e), float(t), p, p < P_TREND))
    return beta, cov, tuple(out), dof


def _brake_force(runs):
    rock = sorted((r.speed_mps, r.drag_N / r.speed_mps**2) for r in runs if r.config == "rocket")
    if len(rock) < 1:
        raise ModelError("wind-tunnel table", "rocket", "no rocket runs to subtract")
    rv, rc = zip(*rock)
    br = [r for r in runs if r.config == "brakes"]
    if len(br) < 4:
        raise ModelError("wind-tunnel table", "brakes", f"expected at least 4 brake runs, got {len(br)}")
    v = np.array([r.speed_mps for r in br])
    f = np.array([r.drag_N for r in br]) - np.interp(v, rv, rc) * v**2
    return v, np.array([r.brake_angle_deg for r in br]), f


def analyse_tunnel(runs, cfg: RocketConfig, temperature_C: float = 15.0, pressure_Pa: float = 101325.0) -> TunnelAnalysis:
    """C_D0 of the brakes from tunnel runs, with and without the boundary-layer correction, the
    trends with Reynolds number and angle, and the brake law extended with ``brake_angle_k``.

    Parameters
    ----------
    runs : sequence of TunnelRun
    cfg : RocketConfig
        The rocket tested (``[air_brakes]`` gives plate count, size, position, max angle).
    temperature_C, pressure_Pa : float
        Tunnel air [degC], [Pa].

    Returns
    -------
    TunnelAnalysis
        C_D0 [-] raw and corrected, trends, the extended law and force residuals [N].
    """
    ab = cfg.air_brakes
    if ab is None:
        raise ModelError(cfg.source, "air_brakes", "the rocket has no air brakes to analyse")
    rho, mu = _air(temperature_C, pressure_Pa)
    v, ang, force = _brake_force(runs)
    th = np.radians(ang)
    q = 0.5 * rho * v**2
    area = ab.count * ab.width_m * ab.height_m
    cd_theta = force / (q * area)
    re_x = rho * v * ab.position_m / mu
    delta = np.array([float(aero.boundary_layer_thickness(ab.position_m, r)) for r in re_x])
    # the plate law per unit C_D0, eq. 45 (aero.brake_plate_cd): without and with the boundary layer
    law_raw = _plate_law(th, np.zeros_like(delta), ab.height_m)
    law = _plate_law(th, delta, ab.height_m)
    cd0_raw = cd_theta / law_raw
    cd0_cor = cd_theta / law
    th_max = math.radians(ab.max_angle_deg)
    xa = aero.brake_cd0(1.0, 1.0, th, th_max) - 1.0      # the angle variable of brake_angle_k
    xr = (re_x - re_x.mean()) / 1e6
    X = np.column_stack([np.ones_like(xa), xr, xa])
    names = ("cd0", "per_reynolds_1e6", "per_angle")
    _, _, tr_raw, _ = _regress(cd0_raw, X, names)
    beta, cov, tr_cor, _ = _regress(cd0_cor, X, names)
    angle_sig = tr_cor[2].significant
    missing = "brake_angle_k" if angle_sig else "none"
    # the extended law the model has: C_D0 (1 + k (theta/theta_max - 1/2)); k = b_angle / b0
    Xa = np.column_stack([np.ones_like(xa), xa])
    ba, *_ = np.linalg.lstsq(Xa, cd0_cor, rcond=None)
    res = cd0_cor - Xa @ ba
    cova = float(res @ res) / max(len(res) - 2, 1) * np.linalg.inv(Xa.T @ Xa)
    k = ba[1] / ba[0]
    grad = np.array([-ba[1] / ba[0] ** 2, 1 / ba[0]])
    se_k = float(np.sqrt(grad @ cova @ grad))
    if not angle_sig:
        k, se_k, cd0_ext = 0.0, 0.0, float(np.mean(cd0_cor))
    else:
        cd0_ext = float(ba[0])
    scale = q * area * law   # force = scale * C_D0(theta)
    f_before = scale * float(np.mean(cd0_cor))
    f_after = scale * aero.brake_cd0(cd0_ext, k, th, th_max)
    loo_b, loo_a = [], []
    for i in range(len(v)):
        m = np.arange(len(v)) != i
        loo_b.append(scale[i] * np.mean(cd0_cor[m]) - force[i])
        b_i, *_ = np.linalg.lstsq(Xa[m], cd0_cor[m], rcond=None)
        loo_a.append(scale[i] * (b_i[0] + b_i[1] * xa[i] if angle_sig else np.mean(cd0_cor[m])) - force[i])
    def rms(e):
        return float(np.sqrt(np.mean(np.square(e))))
    return TunnelAnalysis(v, ang, re_x, cd_theta, cd0_raw, cd0_cor, float(np.mean(cd0_raw)), float(np.mean(cd0_cor)),
                          tr_raw, tr_cor, missing, cd0_ext, float(k), (float(k - 1.96 * se_k), float(k + 1.96 * se_k)),
                          rms(f_before - force), rms(f_after - force), rms(loo_b), rms(loo_a))


def synthetic_tunnel(cfg: RocketConfig, cd0: float = 0.936, angle_k: float = 0.0, reynolds_k: float = 0.0,
                     speeds=(21.0, 28.0, 35.0), angles=(40.0, 60.0, 80.0), rocket_speeds=(21.0, 28.0, 35.0, 42.0),
                     rocket_cd: float = 0.45, structure_cd_area_m2: float = 0.02, noise_rel: float = 0.003,
                     temperature_C: float = 15.0, pressure_Pa: float = 101325.0, seed: int = 0):
    """A table of tunnel runs from the model's plate law (eq. 45 with the boundary layer),
    with a hidden angle trend ``angle_k`` (the ``brake_angle_k`` law) and Reynolds trend
    ``reynolds_k`` (C_D0 change per 1e6 of Re_x), and relative balance noise ``noise_rel``.

    Parameters
    ----------
    cfg : RocketConfig
        The rocket tested (its ``[air_brakes]``).
    cd0 : float
        Plate C_D0 at mid-travel [-].
    angle_k : float
        Hidden ``brake_angle_k`` [-].
    reynolds_k : float
        Hidden C_D0 change per 1e6 of Re_x [-].
    speeds : sequence of float
        Tunnel speeds of the brake runs [m/s].
    angles : sequence of float
        Brake angles [deg].
    rocket_speeds : sequence of float
        Speeds of the structure and rocket runs [m/s].
    rocket_cd : float
        Rocket C_D on its reference area [-].
    structure_cd_area_m2 : float
        Drag area of the mounting structure [m^2].
    noise_rel : float
        Relative balance noise [-].
    temperature_C : float
        Tunnel air temperature [degC].
    pressure_Pa : float
        Tunnel air pressure [Pa].
    seed : int
        Noise seed.

    Returns
    -------
    tuple of TunnelRun
        The runs.
    """
    ab = cfg.air_brakes
    rng = np.random.default_rng(seed)
    rho, mu = _air(temperature_C, pressure_Pa)
    aref = math.pi * (cfg.body.diameter_m / 2) ** 2
    area = ab.count * ab.width_m * ab.height_m
    th_max = math.radians(ab.max_angle_deg)
    re_mid = rho * np.mean(speeds) * ab.position_m / mu
    def struct(V):
        return 0.5 * rho * V**2 * structure_cd_area_m2

    def rocket(V):
        return struct(V) + 0.5 * rho * V**2 * aref * rocket_cd

    def noisy(f):
        return float(f * (1 + noise_rel * rng.standard_normal()))
    runs = [TunnelRun("structure", V, math.nan, noisy(struct(V))) for V in rocket_speeds]
    runs += [TunnelRun("rocket", V, math.nan, noisy(rocket(V))) for V in rocket_speeds]
    for V in speeds:
        re_x = rho * V * ab.position_m / mu
        for a in angles:
            th = math.radians(a)
            c0 = aero.brake_cd0(cd0, angle_k, th, th_max) + reynolds_k * (re_x - re_mid) / 1e6
            cd = float(aero.brake_plate_cd(c0, th, aero.boundary_layer_thickness(ab.position_m, re_x), ab.height_m))
            runs.append(TunnelRun("brakes", V, a, noisy(rocket(V) + 0.5 * rho * V**2 * area * cd)))
    return tuple(runs)


def extended_params(cfg: RocketConfig, analysis: TunnelAnalysis) -> dict:
    """Model parameters of the brake law the tunnel found: ``brake_cd0_scale`` (C_D0 against
    the file's) and ``brake_angle_k``.

    Parameters
    ----------
    cfg : RocketConfig
        The rocket tested (its ``[air_brakes]``).
    analysis : TunnelAnalysis
        The tunnel analysis.

    Returns
    -------
    dict
        ``brake_cd0_scale`` and ``brake_angle_k`` [-].
    """
    return {"brake_cd0_scale": analysis.brake_cd0 / cfg.air_brakes.cd0, "brake_angle_k": analysis.brake_angle_k}


def apogee_gain(model, analysis: TunnelAnalysis, brake) -> dict:
    """Apogee [m] of one braked flight with the tunnel's mean C_D0 (the seed's eq. 74 practice)
    and with the extended law: what ignoring the angle trend costs.

    Parameters
    ----------
    model : FlightModel
        The rocket.
    analysis : TunnelAnalysis
        The tunnel analysis.
    brake : BrakeStep or BrakeSchedule
        The brake command flown.

    Returns
    -------
    dict
        ``apogee_mean_cd0_m``, ``apogee_extended_m``, ``difference_m`` [m].
    """
    cfg = model.cfg
    mean = simulate(model, model.params(brake_cd0_scale=analysis.cd0_mean_corrected / cfg.air_brakes.cd0), brake=brake)
    ext = simulate(model, model.params(**extended_params(cfg, analysis)), brake=brake)
    return {"apogee_mean_cd0_m": mean.apogee_agl_m, "apogee_extended_m": ext.apogee_agl_m,
            "difference_m": mean.apogee_agl_m - ext.apogee_agl_m}
