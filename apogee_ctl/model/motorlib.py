"""The motors the toolkit knows: the shipped library (``models/motors/``, RASP ``.eng`` and RockSim
``.rse`` files, one motor or many per file) and the user's folders (``$APOGEE_CTL_MOTORS``, folders
separated by the path separator ``:``, or a rocket file's ``[motor] file`` naming a folder).

A designation is matched across manufacturers' spellings with
:func:`~apogee_ctl.model.motor.motor_key` (``H669N``, ``AeroTech_H669N``, ``H669N-14A``); where
several makers sell one designation (``C6``: Estes, Quest, Apogee) the design's manufacturer picks.
"""
from __future__ import annotations

import os
from dataclasses import dataclass
from pathlib import Path

from apogee_ctl.errors import ModelError
from .motor import EngFile, folder_motors, motor_key
from .shipped import models_dir

__all__ = ["ENV_FOLDERS", "LibraryMotor", "user_folders", "library", "find_motor",
           "impulse_class", "maker_key"]

ENV_FOLDERS = "APOGEE_CTL_MOTORS"   #: environment variable naming the user's motor folders

_MAKER_ALIASES = {"AT": "AEROTECH", "AEROTECH": "AEROTECH", "CTI": "CESARONI", "CESARONI": "CESARONI",
                  "CESARONITECHNOLOGY": "CESARONI", "ES": "ESTES", "ESTES": "ESTES", "QU": "QUEST",
                  "QUEST": "QUEST", "AP": "APOGEE", "APOGEE": "APOGEE", "AMW": "AMW", "AW": "AMW",
                  "ANIMALMOTORWORKS": "AMW", "LOKI": "LOKI", "LOKIRESEARCH": "LOKI", "PML": "PML"}


@dataclass(frozen=True)
class LibraryMotor:
    """One motor of the library: the file holding it, its curve, and whether it was shipped."""

    path: Path
    eng: EngFile
    shipped: bool

    @property
    def total_impulse_Ns(self) -> float:
        """Total impulse of the curve [N s] (trapezoids)."""
        t, f = self.eng.time_s, self.eng.thrust_N
        return float(sum(0.5 * (a + b) * (tb - ta) for a, b, ta, tb in zip(f, f[1:], t, t[1:])))

    @property
    def burn_time_s(self) -> float:
        """Time of the last point with thrust [s]."""
        t, f = self.eng.time_s, self.eng.thrust_N
        return float(max((ti for ti, fi in zip(t, f) if fi > 0), default=t[-1]))

    @property
    def key(self) -> str:
        """The designation as :func:`~apogee_ctl.model.motor.motor_key` reduces it."""
        return motor_key(self.eng.name)


def maker_key(name: str) -> str:
    """A manufacturer's name or RASP code as one spelling (``AT``, ``AeroTech`` -> ``AEROTECH``).

    Parameters
    ----------
    name : str
        Manufacturer as written (RASP header code or OpenRocket's name).

    Returns
    -------
    str
        Upper case, without spaces and punctuation, aliases joined.
    """
    n = "".join(c for c in name.upper() if c.isalnum())
    return _MAKER_ALIASES.get(n, n)


def impulse_class(total_impulse_Ns: float) -> str:
    """The NAR/TRA impulse class of a total impulse [N s]: A up to 2.5 N s, doubling per letter.

    Parameters
    ----------
    total_impulse_Ns : float
        Total impulse [N s].

    Returns
    -------
    str
        ``"1/4A"``, ``"1/2A"``, ``"A"`` ... ``"O"``, or ``"beyond O"``.
    """
    if total_impulse_Ns <= 0.625:
        return "1/4A"
    if total_impulse_Ns <= 1.25:
        return "1/2A"
    upper = 2.5
    for letter in "ABCDEFGHIJKLMNO":
        if total_impulse_Ns <= upper * (1 + 1e-9):
            return letter
        upper *= 2
    return "beyond O"


def user_folders(extra=()) -> list[Path]:
    """The user's motor folders: ``extra`` then ``$APOGEE_CTL_MOTORS``; each must be a folder.

    Parameters
    ----------
    extra : iterable of str or Path
        Folders given on the command line or in a rocket file.

    Returns
    -------
    list of Path

    Raises
    ------
    ModelError
        A named folder that does not exist or is not a folder.
    """
    out = [Path(p).expanduser() for p in extra]
    env = os.environ.get(ENV_FOLDERS, "")
    out += [Path(p).expanduser() for p in env.split(os.pathsep) if p.strip()]
    for p in out:
        if not p.is_dir():
            raise ModelError(str(p), ENV_FOLDERS if str(p) in env else "motor folder", "not a folder of motor files")
    return out


def library(folders=(), shipped: bool = True, notes: list | None = None) -> list[LibraryMotor]:
    """Every motor of the shipped library (``shipped``) and of the user's ``folders`` (with
    ``$APOGEE_CTL_MOTORS``); the user's first, so theirs wins a designation both hold.

    Parameters
    ----------
    folders : iterable of str or Path
        The user's folders.
    shipped : bool
        Include the shipped motors.
    notes : list, optional
        Receives one line per file, or motor of a file of many, that could not be read and is left
        out (four of the 889 motors of OpenRocket's ``RASAero_Motors.eng`` repeat a time).

    Returns
    -------
    list of LibraryMotor
    """
    out, notes = [], [] if notes is None else notes
    for folder in user_folders(folders):
        out += [LibraryMotor(p, e, False) for p, e in folder_motors(folder, notes=notes)]
    if shipped:
        out += [LibraryMotor(p, e, True) for p, e in folder_motors(models_dir() / "motors", notes=notes)]
    return out


def find_motor(designation: str, manufacturer: str = "", motors=None) -> LibraryMotor:
    """The library's motor of ``designation`` (spellings as :func:`~apogee_ctl.model.motor.motor_key`),
    the ``manufacturer``'s where several makers have it.

    Parameters
    ----------
    designation : str
        E.g. ``H669N`` or ``AeroTech_H669N-14A``.
    manufacturer : str
        E.g. ``AeroTech`` or ``AT``; may be empty.
    motors : list of LibraryMotor, optional
        Where to look (default :func:`library`).

    Returns
    -------
    LibraryMotor

    Raises
    ------
    ModelError
        No motor of that designation, or several makers' and none the given one's.
    """
    motors = library() if motors is None else motors
    want = motor_key(designation)
    hits = [m for m in motors if m.key == want]
    if not hits:
        near = sorted({m.eng.name for m in motors if m.key[:1] == want[:1]})[:10]
        raise ModelError("motor", repr(designation), f"not among the {len(motors)} motors of the library"
                         + (f" (class {want[:1]}: {', '.join(near)})" if near else "")
                         + f"; give its file with --motor FILE.eng or a folder in ${ENV_FOLDERS}")
    makers = {maker_key(m.eng.manufacturer) for m in hits}
    if len(makers) > 1:
        mine = [m for m in hits if maker_key(m.eng.manufacturer) == maker_key(manufacturer)]
        if not mine:
            raise ModelError("motor", repr(designation), f"made by {', '.join(sorted(makers))}; the design names "
                             f"{manufacturer or 'no manufacturer'}: give the file with --motor FILE.eng")
        return mine[0]
    return hits[0]
