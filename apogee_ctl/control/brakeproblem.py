"""The brake-schedule problem, stated once; its transcriptions live in :mod:`apogee_ctl.control.ocp`
(offline NLP: multiple shooting, IPOPT) and :mod:`apogee_ctl.control.mpc` (real-time iteration: one
Gauss-Newton SQP step per control period, ``qrqp``).

From a coast state the brakes stay shut while the Mach number is above ``mach_limit`` (the
lockout); from there to a free final time ``T`` at apogee the brake angle ``theta`` [rad] moves at
a rate ``omega`` [rad/s] that is constant over each interval ``h_k`` of a grid (so ``theta`` is
linear between nodes)::

    min  sum_k  w_mid h_k ((theta_k - theta_max/2) / theta_max)^2       (authority both ways)
              + w_rate h_k (omega_k / rate)^2                            (servo effort)
       + sum_k  w_chatter ((omega_k - omega_{k-1}) / rate)^2             (chatter)
       + w_apogee (z_N - target)^2                                       (soft terminal only)
    s.t. planar coast dynamics (RK4 of :class:`~apogee_ctl.model.reduced.PlanarCoast`, angle linear
         across each interval: :func:`brake_interval`),
         0 <= theta_k <= theta_max,  |omega_k| <= rate,  v_z,N = 0,
         z_N = target                                                    (hard terminal only)

One scaling: angles are made dimensionless by ``theta_max``, rates by the servo ``rate``, and the
mid-travel and rate terms are integrals over the flight's time (per second of coast); the
chatter term is per interval, the apogee term per m^2. The problem is
:meth:`BrakeProblem.residuals`: the cost is their sum of squares, which IPOPT minimises exactly
and the real-time iteration by Gauss-Newton.
"""
from __future__ import annotations

import dataclasses
import math
from dataclasses import dataclass

import casadi as ca

from apogee_ctl.model.dynamics import FlightModel
from apogee_ctl.errors import ModelError
from apogee_ctl.numerics.integrators import rk4_step
from apogee_ctl.model.reduced import planar_coast

__all__ = ["BrakeProblem", "brake_interval"]


@dataclass(frozen=True)
class BrakeProblem:
    """The brake-schedule optimal control problem (see the module docstring).

    Attributes
    ----------
    theta_max_rad : float
        Largest brake angle [rad].
    rate_rad_s : float
        Servo rate limit [rad/s].
    mach_limit : float or None
        Brakes locked shut above this Mach number [-]; None: no lockout after burnout.
    w_mid : float
        Weight of the angle's distance from mid-travel, per second of coast [1/s].
    w_rate : float
        Weight of the servo rate, per second of coast [1/s].
    w_chatter : float
        Weight of the change of rate between intervals, per interval [-].
    w_apogee : float or None
        None: the apogee is a hard constraint ``z_N = target``; a weight [1/m^2]: the penalty
        ``w_apogee (z_N - target)^2`` (``v_z,N = 0`` stays hard).
    """

    theta_max_rad: float
    rate_rad_s: float
    mach_limit: float | None = 0.8
    w_mid: float = 1.0
    w_rate: float = 0.1
    w_chatter: float = 1.0
    w_apogee: float | None = None

    def __post_init__(self):
        src = "BrakeProblem"
        if not (math.isfinite(self.theta_max_rad) and self.theta_max_rad > 0):
            raise ModelError(src, "theta_max_rad", "expected a brake angle > 0 [rad]")
        if not (math.isfinite(self.rate_rad_s) and self.rate_rad_s > 0):
            raise ModelError(src, "rate_rad_s", "expected a rate > 0")
        if self.mach_limit is not None and not self.mach_limit > 0:
            raise ModelError(src, "mach_limit", "expected a Mach number > 0 or None")
        for name in ("w_mid", "w_rate", "w_chatter"):
            w = getattr(self, name)
            if not (math.isfinite(w) and w >= 0):
                raise ModelError(src, name, "expected a finite weight >= 0")
        if self.w_apogee is not None and not (math.isfinite(self.w_apogee) and self.w_apogee > 0):
            raise ModelError(src, "w_apogee", "expected None or a weight > 0")

    @classmethod
    def for_model(cls, model: FlightModel, **fields) -> "BrakeProblem":
        """The problem of ``model``'s brakes: ``theta_max_rad`` and ``rate_rad_s`` from the rocket
        file unless given; other fields as given or their defaults.

        Parameters
        ----------
        model : FlightModel
            A rocket with ``[air_brakes]``.
        **fields
            Any field of :class:`BrakeProblem`; None for ``theta_max_rad``/``rate_rad_s`` means
            the file's value.

        Returns
        -------
        BrakeProblem

        Raises
        ------
        ModelError
            The rocket has no air brakes, or an angle beyond the brakes' travel.
        """
        ab = model.cfg.air_brakes
        if ab is None:
            raise ModelError(model.cfg.source, "air_brakes", "the brake problem needs a rocket with [air_brakes]")
        if fields.get("theta_max_rad") is None:
            fields["theta_max_rad"] = model.brake_angle_max_rad
        if fields.get("rate_rad_s") is None:
            fields["rate_rad_s"] = math.radians(ab.rate_deg_s)
        prob = cls(**fields)
        if prob.theta_max_rad > model.brake_angle_max_rad + 1e-12:
            raise ModelError("BrakeProblem", "theta_max_rad", f"expected (0, {model.brake_angle_max_rad:.4f}] rad")
        return prob

    def replace(self, **changes) -> "BrakeProblem":
        """A copy with some fields changed (validated again).

        Parameters
        ----------
        **changes
            Fields of :class:`BrakeProblem` and their new values.

        Returns
        -------
        BrakeProblem
        """
        return dataclasses.replace(self, **changes)

    @property
    def hard_terminal(self) -> bool:
        """True when the apogee is a constraint rather than a penalty."""
        return self.w_apogee is None

    def residuals(self, theta, omega, h, z_end=None, target=None):
        """The cost as least-squares residuals: ``cost = sum(residuals^2)``.

        Parameters
        ----------
        theta : casadi.SX or casadi.MX
            Node angles ``theta_0..theta_{N-1}`` at the start of each interval [rad].
        omega : casadi.SX or casadi.MX
            Rate over each interval [rad/s] (N).
        h : casadi.SX or casadi.MX
            Interval lengths [s] (N, > 0).
        z_end, target : casadi.SX, casadi.MX or float, optional
            Apogee of the plan and the target [m]; used only with a soft terminal.

        Returns
        -------
        casadi.SX or casadi.MX
            Column of residuals [-]: mid-travel (N), rate (N), chatter (N-1), apogee (0 or 1).
        """
        theta, omega, h = ca.vec(theta), ca.vec(omega), ca.vec(h)
        mid = self.theta_max_rad / 2
        parts = [ca.sqrt(self.w_mid * h) * (theta - mid) / self.theta_max_rad,
                 ca.sqrt(self.w_rate * h) * omega / self.rate_rad_s,
                 math.sqrt(self.w_chatter) * ca.diff(omega) / self.rate_rad_s]
        if not self.hard_terminal:
            parts.append(math.sqrt(self.w_apogee) * (z_end - target))
        return ca.vertcat(*parts)

    def cost(self, theta, omega, h, z_end=None, target=None):
        """The cost, ``sum(residuals^2)``.

        Parameters
        ----------
        theta, omega, h, z_end, target
            As for :meth:`residuals` ([rad], [rad/s], [s], [m], [m]).

        Returns
        -------
        casadi.SX or casadi.MX
            The cost [-].
        """
        return ca.sumsqr(self.residuals(theta, omega, h, z_end, target))


def brake_interval(model: FlightModel, substeps: int, name: str = "brake_interval") -> ca.Function:
    """One grid interval of the planar coast with the brake angle linear across it.

    ``interval(x, theta_start, theta_end, h, p) -> x_end``: ``substeps`` RK4 steps of
    :class:`~apogee_ctl.model.reduced.PlanarCoast` (derived from ``model.f_coast``), the angle seen at
    each RK4 stage at its time (:func:`apogee_ctl.numerics.integrators.rk4_step` with a ramped input):
    both transcriptions of :class:`BrakeProblem` integrate with it.

    Parameters
    ----------
    model : FlightModel
    substeps : int
        RK4 steps per interval [-].
    name : str
        Name of the CasADi function.

    Returns
    -------
    casadi.Function
        Inputs ``x`` (z [m], v_h, v_z [m/s]), ``theta_start``, ``theta_end`` [rad], ``h`` [s],
        ``p`` (model parameters); output ``x_end``.
    """
    pc = planar_coast(model)
    x, a0, a1, h = ca.SX.sym("x", 3), ca.SX.sym("theta_start"), ca.SX.sym("theta_end"), ca.SX.sym("h")
    p = ca.SX.sym("p", model.np_)
    xn = rk4_step(lambda t, xx, uu: pc.f(xx, uu, p), x, h, u=ca.vertcat(a0, 0), u_end=ca.vertcat(a1, 0),
                  substeps=substeps)
    return ca.Function(name, [x, a0, a1, h, p], [ca.cse(xn)], ["x", "theta_start", "theta_end", "h", "p"],
                       ["x_end"])
