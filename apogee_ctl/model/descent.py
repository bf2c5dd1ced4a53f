"""The descent from apogee to the ground under the rocket's recovery devices.

A point mass (the rocket after burnout, its sections tethered together) falls from the apogee
state of the 6-DoF flight under gravity and the drag of the devices deployed so far plus the body's
own drag, in the site's air moving with the site's wind::

    m dv/dt = -rho/2 |v - w| (v - w) (C_A A_ref + sum_i f_i(t) (C_D S)_i) + m g
    f_i(t) = clip((t - t_i) / t_open_i, 0, 1)        (a step at t_i when t_open_i = 0)

with the same air (:func:`~apogee_ctl.model.dynamics.day_air`: the site's weather and the day's
temperature offset) and the same wind (the flight model's own ``wind`` function: the file's
constant, table or ERA5 profile, the added wind of a Monte Carlo draw, its shear and Dryden gusts)
as the ascent. ``C_A`` is the body's axial-force coefficient at the apogee state, from the model's
outputs. Written as CasADi expressions, stepped by the one RK4
(:func:`~apogee_ctl.numerics.integrators.rk4_step`), compiled to C once per rocket; deployment
instants and the ends of the filling times are step boundaries, an altitude trigger and the
landing are located inside their step by :func:`~apogee_ctl.numerics.integrators.find_crossing`
on the partial RK4 step.

Neglected: the devices' added (apparent) mass and opening shock (the drag area grows linearly over
the filling time, with no overshoot), the swing of the rocket under its canopy and the body's
attitude (its drag is taken at zero angle of attack), the sections' separate paths (they come down
together on one shock cord), the Earth's rotation (Coriolis: under a metre of drift in a terminal
descent), and a device released or cut away (every deployed device keeps its drag to the ground).
"""
from __future__ import annotations

import math
from dataclasses import dataclass

import casadi as ca
import numpy as np

from apogee_ctl.errors import ModelError
from apogee_ctl.numerics.compiled import PerModel, compiled, native
from apogee_ctl.numerics.integrators import find_crossing, rk4_step
from .dynamics import CEILING_AGL_M, EPS_SPEED, FlightModel, day_air
from .signals import PARAMS

__all__ = ["DESCENT_STEP", "DESCENT_DT_MAX", "DESCENT_DZ_MAX", "NOT_YET", "BODY_DRAG_SPEED_MPS", "SECTION_MASS_TOLERANCE", "descent_rhs", "DescentModel", "descent_model",
           "Deployment", "Phase", "DescentResult", "fly_descent", "descend", "section_masses"]

DESCENT_STEP = 2.0   #: RK4 step as a share of the drag's time constant, h |lambda| [-] (tests/test_descent.py)
DESCENT_DT_MAX = 2.0  #: longest descent step [s]
DESCENT_DZ_MAX = 20.0  #: most height fallen in one step [m] (the wind profile and the gusts resolved)
NOT_YET = 1e9      #: deployment time of a device not yet deployed [s]
SECTION_MASS_TOLERANCE = 0.05  #: the sections' masses must sum to the burnt-out rocket's within this share [-]
BODY_DRAG_SPEED_MPS = 20.0  #: air speed the body's drag coefficient is read at [m/s]
_CHUNK = 64        #: most RK4 steps per call
_SETTLE_S = 3.0    #: a phase's descent rate is read from this long after its device is fully open [s]


def open_fraction(t, t_deploy, opening_s: float, t_step=None):
    """Share of a device's drag area out at ``t``: 0 before ``t_deploy``, growing linearly over
    ``opening_s``, then 1.

    Parameters
    ----------
    t : float or casadi.SX
        Time since ignition [s].
    t_step : float or casadi.SX, optional
        A time inside the current step [s]: a device opening at once is judged there, so that
        every stage of a step sees the same devices (deployments are step boundaries).
    t_deploy : float or casadi.SX
        Deployment instant [s since ignition].
    opening_s : float
        Filling time [s] (0: at once).

    Returns
    -------
    float or casadi.SX
        The share [-].
    """
    if opening_s <= 0:
        return ca.if_else((t if t_step is None else t_step) >= t_deploy, 1.0, 0.0)
    return ca.fmin(ca.fmax((t - t_deploy) / opening_s, 0.0), 1.0)


def descent_rhs(model: FlightModel, t, s, p, q, t_step=None):
    """d/dt of the descent state ``s = (east, north, up, v_east, v_north, v_up)``.

    Parameters
    ----------
    model : FlightModel
        The rocket (its recovery devices, atmosphere and wind).
    t : float or casadi.SX
        Time since ignition [s].
    s : casadi.SX
        Position above the pad and velocity (6,) [m, m/s].
    p : casadi.SX
        Model parameters [SI units of ``model.param_names``] (wind, shear, gusts, air temperature).
    q : casadi.SX
        ``(mass [kg], body C_A A_ref [m^2], t_deploy of each device [s])``.
    t_step : float or casadi.SX, optional
        A time inside the current RK4 step [s] (:func:`open_fraction`).

    Returns
    -------
    casadi.SX
        ds/dt (6,) [m/s, m/s^2].
    """
    P = {sig.name: p[i] for i, sig in enumerate(PARAMS)}
    pos, vel = s[0:3], s[3:6]
    air = day_air(model.atmosphere, pos[2], P["air_temp_delta"], CEILING_AGL_M)
    rel = vel - model.wind(pos[2], p)
    speed = ca.sqrt(ca.dot(rel, rel) + EPS_SPEED**2)
    cda = q[1]
    for i, dev in enumerate(model.cfg.recovery):
        cda = cda + dev.cd_area_m2 * open_fraction(t, q[2 + i], dev.opening_s, t_step)
    acc = -0.5 * air.density * speed * cda * rel / q[0] - ca.vertcat(0, 0, air.gravity)
    return ca.vertcat(vel, acc)


@dataclass(frozen=True)
class DescentModel:
    """The descent of one rocket as one CasADi function, compiled to C and called through ctypes
    (:class:`~apogee_ctl.numerics.compiled.NativeCall`: a CasADi call from Python costs ~70 us,
    a native one a few; a chunk of steps mapped in CasADi would be unrolled into code a hundred
    times longer to compile).

    Attributes
    ----------
    model : FlightModel
    step : casadi.Function
        ``step(s, t [s], h [s], p, q) -> (s_next, lambda [1/s])``: one RK4 step and the velocity's
        fastest decay rate at its end, ``rho |v - w| C_D S / m`` (the largest eigenvalue of the
        quadratic drag's Jacobian), every device deployed by then counted fully open.
    compile : bool
        Compile to C (else CasADi's virtual machine).
    """

    model: FlightModel
    step: ca.Function
    compile: bool = True

    @property
    def nq(self) -> int:
        """Size of ``q`` [-]: mass, body drag area, one deployment time per device."""
        return 2 + len(self.model.cfg.recovery)

    def compiled_step(self) -> ca.Function:
        """:attr:`step` compiled to C (once per model), or itself when not compiling.

        Returns
        -------
        casadi.Function
        """
        return _CALLS.get(self.model, ("compiled", self.compile), lambda: compiled(self.step) if self.compile else self.step)

    def caller(self):
        """``call(s, t, h, p, q) -> (s_next (6,), lambda (1,))`` as NumPy arrays: the compiled step
        through ctypes (a few microseconds), else through CasADi.

        Returns
        -------
        callable
        """
        def make():
            fn = self.compiled_step()
            call = native(fn) if self.compile else None
            if call is None:   # not compiled, or no compiler
                return lambda *a: [np.asarray(v.full()).ravel() for v in fn(*a)]
            return call.all
        return _CALLS.get(self.model, ("step", self.compile), make)

    def chunk(self, n: int) -> ca.Function:
        """``(s0, t_row [1 x n] [s], h [s], p, q) -> (S [6 x n], lambda [1 x n] [1/s])``: ``n`` steps of
        the compiled step, mapped by CasADi's virtual machine (one call from Python; the compiled
        code is the one step's).

        Parameters
        ----------
        n : int
            Steps [-].

        Returns
        -------
        casadi.Function
        """
        return _CALLS.get(self.model, ("chunk", n, self.compile),
                          lambda: self.compiled_step().mapaccum(f"descent_x{n}", n))


_MODELS = PerModel("descent.model")
_CALLS = PerModel("descent.calls")


def descent_model(model: FlightModel, compile: bool = True) -> DescentModel:
    """The :class:`DescentModel` of ``model``, built once per model.

    Parameters
    ----------
    model : FlightModel
        A rocket with ``[[recovery]]`` devices.
    compile : bool
        Compile the steps (:func:`~apogee_ctl.numerics.compiled.compiled`).

    Returns
    -------
    DescentModel

    Raises
    ------
    ModelError
        The rocket has no recovery device.
    """
    if not model.cfg.recovery:
        raise ModelError(model.cfg.source, "recovery", "no [[recovery]] device: the descent cannot be flown")

    def build():
        s, t, h = ca.SX.sym("s", 6), ca.SX.sym("t"), ca.SX.sym("h")
        p, q = ca.SX.sym("p", model.np_), ca.SX.sym("q", 2 + len(model.cfg.recovery))
        sn = rk4_step(lambda tt, ss, _u: descent_rhs(model, tt, ss, p, q, t + h / 2), s, h, t=t)
        P = {sig.name: p[i] for i, sig in enumerate(PARAMS)}
        rel = sn[3:6] - model.wind(sn[2], p)
        # a device deploying at the step's end counts (deployments end a step, to round-off)
        cda = q[1] + sum(d.cd_area_m2 * ca.if_else(t + h >= q[2 + i] - 1e-6, 1.0, 0.0)
                         for i, d in enumerate(model.cfg.recovery))
        rho = day_air(model.atmosphere, sn[2], P["air_temp_delta"], CEILING_AGL_M).density
        lam = rho * ca.sqrt(ca.dot(rel, rel) + EPS_SPEED**2) * cda / q[0]
        out = ca.cse(ca.vertcat(sn, lam))
        return DescentModel(model, ca.Function("descent_step", [s, t, h, p, q], [out[:6], out[6]]), compile)
    return _MODELS.get(model, compile, build)


# ------------------------------------------------------------------------------ results
@dataclass(frozen=True)
class Deployment:
    """One device's deployment: ``name``, ``kind``, its trigger ``event``, the instant ``t_s``
    [s since ignition], the height ``altitude_m`` [m AGL], airspeed ``speed_mps`` [m/s] and descent
    rate ``rate_mps`` [m/s] there, and a ``note`` when the instant is not the one the file asks for."""

    name: str
    kind: str
    event: str
    t_s: float
    altitude_m: float
    speed_mps: float
    rate_mps: float
    note: str = ""


@dataclass(frozen=True)
class Phase:
    """The descent under one set of devices: from the deployment of ``device`` (``"none"``: from
    apogee before any) at ``t_start_s`` to ``t_end_s`` [s]; ``rate_mps``: the mean descent rate
    from ``_SETTLE_S`` after it is fully open to the phase's end (the second half of a shorter
    phase) [m/s]; ``rate_end_mps``: the rate at its end [m/s]."""

    device: str
    t_start_s: float
    t_end_s: float
    rate_mps: float
    rate_end_mps: float


@dataclass(frozen=True)
class DescentResult:
    """A descent from apogee to the ground.

    Attributes
    ----------
    t : ndarray
        Times [s since ignition], apogee first, landing last.
    s : ndarray
        ``(n, 6)`` position above the pad and velocity [m, m/s].
    deployments : tuple of Deployment
    phases : tuple of Phase
    mass_kg : float
        The falling mass (the rocket after burnout) [kg].
    sections : tuple
        ``(name, mass_kg)`` of each section [-, kg].
    t_apogee_s : float
        [s since ignition].
    """

    t: np.ndarray
    s: np.ndarray
    deployments: tuple
    phases: tuple
    mass_kg: float
    sections: tuple
    t_apogee_s: float

    @property
    def t_landing_s(self) -> float:
        """Landing instant [s since ignition]."""
        return float(self.t[-1])

    @property
    def landing_east_m(self) -> float:
        """Landing point east of the pad [m]."""
        return float(self.s[-1, 0])

    @property
    def landing_north_m(self) -> float:
        """Landing point north of the pad [m]."""
        return float(self.s[-1, 1])

    @property
    def drift_m(self) -> float:
        """Distance of the landing point from the pad [m]."""
        return float(math.hypot(self.s[-1, 0], self.s[-1, 1]))

    @property
    def landing_rate_mps(self) -> float:
        """Descent rate at landing [m/s]."""
        return float(-self.s[-1, 5])

    def landing_energy_J(self) -> dict:
        """Kinetic energy of each section at landing from the descent rate, ``m v_z^2 / 2``
        (the competitions' convention; the drift's horizontal speed is the wind's) [J].

        Returns
        -------
        dict
            Section name -> energy [J].
        """
        return {name: 0.5 * m * self.landing_rate_mps ** 2 for name, m in self.sections}

    def summary(self) -> dict:
        """The figures of the descent (JSON-ready).

        Returns
        -------
        dict
            Deployments, phases with their descent rates [m/s], landing time [s since ignition],
            time from apogee [s], landing point and drift [m], landing rate [m/s], energy per
            section [J].
        """
        return {
            "deployments": [d.__dict__ for d in self.deployments],
            "phases": [ph.__dict__ for ph in self.phases],
            "t_landing_s": self.t_landing_s,
            "descent_time_s": self.t_landing_s - self.t_apogee_s,
            "landing_east_m": self.landing_east_m,
            "landing_north_m": self.landing_north_m,
            "drift_m": self.drift_m,
            "landing_rate_mps": self.landing_rate_mps,
            "mass_kg": self.mass_kg,
            "landing_energy_J": self.landing_energy_J(),
        }

    def rate_under(self, device: str) -> float:
        """The descent rate of the phase that begins with ``device``'s deployment [m/s].

        Parameters
        ----------
        device : str
            A device's name.

        Returns
        -------
        float
            [m/s]; NaN when it never deployed before landing.
        """
        for ph in self.phases:
            if ph.device == device:
                return ph.rate_mps
        return math.nan

    def plot(self, folder):
        """Write the descent plots (:mod:`apogee_ctl.plotting.descent`).

        Parameters
        ----------
        folder : str or Path
            Where the figures go.

        Returns
        -------
        list
            The files written.
        """
        from apogee_ctl.plotting.descent import plot_descent
        return plot_descent(self, folder)


# ------------------------------------------------------------------------------ flying
def section_masses(cfg, mass_kg: float) -> tuple:
    """The ``(name, mass_kg)`` of each section: the file's ``[[section]]``, else one section
    ``"rocket"`` of the whole falling mass.

    Parameters
    ----------
    cfg : RocketConfig
    mass_kg : float
        The falling mass (the rocket after burnout) [kg].

    Returns
    -------
    tuple

    Raises
    ------
    ModelError
        The sections' masses do not sum to ``mass_kg`` within :data:`SECTION_MASS_TOLERANCE`.
    """
    if not cfg.sections:
        return (("rocket", float(mass_kg)),)
    total = sum(s.mass_kg for s in cfg.sections)
    if abs(total - mass_kg) > SECTION_MASS_TOLERANCE * mass_kg:
        raise ModelError(cfg.source, "section", f"the sections' masses sum to {total:.3f} kg, the rocket after "
                                                f"burnout weighs {mass_kg:.3f} kg: expected within "
                                                f"{100 * SECTION_MASS_TOLERANCE:g} %")
    return tuple((s.name, s.mass_kg) for s in cfg.sections)


def _body(model, t, s0, p) -> tuple:
    """The falling mass [kg] and the body's drag area C_A A_ref [m^2] from the model's outputs, at
    ``s0``'s height falling nose first at the air speed :data:`BODY_DRAG_SPEED_MPS` (zero angle of attack)."""
    x = np.zeros(model.nx)
    x[0:3] = s0[0:3]
    x[3:6] = np.asarray(model.wind(s0[2], p)).ravel() + np.array([0.0, 0.0, -BODY_DRAG_SPEED_MPS])
    x[6:10] = (math.sqrt(0.5), 0.0, math.sqrt(0.5), 0.0)   # body axis pointing down
    y = np.asarray(model.y(t, x, np.zeros(model.nu), p)).ravel()
    return float(y[model.out_index("mass")]), float(y[model.out_index("cd")]) * model.geo.aref


def _plan(cfg, t_apogee, z_apogee):
    """Deployment instants known at apogee, the altitude triggers still pending, the notes."""
    t_dep = np.full(len(cfg.recovery), NOT_YET)
    pending, notes = {}, [""] * len(cfg.recovery)
    for i, d in enumerate(cfg.recovery):
        if d.deploy == "apogee":
            t_dep[i] = t_apogee + d.delay_s
        elif d.deploy == "time":
            t_dep[i] = d.time_s + d.delay_s
            if t_dep[i] < t_apogee:
                notes[i] = (f"asked for at {t_dep[i]:.2f} s, before apogee ({t_apogee:.2f} s): deployed at apogee "
                            "(the ascent is flown without recovery devices)")
                t_dep[i] = t_apogee
        elif z_apogee <= d.altitude_m:
            t_dep[i] = t_apogee + d.delay_s
            notes[i] = (f"apogee {z_apogee:.1f} m is below its {d.altitude_m:g} m trigger: deployed at apogee"
                        + (f" + {d.delay_s:g} s" if d.delay_s else ""))
        else:
            pending[i] = d.altitude_m
    return t_dep, pending, notes


def _marks(cfg, q, t) -> list:
    """The deployment instants and the ends of the filling times after ``t``, in order [s]."""
    return sorted({m for d, td in zip(cfg.recovery, q[2:]) if td < NOT_YET
                   for m in (td, td + d.opening_s) if m > t + 1e-9})


def _step_size(lam, s, dt) -> float:
    """The next steps' size [s]: ``dt`` when given, else :data:`DESCENT_STEP` over the drag's
    decay rate ``lam`` [1/s], at most :data:`DESCENT_DT_MAX` and :data:`DESCENT_DZ_MAX` of fall."""
    if dt is not None:
        return dt
    return max(0.005, min(DESCENT_STEP / max(lam, 1e-9), DESCENT_DT_MAX, DESCENT_DZ_MAX / max(abs(s[5]), 1e-9)))


def fly_descent(flight, dt: float | None = None, t_max_s: float = 3600.0, compile: bool = True) -> DescentResult:
    """Fly the descent of a 6-DoF flight from its apogee to the ground (:func:`descend` from its
    apogee state).

    Parameters
    ----------
    flight : FlightResult
        The ascent (:func:`~apogee_ctl.model.simulate.simulate`), of a rocket with ``[[recovery]]``.
    dt : float, optional
        A fixed RK4 step [s] (default: following the drag's time constant).
    t_max_s : float
        Give up when not on the ground this long after apogee [s].
    compile : bool
        Use the compiled step.

    Returns
    -------
    DescentResult
    """
    return descend(flight.model, flight.p, float(flight.t_apogee_s), flight.x[-1, 0:6], dt, t_max_s, compile)


def descend(model: FlightModel, p, t_apogee: float, s_apogee, dt: float | None = None, t_max_s: float = 3600.0,
            compile: bool = True) -> DescentResult:
    """Fly the descent from an apogee state to the ground.

    Parameters
    ----------
    model : FlightModel
        A rocket with ``[[recovery]]`` devices.
    p : array_like
        Model parameters [SI units of ``model.param_names``].
    t_apogee : float
        The apogee instant [s since ignition].
    s_apogee : array_like
        Position above the pad and velocity there (6,) [m, m/s].
    dt : float, optional
        A fixed RK4 step [s]; by default the step follows the drag's time constant
        (:data:`DESCENT_STEP`, :data:`DESCENT_DT_MAX`, :data:`DESCENT_DZ_MAX`).
    t_max_s : float
        Give up (an error) when not on the ground this long after apogee [s].
    compile : bool
        Use the compiled step.

    Returns
    -------
    DescentResult

    Raises
    ------
    ModelError
        No recovery device, or sections whose masses do not match the rocket's.
    SolverError
        Not on the ground within ``t_max_s`` or a non-finite state.
    """
    from apogee_ctl.errors import SolverError
    p = np.asarray(p, float)
    dm = descent_model(model, compile)
    cfg = model.cfg
    t = float(t_apogee)
    s = np.asarray(s_apogee, float).ravel()[0:6].copy()
    mass, body_cda = _body(model, t, s, p)
    sections = section_masses(cfg, mass)
    t_dep, pending, notes = _plan(cfg, t, float(s[2]))
    q = np.r_[mass, body_cda, t_dep]
    call = dm.caller()
    T, S = [np.array([t])], [s[None, :]]
    lam = float(call(s, t, 1e-6, p, q)[1][0])    # the drag's decay rate at apogee (the state is not kept)
    marks = _marks(cfg, q, t)
    triggers = sorted(((alt, i) for i, alt in pending.items()), reverse=True)   # the higher first
    while True:
        if t - t_apogee > t_max_s:
            raise SolverError(f"the rocket {cfg.name} is not on the ground {t_max_s:.0f} s after apogee "
                              f"(at {s[2]:.0f} m, falling at {-s[5]:.2f} m/s)")
        while marks and marks[0] <= t + 1e-9:
            marks.pop(0)
        h = _step_size(lam, s, dt)
        n = min(_CHUNK, int((marks[0] - t) / h + 1e-9)) if marks else _CHUNK
        if n == 0:     # one partial step to the next deployment (or the end of a filling)
            h, n = marks[0] - t, 1
        if n == 1:
            xs, ls = call(s, t, h, p, q)
            X, L = xs[None, :], ls
        else:
            X, L = dm.chunk(n)(s, t + h * np.arange(n)[None, :], h, p, q)
            X, L = np.asarray(X).T, np.asarray(L).ravel()
        if not np.all(np.isfinite(L)):   # lambda holds the whole state
            raise SolverError(f"the descent's state became non-finite near t = {t:.2f} s (rocket {cfg.name})")
        z = X[:, 2]
        hit = None      # the first step through a pending altitude trigger (the higher first) or the ground
        for alt, i in triggers + [(0.0, None)]:
            below = z <= alt
            if below.any():
                j = int(np.argmax(below))
                if hit is None or j < hit[0]:
                    hit = (j, alt, i)
        if hit is None:
            T.append(t + h * np.arange(1, n + 1))
            S.append(X)
            t, s, lam = t + n * h, X[-1], float(L[-1])
            continue
        j, alt, i = hit
        x0, t0 = (s if j == 0 else X[j - 1]), t + j * h

        def g(tau, x0=x0, t0=t0, alt=alt):     # the partial step: the same RK4 of size tau
            return float(call(x0, t0, tau, p, q)[0][2]) - alt
        tau = float(find_crossing(g, 0.0, h, rising=False, g_lo=x0[2] - alt, g_hi=X[j, 2] - alt, xtol=1e-9,
                                  max_iter=60))
        xs, ls = call(x0, t0, tau, p, q)
        T.append(np.r_[t + h * np.arange(1, j + 1), t0 + tau])
        S.append(np.vstack([X[:j], xs[None, :]]))
        t, s, lam = t0 + tau, xs, float(ls[0])
        if i is None:
            break
        del pending[i]
        triggers = [tr for tr in triggers if tr[1] != i]
        q[2 + i] = t + cfg.recovery[i].delay_s
        lam = float(call(s, t, 1e-6, p, q)[1][0])
        marks = _marks(cfg, q, t)
    t_all, s_all = np.concatenate(T), np.vstack(S)
    deps = _deployments(cfg, t_all, s_all, q[2:], notes, model, p)
    return DescentResult(t_all, s_all, deps, _phases(cfg, t_all, s_all, q[2:]), mass, sections, float(t_apogee))


def _deployments(cfg, t, s, t_dep, notes, model, p) -> tuple:
    out = []
    for i, d in enumerate(cfg.recovery):
        if t_dep[i] >= t[-1]:
            out.append(Deployment(d.name, d.kind, d.deploy, math.nan, math.nan, math.nan, math.nan,
                                  notes[i] or "not deployed before landing"))
            continue
        k = int(np.searchsorted(t, t_dep[i] - 1e-9))
        z, v = s[k, 2], s[k, 3:6]
        w = np.asarray(model.wind(z, p)).ravel()
        out.append(Deployment(d.name, d.kind, d.deploy, float(t_dep[i]), float(z), float(np.linalg.norm(v - w)),
                              float(-v[2]), notes[i]))
    return tuple(out)


def _phases(cfg, t, s, t_dep) -> tuple:
    order = sorted((tt, i) for i, tt in enumerate(t_dep) if tt < t[-1])
    starts = [(t[0], None)] + order
    out = []
    for k, (t0, i) in enumerate(starts):
        t1 = starts[k + 1][0] if k + 1 < len(starts) else t[-1]
        if t1 <= t0 + 1e-9:
            continue
        full = t0 + (cfg.recovery[i].opening_s if i is not None else 0.0)
        a = full + _SETTLE_S if full + _SETTLE_S < t1 - 1e-3 else 0.5 * (t0 + t1)
        m = (t >= a) & (t <= t1)
        za, z1 = np.interp(a, t, s[:, 2]), np.interp(t1, t, s[:, 2])
        rate = float((za - z1) / (t1 - a)) if t1 > a else float(-s[m, 5].mean())
        out.append(Phase("none" if i is None else cfg.recovery[i].name, float(t0), float(t1), rate,
                         float(-np.interp(t1 - 1e-6, t, s[:, 5]))))
    return tuple(out)
