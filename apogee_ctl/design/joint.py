"""The joint design search: motor, fin span, ballast and plate size chosen together.

What keeps a dispersed flight from reaching the target falls into three causes, and each design
lever acts on more than one of them:

- the flight *fails*: a draw with its centre of pressure far forward leaves the rail with almost
  no static margin and tumbles (:func:`~apogee_ctl.design.envelope.failure_cause` tells a tumble
  from a numerical divergence); more fin span or ballast forward of the centre of mass gives it
  margin;
- it falls *short* with the brakes shut: more impulse, less mass or less drag (smaller fins) help;
- its full brakes leave it *above* the target: larger plates help.

Every motor of the library that fits the mount is flown exactly on every dispersed flight (the
brake envelope of the file's airframe on that motor, :func:`~apogee_ctl.design.envelope.flight_envelope`),
and each failed flight is asked the smallest forward ballast that keeps it flying, read as the
static margin it needs (:func:`~apogee_ctl.model.dynamics.static_stability` at the rail's exit).
The other airframes (fin span) and ballasts act on each flight as they act on the nominal flight:
the nominal flight of every fin span (a new model: the fins' normal force, centre of pressure and
drag through the model's own geometry and aerodynamics, the fins' added mass merged into the
airframe) is flown at two ballasts and three plate sizes, and each dispersed flight's envelope
is moved by the nominal's change (its unbraked apogee by the nominal's shift, its brakes' drop by
the nominal's ratio). The predicted share of every (motor, fin span, ballast, plates) is read off
these tables at once; the cheapest predicted design is then written as a rocket file and every
flight flown again on it, exactly (that verified share is the one reported; a candidate that
falls short is replaced by the next).

Cost of a design: the mass it adds, ``|ballast| + fins + plates`` [kg] (fins of
:data:`FIN_DENSITY_KG_M3` glass-fibre at the file's thickness, plates at the options' areal
density); also given: the stowed drag the fins add (the body's axial coefficient at Mach 0.5),
the unbraked apogee's margin and the plates' largest load.

Where the time goes, and what was chosen. A new airframe (another motor, fin span, plate size or
mass: each a new flight model) costs the C compiler ~10 functions of seconds each in every worker
process before its first compiled flight, more than its few hundred envelopes flown on CasADi's
virtual machine (about twice a compiled flight): so the searched rocket's flights are compiled
(its functions are the ones every other command on it compiles and caches) and every other
airframe's fly uncompiled (:func:`_compiles`). The nominal tables fly the envelopes' fixed steps,
as the dispersed flights do (not the rocket's own step choice, a ladder of reference flights per
airframe); the worker processes start from the searched rocket with its steps chosen once in this
process (:func:`~apogee_ctl.design.search.primed`). Not used: the compiled batch
(:func:`~apogee_ctl.model.batch.fly_batch`), which holds the brakes at one angle from burnout and
returns apogees only, while the envelope's full-brake flight opens them after the lockout (burnout +
settle time, below the Mach limit, read off the unbraked flight's Mach) at the servo's rate, and
whose folds compile per airframe and per batch size (the cost avoided above); and CasADi's
sensitivities of the envelope to the design: the predictions move each flight's envelope by the
nominal airframe's, which the tables give at the few ballasts and plate scales the candidates lie
between, and a forward sensitivity through a flight's steps is again a new compiled (or a slower
uncompiled) function per airframe; the verification flies every flight exactly whatever predicted it.
"""
from __future__ import annotations

import math
import time
from dataclasses import dataclass, replace
from pathlib import Path

import numpy as np

from apogee_ctl.errors import ModelError, SolverError
from apogee_ctl.flight.presets import load_preset
from apogee_ctl.flight.study import dispersed_samples
from apogee_ctl.model import aero
from apogee_ctl.model.config import RocketConfig
from apogee_ctl.model.dynamics import FlightModel, mass_properties
from apogee_ctl.model.signals import PARAMS
from apogee_ctl.studies.runner import StudyRunner, worker_model
from .envelope import ENVELOPE_DT_COAST_S, ENVELOPE_DT_S, K_RANGE, design_params, failure_cause, flight_envelope
from .search import (FIN_DENSITY_KG_M3, Change, DesignOptions, DesignResult, _plates, changed_config, fitting_motors,
                     primed, with_fins, with_motor)

__all__ = ["FIN_SPANS", "FIN_DENSITY_KG_M3", "PLATE_FILL", "Design", "Prediction", "airframe", "design_config",
           "design_change", "forward_ballast_m", "aft_mass_m", "plate_cap", "predict", "joint_search"]

_NAMES = [s.name for s in PARAMS]
#: fin spans tried, as factors on the file's [-]
FIN_SPANS = (1.0, 1.15, 1.3)
#: the plates cover at most this share of the body's circumference (hinges and gaps) [-]
PLATE_FILL = 0.8
#: predicted share above the request before a design is flown for verification [-] (none: the
#: verification decides, and the next candidate is flown when it falls short)
HEADROOM = 0.0
#: most candidates verified (flown again on every flight) before the search gives up [-]
MAX_VERIFY = 4


@dataclass(frozen=True)
class Design:
    """One candidate: a motor, a fin span, ballast, and the plates' drag-area scale.

    Attributes
    ----------
    motor : str
    motor_file : str
    fin_span_m : float
        Fin span [m].
    ballast_kg : float
        Ballast [kg] (negative: that much mass removed).
    ballast_position_m : float
        Where, from the nose tip [m].
    brake_scale : float
        Multiplier on the plates' drag area [-].
    """

    motor: str
    motor_file: str
    fin_span_m: float
    ballast_kg: float
    ballast_position_m: float
    brake_scale: float


@dataclass(frozen=True)
class Prediction:
    """A design's share read off the tables.

    Attributes
    ----------
    design : Design
    share, short_unbraked, brakes_too_weak, failed : float
        Predicted shares [-].
    size_kg : float
        Mass the design adds or removes [kg].
    """

    design: Design
    share: float
    short_unbraked: float
    brakes_too_weak: float
    failed: float
    size_kg: float


def forward_ballast_m(cfg: RocketConfig) -> float:
    """Where forward ballast goes: the nose cone's forward quarter, from the tip [m].

    Parameters
    ----------
    cfg : RocketConfig

    Returns
    -------
    float
        Distance from the nose tip [m].
    """
    return 0.25 * float(cfg.nose.length_m)


def aft_mass_m(cfg: RocketConfig) -> float:
    """Where mass comes out when the rocket may be lighter (``--lighter``): the fin can, 90 % down
    the body from the tip [m] (mass taken from behind the centre of mass adds static margin).

    Parameters
    ----------
    cfg : RocketConfig

    Returns
    -------
    float
        Distance from the nose tip [m].
    """
    return 0.9 * float(cfg.body.length_m)


def _place(b, at, aft):
    """The ballast's place: forward ballast at ``at``, mass taken out at ``aft``."""
    return at if b >= 0.0 else aft


def plate_cap(cfg: RocketConfig) -> float:
    """Largest brake scale [-]: the plate law's area cap (3 body cross-sections, as the rocket check
    refuses beyond) and :data:`K_RANGE`.

    Parameters
    ----------
    cfg : RocketConfig

    Returns
    -------
    float
        Multiplier on the plates' drag area [-].
    """
    from apogee_ctl.model.plausibility import BRAKE_AREA_MAX_AREF
    ab = cfg.air_brakes
    aref = math.pi * cfg.body.diameter_m ** 2 / 4.0
    return float(min(K_RANGE[1], 0.95 * BRAKE_AREA_MAX_AREF * aref / (ab.count * ab.width_m * ab.height_m)))


def airframe(cfg: RocketConfig, motor_file=None, designation: str | None = None, span_m: float | None = None) -> RocketConfig:
    """The rocket on another motor (:func:`~apogee_ctl.design.search.with_motor`) and/or with
    another fin span (:func:`~apogee_ctl.design.search.with_fins`, the fins' added mass merged).

    Parameters
    ----------
    cfg : RocketConfig
    motor_file : str or Path, optional
        Motor file (default the rocket's).
    designation : str, optional
    span_m : float, optional
        Fin span [m] (default the file's).

    Returns
    -------
    RocketConfig
    """
    same = motor_file is None or Path(motor_file).resolve() == cfg.motor_path().resolve()
    out = cfg if same else with_motor(cfg, motor_file, designation)
    return out if span_m is None else with_fins(out, span_m)


def _plate_mass(cfg, k, opts, delta_m) -> tuple:
    ab = cfg.air_brakes
    w, h = _capped_plates(cfg, k, delta_m)
    return w, h, opts.plate_density_kg_m2 * ab.count * (w * h - ab.width_m * ab.height_m)


def _capped_plates(cfg, k, delta_m) -> tuple:
    """(width, height) of one plate for ``k`` times the drag area: wider up to :data:`PLATE_FILL` of
    the circumference, then taller (through the plate law's own height term)."""
    ab = cfg.air_brakes
    w_max = PLATE_FILL * math.pi * cfg.body.diameter_m / ab.count
    if ab.width_m * k <= w_max or k <= 1.0:
        return ab.width_m * k, ab.height_m
    wide = cfg.with_changes(air_brakes=replace(ab, width_m=w_max))
    return _plates(wide, k * ab.width_m / w_max, ("plate_height",), delta_m)


def design_change(cfg: RocketConfig, d: Design, opts: DesignOptions, delta_m: float) -> Change:
    """The :class:`~apogee_ctl.design.search.Change` a design writes (its figures NaN until flown):
    the plates wider up to :data:`PLATE_FILL` of the circumference, then taller (through the plate
    law's own height term), with their added mass.

    Parameters
    ----------
    cfg : RocketConfig
        The rocket as it is.
    d : Design
    opts : DesignOptions
    delta_m : float
        Boundary layer at the plates when they open [m] (for a taller plate's drag).

    Returns
    -------
    Change
    """
    w, h, plate_kg = _plate_mass(cfg, d.brake_scale, opts, delta_m)
    nan = math.nan
    return Change(d.motor, d.motor_file, d.ballast_kg, d.ballast_position_m, d.brake_scale, w, h, nan, nan, nan, nan,
                  nan, nan, nan, nan, nan, nan, nan, fin_span_m=d.fin_span_m, plate_added_kg=plate_kg)


def design_config(cfg: RocketConfig, d: Design, opts: DesignOptions, delta_m: float) -> RocketConfig:
    """The rocket file of a design (:func:`design_change` through
    :func:`~apogee_ctl.design.search.changed_config`: motor, fins, plates and ballast, each mass
    merged into ``[mass]``).

    Parameters
    ----------
    cfg : RocketConfig
    d : Design
    opts : DesignOptions
    delta_m : float
        Boundary layer at the plates when they open [m].

    Returns
    -------
    RocketConfig
    """
    return changed_config(cfg, design_change(cfg, d, opts, delta_m))


# ------------------------------------------------------------------------------ the tables
def _envelopes_task(cfg, opts, ballast, at, compile_, chunk):
    model = worker_model(cfg)
    return [(i, flight_envelope(model, p, ballast, 1.0, opts.actuator, ballast_at_m=at, compile=compile_))
            for i, p in chunk]


def _failure_task(cfg, chunk):
    model = worker_model(cfg)
    return [(i, failure_cause(model, p)) for i, p in chunk]


def _stabilise_task(cfg, opts, at, b_hi, compile_, chunk):
    """For each failed flight: the smallest ballast at ``at`` that keeps it flying (bisection,
    ``b_hi / 32`` resolution), and its envelope there; ``inf`` when ``b_hi`` does not."""
    model = worker_model(cfg)
    out = []
    for i, p in chunk:
        env = flight_envelope(model, p, b_hi, 1.0, opts.actuator, ballast_at_m=at, compile=compile_)
        if env.error:
            out.append((i, (math.inf, env)))
            continue
        lo, hi, best = 0.0, b_hi, env
        for _ in range(5):
            mid = 0.5 * (lo + hi)
            e = flight_envelope(model, p, mid, 1.0, opts.actuator, ballast_at_m=at, compile=compile_)
            if e.error:
                lo = mid
            else:
                hi, best = mid, e
        out.append((i, (hi, best)))
    return out


def _compiles(cfg_m: RocketConfig, searched: RocketConfig) -> bool:
    """Whether the flights of the airframe ``cfg_m`` are compiled: only the searched rocket's. A new
    airframe (another motor, fins, plates or mass) is a new flight model, and compiling its steps
    (~10 functions, each seconds of the C compiler, in every worker process) costs more than its
    few hundred envelopes flown on CasADi's virtual machine (~2x a compiled flight)."""
    return cfg_m is searched


def _chunks(items, n):
    size = max(1, math.ceil(len(items) / max(1, n)))
    return [items[i:i + size] for i in range(0, len(items), size)]


def _run(runner, task, shared, items, warm):
    """``task`` over chunks of ``items`` on the runner's processes, which fly ``warm`` first (the
    searched rocket, :func:`~apogee_ctl.design.search.primed`: its steps chosen in this process)."""
    rows = {}
    for part in runner.map(task, shared, [(c,) for c in _chunks(items, 4 * runner.slots)], warm):
        rows.update(dict(part))
    return rows


def _rail_state(model: FlightModel, p):
    """The nominal flight's rail exit: its time [s] and Mach [-]."""
    r = _simulate_nominal(model, p)
    return r.t_rail_exit_s, r.v_rail_exit_mps / float(model.atmosphere.speed_of_sound(0.0))


def _simulate_nominal(model, p):
    from apogee_ctl.model.simulate import simulate
    return simulate(model, p=p, compile=False, **_GRID)


#: the nominal tables fly on the envelopes' grid (the shifts they give are applied to envelopes
#: flown on it; the rocket's own step choice would fly a reference ladder per airframe)
_GRID = dict(dt=ENVELOPE_DT_S, dt_coast=ENVELOPE_DT_COAST_S)


def _margin(model, p, t, mach) -> float:
    return float(model.stability(t, 1e-4, mach, p)[0])


@dataclass(frozen=True)
class _Nominal:
    """The nominal flight of one airframe at the ballasts and plate scales of the tables."""

    span_m: float
    ballasts: np.ndarray       # [kg]
    unbraked: np.ndarray       # per ballast [m]
    scales: np.ndarray         # [-]
    drop: np.ndarray           # unbraked - full brakes, per scale at ballast 0 [m]
    drop_b: np.ndarray         # the same per ballast at scale 1 [m]
    margin: np.ndarray         # static margin at the rail's exit per ballast [cal]
    added_kg: float            # the fins' added mass [kg]
    ca_stowed: float           # the body's axial coefficient at Mach 0.5 [-]


def _nominal(cfg_f: RocketConfig, ballasts, at, scales, opts, base_cfg: RocketConfig, aft: float = math.nan) -> _Nominal:
    """The airframe's nominal flight (uncompiled): unbraked and with full brakes at each ballast,
    with full brakes at each plate scale; the static margin at the rail's exit per ballast."""
    from apogee_ctl.flight.baselines import deployment_time, full_brake_ramp
    from apogee_ctl.model.simulate import simulate
    model = FlightModel.from_config(cfg_f)
    p0 = model.p_default
    U, D_b, SM, opening = [], [], [], None
    for b in ballasts:
        q = design_params(model, p0, b, 1.0, _place(b, at, aft))
        try:
            r = simulate(model, p=q, compile=False, **_GRID)
            ramp = full_brake_ramp(model, deployment_time(model, r, opts.actuator), opts.actuator)
            full = simulate(model, p=q, brake=ramp, compile=False, **_GRID).apogee_agl_m
        except (SolverError, ModelError) as exc:
            raise SolverError(f"the nominal flight with fins of {cfg_f.fins.span_m:g} m and {b:g} kg fails: "
                              f"{str(exc).splitlines()[0]}") from exc
        if b == 0.0:
            opening = ramp
            t_rail, mach_rail = r.t_rail_exit_s, r.v_rail_exit_mps / float(model.atmosphere.speed_of_sound(0.0))
        U.append(r.apogee_agl_m)
        D_b.append(r.apogee_agl_m - full)
    for b in ballasts:
        SM.append(_margin(model, design_params(model, p0, b, 1.0, _place(b, at, aft)), t_rail, mach_rail))
    i0 = list(ballasts).index(0.0)
    D = [D_b[i0] if k == 1.0 else
         U[i0] - simulate(model, p=design_params(model, p0, 0.0, k, at), brake=opening, compile=False,
                                   **_GRID).apogee_agl_m
         for k in scales]
    y = model.y(0.0, _coast_state(model, p0), np.zeros(model.nu), p0)
    ca_stowed = float(np.asarray(y).ravel()[model.out_index("cd")])
    added = float(cfg_f.mass.mass_kg - base_cfg.mass.mass_kg)
    return _Nominal(cfg_f.fins.span_m, np.asarray(ballasts, float), np.array(U), np.asarray(scales, float), np.array(D),
                    np.array(D_b), np.array(SM), added, ca_stowed)


def _nominal_task(ballasts, at, scales, opts, aft, chunk):
    return [(key, _nominal(cf, ballasts, at, scales, opts, base, aft)) for key, cf, base in chunk]


def _coast_state(model, p):
    """A state at Mach 0.5 in level flight, attitude along the velocity (for the stowed drag) [-]."""
    x = np.array(model.x0(p), dtype=float)
    a = float(model.atmosphere.speed_of_sound(0.0))
    e = x[6:10]
    axis = np.array([1 - 2 * (e[2] ** 2 + e[3] ** 2), 2 * (e[1] * e[2] + e[0] * e[3]), 2 * (e[1] * e[3] - e[0] * e[2])])
    x[3:6] = 0.5 * a * axis
    x[2] = 10.0
    return x


@dataclass(frozen=True)
class _MotorTables:
    """One motor's exact envelopes, its failed flights' needs, and the nominal tables."""

    cfg: RocketConfig
    name: str
    motor_file: str
    P: np.ndarray
    unbraked: np.ndarray       # per flight, file's airframe, no ballast [m] (NaN: failed)
    drop: np.ndarray           # unbraked - full brakes [m]
    failed: np.ndarray         # bool
    margin_need: np.ndarray    # static margin the failed flight needs beyond the file's [cal] (inf: none found)
    stab_ballast: np.ndarray   # the forward ballast that kept it flying [kg] (NaN: none)
    nominal: dict              # span -> _Nominal
    base: _Nominal             # the nominal the flights' envelopes belong to (file's motor and fins)
    exact: bool                # the flights were flown on this motor (else moved from the file's motor's)
    delta_m: float
    q_open_max: float
    errors: tuple


def _interp(x, xs, ys):
    return np.interp(x, xs, ys)


def predict(t: _MotorTables, span_m: float, ballast_kg: float, at: float, k: float, opts: DesignOptions,
            plate_kg: float = 0.0) -> tuple:
    """A design's predicted share on one motor (see the module's text).

    Parameters
    ----------
    t : _MotorTables
    span_m : float
        Fin span [m] (one of the tables').
    ballast_kg, at : float
        Ballast [kg] and its place from the tip [m].
    k : float
        Brake scale [-].
    opts : DesignOptions
    plate_kg : float
        The plates' added mass [kg] (counted with the ballast's mass effect on the apogee).

    Returns
    -------
    tuple of float
        ``(share, short_unbraked, brakes_too_weak, failed)`` [-].
    """
    base, nom = t.base, t.nominal[span_m]
    bs = nom.ballasts
    m_eff = ballast_kg + plate_kg
    dU = _interp(m_eff, bs, nom.unbraked) - _interp(0.0, base.ballasts, base.unbraked)
    sm_gain = _interp(ballast_kg, bs, nom.margin) - _interp(0.0, base.ballasts, base.margin)
    logk = np.log(nom.scales)
    drop_k = np.interp(math.log(k), logk, nom.drop)
    drop_ratio = drop_k / nom.drop[0] * _interp(m_eff, bs, nom.drop_b) / _interp(0.0, base.ballasts, base.drop_b)
    U = t.unbraked.copy()
    D = t.drop.copy()
    # failed flights kept flying by the margin: their envelope where the bisection found them flying
    fix = t.failed & (sm_gain >= t.margin_need)
    if fix.any():
        sb = t.stab_ballast[fix]
        U[fix] = U[fix] - (_interp(sb, base.ballasts, base.unbraked) - _interp(0.0, base.ballasts, base.unbraked))
        D[fix] = D[fix] / (_interp(sb, base.ballasts, base.drop_b) / _interp(0.0, base.ballasts, base.drop_b))
    failed = t.failed & ~fix
    U2 = U + dU
    F2 = U2 - D * drop_ratio
    n = len(U)
    top, bottom = opts.target + opts.margins.top_m, opts.target - opts.margins.bottom_m
    ok = ~failed
    short = ok & (U2 < top)
    weak = ok & ~short & (F2 > bottom)
    return (float((ok & ~short & ~weak).sum() / n), float(short.sum() / n), float(weak.sum() / n), float(failed.sum() / n))


def _flights(cfg_m, P, opts, runner, b_hi, at, warm) -> dict:
    """One motor's exact envelopes on every flight (file's fins, no ballast), and for each failed
    flight the forward ballast that keeps it flying read as the static margin it needs. The
    searched rocket's flights are compiled (its functions are in the compile cache), another
    motor's uncompiled (see :func:`_compiles`)."""
    idx = list(range(len(P)))
    c = _compiles(cfg_m, warm)
    env = _run(runner, _envelopes_task, (cfg_m, opts, 0.0, at, c), [(i, P[i]) for i in idx], warm)
    env = [env[i] for i in idx]
    failed = np.array([bool(e.error) for e in env])
    U = np.array([e.unbraked_m for e in env])
    D = np.array([e.unbraked_m - e.full_brakes_m for e in env])
    bad = [i for i in idx if failed[i]]
    stab = _run(runner, _stabilise_task, (cfg_m, opts, at, b_hi, c), [(i, P[i]) for i in bad], warm) if bad else {}
    model = worker_model(cfg_m)
    t_rail, mach_rail = _rail_state(model, model.p_default)
    sm0 = _margin(model, design_params(model, model.p_default, 0.0, 1.0, at), t_rail, mach_rail)
    need = np.full(len(P), -np.inf)
    sb = np.full(len(P), np.nan)
    for i in bad:
        b, e = stab[i]
        if math.isfinite(b):
            need[i] = _margin(model, design_params(model, model.p_default, b, 1.0, at), t_rail, mach_rail) - sm0
            sb[i], U[i], D[i] = b, e.unbraked_m, e.unbraked_m - e.full_brakes_m
        else:
            need[i] = math.inf
    ok = [e for e in env if not e.error]
    return dict(unbraked=U, drop=D, failed=failed, margin_need=need, stab_ballast=sb,
                delta_m=float(np.nanmedian([e.delta_open_m for e in ok])) if ok else 0.0,
                q_open_max=max((e.q_open_pa for e in ok), default=math.nan),
                errors=tuple(e.error for e in env if e.error))


def _candidates(t: _MotorTables, opts: DesignOptions, at: float) -> list:
    """Every grid design of one motor with its predicted share and size, the cheapest first."""
    spans = sorted(t.nominal)
    b_grid = np.linspace(t.nominal[spans[0]].ballasts.min(), t.nominal[spans[0]].ballasts.max(), 21)
    if "ballast" not in opts.vary:
        b_grid = np.array([0.0])
    k_cap = plate_cap(t.cfg)
    plates = {"plate_width", "plate_height"} & set(opts.vary)
    ks = np.exp(np.linspace(math.log(K_RANGE[0]), math.log(k_cap), 61)) if plates else np.array([1.0])
    out = []
    for s in spans:
        fin_kg = t.nominal[s].added_kg
        for b in b_grid:
            for k in ks:
                w, h, plate_kg = _plate_mass(t.cfg, k, opts, t.delta_m)
                parts = predict(t, s, float(b), at, float(k), opts, plate_kg)
                if parts[0] >= opts.reachable + HEADROOM:
                    d = Design(t.name, t.motor_file, float(s), float(b), _place(b, at, aft_mass_m(t.cfg)), float(k))
                    out.append(Prediction(d, *parts, abs(float(b)) + abs(fin_kg) + abs(plate_kg)))
                    break          # larger plates on this (fins, ballast) only cost more
    return sorted(out, key=lambda c: (c.size_kg, -c.share))


def _verify(cfg, d: Design, P, opts, runner, delta_m) -> tuple:
    """Every flight flown again on the written design's rocket: (envelopes, share parts)."""
    new = design_config(cfg, d, opts, delta_m)
    preset = load_preset(opts.preset) if isinstance(opts.preset, str) else opts.preset
    P = dispersed_samples(worker_model(new), len(P), opts.seed, preset)   # the same draws on its nominal
    P[:, _NAMES.index("turbulence")] = 0.0
    env = _run(runner, _envelopes_task, (new, opts, 0.0, None, _compiles(new, cfg)), [(i, P[i]) for i in range(len(P))],
               cfg)
    env = [env[i] for i in range(len(P))]
    n, m, tg = len(env), opts.margins, opts.target
    failed = sum(1 for e in env if e.error) / n
    short = sum(1 for e in env if not e.error and e.unbraked_m < tg + m.top_m) / n
    weak = sum(1 for e in env if not e.error and e.unbraked_m >= tg + m.top_m and e.full_brakes_m > tg - m.bottom_m) / n
    return new, env, (1.0 - failed - short - weak, short, weak, failed)


def _change(cfg, new, d: Design, env, parts, predicted, opts, now_ca, nominal: _Nominal) -> Change:
    ab, nb = cfg.air_brakes, new.air_brakes
    ok = [e for e in env if not e.error]
    U = np.array([e.unbraked_m for e in ok]) - opts.target
    qmax = max((e.q_open_pa for e in ok), default=math.nan)
    delta = float(np.nanmedian([e.delta_open_m for e in ok])) if ok else 0.0
    model = worker_model(new)
    cd = aero.brake_plate_cd(nb.cd0, model.brake_angle_max_rad, delta, nb.height_m)
    liftoff = float(mass_properties(new, model.motor, 0.0).mass)
    added = liftoff - float(mass_properties(cfg, worker_model(cfg).motor, 0.0).mass)
    plate_kg = opts.plate_density_kg_m2 * ab.count * (nb.width_m * nb.height_m - ab.width_m * ab.height_m)
    share, short, weak, failed = parts
    return Change(d.motor, d.motor_file, d.ballast_kg, d.ballast_position_m, d.brake_scale, nb.width_m, nb.height_m,
                  float(share), float(predicted), float(short), float(weak), float(failed), added,
                  abs(d.ballast_kg) + abs(nominal.added_kg) + abs(plate_kg), liftoff,
                  float(np.percentile(U, 1)) if U.size else math.nan, float(np.median(U)) if U.size else math.nan,
                  float(qmax * nb.width_m * nb.height_m * float(cd)), 0.0, fin_span_m=d.fin_span_m,
                  fin_added_kg=nominal.added_kg, stowed_ca_delta=nominal.ca_stowed - now_ca, verified=True,
                  plate_added_kg=plate_kg)


def _predicted_change(t: _MotorTables, c: Prediction, opts, now_ca) -> Change:
    d = c.design
    w, h, plate_kg = _plate_mass(t.cfg, d.brake_scale, opts, t.delta_m)
    nom = t.nominal[d.fin_span_m]
    return Change(d.motor, d.motor_file, d.ballast_kg, d.ballast_position_m, d.brake_scale, w, h, c.share, c.share,
                  c.short_unbraked, c.brakes_too_weak, c.failed, d.ballast_kg + nom.added_kg + plate_kg, c.size_kg,
                  math.nan, math.nan, math.nan, math.nan, 0.0, fin_span_m=d.fin_span_m, fin_added_kg=nom.added_kg,
                  stowed_ca_delta=nom.ca_stowed - now_ca, verified=False, plate_added_kg=plate_kg)


def joint_search(rocket: RocketConfig, opts: DesignOptions = DesignOptions(), workers: int | None = None,
                 log=None) -> DesignResult:
    """The cheapest (motor, fin span, ballast, plates) that makes ``opts.reachable`` of the
    dispersed flights reachable (see the module's text), and the best design per fitting motor.

    Parameters
    ----------
    rocket : RocketConfig
        A rocket with air brakes.
    opts : DesignOptions
        ``vary`` may hold ``motor``, ``fin_span``, ``ballast``, ``plate_width``/``plate_height``.
    workers : int, optional
        Local processes (default the CPU count).
    log : callable, optional
        Progress lines (``print``).

    Returns
    -------
    DesignResult
        ``now`` the rocket as it is (flown), ``recommended`` the verified design (or None),
        ``motors`` one row per motor: its cheapest predicted design (verified where flown).
    """
    t_start = time.perf_counter()
    log = log or (lambda s: None)
    cfg = primed(rocket)
    preset = load_preset(opts.preset) if isinstance(opts.preset, str) else opts.preset
    at = opts.ballast_at_m if opts.ballast_at_m is not None else forward_ballast_m(cfg)
    b_hi = 0.1 * cfg.mass.mass_kg
    spans = tuple(cfg.fins.span_m * f for f in FIN_SPANS) if "fin_span" in opts.vary else (cfg.fins.span_m,)
    motors = [(cfg, cfg.motor_path())]
    notes = []
    if "motor" in opts.vary:
        for lm in fitting_motors(cfg):
            try:
                motors.append((with_motor(cfg, lm.path, lm.eng.name), lm.path))
            except ModelError as exc:
                notes.append(f"{lm.eng.name} ({lm.path.name}): {str(exc).splitlines()[0]}")
    tables, cands = [], []
    k_cap = plate_cap(cfg)
    scales = (1.0, k_cap)          # the apogee's drop is near linear in log k between (checked by the verification)
    ballasts = (-b_hi, 0.0, b_hi) if opts.lighter else (0.0, b_hi)
    with StudyRunner(workers, None, "design") as runner:
        t0 = time.perf_counter()
        # every airframe's nominal tables at once (uncompiled flights: no compiler run per airframe)
        jobs = [((j, sp), airframe(cfg_m, span_m=sp), cfg_m) for j, (cfg_m, _) in enumerate(motors) for sp in spans]
        try:
            noms = _run(runner, _nominal_task, (ballasts, at, scales, opts, aft_mass_m(cfg)), jobs, cfg)
        except (ModelError, SolverError) as exc:
            raise SolverError(f"a nominal flight of the design's airframes fails: {str(exc).splitlines()[0]}") from exc
        log(f"nominal tables of {len(motors)} motors x {len(spans)} fin spans: {time.perf_counter() - t0:.1f} s")
        flown = {}

        def table(j, exact):
            cfg_m, path = motors[j]
            model = worker_model(cfg_m) if exact else FlightModel.from_config(cfg_m)
            if exact and j not in flown:
                t1 = time.perf_counter()
                P = dispersed_samples(model, opts.runs, opts.seed, preset)
                P[:, _NAMES.index("turbulence")] = 0.0
                flown[j] = (P, _flights(cfg_m, P, opts, runner, b_hi, at, cfg))
                f = flown[j][1]
                log(f"{model.motor.eng.name}: {len(P)} flights flown ({100 * f['failed'].mean():.1f} % failed, "
                    f"{int(f['failed'].sum())} asked their ballast) in {time.perf_counter() - t1:.1f} s")
            P, f = flown[j] if exact else flown[0]
            nominal = {sp: noms[(j, sp)] for sp in spans}
            base = noms[(j if exact else 0, cfg.fins.span_m)]
            return _MotorTables(cfg_m, model.motor.eng.name, str(path), P, f["unbraked"], f["drop"], f["failed"],
                                f["margin_need"], f["stab_ballast"], nominal, base, exact, f["delta_m"], f["q_open_max"],
                                f["errors"])
        tables = [table(0, True)] + [table(j, opts.exact_motors) for j in range(1, len(motors))]
        cands = [_candidates(t, opts, at) for t in tables]
        # the motor whose prediction leads is flown on every flight before its design is verified
        # (a motor's envelopes moved from another motor's are a screen, not an answer)
        for _ in range(len(motors)):
            lead = min(((c.size_kg, -c.share, j) for j, cs in enumerate(cands) for c in cs[:1]), default=None)
            if lead is None or tables[lead[2]].exact:
                break
            j = lead[2]
            tables[j] = table(j, True)
            cands[j] = _candidates(tables[j], opts, at)
        if not tables:
            raise SolverError("no motor's nominal flight flies: " + "; ".join(notes))
        own = tables[0]
        now_parts = predict(own, cfg.fins.span_m, 0.0, at, 1.0, opts)
        now_ca = own.base.ca_stowed
        now = Change(own.name, own.motor_file, 0.0, at, 1.0, cfg.air_brakes.width_m, cfg.air_brakes.height_m,
                     now_parts[0], now_parts[0], now_parts[1], now_parts[2], now_parts[3], 0.0, 0.0,
                     float(mass_properties(cfg, worker_model(cfg).motor, 0.0).mass),
                     float(np.nanpercentile(own.unbraked[~own.failed], 1) - opts.target),
                     float(np.nanmedian(own.unbraked[~own.failed]) - opts.target), float(
                         own.q_open_max * cfg.air_brakes.width_m * cfg.air_brakes.height_m * float(aero.brake_plate_cd(
                             cfg.air_brakes.cd0, worker_model(cfg).brake_angle_max_rad, own.delta_m,
                             cfg.air_brakes.height_m))), 0.0, fin_span_m=cfg.fins.span_m, fin_added_kg=0.0,
                     stowed_ca_delta=0.0, verified=True)
        recommended, verified_rows, ask, retry = None, {}, opts.reachable, None
        for _ in range(MAX_VERIFY):
            # the cheapest design the exact tables predict; after a verification that fell short, the
            # same with larger plates when flights stayed above the target with full brakes, else one
            # predicted higher by the shortfall
            pool = [(c, t) for t, cs in zip(tables, cands) if t.exact
                    for c in (cs if ask == opts.reachable else _candidates(t, replace(opts, reachable=ask), at))]
            if retry is not None:
                pool = [retry]
            if not pool:
                break
            c, t = min(pool, key=lambda ct: (ct[0].size_kg, -ct[0].share))
            retry = None
            t1 = time.perf_counter()
            new, env, parts = _verify(cfg, c.design, t.P, opts, runner, t.delta_m)
            ch = _change(cfg, new, c.design, env, parts, c.share, opts, now_ca, t.nominal[c.design.fin_span_m])
            log(f"verified {describe_design(ch, now)}: {100 * parts[0]:.1f} % (predicted {100 * c.share:.1f} %) in "
                f"{time.perf_counter() - t1:.1f} s")
            if c.design.motor not in verified_rows or parts[0] > verified_rows[c.design.motor].share:
                verified_rows[c.design.motor] = ch
            if parts[0] >= opts.reachable:
                recommended = ch
                break
            cap = plate_cap(t.cfg)
            if parts[2] > 0.0 and c.design.brake_scale < cap - 1e-9:
                retry = (replace(c, design=replace(c.design, brake_scale=min(cap, 1.3 * c.design.brake_scale))), t)
                continue
            ask = min(1.0, ask + max(c.share - parts[0], 1.0 / len(env)))
            if ask > 1.0 - 1e-12 and c.share >= 1.0:
                break
        # why each flight failed as designed: two flights of it at a tenth of the step, uncompiled
        bad = [(int(i), own.P[i]) for i in np.nonzero(own.failed)[0]]
        why = _run(runner, _failure_task, (cfg,), bad, cfg) if bad else {}
        failures = tuple((i, why[i]) for i, _ in bad)
    rows = []
    for t, cs in zip(tables, cands):
        if t.name in verified_rows:
            rows.append(verified_rows[t.name])
        elif cs:
            rows.append(_predicted_change(t, cs[0], opts, now_ca))
        else:
            best = max(((s, b, k) for s in t.nominal for b in (0.0, b_hi) for k in (1.0, plate_cap(t.cfg))),
                       key=lambda x: predict(t, x[0], x[1], at, x[2], opts)[0])
            parts = predict(t, *best[:2], at, best[2], opts)
            d = Design(t.name, t.motor_file, best[0], best[1], at, best[2])
            rows.append(_predicted_change(t, Prediction(d, *parts, abs(best[1])), opts, now_ca))
    rows.sort(key=lambda c: (c.share < opts.reachable, c.size_kg if c.share >= opts.reachable else -c.share))
    curve = tuple((float(k), float(predict(own, cfg.fins.span_m, 0.0, at, k, opts)[0]))
                  for k in (0.5, 0.75, 1.0, 1.25, 1.5, 2.0, 2.5) if k <= plate_cap(cfg))
    return replace(DesignResult(cfg.name, opts, now, recommended, tuple(rows), curve, 0.0, tuple(notes),
                                tuple(own.unbraked), tuple(own.unbraked - own.drop), failures),
                   wall_s=time.perf_counter() - t_start)


def describe_design(c: Change, now: Change) -> str:
    """A joint design in plain words (the motor, fins, plates, ballast), relative to ``now``.

    Parameters
    ----------
    c, now : Change

    Returns
    -------
    str
        The words [-].
    """
    from .search import describe
    return describe(c, now)

