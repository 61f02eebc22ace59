"""The standing reference configuration of a loaded robot: loops closed, soles on the ground."""

from __future__ import annotations

from pathlib import Path

import numpy as np
import pinocchio as pin

from biped_opt.errors import RobotDescriptionError
from biped_opt.model.planar import frame_planar_jacobian, frame_planar_pose
from biped_opt.model.robot import Robot
from biped_opt.vocabulary import FootKind

_MAX_STEPS = 100
_TOL = 1e-12  # [m, rad]


def reference_vector(model: pin.Model, reference: dict[str, float]) -> np.ndarray:
    """The neutral configuration with the 1-coordinate joints of ``reference`` set [rad | m]."""
    q = pin.neutral(model)
    for name, value in reference.items():
        if model.existJointName(name):
            jid = model.getJointId(name)
            if model.joints[jid].nq == 1:
                q[model.joints[jid].idx_q] = value
    return q


def standing_residual(robot: Robot, data: pin.Data, q: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """Residual and its Jacobian (w.r.t. v) of the standing conditions at q: loop gaps (x, z)
    [m], then per foot its height z [m] and, for a flat foot, its pitch [rad]."""
    model = robot.model
    rows, jac = [], []
    for loop in robot.loops:
        a = frame_planar_pose(model, data, q, loop.frame_a)
        b = frame_planar_pose(model, data, q, loop.frame_b)
        rows.append(b[:2] - a[:2])
        ja = frame_planar_jacobian(model, data, q, loop.frame_a)
        jb = frame_planar_jacobian(model, data, q, loop.frame_b)
        jac.append((jb - ja)[:2])
    for foot in robot.feet:
        p = frame_planar_pose(model, data, q, foot.frame)
        J = frame_planar_jacobian(model, data, q, foot.frame)
        if foot.kind == FootKind.FLAT:
            rows.append(np.array([p[1], p[2]]))
            jac.append(J[1:3])
        else:
            rows.append(np.array([p[1]]))
            jac.append(J[1:2])
    if not rows:
        return np.zeros(0), np.zeros((0, model.nv))
    return np.concatenate(rows), np.vstack(jac)


def solve_reference(robot: Robot, reference: dict[str, float], path: Path) -> np.ndarray:
    """Gauss-Newton on loops + feet on the ground (z = 0, flat soles), base pitch fixed at 0.

    First only the base height and the passive joints move; if that cannot close every residual,
    every joint but base_x and base_pitch moves (minimum-norm steps from the nominal posture).
    """
    model = robot.model
    data = model.createData()
    q0 = reference_vector(model, reference)
    lo, hi = model.lowerPositionLimit, model.upperPositionLimit
    q0 = np.where(np.isfinite(lo) & (q0 < lo), lo, q0)
    q0 = np.where(np.isfinite(hi) & (q0 > hi), hi, q0)

    base_z = robot.joint_v_index("base_z")
    base_x, base_pitch = robot.joint_v_index("base_x"), robot.joint_v_index("base_pitch")
    passive = [robot.joint_v_index(j) for j in robot.passive_joints]
    stages = [
        [base_z, *passive],
        [i for i in range(model.nv) if i not in (base_x, base_pitch)],
    ]
    best = q0
    for free in stages:
        q = q0.copy()
        for _ in range(_MAX_STEPS):
            r, J = standing_residual(robot, data, q)
            if r.size == 0 or np.max(np.abs(r)) < _TOL:
                return q
            dq = np.zeros(model.nv)
            dq[free] = -np.linalg.lstsq(J[:, free], r, rcond=None)[0]
            q = q + dq
        best = q
    r, _ = standing_residual(robot, data, best)
    raise RobotDescriptionError(
        f"{path}: could not find a reference configuration with closed loops and soles flat on "
        f"the ground (residual {np.max(np.abs(r)):.3g}); check the loop closure origins and "
        "the <biped_opt:reference> joint positions"
    )
