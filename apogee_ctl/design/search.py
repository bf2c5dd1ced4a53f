"""The smallest design change that keeps the target reachable in a requested share of flights.

For the rocket's dispersed flights (its spreads and a study preset's structural errors, as the
closed-loop study draws them) :func:`search` asks every flight what it needs
(:func:`~apogee_ctl.design.envelope.flight_needs`: the largest ballast, the smallest brake scale
at two ballasts), so that the reachable share of any (ballast, brake scale) is read off one table;
the cheapest change that reaches the share is then flown again, exactly, on every flight (the
share reported is that verified one). The same is done for each motor of the shipped library that
fits the motor mount (diameter and length no larger than the rocket's motor's), with the ballast
it needs, ranked by the size of the change.

Size of a change: the mass it adds or removes, ``|ballast| + plate areal density x |added plate
area|`` [kg]; a brake change is read as a plate width (exact in the model: see
:mod:`~apogee_ctl.design.envelope`) or, when only the height may change, as the height whose area
and boundary-layer term give the same drag area at the deployment's boundary layer.
"""
from __future__ import annotations

import math
import time
from dataclasses import asdict, dataclass, field, replace
from pathlib import Path

import numpy as np

from apogee_ctl.constants import TARGET_APOGEE_AGL_M
from apogee_ctl.errors import ModelError, SolverError
from apogee_ctl.flight.presets import load_preset
from apogee_ctl.flight.servo import ActuatorOptions
from apogee_ctl.flight.study import dispersed_samples
from apogee_ctl.model import aero
from apogee_ctl.model.config import RocketConfig, load_rocket
from apogee_ctl.model.rocketfile import absolute_paths, dumps_toml, toml_comment
from apogee_ctl.model.dynamics import build_motor, casing_part, mass_properties
from apogee_ctl.model.motor import motor_key
from apogee_ctl.model.motorlib import library
from apogee_ctl.model.signals import PARAMS
from apogee_ctl.model.simulate import step_choice_of
from apogee_ctl.studies.runner import StudyRunner, worker_model
from apogee_ctl.numerics.integrators import find_crossing
from .envelope import K_RANGE, Margins, ballast_position_m, flight_envelope, flight_needs

__all__ = ["VARIABLES", "DesignOptions", "Change", "DesignResult", "search", "share_of", "verify", "with_motor",
           "with_point_mass", "with_fins", "FIN_DENSITY_KG_M3", "changed_config", "write_rocket", "fitting_motors",
           "describe", "primed"]

#: what may change
VARIABLES = ("plate_width", "plate_height", "max_angle", "ballast", "motor", "fin_span")
_NAMES = [s.name for s in PARAMS]


@dataclass(frozen=True)
class DesignOptions:
    """What :func:`search` asks.

    Attributes
    ----------
    target : float
        Target apogee AGL [m].
    reachable : float
        Requested share of reachable flights [-].
    preset : str or Preset
        Study preset of structural errors (``realistic``, ``nominal``, a file, or a loaded preset).
    runs, seed : int
        Dispersed flights and their seed (the closed-loop study's draws of the same seed).
    margins : Margins
        The controller's headroom at each end of the envelope [m].
    vary : tuple
        Design variables that may change (:data:`VARIABLES`).
    plate_density_kg_m2 : float
        Plates' areal density [kg/m^2] (8.1: 3 mm aluminium), for the mass of a larger plate.
    ballast_step_kg : float, optional
        Ballast at which the second brake scale is found [kg] (default 5 % of the airframe).
    lighter : bool
        Allow negative ballast (that much mass removed at the ballast's place).
    ballast_at_m : float, optional
        Where the ballast goes, from the nose tip [m] (default half-way down the nose cone).
    actuator : ActuatorOptions
        Lockout and servo of the full-brake flight.
    exact_motors : bool
        The joint search flies every motor on every flight (default: the file's motor only, the
        others' envelopes moved by their nominal flights, the recommended design verified).
    """

    target: float = TARGET_APOGEE_AGL_M
    reachable: float = 0.99
    preset: object = "realistic"
    runs: int = 500
    seed: int = 0
    margins: Margins = Margins()
    vary: tuple = ("plate_width", "ballast")
    plate_density_kg_m2: float = 8.1
    ballast_step_kg: float | None = None
    lighter: bool = False
    ballast_at_m: float | None = None
    actuator: ActuatorOptions = ActuatorOptions()
    exact_motors: bool = False


@dataclass(frozen=True)
class Change:
    """A design and its figures over the dispersed flights.

    Attributes
    ----------
    motor : str
        Motor designation.
    motor_file : str
    ballast_kg : float
        Ballast [kg] (negative: that much mass removed there).
    ballast_position_m : float
        Where it goes, from the nose tip [m].
    brake_scale : float
        Multiplier on the plates' drag area [-].
    plate_width_m, plate_height_m : float
        One plate [m].
    share : float
        Reachable share [-] (verified: every flight flown again with the change).
    predicted_share : float
        The share the needs table predicted [-].
    short_unbraked : float
        Share of flights whose unbraked apogee falls short of target + margin [-].
    brakes_too_weak : float
        Share of the others whose full-brake apogee stays above target - margin [-].
    failed : float
        Share of flights that failed (diverged, tumbled) [-].
    added_mass_kg : float
        Ballast plus the plates' added mass [kg].
    size_kg : float
        Size of the change [kg] (see the module's text).
    liftoff_mass_kg : float
    unbraked_margin_p1_m, unbraked_margin_median_m : float
        Unbraked apogee above the target, 1st percentile and median [m].
    plate_load_max_n : float
        Largest force on one plate, at the highest dynamic pressure the plates open in (fully open
        there: a bound) [N].
    stowed_drag : float
        Drag the stowed plates add (0: the plate law has none when shut) [-].
    fin_span_m : float
        Fin span [m] (NaN: the file's; the one-motor search does not change it).
    fin_added_kg : float
        Mass the larger fins add [kg].
    stowed_ca_delta : float
        Axial-force coefficient the fins add with the brakes shut, at Mach 0.5 [-].
    verified : bool
        The share was flown on every flight (False: predicted by the joint search's tables).
    plate_added_kg : float
        Mass the larger plates add, merged at the plates into the written rocket [kg].
    """

    motor: str
    motor_file: str
    ballast_kg: float
    ballast_position_m: float
    brake_scale: float
    plate_width_m: float
    plate_height_m: float
    share: float
    predicted_share: float
    short_unbraked: float
    brakes_too_weak: float
    failed: float
    added_mass_kg: float
    size_kg: float
    liftoff_mass_kg: float
    unbraked_margin_p1_m: float
    unbraked_margin_median_m: float
    plate_load_max_n: float
    stowed_drag: float = 0.0
    fin_span_m: float = math.nan
    fin_added_kg: float = 0.0
    stowed_ca_delta: float = 0.0
    verified: bool = True
    plate_added_kg: float = 0.0


@dataclass(frozen=True)
class DesignResult:
    """What :func:`search` found.

    Attributes
    ----------
    rocket : str
    options : DesignOptions
    now : Change
        The rocket as it is.
    recommended : Change or None
        The smallest change reaching the requested share on the file's motor (None: none does).
    motors : tuple of Change
        The best change per fitting motor, ranked (those reaching the share first, then by size).
    share_curve : tuple
        ``(brake_scale, share)`` at the file's ballast [-] (the share as a function of the plates).
    wall_s : float
    notes : tuple of str
    unbraked_m, full_brakes_m : tuple
        Each dispersed flight's envelope as designed [m] (NaN: failed).
    failures : tuple
        ``(flight index, FailureCause)`` of each flight that fails as designed (the joint search).
    """

    rocket: str
    options: DesignOptions
    now: Change
    recommended: Change | None
    motors: tuple
    share_curve: tuple
    wall_s: float
    notes: tuple = field(default_factory=tuple)
    unbraked_m: tuple = ()
    full_brakes_m: tuple = ()
    failures: tuple = ()

    def plot(self, folder):
        """Write the design plot into ``folder`` (see :mod:`apogee_ctl.plotting.design`).

        Parameters
        ----------
        folder : str or pathlib.Path
            Folder the figure is written into.

        Returns
        -------
        list of pathlib.Path
            The files written.
        """
        from apogee_ctl.plotting.design import plot_design
        return plot_design(self, folder)

    def sentence(self) -> str:
        """The answer in plain words.

        Returns
        -------
        str
            One sentence [-].
        """
        o, n, r = self.options, self.now, self.recommended
        head = (f"{100 * n.share:.1f} % of {o.runs} flights reach {o.target:g} m "
                f"({100 * n.short_unbraked:.1f} % short with the brakes shut, {100 * n.brakes_too_weak:.1f} % "
                f"above it with full brakes, {100 * n.failed:.1f} % failed)")
        if n.share >= o.reachable:
            return head + f": the requested {100 * o.reachable:g} % is met as designed."
        if r is None:
            best = next((m for m in self.motors if m.share >= o.reachable), None)
            tail = f"; on the {best.motor}: {describe(best, n)}" if best else "; no fitting motor reaches it either"
            return head + f": no change of {', '.join(o.vary)} on this motor reaches {100 * o.reachable:g} %" + tail + "."
        return head + f": {100 * o.reachable:g} % needs {describe(r, n)} ({100 * r.share:.1f} % verified)."

    def to_dict(self) -> dict:
        """The JSON of ``apogee-ctl design``.

        Returns
        -------
        dict
            Plain JSON-ready data [units in the keys].
        """
        o = replace(self.options, preset=getattr(self.options.preset, "name", str(self.options.preset)))
        return {"rocket": self.rocket, "options": asdict(o),
                "now": asdict(self.now), "recommended": None if self.recommended is None else asdict(self.recommended),
                "motors": [asdict(m) for m in self.motors], "share_curve": [list(c) for c in self.share_curve],
                "answer": self.sentence(), "wall_s": self.wall_s, "notes": list(self.notes),
                "failures": [dict(flight=i, **asdict(c)) for i, c in self.failures]}


def describe(c: Change, now: Change) -> str:
    """A change in plain words, relative to ``now``.

    Parameters
    ----------
    c, now : Change
        The change and the rocket as it is.

    Returns
    -------
    str
        The words [-].
    """
    parts = []
    if c.motor != now.motor:
        parts.append(f"the {c.motor} motor")
    if math.isfinite(c.fin_span_m) and math.isfinite(now.fin_span_m) and abs(c.fin_span_m - now.fin_span_m) > 1e-6:
        parts.append(f"fins {1e3 * c.fin_span_m:.0f} mm in span (now {1e3 * now.fin_span_m:.0f})")
    if abs(c.plate_width_m - now.plate_width_m) > 1e-6:
        parts.append(f"plates {1e3 * c.plate_width_m:.0f} mm wide (now {1e3 * now.plate_width_m:.0f})")
    if abs(c.plate_height_m - now.plate_height_m) > 1e-6:
        parts.append(f"plates {1e3 * c.plate_height_m:.0f} mm high (now {1e3 * now.plate_height_m:.0f})")
    if c.ballast_kg > 1e-6:
        parts.append(f"{c.ballast_kg:.2f} kg of ballast {c.ballast_position_m:.2f} m from the tip")
    elif c.ballast_kg < -1e-6:
        parts.append(f"{-c.ballast_kg:.2f} kg less mass {c.ballast_position_m:.2f} m from the tip")
    return ", ".join(parts) or "no change"


def with_motor(cfg: RocketConfig, motor_file, designation: str | None = None) -> RocketConfig:
    """``cfg`` on another motor: the airframe's mass keeps or drops the casing as the file says
    (a file whose ``[mass]`` includes the empty casing swaps the old casing for the new one, each
    as the model places it: :func:`~apogee_ctl.model.dynamics.casing_part`).

    Parameters
    ----------
    cfg : RocketConfig
    motor_file : str or Path
        A RASP ``.eng`` or RockSim ``.rse`` file.
    designation : str, optional
        The motor of a file of many.

    Returns
    -------
    RocketConfig
    """
    motor = replace(cfg.motor, file=str(Path(motor_file).resolve()), casing_mass_kg=None, casing_cm_from_nozzle_m=None,
                    casing_ixx_kg_m2=None, casing_iyy_kg_m2=None, grain=None, designation=designation)
    out = cfg.with_changes(motor=motor)
    if not cfg.mass.includes_motor_casing:
        return out
    (m0, x0, ixx_0, i0), (m1, x1, ixx_1, i1) = casing_part(cfg, build_motor(cfg)), casing_part(out, build_motor(out))
    ms = cfg.mass
    mass = ms.mass_kg - m0 + m1
    cm = (ms.mass_kg * ms.cm_m - m0 * x0 + m1 * x1) / mass
    iyy = ms.iyy_kg_m2 + ms.mass_kg * (ms.cm_m - cm) ** 2 - i0 - m0 * (x0 - cm) ** 2 + i1 + m1 * (x1 - cm) ** 2
    ixx = ms.ixx_kg_m2 - ixx_0 + ixx_1
    return out.with_changes(mass=replace(ms, mass_kg=mass, cm_m=cm, iyy_kg_m2=iyy, ixx_kg_m2=ixx))


def with_point_mass(ms, mass_kg: float, at_m: float):
    """The airframe's ``[mass]`` with a point mass added (negative: removed) at ``at_m`` from the
    tip: mass, centre of mass, and the transverse inertia by the parallel axes.

    Parameters
    ----------
    ms : Mass
        The rocket file's ``[mass]``.
    mass_kg : float
        Point mass [kg].
    at_m : float
        Its distance from the nose tip [m].

    Returns
    -------
    Mass
    """
    if mass_kg == 0.0:
        return ms
    mass = ms.mass_kg + mass_kg
    cm = (ms.mass_kg * ms.cm_m + mass_kg * at_m) / mass
    iyy = ms.iyy_kg_m2 + ms.mass_kg * (ms.cm_m - cm) ** 2 + mass_kg * (at_m - cm) ** 2
    return replace(ms, mass_kg=mass, cm_m=cm, iyy_kg_m2=iyy)


#: glass-fibre laminate (G10/FR4) of larger fins [kg/m^3]
FIN_DENSITY_KG_M3 = 1850.0


def with_fins(cfg: RocketConfig, span_m: float) -> RocketConfig:
    """``cfg`` with another fin span (the model's own geometry and aerodynamics take it from the
    fins' table: normal force, centre of pressure, drag); the fins' added mass (their area change
    times the file's thickness and :data:`FIN_DENSITY_KG_M3`) merged into ``[mass]`` at half the
    root chord behind the fins' leading edge.

    Parameters
    ----------
    cfg : RocketConfig
    span_m : float
        Fin span [m].

    Returns
    -------
    RocketConfig
    """
    if abs(span_m - cfg.fins.span_m) < 1e-9:
        return cfg
    fins = replace(cfg.fins, span_m=float(span_m))

    def area(f):
        return 0.5 * (f.root_chord_m + f.tip_chord_m) * f.span_m
    added = fins.count * (area(fins) - area(cfg.fins)) * fins.thickness_m * FIN_DENSITY_KG_M3
    return cfg.with_changes(fins=fins, mass=with_point_mass(cfg.mass, added, fins.position_m + 0.5 * fins.root_chord_m))


def changed_config(cfg: RocketConfig, c: Change) -> RocketConfig:
    """The rocket file of a change: motor, fins (:func:`with_fins`), plates (their added mass
    ``c.plate_added_kg`` at the plates), and the ballast, each a point mass merged into the
    airframe's ``[mass]`` (:func:`with_point_mass`).

    Parameters
    ----------
    cfg : RocketConfig
    c : Change

    Returns
    -------
    RocketConfig
    """
    out = cfg if Path(c.motor_file).resolve() == cfg.motor_path().resolve() else with_motor(cfg, c.motor_file, c.motor)
    if math.isfinite(c.fin_span_m):
        out = with_fins(out, c.fin_span_m)
    mass = with_point_mass(out.mass, c.plate_added_kg, out.air_brakes.position_m)
    mass = with_point_mass(mass, c.ballast_kg, c.ballast_position_m)
    return out.with_changes(mass=mass,
                            air_brakes=replace(out.air_brakes, width_m=c.plate_width_m, height_m=c.plate_height_m))


def write_rocket(cfg: RocketConfig, c: Change, out_path, note: str = "") -> RocketConfig:
    """Write the rocket file of a change (the file's own text and spreads kept, file references
    made absolute) and read it back.

    Parameters
    ----------
    cfg : RocketConfig
        The rocket the change is of (read from a file).
    c : Change
    out_path : str or Path
    note : str
        What the change is, for the file's head comment.

    Returns
    -------
    RocketConfig
        The written rocket, as :func:`~apogee_ctl.model.config.load_rocket` reads it.
    """
    import tomllib
    new = changed_config(cfg, c)
    data = tomllib.loads(Path(cfg.source).read_text())
    data["mass"].update(mass_kg=new.mass.mass_kg, cm_m=new.mass.cm_m, ixx_kg_m2=new.mass.ixx_kg_m2,
                        iyy_kg_m2=new.mass.iyy_kg_m2)
    data["air_brakes"].update(width_m=c.plate_width_m, height_m=c.plate_height_m)
    data["fins"].update(span_m=new.fins.span_m)
    if new.motor.file != cfg.motor.file:
        data["motor"] = {k: v for k, v in data["motor"].items()
                         if k in ("nozzle_position_m",)} | {"file": new.motor.file}
    absolute_paths(data, Path(cfg.source).parent)
    head = (f"# {toml_comment(cfg.name)} changed by apogee-ctl design: {toml_comment(note)}\n"
            f"# reachable share {100 * c.share:.1f} % of the search's flights\n")
    out = Path(out_path)
    tmp = out.with_name(out.name + ".part")
    tmp.write_text(head + dumps_toml(data))
    try:
        back = load_rocket(tmp)
    except ModelError:
        tmp.unlink(missing_ok=True)
        raise
    tmp.replace(out)
    return replace(back, source=str(out))


#: motors of the library considered beside the rocket's: total impulse within this factor of its [-]
IMPULSE_BAND = (0.7, 1.3)
#: most alternative motors flown through the whole search (the closest in impulse first)
MAX_MOTORS = 4


def fitting_motors(cfg: RocketConfig, max_motors: int = MAX_MOTORS) -> list:
    """Motors of the library (shipped and the user's) that fit the motor mount (no wider and no
    longer than the rocket's motor) with a total impulse within :data:`IMPULSE_BAND` of its, the
    most impulse per kilogram of lift-off mass first (the ideal speed at burnout scales with it:
    the motors that leave the most room for brakes and ballast).

    Parameters
    ----------
    cfg : RocketConfig
    max_motors : int
        Most motors returned besides the rocket's own.

    Returns
    -------
    list of LibraryMotor
    """
    own = build_motor(cfg)
    lo, hi = (f * own.total_impulse_Ns for f in IMPULSE_BAND)
    seen, out = {motor_key(own.eng.name)}, []
    for lm in library():
        e = lm.eng
        if motor_key(e.name) in seen or not (e.diameter_m <= own.eng.diameter_m + 1e-6 and e.length_m <= own.eng.length_m + 1e-6):
            continue
        if lo <= lm.total_impulse_Ns <= hi:
            seen.add(motor_key(e.name))
            out.append(lm)
    airframe = cfg.mass.mass_kg - (own.casing_mass_kg if cfg.mass.includes_motor_casing else 0.0)
    out.sort(key=lambda m: -m.total_impulse_Ns / (airframe + m.eng.total_mass_kg))
    return out[:max_motors]


def _needs_task(cfg, target, margins, ballasts, actuator, ballast_at, index, p):
    return index, flight_needs(worker_model(cfg), p, target, margins, ballasts, actuator, ballast_at_m=ballast_at)


def _envelope_task(cfg, ballast, k, actuator, ballast_at, index, p):
    return index, flight_envelope(worker_model(cfg), p, ballast, k, actuator, ballast_at_m=ballast_at)


def primed(cfg: RocketConfig) -> RocketConfig:
    """``cfg`` with its flight model built and its steps chosen in this process, for the worker
    processes to start from (forked, each inherits both: their first flight, the study runner's
    warm-up, then costs one flight instead of the step choice's ladder of reference flights; the
    search's own flights fly the envelopes' fixed steps).

    Parameters
    ----------
    cfg : RocketConfig

    Returns
    -------
    RocketConfig
        ``cfg`` itself.
    """
    try:
        step_choice_of(worker_model(cfg))
    except (SolverError, ModelError):     # a rocket whose nominal flight fails: each flight says why
        pass
    return cfg


def _map(task, shared, cfg, P, workers, warm=None):
    rows = [None] * len(P)
    with StudyRunner(1 if len(P) == 1 else workers, None, "design") as runner:
        for i, n in runner.map(task, shared, [(i, P[i]) for i in range(len(P))], cfg if warm is None else warm):
            rows[i] = n
    return rows


def _needs(cfg, P, opts, ballasts, workers, warm=None):
    return _map(_needs_task, (cfg, opts.target, opts.margins, tuple(ballasts), opts.actuator, opts.ballast_at_m), cfg, P,
                workers, warm)


def verify(cfg: RocketConfig, P, opts: DesignOptions, ballast_kg: float, brake_scale: float, workers=None,
           warm: RocketConfig | None = None):
    """Every flight flown again with the change: the envelopes and the verified share parts.

    Parameters
    ----------
    cfg : RocketConfig
    P : np.ndarray
        The dispersed flights' parameters [units of PARAMS].
    opts : DesignOptions
    ballast_kg, brake_scale : float
        The change [kg], [-].
    workers : int, optional
    warm : RocketConfig, optional
        The rocket the worker processes fly first (default ``cfg``; a :func:`primed` one costs one flight).

    Returns
    -------
    tuple
        ``(envelopes, (share, short_unbraked, brakes_too_weak, failed))``.
    """
    env = _map(_envelope_task, (cfg, ballast_kg, brake_scale, opts.actuator, opts.ballast_at_m), cfg, P, workers, warm)
    n, m, t = len(env), opts.margins, opts.target
    failed = sum(1 for e in env if e.error) / n
    short = sum(1 for e in env if not e.error and e.unbraked_m < t + m.top_m) / n
    weak = sum(1 for e in env if not e.error and e.unbraked_m >= t + m.top_m and e.full_brakes_m > t - m.bottom_m) / n
    return env, (1.0 - failed - short - weak, short, weak, failed)


def share_of(needs, ballast_kg: float, brake_scale: float) -> tuple[float, float, float, float]:
    """The reachable share of (``ballast_kg``, ``brake_scale``) read off the needs table (the
    smallest brake scale interpolated linearly in the ballast between the table's ballasts).

    Parameters
    ----------
    needs : list of FlightNeeds
    ballast_kg : float
        Ballast [kg].
    brake_scale : float
        Multiplier on the plates' drag area [-].

    Returns
    -------
    tuple of float
        ``(share, short_unbraked, brakes_too_weak, failed)`` [-].
    """
    t = _NeedsTable(needs)
    short, weak = t.counts(ballast_kg, np.array([brake_scale]))
    n = t.n
    return 1.0 - t.failed / n - short / n - int(weak[0]) / n, short / n, int(weak[0]) / n, t.failed / n


class _NeedsTable:
    """A needs table as arrays: per flight the largest ballast and the smallest brake scale at
    any ballast (linear through the first and last of the table's ballasts where all are finite,
    ``np.interp`` where some are not), counted for many brake scales at once."""

    def __init__(self, needs):
        self.n = len(needs)
        self.failed = sum(1 for x in needs if x.error)
        self.ok = [x for x in needs if not x.error]
        self.b_max = np.array([x.ballast_max_kg for x in self.ok], dtype=float)

    def scales(self, ballast_kg: float) -> np.ndarray:
        """The smallest brake scale of each flight that is not short at ``ballast_kg`` [-]."""
        out = []
        for x in self.ok:
            if ballast_kg > x.ballast_max_kg:
                continue
            ks = x.brake_scale
            if len(ks) == 1 or not all(math.isfinite(k) for k in ks):
                k = float(ks[0]) if len(ks) == 1 or not math.isfinite(ks[0]) else float(
                    np.interp(ballast_kg, x.ballasts_kg, np.array(ks, dtype=float)))
            else:
                b0, b1 = x.ballasts_kg[0], x.ballasts_kg[-1]
                k = float(ks[0] + (ks[-1] - ks[0]) * (ballast_kg - b0) / (b1 - b0))
            out.append(k)
        return np.array(out, dtype=float)

    def counts(self, ballast_kg: float, brake_scales: np.ndarray) -> tuple:
        """(flights short with the brakes shut, flights too weak at each of ``brake_scales``) [-]."""
        short = int(np.sum(ballast_kg > self.b_max))
        k = self.scales(ballast_kg)
        k = np.sort(k[~np.isnan(k)])            # a NaN scale is never above the plates
        weak = np.searchsorted(k, np.asarray(brake_scales, dtype=float), side="right")   # brake_scale < k_i
        return short, len(k) - weak


def _plates(cfg, scale, vary, delta_m):
    """(width, height) of one plate giving ``scale`` times the drag area: the width when it may
    change, else the height whose area times the plate law's coefficient
    (:func:`~apogee_ctl.model.aero.brake_plate_cd`, its boundary-layer term at ``delta_m`` [m])
    is ``scale`` times the file's."""
    ab = cfg.air_brakes
    if scale == 1.0 or "plate_width" in vary or "plate_height" not in vary:
        return ab.width_m * scale, ab.height_m

    def area(h):          # drag area per unit width, fully open [m]
        return h * float(aero.brake_plate_cd(1.0, 0.5 * math.pi, delta_m, h))
    goal = scale * area(ab.height_m)
    lo, hi = (ab.height_m, 20.0 * ab.height_m) if scale > 1 else (0.5 * delta_m, ab.height_m)
    h = find_crossing(lambda x: area(x) - goal, lo, hi, rising=True, ftol=1e-12, xtol=1e-9)
    return ab.width_m, float(h)


def _boundary_layer_m(needs) -> float:
    """The boundary layer at the plates when they open, at the median flight [m]."""
    return float(np.nanmedian([x.delta_open_m for x in needs if not x.error]))


def _change(cfg, model, env, opts, motor_name, motor_file, ballast, k, predicted, share_parts, delta_m) -> Change:
    ab = cfg.air_brakes
    w, h = _plates(cfg, k, opts.vary, delta_m)
    added = ballast + opts.plate_density_kg_m2 * ab.count * (w * h - ab.width_m * ab.height_m)
    size = abs(ballast) + opts.plate_density_kg_m2 * ab.count * abs(w * h - ab.width_m * ab.height_m)
    ok = [x for x in env if not x.error]
    U = np.array([x.unbraked_m for x in ok]) - opts.target
    qmax = max((x.q_open_pa for x in ok), default=math.nan)
    cd = aero.brake_plate_cd(ab.cd0, model.brake_angle_max_rad, delta_m, h)
    liftoff = float(mass_properties(model.cfg, model.motor, 0.0).mass) + ballast
    share, short, weak, failed = share_parts
    at = opts.ballast_at_m if opts.ballast_at_m is not None else ballast_position_m(model)
    return Change(motor_name, str(motor_file), float(ballast), float(at), float(k), float(w), float(h), float(share),
                  float(predicted),
                  float(short), float(weak), float(failed), float(added), float(size), liftoff,
                  float(np.percentile(U, 1)) if U.size else math.nan, float(np.median(U)) if U.size else math.nan,
                  float(qmax * w * h * float(cd)))


def _best(needs, opts, b_lo, b_hi):
    """The cheapest (ballast, brake scale) the table says reaches the share, or None."""
    best = None
    ballasts = np.unique(np.concatenate([np.linspace(b_lo, b_hi, 41), [0.0]])) if "ballast" in opts.vary else [0.0]
    ks = np.exp(np.linspace(math.log(K_RANGE[0]), math.log(K_RANGE[1]), 241))
    plates = {"plate_width", "plate_height"} & set(opts.vary)
    if not plates:
        ks = np.array([1.0])
    table = _NeedsTable(needs)
    n = table.n
    for b in ballasts:
        if b < 0 and not opts.lighter:
            continue
        short, weak = table.counts(b, ks)
        for k, w in zip(ks, weak):
            s = 1.0 - table.failed / n - short / n - int(w) / n
            if s >= opts.reachable:
                size = abs(b) + abs(k - 1.0)          # ranked again on the mass of the change below
                if best is None or size < best[2]:
                    best = (float(b), float(k), size, s)
                break
    return best


def _evaluate(cfg, P, opts, workers, motor_file, warm):
    """Needs table of one motor, the rocket as it is, and its best change verified (or None)."""
    model = worker_model(cfg)
    step = opts.ballast_step_kg if opts.ballast_step_kg is not None else 0.05 * cfg.mass.mass_kg
    ballasts = (0.0, step) if "ballast" in opts.vary else (0.0,)
    needs = _needs(cfg, P, opts, ballasts, workers, warm)
    ok = [x for x in needs if not x.error]
    finite_b = [x.ballast_max_kg for x in ok if np.isfinite(x.ballast_max_kg)]
    b_hi = max(step, float(np.percentile(finite_b, 50))) if finite_b else step
    b_lo = -0.1 * cfg.mass.mass_kg if opts.lighter else 0.0
    delta = _boundary_layer_m(needs) if ok else 0.0
    name = model.motor.eng.name
    now_parts = share_of(needs, 0.0, 1.0)
    now = _change(cfg, model, needs, opts, name, motor_file, 0.0, 1.0, now_parts[0], now_parts, delta)
    best = _best(needs, opts, b_lo, b_hi)
    if best is None:
        return needs, now, None
    b, k, _, predicted = best
    for _ in range(4):             # the table interpolates in the ballast: verified, widened until it holds
        env, parts = verify(cfg, P, opts, b, k, workers, warm)
        if parts[0] >= opts.reachable or k >= K_RANGE[1] or not ({"plate_width", "plate_height"} & set(opts.vary)):
            break
        k = min(k * 1.05, K_RANGE[1])
    if parts[0] < opts.reachable:
        return needs, now, None
    return needs, now, _change(cfg, model, env, opts, name, motor_file, b, k, predicted, parts, delta)


def search(rocket: RocketConfig, opts: DesignOptions = DesignOptions(), workers: int | None = None) -> DesignResult:
    """The smallest change of ``opts.vary`` that makes ``opts.reachable`` of the dispersed flights
    reachable, on the file's motor and (with ``motor`` in ``opts.vary``) on each fitting motor.

    Parameters
    ----------
    rocket : RocketConfig
        A rocket with air brakes.
    opts : DesignOptions
    workers : int, optional
        Local processes (default the CPU count).

    Returns
    -------
    DesignResult

    Raises
    ------
    ModelError
        A rocket without air brakes, an unknown design variable, a share outside (0, 1].
    """
    t0 = time.perf_counter()
    cfg = rocket
    if cfg.air_brakes is None:
        raise ModelError(str(cfg.source), "air_brakes", "the design search needs a rocket with [air_brakes]")
    bad = [v for v in opts.vary if v not in VARIABLES]
    if bad:
        raise ModelError("command line", "--vary", f"expected some of {', '.join(VARIABLES)}, found {', '.join(bad)}")
    if not 0.0 < opts.reachable <= 1.0:
        raise ModelError("command line", "--reachable", f"expected a share in (0, 1], found {opts.reachable:g}")
    if "max_angle" in opts.vary:
        raise ModelError("command line", "--vary", "max_angle: not searched (the servo's travel is the rocket's; "
                                                   "give a rocket file with another max_angle_deg to compare)")
    preset = load_preset(opts.preset) if isinstance(opts.preset, str) else opts.preset
    model = worker_model(primed(cfg))
    P = dispersed_samples(model, opts.runs, opts.seed, preset)
    P[:, _NAMES.index("turbulence")] = 0.0     # no gust field in the search's flights: see design.envelope
    needs, now, rec = _evaluate(cfg, P, opts, workers, cfg.motor_path(), cfg)
    curve = tuple((float(k), float(share_of(needs, 0.0, k)[0])) for k in (0.5, 0.75, 1.0, 1.25, 1.5, 2.0, 3.0, 4.0))
    motors = []
    notes = []
    if "motor" in opts.vary:
        motors.append(rec or now)
        for lm in fitting_motors(cfg):
            try:
                mcfg = with_motor(cfg, lm.path, lm.eng.name)
                mmodel = worker_model(mcfg)
                Pm = dispersed_samples(mmodel, opts.runs, opts.seed, preset)
                Pm[:, _NAMES.index("turbulence")] = 0.0
                _, m_now, m_rec = _evaluate(mcfg, Pm, opts, workers, lm.path, cfg)
                motors.append(m_rec or m_now)
            except (ModelError, SolverError) as exc:
                notes.append(f"{lm.eng.name} ({lm.path.name}): {str(exc).splitlines()[0]}")
        motors.sort(key=lambda c: (c.share < opts.reachable, c.size_kg if c.share >= opts.reachable else -c.share))
    return DesignResult(cfg.name, opts, now, rec, tuple(motors), curve, time.perf_counter() - t0, tuple(notes),
                        tuple(x.unbraked_m for x in needs), tuple(x.full_brakes_m for x in needs))
