"""Where the flight computer's miss comes from on a pressure barometer: ``python tests/bench_fc_air_budget.py [SEEDS]``.

Two parts, both against truths that are not ours.

1. **Per flight** (the exported C flight computer, as tests/bench_fc_foreign.py builds and flies
   it, nominal case, RocketPy's loop and the independent simulator's, seeds 0..SEEDS-1): at the
   unlock (the first coast step with the brakes free, where the air estimate is held) the air
   filter's temperature offset dT [K] and its sigma [K] (the truth's is 0), its height and climb
   rate errors [m, m/s] and the coast EKF's; at the last step the coast EKF's height error [m];
   the miss [m] split into the air part (the held dT's error carried to the apogee with the
   opposite sign: ``-dT h / (T + dT)``, ``T`` the file's pad temperature; a day read warm reads
   the heights high, and the brakes take the apogee low) and the rest.
2. **The bound** (the independent simulator's unbraked flight sampled at 20 Hz): the Cramer-Rao
   bound on dT [K] of a linearised batch estimate from every barometer sample up to a time
   (1 m of noise), the accelerometer's noise (0.3 m/s^2 a sample) integrated into the heights,
   and the priors of the launch's height (1 m) and climb rate, the accelerometer's bias and the
   barometer's lag, at burnout, the unlock and later. The launch's climb-rate spread is the
   ignition's dating window (:func:`~apogee_ctl.control.estimator.ignition_function` at the
   launch sample the independent loop gives, 97 m/s^2 one 50 ms gap after the last rest sample).

Slow (a minute a seed); not part of the tests.
"""
from __future__ import annotations

import math
import sys
import tempfile
from pathlib import Path

import numpy as np

HERE = Path(__file__).resolve().parent
sys.path.insert(0, str(HERE))
sys.path.insert(0, str(HERE.parent))

import independent_sim as isim  # noqa: E402
import rocketpy_fc_loop as L  # noqa: E402

__all__ = ["flights", "bound", "main"]

RATE_HZ, ACCEL_SIGMA, BARO_SIGMA_M = 20.0, 0.3, 1.0


def flights(fc: L.FlightComputerC, loop: str, seeds: int):
    """One line per flight of part 1 (see the module docstring)."""
    from bench_fc_foreign import CASES, LOOPS
    hidden, ins, target, _ = CASES["nominal"]
    rec = []
    sample, step = L.Board.sample, fc.step

    def recording_sample(board, r, t_fc):
        v = sample(board, r, t_fc)
        rec.append([r, None])
        return v

    def recording_step(values, dt):
        out = step(values, dt)
        rec[-1][1] = fc.status()
        return out

    L.Board.sample, fc.step = recording_sample, recording_step
    try:
        for seed in range(seeds):
            rec.clear()
            f = LOOPS[loop](fc, hidden, ins, seed=seed, target=target, rate_hz=RATE_HZ)
            z = np.array([r.z_m for r, _ in rec])
            t = np.array([r.t_s for r, _ in rec])
            st = [s for _, s in rec]
            k = next(i for i, s in enumerate(st) if s["phase"] == 2 and not s["locked"])
            v = (z[k + 1] - z[k - 1]) / (t[k + 1] - t[k - 1])
            s = st[k]
            # a day read warmer than it is reads the heights high: the brakes take the apogee low
            air = -(s["air_x"][2] - hidden.air_temp_delta_K) * f.apogee_m / (L.ROCKET.pad_temperature_K + hidden.air_temp_delta_K)
            yield (f"{loop:11s} seed {seed:2d}  miss {f.miss_m:+6.1f} m = air {air:+6.1f} + rest {f.miss_m - air:+6.1f}  | "
                   f"unlock t {t[k]:4.2f} s z {z[k]:4.0f} m: dT {s['air_x'][2]:+5.2f} sigma {s['air_dT_sigma_K']:.2f} K, "
                   f"air dz {s['air_x'][0] - z[k]:+5.1f} dv {s['air_x'][1] - v:+5.2f}, EKF dz {s['x'][0] - z[k]:+5.1f} "
                   f"dv {s['x'][2] - v:+5.2f}  | apogee: EKF dz {st[-1]['x'][0] - z[-1]:+5.1f} m")
    finally:
        L.Board.sample, fc.step = sample, step


def bound(r: dict, t_end: float, v0_sigma: float, bias_sigma: float, lag_sigma: float, accel_sigma: float = ACCEL_SIGMA,
          z0_sigma: float = 1.0, baro_sigma: float = BARO_SIGMA_M, temperature_K: float = L.ROCKET.pad_temperature_K) -> float:
    """The Cramer-Rao bound on dT [K] from the samples of the flight ``r`` (:func:`independent_sim.fly`,
    ``dt_out`` the sample period) up to ``t_end`` [s] (see the module docstring; dT's prior 10 K)."""
    keep = r["t"] <= t_end
    t, z, vz = r["t"][keep], r["z"][keep], r["vz"][keep]
    dt = float(t[1] - t[0])
    sin_path = np.clip(vz / np.maximum(r["speed"][keep], 1e-9), 0.0, 1.0)
    n = len(t)
    # the heights' response to: launch height and climb rate, dT, bias, lag, each step's accelerometer noise
    lever = np.maximum(t[:, None] - t[None, :] - 0.5 * dt, 0.0) * dt * (t[:, None] > t[None, :])
    H = np.column_stack([np.ones(n), t, -z / temperature_K, lever @ sin_path, -vz, lever * sin_path[None, :]])
    prior = np.r_[z0_sigma, v0_sigma, 10.0, bias_sigma, lag_sigma, np.full(n, accel_sigma)] ** -2.0
    info = H.T @ H / baro_sigma**2 + np.diag(prior)
    return math.sqrt(np.linalg.inv(info)[2, 2])


def main(seeds: int = 5) -> int:
    from apogee_ctl import FlightModel, load_rocket
    from apogee_ctl.control.estimator import ignition
    model = FlightModel.from_config(load_rocket(L.ROCKET_FILE))
    sin_e = math.sin(math.radians(L.ROCKET.rail_elevation_deg))
    var_vz = float(ignition(model)(97.0, 1.2 * 9.80665, 1.0 / RATE_HZ, sin_e, ACCEL_SIGMA)[4])
    pad_bias = ACCEL_SIGMA / math.sqrt(40.0)
    r = isim.fly(rocket=L.ROCKET, dt_out=1.0 / RATE_HZ)
    times = (3.6, 4.66, 8.0, 12.0, float(r["t_apogee_s"]))
    print(f"Cramer-Rao bound on dT [K] at t since lift-off [s] (burnout 3.6, unlock 4.66, unbraked apogee {times[-1]:.1f}); "
          f"the dating window's climb-rate spread {math.sqrt(var_vz):.2f} m/s")
    for label, kw in (("climb rate from the dating, bias 0.3 (no pad), lag 0.1 s", (math.sqrt(var_vz), 0.3, 0.1)),
                      ("climb rate from the dating, bias the pad's 0.047, lag 0.1 s", (math.sqrt(var_vz), pad_bias, 0.1)),
                      ("  the same, lag known", (math.sqrt(var_vz), pad_bias, 1e-4)),
                      ("climb rate to 0.1 m/s (ignition to 1 ms), pad bias, lag 0.1 s", (0.1, pad_bias, 0.1)),
                      ("  everything known but the accelerometer's noise", (0.1, 1e-4, 1e-4))):
        print(f"  {label:64s}" + " ".join(f"{te:5.1f}: {bound(r, te, *kw):.2f}" for te in times), flush=True)
    with tempfile.TemporaryDirectory() as tmp:     # this tree's flight computer, exported afresh
        fc = L.FlightComputerC(L.export_library(Path(tmp) / "target_3048"))
        for loop in ("rocketpy", "independent"):
            for line in flights(fc, loop, seeds):
                print(line, flush=True)
    return 0


if __name__ == "__main__":
    sys.exit(main(int(sys.argv[1]) if len(sys.argv) > 1 else 5))
