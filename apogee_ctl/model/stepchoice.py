"""The steps of an open-loop flight chosen from the rocket's own error, once per model.

The apogee of the nominal flight is flown on the knot-aligned grid
(:func:`apogee_ctl.model.stepgrid.step_grid`) at a tight reference (boost and coast steps of
:data:`TIGHT_STEPS_S`) and with each phase's step taken from a ladder of coarser steps, the other
phase kept tight: the error of a phase's step is its apogee's distance from the reference. The
boost step is the longest whose error is within half of :data:`APOGEE_TOL_M` and whose RK4 step
stays stable on every mode along the boost (:func:`~apogee_ctl.numerics.integrators.rk4_substeps`
on the eigenvalues of the model's Jacobian, at the boost's states); the coast step is the one of
least work (steps times the substeps its fastest mode needs at burnout,
:func:`~apogee_ctl.model.simulate.coast_substeps`) within the other half. The pair is then flown
together and stepped down until the sum is within the tolerance.

The steps come from the nominal flight; a dispersed flight moves the error little (its thrust,
drag and wind scale the same smooth solution), and :data:`APOGEE_TOL_M` keeps half of the
project's 1 cm in hand for it (tests/test_stepchoice.py checks every shipped rocket, nominal and
dispersed, against the tight reference).
"""
from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from apogee_ctl.errors import SolverError
from apogee_ctl.numerics.compiled import PerModel
from .dynamics import FlightModel

__all__ = ["APOGEE_TOL_M", "TIGHT_STEPS_S", "BOOST_LADDER_S", "COAST_LADDER_S", "StepChoice", "choose_steps",
           "step_choice"]

APOGEE_TOL_M = 0.004           #: the chosen steps' apogee error on the nominal flight, at most [m]
TIGHT_STEPS_S = (0.0002, 0.005)  #: boost and coast steps of the reference flight [s]
BOOST_LADDER_S = (0.01, 0.02, 0.025, 0.04, 0.05, 0.08, 0.1)          #: boost steps tried, shortest first [s]
COAST_LADDER_S = (0.04, 0.05, 0.08, 0.1, 0.125, 0.16, 0.2, 0.25) #: coast steps tried, shortest first [s]


@dataclass(frozen=True)
class StepChoice:
    """The steps chosen for a rocket and the errors that chose them.

    Attributes
    ----------
    dt_boost_s, dt_coast_s : float
        Longest boost step and coast step [s].
    apogee_error_m : float
        Apogee of the nominal flight at the chosen steps minus the reference's [m].
    reference_apogee_m : float
        The reference's apogee [m above the pad].
    boost_errors_m, coast_errors_m : dict
        Step [s] -> apogee error of that phase's step alone [m] (the ladders as far as tried).
    boost_steps, coast_steps : int
        Steps of each phase of the nominal flight at the chosen steps [-].
    coast_substeps : int
        RK4 substeps of each coast step of the nominal flight [-].
    """

    dt_boost_s: float
    dt_coast_s: float
    apogee_error_m: float
    reference_apogee_m: float
    boost_errors_m: dict
    coast_errors_m: dict
    boost_steps: int
    coast_steps: int
    coast_substeps: int


def _boost_stable(flights, ref, nb_ref: int, h: float) -> bool:
    """Whether a boost step ``h`` keeps every decaying mode of the boost stable, on the burnt-out
    rocket's Jacobian at the reference boost's states (lighter than the burning rocket: its modes
    are the faster)."""
    k = np.unique(np.linspace(1, nb_ref, 40).astype(int))
    subs = flights.substeps(ref.x[k].T, float(ref.t[nb_ref]), ref.p, h)
    return bool(np.all(subs == 1))


def choose_steps(model: FlightModel, flights, tol_m: float = APOGEE_TOL_M) -> StepChoice:
    """Choose the boost and coast steps of ``model`` from its nominal flight (the module docstring).

    Parameters
    ----------
    model : FlightModel
    flights : object
        What flies the nominal flight: ``flights.fly(dt, dt_coast) -> (FlightResult, boost steps,
        coast steps)`` and ``flights.substeps(X, t, p, h) -> substeps per column`` (the
        simulator's, :func:`apogee_ctl.model.simulate.step_choice_of`).
    tol_m : float
        Largest apogee error of the chosen pair against the reference [m].

    Returns
    -------
    StepChoice

    Raises
    ------
    SolverError
        Not even the shortest steps of the ladders are within the tolerance (a ladder's step at
        which the flight diverges counts as outside it), or the reference flight diverges.
    """
    def _apogee(dt, dt_coast):
        """The nominal flight at these steps, or None when it diverges at them (a step too long
        for the rocket's fastest mode: the ladder stops there)."""
        try:
            return flights.fly(dt, dt_coast)
        except SolverError:
            return None, None, None

    tb_ref, tc_ref = TIGHT_STEPS_S
    ref, nb_ref, _ = flights.fly(tb_ref, tc_ref)
    a_ref = ref.apogee_agl_m
    boost_err, coast_err = {}, {}
    hb = BOOST_LADDER_S[0]
    for h in BOOST_LADDER_S:
        r = _apogee(h, tc_ref)[0]
        e = r.apogee_agl_m - a_ref if r is not None else float("inf")
        boost_err[h] = e
        if not (abs(e) <= tol_m / 2 and _boost_stable(flights, ref, nb_ref, h)):
            break
        hb = h
    work = {}
    for h in COAST_LADDER_S:
        r, nb, nc = _apogee(tb_ref, h)
        e = r.apogee_agl_m - a_ref if r is not None else float("inf")
        coast_err[h] = e
        if not abs(e) <= tol_m / 2:
            break
        work[h] = nc * int(flights.substeps(r.x[nb][:, None], float(r.t[nb]), r.p, h)[0])
    hc = min(work, key=lambda h: work[h]) if work else COAST_LADDER_S[0]   # a tie: the shorter step, no substeps
    ib, ic = BOOST_LADDER_S.index(hb), COAST_LADDER_S.index(hc)
    while True:
        r, nb, nc = _apogee(BOOST_LADDER_S[ib], COAST_LADDER_S[ic])
        e = r.apogee_agl_m - a_ref if r is not None else float("inf")
        if abs(e) <= tol_m:
            break
        if ib == 0 and ic == 0:
            raise SolverError(f"{model.cfg.name}: the apogee at steps {BOOST_LADDER_S[0]} / {COAST_LADDER_S[0]} s is "
                              f"{e * 1e3:+.1f} mm from the reference at {tb_ref} / {tc_ref} s (tolerance {tol_m * 1e3:g} mm)")
        # step down the phase whose own error is the larger
        if ic == 0 or (ib > 0 and abs(boost_err[BOOST_LADDER_S[ib]]) >= abs(coast_err[COAST_LADDER_S[ic]])):
            ib -= 1
        else:
            ic -= 1
    hb, hc = BOOST_LADDER_S[ib], COAST_LADDER_S[ic]
    subs = int(flights.substeps(r.x[nb][:, None], float(r.t[nb]), r.p, hc)[0])
    return StepChoice(hb, hc, float(e), float(a_ref), boost_err, coast_err, int(nb), int(nc), int(subs))


_CHOICES = PerModel("stepchoice.choice")


def step_choice(model: FlightModel, flights) -> StepChoice:
    """:func:`choose_steps` of ``model`` at :data:`APOGEE_TOL_M`, made once per model and kept.

    Parameters
    ----------
    model : FlightModel
    flights : object
        As :func:`choose_steps` (used on the first call for the model only).

    Returns
    -------
    StepChoice
    """
    return _CHOICES.get(model, "choice", lambda: choose_steps(model, flights))
