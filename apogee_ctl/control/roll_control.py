"""Aileron roll-rate controller: PI on the roll rate, gain-scheduled on dynamic pressure.

At each schedule point the roll axis of :func:`apogee_ctl.control.linear.linearise` gives
``p_dot = L_p p + L_d aileron + L_c fin_cant``. The PI ``aileron = -(K_p p + K_i int p dt)`` puts
its zero on the plant pole (``K_i = -L_p K_p``) and its crossover at ``crossover_rad_s``
(``K_p = w_c / L_d``), so the loop is ``w_c / s`` times the computer's delay at every point.
The gains are interpolated in log dynamic pressure between the points and held beyond them.
Margins are computed with python-control (``ct.stability_margins``) on the loop with a Pade
approximation of one control period of delay (the 100 Hz sample-and-hold), for the plant with
the model's effectiveness and with it scaled (the seed's tunnel found about 3x theory).
"""
from __future__ import annotations

import math
from dataclasses import dataclass

import control as ct
import numpy as np

from apogee_ctl.model.dynamics import FlightModel
from apogee_ctl.errors import ModelError
from .linear import Linearisation, OperatingPoint, linearise

__all__ = ["SchedulePoint", "Margins", "RollController", "schedule_points", "design_roll_controller", "margins_along"]


@dataclass(frozen=True)
class SchedulePoint:
    """One design point: time [s], dynamic pressure [Pa], plant L_p [1/s], L_d [1/s^2 per rad],
    gains K_p [s], K_i [-] (aileron rad per rad/s and per rad)."""

    t_s: float
    dynamic_pressure_Pa: float
    lp_per_s: float
    ld_per_s2: float
    kp: float
    ki: float


@dataclass(frozen=True)
class Margins:
    """Roll-loop margins at one point: gain margin [dB] (inf if none), phase margin [deg],
    their frequencies [rad/s], and the closed-loop stability flag."""

    t_s: float
    dynamic_pressure_Pa: float
    effectiveness_scale: float
    gain_margin_db: float
    phase_margin_deg: float
    w_gain_rad_s: float
    w_phase_rad_s: float
    stable: bool


@dataclass(frozen=True)
class RollController:
    """The scheduled PI: ``schedule`` sorted by dynamic pressure; ``delay_s`` the delay assumed
    in the margins [s]; ``design_effectiveness_scale`` the aileron_eff_scale the plant was
    assumed to have."""

    model: FlightModel
    schedule: tuple
    crossover_rad_s: float
    delay_s: float
    design_effectiveness_scale: float

    def gains(self, dynamic_pressure_Pa: float) -> tuple[float, float]:
        """``(K_p, K_i)`` at a dynamic pressure [Pa] (log-linear, held beyond the table)."""
        lq = np.log([s.dynamic_pressure_Pa for s in self.schedule])
        x = math.log(max(dynamic_pressure_Pa, 1e-9))
        return (float(np.interp(x, lq, [s.kp for s in self.schedule])),
                float(np.interp(x, lq, [s.ki for s in self.schedule])))

    def loop(self, lin: Linearisation, kp: float | None = None, ki: float | None = None):
        """Open loop ``C(s) P(s) e^{-s T}`` (Pade order 3) from aileron to roll rate (sign
        flipped so that negative feedback closes it), with the scheduled gains unless given."""
        if kp is None:
            kp, ki = self.gains(lin.dynamic_pressure_Pa)
        # roll rate / aileron; the roll angle does not feed back (A[p, phi] = 0), so the rate
        # plant is first order (keeping phi would leave an s/s pair in the loop)
        if abs(lin.roll.A[1, 0]) > 1e-9 * max(1.0, abs(lin.roll.A[1, 1])):
            raise ModelError("roll model", f"t = {lin.op.t_s:.3f} s", "roll angle feeds the roll rate: not a rate plant")
        plant = ct.ss([[lin.roll.A[1, 1]]], [[lin.roll.B[1, 0]]], [[1.0]], [[0.0]])
        pi = ct.tf([kp, ki], [1, 0])
        num, den = ct.pade(self.delay_s, 3)
        return pi * ct.tf(plant) * ct.tf(num, den)

    def margins(self, lin: Linearisation, effectiveness_scale: float = 1.0) -> Margins:
        """Margins of the scheduled loop on the plant ``lin`` (linearised with the model's
        aileron_eff_scale) with its aileron authority multiplied by ``effectiveness_scale``."""
        L = self.loop(lin) * effectiveness_scale
        gm, pm, _, wg, wp, _ = ct.stability_margins(L)
        cl = ct.feedback(L, 1)
        stable = bool(np.all(np.real(ct.poles(cl)) < 0))
        return Margins(lin.op.t_s, lin.dynamic_pressure_Pa, effectiveness_scale,
                       float(20 * math.log10(gm)) if np.isfinite(gm) and gm > 0 else math.inf,
                       float(pm), float(wg), float(wp), stable)

    def controller(self, control_rate_hz: float = 100.0, p=None):
        """A callable ``aileron(t, x) -> rad`` for :func:`~apogee_ctl.model.simulate.simulate`: the
        PI with its integrator at ``control_rate_hz``, dynamic pressure from ``model.y`` with
        parameters ``p`` (nominal: the controller does not know the disturbance), off on the
        rail, clipped to the aileron limit with the integrator held while clipped."""
        m = self.model
        p = m.p_default if p is None else np.asarray(p, dtype=float)
        iq, itr = m.out_index("dynamic_pressure"), m.out_index("rail_travel")
        dt = 1.0 / control_rate_hz
        state = {"integral": 0.0}
        u0 = np.zeros(m.nu)
        lim = m.aileron_max

        def aileron(t, x):
            y = np.array(m.y(t, x, u0, p)).ravel()
            if y[itr] < m.rail_length:
                return 0.0
            kp, ki = self.gains(float(y[iq]))
            rate = float(x[10])
            cmd = -(kp * rate + ki * state["integral"])
            if abs(cmd) < lim:
                state["integral"] += rate * dt
            return float(np.clip(cmd, -lim, lim))

        return aileron


def schedule_points(result, n: int = 12, t_from_s: float | None = None) -> list[float]:
    """``n`` instants [s] from just past the rail (``t_from_s``, default rail exit + 0.1 s) to
    just before apogee, equally spaced in time."""
    t0 = result.t_rail_exit_s + 0.1 if t_from_s is None else t_from_s
    return list(np.linspace(t0, result.t_apogee_s - 0.05, n))


def design_roll_controller(model: FlightModel, result, times=None, crossover_rad_s: float = 30.0,
                           delay_s: float = 0.01, design_effectiveness_scale: float = 1.0) -> RollController:
    """Design the scheduled PI along ``result`` (a flight of ``model``).

    Parameters
    ----------
    model : FlightModel
        A rocket with ``[ailerons]``.
    result : FlightResult
        The nominal flight the schedule follows.
    times : sequence of float, optional
        Schedule instants [s] (default :func:`schedule_points`).
    crossover_rad_s : float
        Loop crossover [rad/s].
    delay_s : float
        Delay assumed in the margins [s] (one 100 Hz control period).
    design_effectiveness_scale : float
        ``aileron_eff_scale`` the design assumes (1: theory; 3: the seed's tunnel).
    """
    if model.cfg.ailerons is None:
        raise ModelError(model.cfg.source, "ailerons", "the rocket has no [ailerons]: no roll controller")
    times = schedule_points(result) if times is None else list(times)
    pts = []
    k = model.param_names.index("aileron_eff_scale")
    for t in times:
        op = OperatingPoint.from_flight(result, t)
        pd = op.p.copy()
        pd[k] *= design_effectiveness_scale
        lin = linearise(model, OperatingPoint(op.t_s, op.x, op.u, pd))
        lp, ld = float(lin.roll.A[1, 1]), float(lin.roll.B[1, 0])
        kp = crossover_rad_s / ld
        pts.append(SchedulePoint(float(t), lin.dynamic_pressure_Pa, lp, ld, kp, -lp * kp))
    pts.sort(key=lambda s: s.dynamic_pressure_Pa)
    return RollController(model, tuple(pts), crossover_rad_s, delay_s, design_effectiveness_scale)


def margins_along(ctrl: RollController, result, times=None, effectiveness_scale: float = 1.0) -> list[Margins]:
    """Margins of ``ctrl`` at the instants ``times`` of ``result`` (default: the schedule's)."""
    times = sorted(s.t_s for s in ctrl.schedule) if times is None else times
    return [ctrl.margins(linearise(ctrl.model, OperatingPoint.from_flight(result, t)), effectiveness_scale)
            for t in times]
