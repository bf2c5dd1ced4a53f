"""What each dispersed flight needs of the design for the target to be reachable.

A flight is *reachable* when its unbraked apogee clears the target by ``margin_top`` and its
full-brake apogee (the brakes opened as soon as the true flight allows, at the servo rate:
:func:`~apogee_ctl.flight.baselines.full_brake_ramp`) falls below it by ``margin_bottom``. Rather
than flying a sample of candidate designs, each dispersed flight is asked two questions, each by
the one crossing finder (:func:`~apogee_ctl.numerics.integrators.find_crossing`) on the simulator's
compiled flight:

- the largest ballast ``b_i`` [kg] with which its unbraked apogee still clears the target by
  ``margin_top`` (negative: the rocket must be lighter);
- at a given ballast, the smallest brake scale ``k_i`` [-] (a multiplier on the plates' drag
  area, the model's ``brake_cd0_scale``) with which full brakes bring it ``margin_bottom`` below.

The reachable share of any design (ballast ``b``, brake scale ``k``) is then the share of flights
with ``b <= b_i`` and ``k >= k_i(b)``: one table, computed once, for every candidate.

The design variables act on the model's parameters: a plate width scaled by ``k`` is exactly
``brake_cd0_scale`` times ``k`` (the plates' drag and lift are proportional to their area and their
boundary-layer term depends on the height only); ballast is the model's own point mass
(``ballast_mass`` at ``ballast_position``, half-way down the nose cone unless told: forward of the
centre of mass, it adds static margin as well as mass). The flights are flown without gusts (a gust field costs
~30x a flight); the margins cover them, and the closed-loop study of a written design flies them.
"""
from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

from apogee_ctl.errors import ModelError, SolverError
from apogee_ctl.flight.baselines import deployment_time, full_brake_ramp
from apogee_ctl.flight.servo import ActuatorOptions
from apogee_ctl.model import aero
from apogee_ctl.model.dynamics import FlightModel
from apogee_ctl.model.signals import PARAMS
from apogee_ctl.model.simulate import simulate
from apogee_ctl.numerics.integrators import find_crossing

__all__ = ["K_RANGE", "Margins", "FlightNeeds", "FlightEnvelope", "FailureCause", "design_params", "flight_needs",
           "flight_envelope", "failure_cause",
           "dry_mass_kg", "ballast_position_m"]

_NAMES = [s.name for s in PARAMS]
#: brake scales searched [-]: a flight that needs more than the upper end is "out of reach"
K_RANGE = (1.0 / 8.0, 8.0)
#: a dynamic pressure no subsonic flight reaches at the brakes' opening (Mach 1 at sea level: 71 kPa) [Pa]
Q_IMPLAUSIBLE_PA = 2e5
_TOL_M = 1.0   #: apogee tolerance of the root searches [m] (the margins are ten times it)


@dataclass(frozen=True)
class Margins:
    """The controller's headroom at each end of the brake envelope.

    Attributes
    ----------
    top_m : float
        The unbraked apogee must clear the target by this much [m].
    bottom_m : float
        The full-brake apogee must fall this far below the target [m].
    """

    top_m: float = 10.0
    bottom_m: float = 10.0


@dataclass(frozen=True)
class FlightNeeds:
    """What one dispersed flight needs of the design.

    Attributes
    ----------
    unbraked_m : float
        Unbraked apogee of the file's design [m] (NaN: the flight failed).
    full_brakes_m : float
        Full-brake apogee of the file's design [m].
    ballast_max_kg : float
        Largest ballast that keeps the unbraked apogee ``margin_top`` above the target [kg]
        (``-inf``: none, even far lighter; ``inf``: any).
    brake_scale : tuple
        Smallest brake scale per ballast of ``ballasts_kg`` [-] (``inf``: beyond :data:`K_RANGE`).
    ballasts_kg : tuple
        The ballasts ``brake_scale`` was found at [kg].
    q_open_pa : float
        Dynamic pressure when the brakes start to open, file's design [Pa].
    delta_open_m : float
        Boundary-layer thickness at the plates then [m].
    error : str
        Why the flight failed ("" if it did not).
    """

    unbraked_m: float
    full_brakes_m: float
    ballast_max_kg: float
    brake_scale: tuple
    ballasts_kg: tuple
    q_open_pa: float
    delta_open_m: float
    error: str = ""


@dataclass(frozen=True)
class FlightEnvelope:
    """One dispersed flight's brake envelope for one design.

    Attributes
    ----------
    unbraked_m, full_brakes_m : float
        Apogees with the brakes shut and fully open as soon as allowed [m] (NaN: failed).
    q_open_pa : float
        Dynamic pressure when the brakes start to open [Pa].
    error : str
        Why the flight failed ("" if it did not).
    delta_open_m : float
        Boundary-layer thickness at the plates when they open [m].
    """

    unbraked_m: float
    full_brakes_m: float
    q_open_pa: float
    error: str = ""
    delta_open_m: float = math.nan

    def reachable(self, target: float, margins: "Margins") -> bool:
        """Whether the target lies inside the envelope with the margins.

        Parameters
        ----------
        target : float
            Target apogee AGL [m].
        margins : Margins
            Headroom at each end [m].

        Returns
        -------
        bool
            True when reachable [-].
        """
        return (not self.error and self.unbraked_m >= target + margins.top_m
                and self.full_brakes_m <= target - margins.bottom_m)


def dry_mass_kg(model: FlightModel) -> float:
    """The airframe mass the ballast adds to (the rocket file's ``[mass] mass_kg``) [kg].

    Parameters
    ----------
    model : FlightModel

    Returns
    -------
    float
        Airframe mass [kg].
    """
    return float(model.cfg.mass.mass_kg)


def design_params(model: FlightModel, p, ballast_kg: float = 0.0, brake_scale: float = 1.0,
                  ballast_at_m: float | None = None) -> np.ndarray:
    """A dispersed flight's parameters with the design change applied.

    Parameters
    ----------
    model : FlightModel
    p : array_like
        The flight's parameters (nominal composed with its draws) [units of PARAMS].
    ballast_kg : float
        Ballast added [kg] (negative: mass removed there).
    brake_scale : float
        Multiplier on the plates' drag area [-].
    ballast_at_m : float, optional
        The ballast's distance from the nose tip [m] (default :func:`ballast_position_m`).

    Returns
    -------
    np.ndarray
        The changed parameters [units of PARAMS].
    """
    q = np.array(p, dtype=float)
    q[_NAMES.index("ballast_mass")] += ballast_kg
    q[_NAMES.index("ballast_position")] = ballast_position_m(model) if ballast_at_m is None else ballast_at_m
    q[_NAMES.index("brake_cd0_scale")] *= brake_scale
    return q


def ballast_position_m(model: FlightModel) -> float:
    """Where a design's ballast goes by default: half-way down the nose cone, from the tip [m]
    (forward of the centre of mass: ballast there adds static margin).

    Parameters
    ----------
    model : FlightModel

    Returns
    -------
    float
        Distance from the nose tip [m].
    """
    return 0.5 * float(model.cfg.nose.length_m)


#: The envelope's steps [s]: one grid for every design (the steps a rocket would choose for itself
#: differ between two designs, and a brake ramp's instants fall inside them).
ENVELOPE_DT_S, ENVELOPE_DT_COAST_S = 0.01, 0.04


def _unbraked(model, p, ballast, at, compile=True):
    return simulate(model, p=design_params(model, p, ballast, 1.0, at), compile=compile, dt=ENVELOPE_DT_S,
                    dt_coast=ENVELOPE_DT_COAST_S)


def _full(model, p, ballast, k, t_open, actuator, angle_deg, at, compile=True):
    return simulate(model, p=design_params(model, p, ballast, k, at),
                    brake=full_brake_ramp(model, t_open, actuator, angle_deg), compile=compile, dt=ENVELOPE_DT_S,
                    dt_coast=ENVELOPE_DT_COAST_S).apogee_agl_m


def _opening(model, base, actuator):
    """When the brakes start to open in the unbraked flight ``base``: the time [s], the dynamic
    pressure [Pa] and the boundary layer at the plates [m]; a flight whose state is not physical
    there (a numerical blow-up that reached apogee) is a failed flight."""
    t0 = deployment_time(model, base, actuator)
    q_open, re_open = _outputs_at(model, base, t0, ("dynamic_pressure", "reynolds"))
    if not (math.isfinite(q_open) and q_open < Q_IMPLAUSIBLE_PA and math.isfinite(base.apogee_agl_m)):
        raise SolverError(f"implausible flight: dynamic pressure {q_open:.3g} Pa when the brakes open")
    ab = model.cfg.air_brakes
    delta = float(aero.boundary_layer_thickness(ab.position_m, re_open * ab.position_m / model.cfg.body.length_m))
    return t0, q_open, delta


def _outputs_at(model, r, t, names) -> tuple:
    """Outputs of the flight ``r`` at ``t`` [s], linear between the two samples around it (the
    values of ``np.interp`` on the whole series, from the model's outputs at those two samples
    only: every sample's outputs cost more than the flight)."""
    j = int(np.clip(np.searchsorted(r.t, t, side="right"), 1, len(r.t) - 1))
    rows = [j - 1, j]
    y = np.column_stack([np.asarray(model.y(r.t[i], r.x[i], r.u[i], r.p)).ravel() for i in rows])
    return tuple(float(np.interp(t, r.t[rows], y[model.out_index(n)])) for n in names)


def _ballast_root(model, p, target, margin, u0, dry, at):
    """Largest ballast [kg] with the unbraked apogee at ``target + margin``, searched from -50 % to
    +100 % of the airframe's mass (a flight that fails under the ballast counts as falling short)."""
    goal = target + margin

    def g(b):
        try:
            return _unbraked(model, p, b, at).apogee_agl_m - goal
        except (SolverError, ModelError):
            return -goal
    g0 = u0 - goal
    lo, hi = (0.0, dry) if g0 >= 0 else (-0.5 * dry, 0.0)
    g_end = g(hi) if g0 >= 0 else g(lo)
    if g0 >= 0 and g_end >= 0:
        return math.inf
    if g0 < 0 and g_end < 0:
        return -math.inf
    g_lo, g_hi = (g0, g_end) if g0 >= 0 else (g_end, g0)
    return float(find_crossing(g, lo, hi, rising=False, g_lo=g_lo, g_hi=g_hi, ftol=_TOL_M, xtol=1e-2, max_iter=10))


def _brake_root(model, p, target, margin, ballast, t_open, actuator, angle_deg, b1, at):
    """Smallest brake scale [-] with the full-brake apogee at ``target - margin`` (in log k)."""
    goal = target - margin
    lo, hi = math.log(K_RANGE[0]), math.log(K_RANGE[1])

    def g(s):           # a flight that fails with these plates does not reach the target with them
        try:
            return _full(model, p, ballast, math.exp(s), t_open, actuator, angle_deg, at) - goal
        except (SolverError, ModelError):
            return 1e6 if s > 0 else -1e6
    g0 = b1 - goal
    if g0 <= 0:           # reachable already: how much smaller could the plates be?
        g_lo = g(lo)
        if g_lo <= 0:
            return K_RANGE[0]
        return math.exp(find_crossing(g, lo, 0.0, rising=False, g_lo=g_lo, g_hi=g0, ftol=_TOL_M, xtol=1e-2, max_iter=10))
    g_hi = g(hi)
    if g_hi > 0:
        return math.inf
    return math.exp(find_crossing(g, 0.0, hi, rising=False, g_lo=g0, g_hi=g_hi, ftol=_TOL_M, xtol=1e-2, max_iter=10))


def flight_needs(model: FlightModel, p, target: float, margins: Margins = Margins(), ballasts_kg=(0.0,),
                 actuator: ActuatorOptions = ActuatorOptions(), angle_deg: float | None = None,
                 ballast_root: bool = True, ballast_at_m: float | None = None) -> FlightNeeds:
    """Ask one dispersed flight what it needs of the design (see the module's text).

    Parameters
    ----------
    model : FlightModel
        The rocket (without gusts).
    p : array_like
        The flight's parameters [units of PARAMS].
    target : float
        Target apogee AGL [m].
    margins : Margins
    ballasts_kg : tuple of float
        Ballasts at which the smallest brake scale is found [kg].
    actuator : ActuatorOptions
        Lockout and servo rate of the full-brake flight.
    angle_deg : float, optional
        Full brake angle [deg] (default the rocket file's travel).
    ballast_root : bool
        Also find the largest ballast (else ``ballast_max_kg`` is NaN).
    ballast_at_m : float, optional
        Where the ballast goes, from the nose tip [m] (default :func:`ballast_position_m`).

    Returns
    -------
    FlightNeeds
    """
    dry = dry_mass_kg(model)
    try:
        base = _unbraked(model, p, 0.0, ballast_at_m)
        t0, q_open, delta = _opening(model, base, actuator)
        full0 = _full(model, p, 0.0, 1.0, t0, actuator, angle_deg, ballast_at_m)
        b_max = _ballast_root(model, p, target, margins.top_m, base.apogee_agl_m, dry, ballast_at_m) if ballast_root else math.nan
        ks = []
        for b in ballasts_kg:
            try:
                if b == 0.0:
                    t_b, full_b = t0, full0
                else:
                    t_b = deployment_time(model, _unbraked(model, p, b, ballast_at_m), actuator)
                    full_b = _full(model, p, b, 1.0, t_b, actuator, angle_deg, ballast_at_m)
                ks.append(_brake_root(model, p, target, margins.bottom_m, b, t_b, actuator, angle_deg, full_b, ballast_at_m))
            except (SolverError, ModelError):     # fails with this ballast: not reachable with it
                ks.append(math.inf)
        return FlightNeeds(base.apogee_agl_m, full0, b_max, tuple(ks), tuple(ballasts_kg), q_open, delta)
    except (SolverError, ModelError) as exc:
        nan = math.nan
        return FlightNeeds(nan, nan, -math.inf, tuple(math.inf for _ in ballasts_kg), tuple(ballasts_kg), nan, nan,
                           str(exc).splitlines()[0])


def flight_envelope(model: FlightModel, p, ballast_kg: float = 0.0, brake_scale: float = 1.0,
                    actuator: ActuatorOptions = ActuatorOptions(), angle_deg: float | None = None,
                    ballast_at_m: float | None = None, compile: bool = True) -> FlightEnvelope:
    """One dispersed flight flown with the brakes shut and fully open, for one design.

    Parameters
    ----------
    model : FlightModel
        The rocket (without gusts).
    p : array_like
        The flight's parameters [units of PARAMS].
    ballast_kg : float
        Ballast at the airframe's centre of mass [kg].
    brake_scale : float
        Multiplier on the plates' drag area [-].
    actuator : ActuatorOptions
    angle_deg : float, optional
        Full brake angle [deg] (default the rocket file's travel).
    ballast_at_m : float, optional
        Where the ballast goes, from the nose tip [m] (default :func:`ballast_position_m`).
    compile : bool
        Fly the compiled steps (False: CasADi's virtual machine, no compiler run for a new rocket).

    Returns
    -------
    FlightEnvelope
    """
    try:
        base = _unbraked(model, p, ballast_kg, ballast_at_m, compile)
        t0, q_open, delta = _opening(model, base, actuator)
        full = _full(model, p, ballast_kg, brake_scale, t0, actuator, angle_deg, ballast_at_m, compile)
        return FlightEnvelope(base.apogee_agl_m, full, q_open, delta_open_m=delta)
    except (SolverError, ModelError) as exc:
        return FlightEnvelope(math.nan, math.nan, math.nan, str(exc).splitlines()[0])


@dataclass(frozen=True)
class FailureCause:
    """Why a dispersed flight failed: a tumble of a statically marginal airframe (physics) or the
    integrator (numerics).

    Attributes
    ----------
    static_margin_cal : float
        Static margin at the rail's exit (the model's own centre of pressure and of mass) [cal].
    v_rail_mps : float
        Speed at the rail's exit [m/s].
    wind_mps : float
        The draw's wind at 10 m [m/s].
    alpha_max_deg : float
        Largest angle of attack in the first second after the rail (where the flow matters) [deg].
    normal : str
        The flight at the simulator's step: its error, or its apogee.
    small : str
        The same flight at a tenth of the step.
    cause : str
        ``tumble`` (the angle of attack leaves the aerodynamic model's range at both steps: the
        airframe is unstable in that wind, a physical failure), ``numerical`` (the smaller step
        flies it within range) or ``ok`` (it did not fail).
    """

    static_margin_cal: float
    v_rail_mps: float
    wind_mps: float
    alpha_max_deg: float
    normal: str
    small: str
    cause: str


def _outcome(model, p, dt, dt_coast, compile, actuator):
    """(flew, what happened, largest angle of attack [deg]) of the unbraked flight, and of the
    full-brake flight when the unbraked one flies (a margin the plates' wake takes from the fins)."""
    try:
        r = simulate(model, p=p, dt=dt, dt_coast=dt_coast, compile=compile)
        brake = full_brake_ramp(model, deployment_time(model, r, actuator), actuator)
        what = f"apogee {r.apogee_agl_m:.0f} m"
        a = float(np.nanmax(np.where(r.series("mach") >= _alpha_mach(), np.degrees(r.series("alpha")), 0.0)))
    except (SolverError, ModelError) as exc:
        return False, str(exc).splitlines()[0], math.nan
    try:
        rb = simulate(model, p=p, brake=brake, dt=dt, dt_coast=dt_coast, compile=compile)
    except (SolverError, ModelError) as exc:
        return False, "with full brakes: " + str(exc).splitlines()[0], math.nan
    ab = float(np.nanmax(np.where(rb.series("mach") >= _alpha_mach(), np.degrees(rb.series("alpha")), 0.0)))
    return True, what + f", {rb.apogee_agl_m:.0f} m with full brakes", max(a, ab)


def _alpha_mach():
    from apogee_ctl.model.plausibility import ALPHA_CHECK_MACH
    return ALPHA_CHECK_MACH


def failure_cause(model: FlightModel, p, dt: float = 0.01, dt_coast: float = 0.04,
                  actuator: ActuatorOptions = ActuatorOptions()) -> FailureCause:
    """Tell a physical failure from a numerical one for one dispersed flight (unbraked).

    The boost is flown at the simulator's step up to 3 s (or burnout): the rail's exit (speed,
    static margin) and the largest angle of attack in the second after it; then the whole flight,
    brakes shut and fully open (as the envelope flies them), at ``dt`` and at ``dt / 10``
    (uncompiled, so no compiler run).

    Parameters
    ----------
    model : FlightModel
    p : array_like
        The flight's parameters [units of PARAMS].
    dt, dt_coast : float
        The simulator's boost and coast steps [s].
    actuator : ActuatorOptions
        Lockout and servo of the full-brake flight.

    Returns
    -------
    FailureCause
    """
    from apogee_ctl.model.plausibility import ALPHA_VALID_DEG
    from apogee_ctl.model.simulate import boost_span, rail_axis, rail_exit, stepper
    p = np.asarray(p, dtype=float)
    wind = float(np.linalg.norm(np.asarray(model.wind(10.0, p)).ravel()[:2]))
    st = stepper(model, dt, True, dt_coast, boost_s=boost_span(model, p))
    n = min(st.n_boost, int(np.searchsorted(st.grid.boost, 3.0, side="left")))     # the first 3 s
    x0 = np.asarray(model.x0(p), dtype=float)
    trow = st.time(np.arange(n))
    U = np.zeros((model.nu, n))
    X = st.chunk(False, n)(x0, trow, U, p, st.time(1 + np.arange(n))[None, :] - trow[None, :]).full().T
    T = st.time(1 + np.arange(n))
    fin = np.isfinite(X).all(axis=1) & (np.linalg.norm(X[:, 3:6], axis=1) < 5e3)
    last = int(np.argmin(fin)) if not fin.all() else n
    X, T, U = X[:last], T[:last], U[:, :last]
    e = rail_axis(model, x0)
    travel = X[:, 0:3] @ e
    j = int(np.argmax(travel >= model.rail_length))
    if last == 0 or travel[j] < model.rail_length:
        return FailureCause(math.nan, math.nan, wind, math.nan, "", "", "numerical")
    xi, ti = (x0, float(trow[0])) if j == 0 else (X[j - 1], float(T[j - 1]))
    t_ex, v_ex = rail_exit(st, xi, ti, np.zeros(model.nu), p, e)
    Y = np.array(model.y.map(len(T))(T[None, :], X.T, U, p)).T
    mach = Y[:, model.out_index("mach")]
    after = (T > t_ex) & (T <= t_ex + 1.0)
    alpha = float(np.degrees(Y[after, model.out_index("alpha")]).max()) if after.any() else math.nan
    sm = float(model.stability(t_ex, 1e-4, float(np.interp(t_ex, T, mach)), p)[0])
    ok_n, normal, a_n = _outcome(model, p, dt, dt_coast, True, actuator)
    ok_s, small, a_s = _outcome(model, p, dt / 10.0, dt_coast / 10.0, False, actuator)
    if ok_n and a_n <= ALPHA_VALID_DEG:
        cause = "ok"
    elif ok_s and a_s <= ALPHA_VALID_DEG:
        cause = "numerical"
    else:
        cause = "tumble"
    return FailureCause(sm, v_ex, wind, alpha, normal, small, cause)
