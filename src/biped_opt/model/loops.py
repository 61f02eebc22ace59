"""Numeric loop closures of a robot (Pinocchio, no CasADi): residual, Jacobian, assembly.

A loop closure holds when the planar position (x, z) of its ``frame_b`` equals that of its
``frame_a`` (:class:`~biped_opt.model.robot.LoopClosure`).
"""

from __future__ import annotations

import numpy as np

from biped_opt.errors import RobotDescriptionError
from biped_opt.model.planar import frame_planar_jacobian, frame_planar_pose
from biped_opt.model.robot import Robot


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
