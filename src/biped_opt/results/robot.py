"""The robot of a result: a record that reloads anywhere, and the reload itself.

``result.json`` keeps under ``robot_record`` how the robot was loaded: its source (``builtin``,
``example-robot-data`` or ``file``), the name to look it up by (built-in and example-robot-data
robots), the absolute URDF path, the SHA-256 of the URDF file, and the feet, joint pairs and
sagittal reduction and loop lever scale that :func:`biped_opt.load_robot` was given (explicitly
or by default), so
that ``biped-opt play`` rebuilds the same model from any working directory.  For a user URDF
the result folder also holds a copy, ``robot.urdf``, used when the original file is gone.
"""

from __future__ import annotations

import hashlib
import warnings
from pathlib import Path
from typing import Any

from biped_opt.errors import ResultFileError, RobotNotFoundError
from biped_opt.model.loader import load_robot
from biped_opt.model.resources import resolve_robot
from biped_opt.model.robot import FootSpec, Robot
from biped_opt.model.robot_spec import robot_arguments
from biped_opt.results.files import ROBOT_COPY
from biped_opt.vocabulary import Actuation


class RobotChangedWarning(UserWarning):
    """The URDF of a result's robot differs from the one the result was solved with."""


def file_sha256(path: Path) -> str:
    """Hex SHA-256 digest of a file's bytes."""
    return hashlib.sha256(Path(path).read_bytes()).hexdigest()


def robot_record(robot: Robot) -> dict[str, Any]:
    """The JSON-able record of how ``robot`` was loaded (see the module docstring)."""
    path = Path(robot.urdf_path).resolve() if robot.urdf_path is not None else None
    sym = robot.symmetry
    return {
        "name": robot.name,
        "source": robot.source or "file",
        "lookup": path.stem if path is not None and robot.source != "file" else None,
        "urdf": str(path) if path is not None else None,
        "sha256": file_sha256(path) if path is not None and path.is_file() else None,
        "feet": [
            {"side": f.name, "frame": f.frame, "heel": f.heel, "toe": f.toe} for f in robot.feet
        ],
        "pairs": [list(p) for p in sym.joint_pairs] + [[c, c] for c in sym.central_joints],
        "sagittal_reduction": bool(robot.locked_joints),
        "loop_lever_scale": float(robot.loop_lever_scale),
    }


def _load_arguments(record: dict[str, Any]) -> dict[str, Any]:

    feet = record.get("feet") or None
    pairs = record.get("pairs") or None
    return {
        "feet": [FootSpec(f["side"], f["frame"], f.get("heel"), f.get("toe")) for f in feet]
        if feet
        else None,
        "joint_pairs": [tuple(p) for p in pairs] if pairs else None,
        "sagittal_reduction": bool(record.get("sagittal_reduction")),
        "loop_lever_scale": float(record.get("loop_lever_scale", 1.0)),
        # a viewer needs the kinematics only; the inertia symmetry was checked at solve time
        "mirrored_inertia": False,
    }


def _urdf_of(record: dict[str, Any], folder: Path) -> tuple[str | Path, Path | None]:
    """(source for load_robot, file whose hash is compared) of a record."""
    urdf = Path(record["urdf"]) if record.get("urdf") else None
    if record.get("source") in ("builtin", "example-robot-data") and record.get("lookup"):
        try:
            path, _ = resolve_robot(record["lookup"])
            return record["lookup"], path
        except RobotNotFoundError:
            pass
    if urdf is not None and urdf.is_file():
        return urdf, urdf
    copy = folder / ROBOT_COPY
    if copy.is_file():
        warnings.warn(
            f"the robot's URDF {str(urdf)!r} is gone; using the copy saved with the result, "
            f"{copy} (meshes next to the original file are not found from there)",
            RobotChangedWarning,
            stacklevel=3,
        )
        return copy, copy
    raise RobotNotFoundError(
        f"the result in {folder} was solved with the URDF {str(urdf)!r}, which no longer "
        f"exists, and the folder holds no {ROBOT_COPY} copy; restore the file"
    )


def load_result_robot(meta: dict[str, Any], folder: str | Path) -> Robot:
    """The robot of a saved result, from its ``robot_record`` (or older fields).

    Warns (:class:`RobotChangedWarning`) when the URDF's SHA-256 differs from the recorded one.
    """

    folder = Path(folder)
    record = meta.get("robot_record")
    if not isinstance(record, dict):
        return _load_legacy(meta)
    source, hashed = _urdf_of(record, folder)
    expected = record.get("sha256")
    if expected and hashed is not None and file_sha256(hashed) != expected:
        warnings.warn(
            f"the URDF {hashed} has changed since this result was solved (SHA-256 "
            f"{file_sha256(hashed)[:12]}..., recorded {expected[:12]}...); the playback may "
            "not match the solved gait",
            RobotChangedWarning,
            stacklevel=2,
        )
    return load_robot(source, **_load_arguments(record))


def _load_legacy(meta: dict[str, Any]) -> Robot:
    """Results written before robot records: the CLI's robot_args, else the robot's name."""

    args = meta.get("robot_args")
    if isinstance(args, dict) and args.get("robot"):
        return load_robot(
            args["robot"],
            **robot_arguments(args.get("foot"), args.get("pair"), args.get("sagittal")),
        )
    name = meta.get("robot")
    if meta.get("robot_source") in ("builtin", "example-robot-data") and isinstance(name, str):
        return load_robot(name)
    raise ResultFileError(
        f"this result records no loadable robot (robot {name!r}, source "
        f"{meta.get('robot_source')!r}); solve it again with this version of biped_opt"
    )


def check_warm_start(
    meta: dict[str, Any], robot: Robot, where: str, actuation: str | None = None
) -> None:
    """A warm-start result must come from a robot of the same state layout (and, when
    ``actuation`` is given, the same actuation: rigid and soft states differ)."""
    same = (
        int(meta["nq"]) == robot.nq
        and int(meta["nv"]) == robot.nv
        and list(meta.get("actuated_joints") or robot.actuated_joints)
        == list(robot.actuated_joints)
    )
    if not same:
        raise ResultFileError(
            f"warm start {where}: solved for robot {meta.get('robot')!r} (nq={meta['nq']}, "
            f"actuated {meta.get('actuated_joints')}), but this robot {robot.name!r} has "
            f"nq={robot.nq}, actuated {list(robot.actuated_joints)}; give a result of the same "
            "robot"
        )
    if actuation is not None and Actuation.parse(meta["actuation"]) is not Actuation.parse(
        actuation
    ):
        raise ResultFileError(
            f"warm start {where}: a {meta['actuation']} result cannot seed a {actuation} solve "
            f"(their states differ); give a {actuation} result, or none (a soft solve is then "
            "seeded by the rigid gait of the same stride)"
        )
