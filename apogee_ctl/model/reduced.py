"""Reduced models derived from the one flight model, never rewritten.

:class:`PlanarCoast` is the coast phase at zero angle of attack in the vertical plane of the
flight: state ``(z, v_h, v_z)`` (height AGL [m], horizontal and vertical speed [m/s]). Its right-hand
side is ``model.f_coast`` evaluated on the 13-state embedding of the reduced state (attitude along
the air-relative velocity, zero body rates), keeping the translational rows. The brake optimiser and
the MPC plan on it; their answers are verified on the full 6-DoF.
"""
from __future__ import annotations

from dataclasses import dataclass

import casadi as ca
import numpy as np

from apogee_ctl.numerics.compiled import PerModel
from .dynamics import FlightModel, launch_quaternion

__all__ = ["NX_PLANAR", "STATE_NAMES", "CORRECTED_PARAMS", "PlanarCoast", "planar_coast", "corrected_params"]

NX_PLANAR = 3
STATE_NAMES = ("z", "v_h", "v_z")
#: Model parameters the flight computer's estimator corrects online and its controller plans with.
CORRECTED_PARAMS = ("drag_scale", "brake_cd0_scale")


@dataclass(frozen=True)
class PlanarCoast:
    """Planar zero-alpha coast model: ``f(xr, u, p) -> dxr/dt`` (CasADi Function, SX)."""

    model: FlightModel
    f: ca.Function
    embed: ca.Function

    @classmethod
    def from_model(cls, model: FlightModel) -> "PlanarCoast":
        """Derive the reduction of ``model``.

        Parameters
        ----------
        model : FlightModel

        Returns
        -------
        PlanarCoast
        """
        xr = ca.SX.sym("xr", NX_PLANAR)
        u = ca.SX.sym("u", model.nu)
        p = ca.SX.sym("p", model.np_)
        x13 = _embed(model, xr, p)
        xd = model.f_coast(0.0, x13, u, p)
        # horizontal acceleration along the flight direction (north in the embedding)
        rhs = ca.vertcat(xd[2], xd[4], xd[5])
        f = ca.Function("planar_coast", [xr, u, p], [ca.cse(rhs)], ["x", "u", "p"], ["xdot"])
        emb = ca.Function("planar_embed", [xr, p], [x13], ["x", "p"], ["x13"])
        return cls(model, f, emb)

    @staticmethod
    def project(x13) -> np.ndarray:
        """The reduced state of a full state.

        Parameters
        ----------
        x13 : array_like
            Full state [SI units of :data:`~apogee_ctl.model.dynamics.STATES`].

        Returns
        -------
        ndarray
            ``(z [m], v_h [m/s], v_z [m/s])``.
        """
        x13 = np.asarray(x13, dtype=float)
        return np.array([x13[2], np.hypot(x13[3], x13[4]), x13[5]])


def _embed(model: FlightModel, xr, p):
    """13-state with the body axis along the air-relative velocity, flying north."""
    z, vh, vz = xr[0], xr[1], xr[2]
    wn = model.wind(z, p)[1]           # the model's wind rule, its north component at this height
    gamma = ca.atan2(vz, vh - wn)
    q = launch_quaternion(gamma, 0.0)
    return ca.vertcat(0, 0, z, 0, vh, vz, q, 0, 0, 0)


_REDUCTIONS = PerModel("reduced.planar_coast")


def planar_coast(model: FlightModel) -> PlanarCoast:
    """The :class:`PlanarCoast` of ``model``, derived once per model and kept by this module.

    Parameters
    ----------
    model : FlightModel

    Returns
    -------
    PlanarCoast
    """
    return _REDUCTIONS.get(model, "planar_coast", lambda: PlanarCoast.from_model(model))


def corrected_params(model: FlightModel, corrections):
    """The nominal parameter vector with :data:`CORRECTED_PARAMS` replaced by ``corrections``.

    Parameters
    ----------
    model : FlightModel
    corrections : casadi.SX
        Values of :data:`CORRECTED_PARAMS` [-] (symbols: the estimator's states, the NMPC's inputs).

    Returns
    -------
    casadi.SX
        Full parameter vector [SI units of :data:`~apogee_ctl.model.dynamics.PARAMS`].
    """
    pfull = ca.SX(model.p_default)
    for j, name in enumerate(CORRECTED_PARAMS):
        pfull[model.param_names.index(name)] = corrections[j]
    return pfull
