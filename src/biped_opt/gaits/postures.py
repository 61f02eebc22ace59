"""Key postures of a gait by numeric inverse kinematics (numeric Pinocchio, no CasADi).

The initial guess of a gait is a piecewise-linear interpolation between a few key postures (support
postures and a mid-swing posture).  Each posture is found by least squares: foot targets (planar
position and, for flat feet, pitch), loop closures, an upright trunk, and a weak pull towards the
robot's reference configuration.
"""

from __future__ import annotations

from collections.abc import Mapping, Sequence
from dataclasses import dataclass

import numpy as np
from scipy.optimize import least_squares

from biped_opt.errors import ProblemDefinitionError
from biped_opt.model.loops import loop_residual
from biped_opt.model.planar import frame_planar_pose
from biped_opt.vocabulary import FootKind


@dataclass(frozen=True)
class FootTarget:
    """Where a foot should be: sole frame position (x, z) [m] and, for flat feet, pitch [rad]."""

    x: float
    z: float
    pitch: float | None = 0.0


def solve_posture(
    robot,
    targets: Mapping[str, FootTarget],
    q_start: np.ndarray | None = None,
    regularisation: float = 0.05,
    base_pitch: float = 0.0,
) -> np.ndarray:
    """A configuration that puts the named feet on their targets with the loops closed.

    Args:
        robot: a loaded :class:`biped_opt.model.Robot`.
        targets: foot name -> target of its sole frame.
        q_start: starting configuration (default: the robot's reference configuration).
        regularisation: weight of the pull towards ``q_start`` on the joint coordinates [-].
        base_pitch: trunk pitch to hold [rad].

    Returns:
        q [nq] satisfying the targets to the solver's tolerance.

    Raises:
        ProblemDefinitionError: when the targets cannot be reached (residual above 1e-6).
    """
    model = robot.model
    data = model.createData()
    feet = {foot.name: foot for foot in robot.feet}
    unknown = set(targets) - set(feet)
    if unknown:
        raise ProblemDefinitionError(
            f"no foot named {sorted(unknown)}; the robot's feet are {sorted(feet)}"
        )
    q0 = np.array(robot.q_reference() if q_start is None else q_start, dtype=float)
    residual = _residual(robot, data, feet, targets, q0, regularisation, base_pitch)
    lower, upper = _joint_limits(model)
    x0 = np.clip(q0, lower + 1e-9, upper - 1e-9)
    # A soft pass finds the posture near the reference, a stiff pass makes the task rows exact.
    q = x0
    for weight in (1.0, 1e4):
        q = least_squares(
            residual,
            q,
            args=(weight,),
            bounds=(lower, upper),
            xtol=1e-14,
            ftol=1e-14,
            gtol=1e-14,
        ).x
    # The regularisation rows are soft; the task rows must vanish.
    n_soft = 1 + model.nq - 3
    hard = residual(q)[:-n_soft]
    if hard.size and np.max(np.abs(hard)) > 1e-6:
        raise ProblemDefinitionError(
            f"posture targets {dict(targets)} are out of reach for robot {robot.name!r} "
            f"(residual {np.max(np.abs(hard)):.2e} m); try a shorter step or lower clearance"
        )
    return q


def _residual(robot, data, feet, targets, q0, regularisation: float, base_pitch: float):
    """Residual of :func:`solve_posture`: weighted task rows (foot targets [m, rad], loop
    closures, trunk pitch), then the soft pull of the joint coordinates towards ``q0``."""
    model = robot.model

    def residual(q: np.ndarray, weight: float = 1.0) -> np.ndarray:
        rows: list[float] = []
        for name, target in targets.items():
            pose = frame_planar_pose(model, data, q, feet[name].frame)
            rows += [pose[0] - target.x, pose[1] - target.z]
            if target.pitch is not None and feet[name].kind == FootKind.FLAT:
                rows.append(pose[2] - target.pitch)
        rows += list(loop_residual(robot, q))
        rows.append(10.0 * (q[2] - base_pitch))
        hard = weight * np.asarray(rows)
        return np.concatenate([hard, regularisation * (q[3:] - q0[3:])])

    return residual


def _joint_limits(model) -> tuple[np.ndarray, np.ndarray]:
    """Finite position limits of the joints; the floating base (x, z, pitch) is free."""
    lower = np.full(model.nq, -np.inf)
    upper = np.full(model.nq, np.inf)
    finite = np.isfinite(model.lowerPositionLimit) & np.isfinite(model.upperPositionLimit)
    finite[:3] = False
    lower[finite] = model.lowerPositionLimit[finite]
    upper[finite] = model.upperPositionLimit[finite]
    return lower, upper


def interpolate_postures(
    times: Sequence[float], postures: Sequence[np.ndarray], t: np.ndarray
) -> np.ndarray:
    """Piecewise-linear interpolation of configurations at times ``t`` [s] -> (len(t), nq)."""
    knots = np.asarray(times, dtype=float)
    table = np.asarray(postures, dtype=float)
    return np.stack([np.interp(t, knots, table[:, i]) for i in range(table.shape[1])], axis=1)
