"""Numeric planar frame quantities and loop-closure residuals (Pinocchio, no CasADi).

The planar rows of a frame quantity are ``(x, z, pitch)`` = rows ``(0, 2, 4)`` of the
``LOCAL_WORLD_ALIGNED`` 6-vector (linear; angular), see docs/design.md.
"""

from __future__ import annotations

import math
from typing import TYPE_CHECKING

import numpy as np
import pinocchio as pin

from biped_opt.errors import RobotDescriptionError
from biped_opt.vocabulary import FootKind

if TYPE_CHECKING:
    from biped_opt.model.robot import Robot

BASE_JOINTS = ("base_x", "base_z", "base_pitch")
"""Names of the three planar base joints the loader inserts before the URDF root link
(``q[0:3] = (x [m], z [m], pitch [rad])``)."""

PLANAR_ROWS = (0, 2, 4)
"""Rows (x, z, pitch) of a LOCAL_WORLD_ALIGNED 6-vector."""

CONTACT_ROWS: dict[FootKind, tuple[int, ...]] = {
    FootKind.FLAT: PLANAR_ROWS,
    FootKind.POINT: PLANAR_ROWS[:2],
}
"""LOCAL_WORLD_ALIGNED rows a foot contact constrains: (x, z, pitch) flat, (x, z) point."""


def frame_planar_pose(model: pin.Model, data: pin.Data, q: np.ndarray, frame: str) -> np.ndarray:
    """Planar pose ``(x [m], z [m], pitch [rad])`` of a frame in the world at configuration q.

    pitch is the rotation about +y: for R = R_y(pitch), pitch = atan2(R[0, 2], R[0, 0]).
    """
    fid = model.getFrameId(frame)
    pin.framesForwardKinematics(model, data, q)
    M = data.oMf[fid]
    R = M.rotation
    return np.array([M.translation[0], M.translation[2], math.atan2(R[0, 2], R[0, 0])])


def frame_planar_jacobian(
    model: pin.Model, data: pin.Data, q: np.ndarray, frame: str
) -> np.ndarray:
    """Planar Jacobian (3 x nv) of a frame: rows (x, z, pitch) of the LWA frame Jacobian."""
    fid = model.getFrameId(frame)
    J = pin.computeFrameJacobian(model, data, q, fid, pin.LOCAL_WORLD_ALIGNED)
    return J[list(PLANAR_ROWS), :]


def loop_residual(robot: Robot, q: np.ndarray) -> np.ndarray:
    """Loop-closure residual [m]: planar position (x, z) of frame_b minus frame_a, 2 rows a loop."""
    data = robot.model.createData()
    out = []
    for loop in robot.loops:
        a = frame_planar_pose(robot.model, data, q, loop.frame_a)
        b = frame_planar_pose(robot.model, data, q, loop.frame_b)
        out.append(b[:2] - a[:2])
    return np.concatenate(out) if out else np.zeros(0)


def loop_jacobian(robot: Robot, q: np.ndarray) -> np.ndarray:
    """Jacobian (2 n_loops x nv) of :func:`loop_residual` with respect to v (``q`` plus ``dq``)."""
    data = robot.model.createData()
    rows = []
    for loop in robot.loops:
        Ja = frame_planar_jacobian(robot.model, data, q, loop.frame_a)
        Jb = frame_planar_jacobian(robot.model, data, q, loop.frame_b)
        rows.append((Jb - Ja)[:2])
    return np.vstack(rows) if rows else np.zeros((0, robot.model.nv))


def close_loops(
    robot: Robot,
    q: np.ndarray,
    tol: float = 1e-12,
    max_iterations: int = 100,
    max_step: float = 0.2,
) -> np.ndarray:
    """Solve the loop closures for the passive joints, the other coordinates held fixed.

    Gauss-Newton (least squares) on :func:`loop_residual` in the passive joints of
    ``robot.passive_joints``, starting from the passive coordinates in ``q``; steps are scaled to
    at most ``max_step`` [rad] so that the solution stays on the assembly branch nearest to the
    start (a four-bar has two: for SoftLegs the parallelogram and the crossed one).  Returns the
    closed configuration; raises RobotDescriptionError if the residual does not fall below
    ``tol`` [m] (e.g. a crank beyond the linkage's range).
    """
    q = np.array(q, dtype=float)
    if not robot.loops:
        return q
    free = [robot.joint_v_index(j) for j in robot.passive_joints]
    r = loop_residual(robot, q)
    for _ in range(max_iterations):
        if np.max(np.abs(r)) < tol:
            return q
        J = loop_jacobian(robot, q)[:, free]
        step = np.linalg.lstsq(J, r, rcond=None)[0]
        q[free] -= step * min(1.0, max_step / max(np.max(np.abs(step)), 1e-300))
        r = loop_residual(robot, q)
    if np.max(np.abs(r)) < tol:
        return q
    raise RobotDescriptionError(
        f"the loop closures of {robot.name!r} cannot be closed at this configuration "
        f"(residual {np.max(np.abs(r)):.3g} m after {max_iterations} Gauss-Newton steps)"
    )
