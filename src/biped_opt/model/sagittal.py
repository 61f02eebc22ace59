"""The plane of motion of a robot: joint axes in the world, rotation into x–z, sagittal reduction.

A planar model moves in the world's x–z plane: every revolute axis is parallel to y and every
prismatic axis perpendicular to it.  A robot whose revolute axes share another common direction
``n`` is rotated so that ``n -> y``; a 3D robot is reduced by locking every joint that leaves the
plane (and every passive joint that is not in a kinematic loop).
"""

from __future__ import annotations

import math
from pathlib import Path

import numpy as np
import pinocchio as pin

from biped_opt.errors import RobotDescriptionError
from biped_opt.model.planar import BASE_JOINTS
from biped_opt.model.urdf_extensions import ConstraintElement, UrdfDescription

_REVOLUTE = ("JointModelRX", "JointModelRY", "JointModelRZ", "JointModelRevoluteUnaligned")
_PRISMATIC = ("JointModelPX", "JointModelPY", "JointModelPZ", "JointModelPrismaticUnaligned")
Y_AXIS = np.array([0.0, 1.0, 0.0])
"""Normal of the plane of motion (world y)."""
PARALLEL_TOL = 1e-6
"""Tolerance [-] on the cross (dot) product of unit axes counted as parallel (perpendicular)."""

JointAxes = dict[str, tuple[str, np.ndarray]]
"""Per 1-DoF joint name: ("revolute" | "prismatic" | Pinocchio shortname, unit world axis)."""


def world_axes(model: pin.Model, q: np.ndarray) -> JointAxes:
    """Per 1-DoF joint: ("revolute" | "prismatic" | shortname, unit world axis) at q."""
    data = model.createData()
    pin.computeJointJacobians(model, data, q)
    out = {}
    for jid in range(1, model.njoints):
        joint = model.joints[jid]
        short = joint.shortname()
        name = model.names[jid]
        if joint.nv != 1:
            out[name] = (short, np.zeros(3))
            continue
        J = pin.getJointJacobian(model, data, jid, pin.LOCAL_WORLD_ALIGNED)[:, joint.idx_v]
        if short in _REVOLUTE:
            out[name] = ("revolute", J[3:] / np.linalg.norm(J[3:]))
        elif short in _PRISMATIC:
            out[name] = ("prismatic", J[:3] / np.linalg.norm(J[:3]))
        else:
            out[name] = (short, np.zeros(3))
    return out


def in_plane(kind: str, axis: np.ndarray, normal: np.ndarray = Y_AXIS) -> bool:
    """Whether a ``kind`` joint with world ``axis`` keeps the robot in the plane of ``normal``."""
    if kind == "revolute":
        return bool(np.linalg.norm(np.cross(axis, normal)) < PARALLEL_TOL)
    if kind == "prismatic":
        return bool(abs(float(np.dot(axis, normal))) < PARALLEL_TOL)
    return False


def plane_rotation(axes: JointAxes) -> tuple[np.ndarray | None, list[tuple[str, np.ndarray, str]]]:
    """Rotation that brings the robot's plane normal to y (None if already y), joints off-plane.

    If some revolute axis is parallel to y, the normal is y; otherwise, if every revolute axis
    is parallel to one direction n, the robot is planar about n and is rotated so that n -> y.
    """
    revolute = [a for k, a in axes.values() if k == "revolute"]
    normal = Y_AXIS
    if revolute and not any(in_plane("revolute", a) for a in revolute):
        normal = revolute[0]
    off = [(n, a, k) for n, (k, a) in axes.items() if not in_plane(k, a, normal)]
    if off or np.linalg.norm(np.cross(normal, Y_AXIS)) < PARALLEL_TOL:
        if off:
            off = [(n, a, k) for n, (k, a) in axes.items() if not in_plane(k, a, Y_AXIS)]
        return None, off
    return rotation_to_y(normal), []


def rotation_to_y(n: np.ndarray) -> np.ndarray:
    """The smallest rotation R with R n = y (Rodrigues)."""
    n = n / np.linalg.norm(n)
    v = np.cross(n, Y_AXIS)
    s, c = np.linalg.norm(v), float(np.dot(n, Y_AXIS))
    if s < 1e-12:
        return np.eye(3) if c > 0 else np.diag([1.0, 1.0, 1.0])  # n = -y is fine as it is
    K = np.array([[0, -v[2], v[1]], [v[2], 0, -v[0]], [-v[1], v[0], 0]]) / s
    angle = math.atan2(s, c)
    return np.eye(3) + math.sin(angle) * K + (1 - math.cos(angle)) * K @ K


def require_in_plane(path: Path, out_of_plane: list[tuple[str, np.ndarray, str]]) -> None:
    """Raise when joints leave the x–z plane of a robot loaded without sagittal reduction."""
    if not out_of_plane:
        return
    name, axis, jtype = out_of_plane[0]
    raise RobotDescriptionError(
        f"{path}: {jtype} joint {name!r} has world axis {np.round(axis, 4).tolist()} at the "
        "reference configuration, which does not keep the robot in the sagittal plane x–z "
        "(valid: revolute axes parallel to y, prismatic axes perpendicular to y; "
        f"{len(out_of_plane)} joint(s) violate this: {[o[0] for o in out_of_plane][:10]}); "
        "for a 3D robot load it with sagittal_reduction=True to lock these joints"
    )


def loop_joints(model: pin.Model, constraints: list[ConstraintElement]) -> set[str]:
    """Names of the joints on the tree path between the two links of each loop closure."""
    out: set[str] = set()
    for c in constraints:
        chains = []
        for link in (c.parent_link, c.child_link):
            if not model.existBodyName(link):
                continue
            j, chain = model.frames[model.getBodyId(link)].parentJoint, []
            while j > 0:
                chain.append(j)
                j = model.parents[j]
            chains.append(chain)
        if len(chains) == 2:
            out.update(model.names[j] for j in set(chains[0]) ^ set(chains[1]))
    return out


def sagittal_locked_joints(full: pin.Model, q_full: np.ndarray, desc: UrdfDescription) -> list[str]:
    """Joints a sagittal reduction locks: those leaving the plane, and the passive joints that are
    not in a kinematic loop (fingers, mimic joints: they would be unactuated free DoFs)."""
    full_axes = world_axes(full, q_full)
    in_loops = loop_joints(full, desc.constraints)
    actuated_names = (
        {a.joint for a in desc.actuators}
        if desc.actuators
        else {
            full.names[j]
            for j in range(1, full.njoints)
            if full.effortLimit[full.joints[j].idx_v : full.joints[j].idx_v + 1].sum() > 0
        }
    )
    locked: list[str] = []
    for jid in range(1, full.njoints):
        name = full.names[jid]
        if name in BASE_JOINTS:
            continue
        kind_j, axis = full_axes[name]
        passive_free = name not in actuated_names and name not in in_loops
        if not in_plane(kind_j, axis) or passive_free:
            locked.append(name)
    return locked


def check_planar_model(model: pin.Model, path: Path, reduced: bool, locked: list[str]) -> JointAxes:
    """Check that the final model has 1-DoF joints only, all in the x–z plane; its world axes."""
    for j in range(1, model.njoints):
        if model.joints[j].nq != 1 or model.joints[j].nv != 1:
            raise RobotDescriptionError(
                f"{path}: joint {model.names[j]!r} ({model.joints[j].shortname()}) has "
                f"{model.joints[j].nq} coordinates; a planar model needs 1-DoF joints only"
            )
    if reduced and model.njoints - 1 == len(BASE_JOINTS):
        raise RobotDescriptionError(
            f"{path}: no joint moves in the sagittal plane x–z (all {len(locked)} were locked)"
        )
    axes = world_axes(model, pin.neutral(model))
    bad = [(n, a, k) for n, (k, a) in axes.items() if not in_plane(k, a)]
    if bad:  # cannot happen after the checks above, kept as a guard against new joint kinds
        raise RobotDescriptionError(f"{path}: joints {[b[0] for b in bad]} leave the x–z plane")
    return axes
