"""The flight model's signal tables: every state, input, parameter and output with its unit.

A leaf module (it imports nothing of the package), so that the files, the dispersions and the
plots can name the model's quantities without building or importing the model.
"""
from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

__all__ = ["Signal", "STATES", "INPUTS", "PARAMS", "OUTPUTS", "CHANNELS", "names", "param_defaults", "unit_of"]


@dataclass(frozen=True)
class Signal:
    """A named state, input, parameter or output with its unit and meaning."""

    name: str
    unit: str
    doc: str
    default: float = 0.0


STATES = (
    Signal("x", "m", "east position of the centre of mass"),
    Signal("y", "m", "north position"),
    Signal("z", "m", "height above the pad (AGL)"),
    Signal("vx", "m/s", "east velocity"),
    Signal("vy", "m/s", "north velocity"),
    Signal("vz", "m/s", "vertical velocity"),
    Signal("qw", "-", "attitude quaternion body->world, scalar part"),
    Signal("qx", "-", "quaternion x"),
    Signal("qy", "-", "quaternion y"),
    Signal("qz", "-", "quaternion z"),
    Signal("p", "rad/s", "roll rate (body x)"),
    Signal("q", "rad/s", "pitch rate (body y)"),
    Signal("r", "rad/s", "yaw rate (body z)"),
)
INPUTS = (
    Signal("brake_angle", "rad", "air-brake plate angle from the body surface"),
    Signal("aileron", "rad", "aileron deflection, positive = positive roll moment"),
)
#: Model parameters: their defaults mean "nominal", so dispersion and identification change
#: them without touching the equations.
PARAMS = (
    Signal("drag_scale", "-", "multiplier on the body axial-force coefficient C_A", 1.0),
    Signal("cn_scale", "-", "multiplier on the normal-force coefficient C_N", 1.0),
    Signal("xcp_scale", "-", "multiplier on the centre-of-pressure distance from the tip", 1.0),
    Signal("thrust_scale", "-", "multiplier on thrust (same propellant mass)", 1.0),
    Signal("dry_mass_scale", "-", "multiplier on mass and inertia without propellant", 1.0),
    Signal("wind_u", "m/s", "east wind added to the file's wind", 0.0),
    Signal("wind_v", "m/s", "north wind added to the file's wind", 0.0),
    Signal("brake_cd0_scale", "-", "multiplier on the brake plate C_D0", 1.0),
    Signal("brake_angle_k", "-", "brake C_D0 slope with angle: C_D0 (1 + k (theta/theta_max - 1/2))", 0.0),
    Signal("drag_mach_k", "-", "drag rise: C_A (1 + k M^2)", 0.0),
    Signal("rail_angle_delta", "rad", "added to the rail elevation", 0.0),
    Signal("heading_delta", "rad", "added to the launch heading", 0.0),
    Signal("thrust_misalign", "rad", "angle of the thrust line from the body axis", 0.0),
    Signal("thrust_misalign_azimuth", "rad", "body azimuth of the misalignment", 0.0),
    Signal("fin_cant", "rad", "fin cant added to the file's", 0.0),
    Signal("aileron_eff_scale", "-", "multiplier on aileron effectiveness", 1.0),
    Signal("thrust_tilt", "-", "thrust curve tilt: T (1 + k (t/t_burn - 1/2)) during the burn", 0.0),
    # structural errors of the flown rocket (truth side: neutral in the nominal model the flight
    # computer plans with; sizes and sources in models/presets/realistic.toml)
    *(Signal(f"drag_shape_{k}", "-", f"C_A (1 + sum c_k B_k(M)): coefficient {k} of the cubic Bernstein basis "
             "in Mach 0-1 (held beyond)", 0.0) for k in range(4)),
    Signal("brake_exponent_delta", "-", "brake plate law sin^(3 + d) theta instead of the seed's sin^3 (drag and lift)", 0.0),
    Signal("brake_mach_k", "-", "brake plate drag rise: C_D0 (1 + k M^2)", 0.0),
    Signal("brake_fin_loss", "-", "fraction of the fins' normal force lost in the plates' wake at full deployment", 0.0),
    Signal("wind_shear_exp", "-", "power-law exponent of the wind with height (0: uniform)", 0.0),
    Signal("turbulence", "-", "Dryden gust intensity, 1 = MIL-F-8785C light turbulence (0: none)", 0.0),
    Signal("turbulence_seed", "-", "seed of the gust field's phases", 0.0),
    Signal("burn_time_scale", "-", "burn time multiplier at the same impulse (thrust curve stretched in time)", 1.0),
    Signal("motor_temp_delta", "K", "grain temperature above the thrust curve's: burn time x exp(-sigma_p dT)", 0.0),
    Signal("air_temp_delta", "K", "the day's air warmer than the site's weather, the whole profile shifted", 0.0),
    Signal("thrust_warp", "-", "the burn's clock warped at the same impulse and burn time: burn fraction "
           "u -> u + a u (1 - u) (a > 0 front-loaded, a progressive grain a < 0)", 0.0),
) + tuple(Signal(f"drag_corr_{i}", "-", f"drag correction: C_A (1 + sum_i w_i hat_i(M)), hat at Mach {m}", 0.0)
                 for i, m in enumerate((0.3, 0.6, 0.8, 0.95))) \
  + tuple(Signal(f"drag_knot_{i}", "-", f"Mach of the drag correction's knot {i} (its hat functions' layout)", m)
          for i, m in enumerate((0.3, 0.6, 0.8, 0.95))) \
  + tuple(Signal(f"thrust_corr_{i}", "-", "thrust correction: T (1 + sum_i w_i hat_i(t/t_burn)), hat at "
                 f"{f:.0%} of the burn", 0.0) for i, f in enumerate((0.1, 0.35, 0.6, 0.85))) \
  + tuple(Signal(f"brake_corr_{i}", "-", "brake plate drag correction: C_D0 (1 + sum_i w_i hat_i(theta/theta_max)), "
                 f"hat at {f:.0%} deployment", 0.0) for i, f in enumerate((0.25, 0.5, 0.75, 1.0))) \
  + (Signal("ballast_mass", "kg", "point mass added to the airframe (a design's ballast; 0: none)", 0.0),
     Signal("ballast_position", "m", "the ballast's distance from the nose tip", 0.0))
#: Mach knots of the hat functions of the ``drag_corr_i`` parameters (non-parametric drag correction):
#: three of the four where a subsonic rocket's drag changes with Mach (the transonic rise), the
#: factor held below the first (the drag of low Mach is flat in Mach) and beyond the last
DRAG_CORR_MACH = (0.3, 0.6, 0.8, 0.95)
#: knots of the ``thrust_corr_i`` hat functions, as fractions of the motor's burn time [-]
THRUST_CORR_BURN = (0.1, 0.35, 0.6, 0.85)
#: knots of the ``brake_corr_i`` hat functions, as fractions of the brakes' full deployment angle [-]
BRAKE_CORR_DEPLOY = (0.25, 0.5, 0.75, 1.0)
OUTPUTS = (
    Signal("altitude_agl", "m", "height of the centre of mass above the pad"),
    Signal("speed", "m/s", "airspeed"),
    Signal("mach", "-", "Mach number"),
    Signal("reynolds", "-", "Reynolds number on the body length"),
    Signal("dynamic_pressure", "Pa", "q = rho V^2 / 2"),
    Signal("alpha", "rad", "angle of attack at the centre of pressure"),
    Signal("cd", "-", "axial-force coefficient of the body, C_A"),
    Signal("cd_brakes", "-", "axial coefficient of the brakes on A_ref"),
    Signal("cn_alpha", "1/rad", "normal-force slope C_N/alpha"),
    Signal("xcp", "m", "centre of pressure from the tip"),
    Signal("xcm", "m", "centre of mass from the tip"),
    Signal("static_margin_cal", "cal", "(x_cp - x_cm)/d with body lift"),
    Signal("static_margin_cal_no_body_lift", "cal", "same without body lift (eq. 9 off)"),
    Signal("brake_angle", "rad", "air-brake angle"),
    Signal("thrust", "N", "thrust"),
    Signal("mass", "kg", "total mass"),
    Signal("accel_axial", "m/s^2", "specific force along the body axis (accelerometer, +g on the pad)"),
    Signal("rail_travel", "m", "distance travelled along the rail"),
    Signal("pitch_damping", "N m s", "pitch damping coefficient, eq. 20 + eq. 21"),
    Signal("roll_moment", "N m", "roll moment of ailerons and cant"),
    Signal("drag_force", "N", "total axial force (body + brakes)"),
)


#: A flight log's canonical channels and their SI units (what a flight computer records).
CHANNELS = {
    "altitude_agl": "m", "vz": "m/s", "accel_axial": "m/s^2", "pressure": "Pa",
    "gyro_x": "rad/s", "gyro_y": "rad/s", "gyro_z": "rad/s", "brake_angle": "rad",
}


def names(signals) -> list[str]:
    """The names of a tuple of :class:`Signal`."""
    return [s.name for s in signals]


def unit_of(name: str) -> str:
    """The unit of the state, input, parameter or output called ``name`` (the first table that has it)."""
    for table in (STATES, INPUTS, PARAMS, OUTPUTS):
        for s in table:
            if s.name == name:
                return s.unit
    raise KeyError(f"no signal {name!r}")


def param_defaults(cfg) -> np.ndarray:
    """Nominal parameters of rocket ``cfg``: the :data:`PARAMS` defaults, changed by the file's
    ``[effects]`` [each parameter's unit]."""
    p = {s.name: s.default for s in PARAMS}
    e = getattr(cfg, "effects", None)
    if e is not None:
        p.update(drag_scale=e.drag_scale, drag_mach_k=e.drag_mach_k, thrust_scale=e.thrust_scale,
                 thrust_tilt=e.thrust_tilt, thrust_warp=e.thrust_warp, burn_time_scale=e.burn_time_scale,
                 brake_cd0_scale=e.brake_cd0_scale, brake_angle_k=e.brake_angle_k,
                 brake_exponent_delta=e.brake_exponent_delta, brake_mach_k=e.brake_mach_k,
                 thrust_misalign=math.radians(e.thrust_misalign_deg),
                 thrust_misalign_azimuth=math.radians(e.thrust_misalign_azimuth_deg))
    return np.array([p[s.name] for s in PARAMS])
