"""A folder of solved gaits as a library of warm starts.

Any folder that holds result folders (at any depth, through symbolic links too) is a library:
a study folder (its ``results/<case id>/`` and the multi-start's ``starts/`` folders, its
sensitivity variants), a folder of ``biped-opt solve`` outputs or of links to chosen results, or
a single result folder.  :func:`nearest_result` picks
the gait a new solve should start from; only ``result.json`` files are read to choose it.

The choice, in order of precedence:

1. the same robot state layout (:func:`~biped_opt.results.robot.check_warm_start`), the same
   gait and a converged status: anything else is not a candidate;
2. the same actuation before the other one (a rigid result seeds a soft solve and the other way
   round through :func:`~biped_opt.gaits.guess.lift_across_actuations`, but a start of the same
   actuation carries its motor states and stiffness);
3. a verified result before an unverified one;
4. the nearest point: ``|v - v_0| / 0.05 + |f_h - f_h0| / 0.01``, one step of the paper's grid
   in speed [m/s] or clearance [m] each counting 1;
5. the lower Cost of Transport (several starts of the same case).
"""

from __future__ import annotations

import math
import os
from dataclasses import dataclass
from pathlib import Path

from biped_opt.errors import BipedOptError, ResultFileError
from biped_opt.model.robot import Robot
from biped_opt.results.fields import opt_float
from biped_opt.results.files import RESULT_JSON, RESULT_NPZ, read_json
from biped_opt.results.gait_result import verified_record
from biped_opt.results.robot import check_warm_start
from biped_opt.vocabulary import Actuation, Gait, is_converged

__all__ = ["LibraryEntry", "SPEED_STEP", "CLEARANCE_STEP", "library_entries", "nearest_result"]

SPEED_STEP = 0.05
"""Speed difference [m/s] that counts as one step of the distance (the paper's grid step)."""
CLEARANCE_STEP = 0.01
"""Clearance difference [m] that counts as one step of the distance (the paper's grid step)."""


@dataclass(frozen=True)
class LibraryEntry:
    """One converged result of a library, as read from its ``result.json``.

    Attributes:
        folder: the result folder.
        gait, actuation: as solved.
        speed: forward speed [m/s]; clearance: swing-foot clearance f_h [m].
        cot: Cost of Transport of eq. (7) [N m s] (None when not recorded).
        verified: every verification check passed (False when the check did not run).
    """

    folder: Path
    gait: Gait
    actuation: Actuation
    speed: float
    clearance: float
    cot: float | None
    verified: bool

    def distance(self, speed: float, clearance: float) -> float:
        """Grid steps from (``speed`` [m/s], ``clearance`` [m]) to this entry [-]."""
        return (
            abs(self.speed - speed) / SPEED_STEP + abs(self.clearance - clearance) / CLEARANCE_STEP
        )

    def describe(self) -> str:
        """One line: folder, gait, actuation, speed and clearance."""
        return (
            f"{self.folder} ({self.gait.value} {self.actuation.value} at {self.speed:g} m/s, "
            f"f_h = {self.clearance:g} m)"
        )


def library_entries(root: str | Path, robot: Robot | None = None) -> list[LibraryEntry]:
    """Every converged result under ``root`` (``root`` itself included), sorted by path.

    Results that cannot be read, did not converge or (when ``robot`` is given) were solved for
    another state layout are left out.  Raises ResultFileError when ``root`` is not a folder.
    """
    root = Path(root).expanduser()
    if not root.is_dir():
        raise ResultFileError(
            f"{str(root)!r} is not a folder; give a result folder or a folder of results "
            "(a study folder, a folder of `biped-opt solve` outputs)"
        )
    entries = []
    for path in sorted(_result_files(root)):
        if not (path.parent / RESULT_NPZ).is_file():
            continue
        entry = _entry(path, robot)
        if entry is not None:
            entries.append(entry)
    return entries


def _result_files(root: Path) -> list[Path]:
    """Every ``result.json`` under ``root``, symbolic links to folders followed (a library may
    be a folder of links to the results it should offer), each real folder once."""
    found, seen = [], set()
    for folder, dirs, files in os.walk(root, followlinks=True):
        real = os.path.realpath(folder)
        if real in seen:  # a link back up the tree, or a second link to the same folder
            dirs.clear()
            continue
        seen.add(real)
        dirs.sort()  # the first of several links to one folder is the first by name
        if RESULT_JSON in files:
            found.append(Path(folder) / RESULT_JSON)
    return found


def nearest_result(
    root: str | Path,
    robot: Robot,
    gait: Gait | str,
    actuation: Actuation | str,
    speed: float,
    clearance: float,
) -> LibraryEntry:
    """The result under ``root`` a solve of (gait, actuation, speed [m/s], clearance [m]) of
    ``robot`` should start from (the module docstring gives the rule).

    Raises ResultFileError naming what the library holds when no result qualifies.
    """
    gait, actuation = Gait.parse(gait, "gait"), Actuation.parse(actuation, "actuation")
    usable = [e for e in library_entries(root, robot) if e.gait is gait]
    if not usable:
        everything = library_entries(root)  # for the message only
        held = sorted({f"{e.gait.value} {e.actuation.value}" for e in everything})
        raise ResultFileError(
            f"no converged {gait.value} result of robot {robot.name!r} under {root}; "
            f"it holds {len(everything)} converged result(s)"
            + (f" ({', '.join(held)}, of this robot or another)" if held else "")
            + "; solve without --warm-start or give another folder"
        )
    return min(
        usable,
        key=lambda e: (
            e.actuation is not actuation,
            not e.verified,
            round(e.distance(speed, clearance), 9),
            math.inf if e.cot is None else e.cot,
            str(e.folder),
        ),
    )


def _entry(path: Path, robot: Robot | None) -> LibraryEntry | None:
    """The entry of one result.json, or None when it is unreadable or not a candidate."""
    try:
        meta = read_json(path)
        if not is_converged(meta.get("status")):
            return None
        if robot is not None:
            check_warm_start(meta, robot, str(path.parent))
        return LibraryEntry(
            folder=path.parent,
            gait=Gait.parse(meta["gait"], "gait"),
            actuation=Actuation.parse(meta["actuation"], "actuation"),
            speed=float(meta["speed"]),
            clearance=float(meta["clearance"]),
            cot=opt_float(meta, "cot"),
            verified=bool(verified_record(meta)),
        )
    except (BipedOptError, KeyError, TypeError, ValueError):
        return None
