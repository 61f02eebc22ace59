"""Checks of a loaded planar robot: mass, actuators, feet, and that the left/right map mirrors it.

Paired joints must have the same type, axis and limits, and numerically, at a few seeded
configurations q, the joints and feet of one side at q must be where those of the other side are
at ``Pi q``, and the mass matrix and gravity torques must satisfy ``M(Pi q) = Pi M(q) Pi`` and
``g(Pi q) = Pi g(q)`` (Pi of eq. (6)).  Every failure is a
:class:`~biped_opt.errors.RobotDescriptionError` subclass naming the joint, the value and what
would be valid.
"""

from __future__ import annotations

import math
from typing import TYPE_CHECKING

import numpy as np
import pinocchio as pin

from biped_opt.errors import ActuationError, FootError, InertialError, MirrorError
from biped_opt.model.planar import BASE_JOINTS

if TYPE_CHECKING:
    from biped_opt.model.robot import Robot

MIRROR_CONFIGURATIONS = 3
"""Number of seeded random configurations at which the left/right map is checked."""

MIRROR_POSITION_TOL = 1e-5
"""Tolerance [m] on mirrored joint and foot positions."""

MIRROR_DYNAMICS_TOL = 1e-4
"""Relative tolerance [-] on the mirrored mass matrix and gravity torques."""


def check_robot(robot: Robot, *, mirrored_inertia: bool = True) -> None:
    """Checks of the loaded planar robot: mass, actuators, feet and the left/right map.

    mirrored_inertia: also require ``M(Pi q) = Pi M(q) Pi`` and ``g(Pi q) = Pi g(q)``; turn it
    off only for a robot whose measured left and right links differ slightly, on which the
    left/right swap of the gait is then an approximation.
    """
    where = str(robot.urdf_path) if robot.urdf_path is not None else robot.name
    if not robot.mass > 0:
        raise InertialError(
            f"{where}: the robot's total mass is {robot.mass} kg (every link massless); valid: "
            "at least one link with <inertial><mass value=...> > 0"
        )
    if not robot.actuated_joints:
        movable = [n for n in robot.symmetry.joint_names if n not in BASE_JOINTS]
        raise ActuationError(
            f"{where}: no joint is actuated (movable joints: {', '.join(movable) or 'none'}); "
            "valid: at least one joint with <limit effort=...> > 0 or a <biped_opt:actuator> "
            "element"
        )
    _check_feet(where, robot)
    _check_pairs(where, robot)
    _check_mirrored_motion(where, robot, mirrored_inertia)


def _check_feet(where: str, robot: Robot) -> None:
    if len(robot.feet) != 2:
        return
    left, right = robot.feet
    shared = set(left.contact_frames + (left.frame,)) & set(right.contact_frames + (right.frame,))
    if shared:
        raise FootError(
            f"{where}: the left and right feet share the frame(s) {sorted(shared)}; valid: two "
            "distinct frames, one on each leg (e.g. --foot left=foot_a --foot right=foot_b)"
        )


def _joint_data(robot: Robot, name: str) -> tuple[float, float, float, float]:
    m = robot.model
    j = m.joints[m.getJointId(name)]
    return (
        float(m.lowerPositionLimit[j.idx_q]),
        float(m.upperPositionLimit[j.idx_q]),
        float(m.effortLimit[j.idx_v]),
        float(m.velocityLimit[j.idx_v]),
    )


def _same(a: float, b: float) -> bool:
    return bool(np.isclose(a, b, rtol=1e-6, atol=1e-9) or (a == b))


def _check_pairs(where: str, robot: Robot) -> None:
    actuators = {a.joint: a for a in robot.actuators}
    sym = robot.symmetry
    for (a, b), sign in zip(sym.joint_pairs, sym.signs, strict=True):
        lo_a, hi_a, eff_a, vel_a = _joint_data(robot, a)
        lo_b, hi_b, eff_b, vel_b = _joint_data(robot, b)
        mirrored = (lo_b, hi_b) if sign > 0 else (-hi_b, -lo_b)
        for what, va, vb in (
            ("position limits [lower, upper]", (lo_a, hi_a), mirrored),
            ("effort limit", (eff_a,), (eff_b,)),
            ("velocity limit", (vel_a,), (vel_b,)),
        ):
            if not all(_same(x, y) for x, y in zip(va, vb, strict=True)):
                raise MirrorError(
                    f"{where}: symmetry pair ({a!r}, {b!r}): {what} {list(va)} and "
                    f"{list(vb) if sign > 0 or len(va) == 1 else [lo_b, hi_b]} differ; valid: "
                    "paired joints with equal limits (mirrored when their axes are opposite)"
                )
        if a in actuators and b in actuators:
            da, db = actuators[a], actuators[b]
            for key in ("torque_limit", "motor_inertia", "motor_damping"):
                if not _same(getattr(da, key), getattr(db, key)):
                    raise MirrorError(
                        f"{where}: symmetry pair ({a!r}, {b!r}): actuator {key} "
                        f"{getattr(da, key)} and {getattr(db, key)} differ; valid: equal "
                        "actuators on paired joints"
                    )


def _random_configurations(robot: Robot, count: int) -> list[np.ndarray]:
    model = robot.model
    rng = np.random.default_rng(20240607)
    lo = np.where(np.isfinite(model.lowerPositionLimit), model.lowerPositionLimit, -1.0)
    hi = np.where(np.isfinite(model.upperPositionLimit), model.upperPositionLimit, 1.0)
    lo, hi = np.maximum(lo, -math.pi), np.minimum(hi, math.pi)
    return [lo + (hi - lo) * rng.uniform(0.1, 0.9, size=model.nq) for _ in range(count)]


def _positions(robot: Robot, data: pin.Data, q: np.ndarray) -> dict[str, np.ndarray]:
    model = robot.model
    pin.framesForwardKinematics(model, data, q)
    out = {
        model.names[j]: data.oMi[j].translation[[0, 2]].copy()
        for j in range(1, model.njoints)
        if model.names[j] not in BASE_JOINTS
    }
    for foot in robot.feet:
        for role, frame in (("frame", foot.frame), ("heel", foot.heel), ("toe", foot.toe)):
            if frame is not None:
                out[f"{foot.name} foot {role}"] = (
                    data.oMf[model.getFrameId(frame)].translation[[0, 2]].copy()
                )
    return out


def _mirror_key(robot: Robot, key: str) -> str:
    for side, other in (("left foot", "right foot"), ("right foot", "left foot")):
        if key.startswith(side):
            return other + key[len(side) :]
    return robot.symmetry.mirror(key)


def _pair_listing(robot: Robot) -> str:
    sym = robot.symmetry
    items = [f"{a}:{b}" for a, b in sym.joint_pairs] + [f"{c}:{c}" for c in sym.central_joints]
    return ", ".join(items) or "none"


def _check_mirrored_motion(where: str, robot: Robot, mirrored_inertia: bool) -> None:
    data = robot.model.createData()
    P = robot.symmetry.permutation_q()
    for q in _random_configurations(robot, MIRROR_CONFIGURATIONS):
        qm = P @ q
        at_q, at_qm = _positions(robot, data, q), _positions(robot, data, qm)
        for key, p in at_q.items():
            other = _mirror_key(robot, key)
            err = float(np.max(np.abs(p - at_qm[other])))
            if err > MIRROR_POSITION_TOL:
                raise MirrorError(
                    f"{where}: the left/right map does not mirror the robot: at "
                    f"q = {np.round(q, 3).tolist()}, {key} is at (x, z) = "
                    f"{np.round(p, 5).tolist()} m but {other} at Pi q is at "
                    f"{np.round(at_qm[other], 5).tolist()} m "
                    f"({err:.3g} m apart, tolerance {MIRROR_POSITION_TOL} m); pairs used: "
                    f"{_pair_listing(robot)}; valid: each pair joins a joint with its mirror "
                    "on the other leg (hip with hip, knee with knee)"
                )
        if mirrored_inertia:
            _check_mirrored_dynamics(where, robot, data, q, P)


def _symmetric(A: np.ndarray) -> np.ndarray:
    return np.triu(A) + np.triu(A, 1).T if A.ndim == 2 else A


def _check_mirrored_dynamics(
    where: str, robot: Robot, data: pin.Data, q: np.ndarray, P: np.ndarray
) -> None:
    """``M(Pi q) = Pi M(q) Pi`` and ``g(Pi q) = Pi g(q)`` within :data:`MIRROR_DYNAMICS_TOL`."""
    model = robot.model
    for what, f in (
        ("mass matrix", lambda x: pin.crba(model, data, x).copy()),
        ("gravity torques", lambda x: pin.computeGeneralizedGravity(model, data, x).copy()),
    ):
        A, B = _symmetric(f(q)), _symmetric(f(P @ q))
        expected = P @ A @ P.T if A.ndim == 2 else P @ A
        scale = max(float(np.max(np.abs(A))), 1e-12)
        err = float(np.max(np.abs(B - expected))) / scale
        if err > MIRROR_DYNAMICS_TOL:
            raise MirrorError(
                f"{where}: paired links do not have mirrored masses and inertias: the "
                f"{what} at Pi q differs from Pi (its value at q) by {err:.3g} (relative, "
                f"tolerance {MIRROR_DYNAMICS_TOL}); pairs used: {_pair_listing(robot)}; "
                "valid: equal masses, centres of mass and inertias on both legs (from Python, "
                "load_robot(..., mirrored_inertia=False) accepts a slightly asymmetric robot)"
            )
