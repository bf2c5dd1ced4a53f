"""The pad as a calibration: what the flight computer learns, and refuses, before the launch.

At rest on the rail the instruments read known values: the accelerometer ``g sin(elevation)``
along the body axis, the barometer the pad's height (zero), the attitude reference the rail's
elevation, the brake feedback a shut brake, and the samples come one control period apart.
:class:`PadCalibration` keeps exponentially weighted means and variances of the pad's samples
(time constant ``window_s``; a plain running mean until that many samples) and, once
``min_s`` of samples are in, checks them against those values. What it learns is handed to the
filters at the launch:

- the accelerometer's bias: the rest mean less ``g sin(elevation)`` (the elevation its pad mean,
  else the rail's). Its scale is not separable from the bias in one attitude: a scale error
  ``k`` reads ``k g sin(elevation)`` on the pad (taken as bias) and ``k a`` in flight; it stays
  with the coast filter's bias state;
- the barometer's zero (its rest mean) and noise (its standard deviation, reported);
- the accelerometer's rest noise (reported).

What it refuses (:data:`CONFIG_ERRORS`, a bit each; any one keeps the brakes shut for the flight):
an accelerometer far from ``g`` along the rail (one reading in g, one with gravity removed, one
mounted the wrong way), a barometer far from the pad's height (a height above sea level), an
elevation far from the rail's (degrees), brake feedback outside the brakes' travel (degrees, at
any time of the flight), a sample interval far from the export's period (milliseconds), and (for
a pressure input) a pad pressure far from the rocket file's.
"""
from __future__ import annotations

import math
from dataclasses import dataclass

__all__ = ["CONFIG_ERRORS", "PadSettings", "PadCalibration", "config_text", "pad_pressure_error"]

#: Configuration errors: bit -> (name, text). The C flight computer's apc_config_text() gives the same.
CONFIG_ERRORS = {
    1: ("accel_units", "accelerometer at rest not near g along the rail (in g? gravity removed? mounted reversed?)"),
    2: ("baro_zero", "barometer at rest not near the pad's height (height above sea level instead of the pad?)"),
    4: ("elev_units", "elevation at rest not near the rail's in radians (degrees?)"),
    8: ("brake_fb_range", "brake feedback outside the brakes' travel in radians (degrees?)"),
    16: ("dt_units", "sample interval not near the export's period in seconds (milliseconds?)"),
    32: ("pressure_pad", "static pressure at rest not near the rocket file's pad pressure (hPa? kPa? sea level?)"),
}


def config_text(code: int) -> str:
    """The configuration errors of ``code`` (a sum of :data:`CONFIG_ERRORS` bits) in words, ``; ``
    between them; ``"ok"`` for 0."""
    return "; ".join(text for bit, (_, text) in CONFIG_ERRORS.items() if code & bit) or "ok"


@dataclass(frozen=True)
class PadSettings:
    """Limits of :class:`PadCalibration`.

    Attributes
    ----------
    window_s : float
        Time constant of the pad's means [s] (the last seconds before ignition count most).
    min_s : float
        Pad samples needed before the checks are made and the calibration used [s].
    accel_tol_mps2 : float
        Largest accelerometer rest error accepted (and calibrated away) [m/s^2]; beyond it the
        units or the mounting are wrong (a reading in g is 8.8 m/s^2 off, gravity removed 9.8).
    baro_tol_m : float
        Largest barometer rest height accepted (and zeroed) [m].
    elev_tol_rad : float
        Largest elevation rest error from the rail's [rad] (10 deg; degrees read 80 away).
    brake_tol_rad : float
        Brake feedback accepted this far outside ``[0, travel]`` [rad].
    dt_ratio : tuple
        Mean pad sample interval accepted over the export's period, (low, high) [-].
    bias_sigma_mps2 : float
        The prior standard deviation of the bias left after the calibration in the coast filter
        [m/s^2]. As wide as an uncalibrated one: at 0.05 m/s^2 the filter, no longer free to move
        the bias, took a barometer in the brakes' wake (1 m/deg) and 50 % dropouts to 12.5 and
        11.3 m mean misses (tests/test_faults.py, goal 10 m).
    pressure_rel_tol : float
        Largest relative error of the pad pressure from the rocket file's [-] (10 %: 1400 m of
        height; hPa or kPa are 100 and 1000 times off).
    """

    window_s: float = 2.0
    min_s: float = 1.0
    accel_tol_mps2: float = 1.5
    baro_tol_m: float = 50.0
    elev_tol_rad: float = math.radians(10.0)
    brake_tol_rad: float = 0.1
    dt_ratio: tuple = (0.5, 2.0)
    bias_sigma_mps2: float = 0.3
    pressure_rel_tol: float = 0.1


def pad_pressure_error(mean_pa: float, pad_pa: float, settings: PadSettings = PadSettings()) -> int:
    """The ``pressure_pad`` bit (32) when the pad's mean static pressure ``mean_pa`` [Pa] is not
    within ``pressure_rel_tol`` of the rocket file's ``pad_pa`` [Pa], else 0 (NaN: not checked)."""
    if not math.isfinite(mean_pa):
        return 0
    return 0 if abs(mean_pa - pad_pa) <= settings.pressure_rel_tol * pad_pa else 32


class _Ewm:
    """Exponentially weighted mean and variance (a running mean until ``1/alpha`` samples)."""

    def __init__(self):
        self.n, self.mean, self.var = 0, 0.0, 0.0

    def add(self, v: float, alpha: float):
        self.n += 1
        a = max(1.0 / self.n, alpha)
        d = v - self.mean
        self.mean += a * d
        self.var = (1.0 - a) * (self.var + a * d * d)


class PadCalibration:
    """The pad's statistics, checks and calibration (see the module docstring).

    Parameters
    ----------
    g0 : float
        Gravity at the pad [m/s^2].
    rail_rad : float
        The rail's elevation [rad].
    period_s : float
        The export's (the loop's) control period [s].
    theta_max_rad : float
        The brakes' travel [rad].
    rest_mps2 : float
        A sample below this axial specific force is at rest [m/s^2].
    settings : PadSettings
    """

    def __init__(self, g0: float, rail_rad: float, period_s: float, theta_max_rad: float, rest_mps2: float,
                 settings: PadSettings = PadSettings()):
        self.g0, self.rail, self.period, self.theta_max, self.rest = g0, rail_rad, period_s, theta_max_rad, rest_mps2
        self.s = settings
        self.accel, self.baro, self.elev, self.dt = _Ewm(), _Ewm(), _Ewm(), _Ewm()
        self.errors = 0
        self.bias_mps2 = 0.0        # the accelerometer's bias learnt on the pad [m/s^2]
        self.baro_zero_m = 0.0      # the barometer's rest reading [m]
        self.calibrated = False     # the calibration was made (enough pad samples)

    def add(self, baro: float, accel: float, elev: float, dt: float):
        """One pad sample (NaN: missing): the statistics, then the checks once ``min_s`` are in."""
        if math.isfinite(dt):
            self.dt.add(dt, 0.0)
        alpha = min(self.period / self.s.window_s, 1.0)
        if math.isfinite(accel) and accel < self.rest:
            self.accel.add(accel, alpha)
        if math.isfinite(baro):
            self.baro.add(baro, alpha)
        if math.isfinite(elev):
            self.elev.add(elev, alpha)
        self.errors |= self.pad_errors()

    def _enough(self, e: _Ewm) -> bool:
        return e.n * self.period >= self.s.min_s - 1e-9

    def rest_elevation(self) -> float:
        """The elevation at rest [rad]: the pad's mean when it has one near the rail's, else the rail's."""
        ok = self._enough(self.elev) and abs(self.elev.mean - self.rail) <= self.s.elev_tol_rad
        return self.elev.mean if ok else self.rail

    def bias_variance(self) -> float:
        """The variance of the calibrated bias as the pad's rest noise leaves it [m^2/s^4]: the
        accelerometer's rest variance over the samples its mean weighs (``n`` while a running
        mean, ``(2 - alpha) / alpha`` once exponentially weighted)."""
        alpha = min(self.period / self.s.window_s, 1.0)
        return self.accel.var * max(1.0 / max(self.accel.n, 1), alpha / (2.0 - alpha))

    def pad_errors(self) -> int:
        """The configuration errors the pad's statistics show now (0 before ``min_s`` of samples)."""
        s, err = self.s, 0
        if self._enough(self.elev) and abs(self.elev.mean - self.rail) > s.elev_tol_rad:
            err |= 4
        if self._enough(self.accel) and abs(self.accel.mean - self.g0 * math.sin(self.rest_elevation())) > s.accel_tol_mps2:
            err |= 1
        if self._enough(self.baro) and abs(self.baro.mean) > s.baro_tol_m:
            err |= 2
        if self._enough(self.dt) and not s.dt_ratio[0] * self.period <= self.dt.mean <= s.dt_ratio[1] * self.period:
            err |= 16
        return err

    def brake_feedback(self, fb_rad: float):
        """Check one brake feedback sample [rad] (at any time of the flight)."""
        if math.isfinite(fb_rad) and not -self.s.brake_tol_rad <= fb_rad <= self.theta_max + self.s.brake_tol_rad:
            self.errors |= 8

    def launch(self):
        """Freeze the calibration at the launch: the bias and zero from enough rest samples (none
        from too few: the flight is flown uncalibrated, ``calibrated`` False)."""
        self.calibrated = self._enough(self.accel) and self._enough(self.baro) and not self.errors
        if self.calibrated:
            self.bias_mps2 = self.accel.mean - self.g0 * math.sin(self.rest_elevation())
            self.baro_zero_m = self.baro.mean

    def report(self) -> dict:
        """The pad's account: samples [-], means and standard deviations (accelerometer [m/s^2],
        barometer [m], elevation [rad], interval [s]), the calibration and the errors (code and text)."""
        return {"samples": {k: getattr(self, k).n for k in ("accel", "baro", "elev", "dt")},
                "accel_mean_mps2": self.accel.mean, "accel_sigma_mps2": math.sqrt(self.accel.var),
                "baro_mean_m": self.baro.mean, "baro_sigma_m": math.sqrt(self.baro.var),
                "elev_mean_rad": self.elev.mean, "dt_mean_s": self.dt.mean, "calibrated": self.calibrated,
                "accel_bias_mps2": self.bias_mps2, "baro_zero_m": self.baro_zero_m,
                "config_error": self.errors, "config_text": config_text(self.errors)}
