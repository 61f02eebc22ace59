"""Physical and structural checks of a robot description, run by the loader.

Two stages:

- :func:`check_description` reads the URDF as written, before Pinocchio sees it: every number
  is finite, every link's mass and inertia is physically possible (mass >= 0, an inertia tensor
  with principal moments >= 0 that satisfy the triangle inequality), joint axes
  are non-zero and joint limits ordered.
- :func:`check_robot` checks the loaded planar robot: it has mass and an actuator, its two feet
  are distinct frames, and the left/right map really mirrors the robot: paired joints have the
  same type, axis and limits, and numerically, at a few seeded configurations q, the joints and
  feet of one side at q are where those of the other side are at ``Pi q``, and the mass matrix
  and gravity torques satisfy ``M(Pi q) = Pi M(q) Pi`` and ``g(Pi q) = Pi g(q)``.

Every failure is a :class:`~biped_opt.errors.RobotDescriptionError` subclass naming the link or
joint, the value and what would be valid.
"""

from __future__ import annotations

import math
import xml.etree.ElementTree as ET
from typing import TYPE_CHECKING

import numpy as np
import pinocchio as pin

from biped_opt.errors import (
    ActuationError,
    FootError,
    InertialError,
    InvalidNumberError,
    MirrorError,
    RobotDescriptionError,
)

if TYPE_CHECKING:
    from biped_opt.model.robot import Robot
    from biped_opt.model.urdf_extensions import UrdfDescription

NUMERIC_ATTRIBUTES = frozenset(
    {
        "xyz", "rpy", "value", "ixx", "ixy", "ixz", "iyy", "iyz", "izz", "lower", "upper",
        "effort", "velocity", "damping", "friction", "position", "torque_limit",
        "motor_inertia", "motor_damping", "multiplier", "offset", "size", "radius", "length",
        "scale", "soft_lower_limit", "soft_upper_limit", "k_position", "k_velocity",
    }
)  # fmt: skip
"""Attributes whose values must be (lists of) finite numbers wherever they appear."""

INERTIA_REL_TOL = 1e-6
"""Relative tolerance [-] of the triangle inequality and positive definiteness of an inertia."""

MIRROR_CONFIGURATIONS = 3
"""Number of seeded random configurations at which the left/right map is checked."""

MIRROR_POSITION_TOL = 1e-5
"""Tolerance [m] on mirrored joint and foot positions."""

MIRROR_DYNAMICS_TOL = 1e-4
"""Relative tolerance [-] on the mirrored mass matrix and gravity torques."""

_SKIPPED = ("gazebo", "transmission", "material")


def _where(desc: UrdfDescription) -> str:
    return str(desc.path) if desc.path is not None else "URDF text"


def _numbers(text: str) -> list[float] | None:
    try:
        return [float(t) for t in text.split()]
    except ValueError:
        return None


def _scalar(where: str, label: str, text: str) -> float:
    values = _numbers(text)
    if values is None or len(values) != 1 or not math.isfinite(values[0]):
        raise InvalidNumberError(f"{where}: {label} is {text!r}; valid: one finite number")
    return values[0]


def _tag(elem: ET.Element) -> str:
    return elem.tag.rsplit("}", 1)[-1]


def _element_label(owner: ET.Element, elem: ET.Element) -> str:
    label = f"{_tag(owner)} {owner.get('name', owner.get('joint', ''))!r}"
    return label if elem is owner else f"{label} <{_tag(elem)}>"


def check_numbers(desc: UrdfDescription) -> None:
    """Every numeric attribute of links, joints and extension elements is a finite number."""
    for owner in desc.root:
        if not isinstance(owner.tag, str) or owner.tag in _SKIPPED:
            continue
        for elem in owner.iter():
            if not isinstance(elem.tag, str) or _tag(elem) in _SKIPPED:
                continue
            for attr, text in elem.attrib.items():
                if attr not in NUMERIC_ATTRIBUTES or (elem.tag == "mesh" and attr != "scale"):
                    continue
                values = _numbers(text)
                if values is None or not all(math.isfinite(v) for v in values):
                    raise InvalidNumberError(
                        f"{_where(desc)}: {_element_label(owner, elem)} has {attr}={text!r}; "
                        "valid: finite decimal numbers (no nan, inf or text)"
                    )


def _inertia_matrix(where: str, link: str, inertia: ET.Element) -> np.ndarray:
    get = {
        k: _scalar(where, f"link {link!r} <inertia {k}>", inertia.get(k, "0"))
        for k in ("ixx", "ixy", "ixz", "iyy", "iyz", "izz")
    }
    return np.array(
        [
            [get["ixx"], get["ixy"], get["ixz"]],
            [get["ixy"], get["iyy"], get["iyz"]],
            [get["ixz"], get["iyz"], get["izz"]],
        ]
    )


def check_link_inertial(where: str, link: str, inertial: ET.Element) -> None:
    """One link's ``<inertial>``: mass [kg] >= 0 and an inertia tensor [kg m^2] whose principal
    moments are >= 0 and satisfy the triangle inequality.

    Semi-definite tensors are accepted (a point mass, a thin rod: sensor links of real URDFs
    are written so), and so is a small inertia on a massless link (foot links of solo/bolt).
    """
    mass_el = inertial.find("mass")
    if mass_el is None or mass_el.get("value") is None:
        raise InertialError(
            f"{where}: link {link!r} has <inertial> without <mass value=...>; valid: a mass [kg] "
            "> 0 (or remove <inertial> for a massless link)"
        )
    mass = _scalar(where, f"link {link!r} <mass value>", mass_el.get("value", ""))
    inertia_el = inertial.find("inertia")
    I = _inertia_matrix(where, link, inertia_el) if inertia_el is not None else np.zeros((3, 3))
    if mass < 0:
        raise InertialError(f"{where}: link {link!r} has mass {mass} kg; valid: a mass >= 0 kg")
    eig = np.linalg.eigvalsh(I)
    scale = float(np.max(np.abs(eig)))
    if eig[0] < -INERTIA_REL_TOL * scale:
        raise InertialError(
            f"{where}: link {link!r} (mass {mass} kg) has an inertia tensor with principal moments "
            f"{np.round(eig, 12).tolist()} kg m^2; valid: a positive (semi-)definite tensor, every "
            "principal moment >= 0 (a negative moment such as iyy = -0.5 is impossible)"
        )
    a, b, c = eig
    if a + b < c * (1 - INERTIA_REL_TOL):
        raise InertialError(
            f"{where}: link {link!r} has principal moments {np.round(eig, 12).tolist()} kg m^2 "
            f"that break the triangle inequality ({a:.6g} + {b:.6g} < {c:.6g}); valid: each "
            "principal moment at most the sum of the other two, as for any real body"
        )


def check_description(desc: UrdfDescription) -> None:
    """Checks of the URDF as written: numbers, link inertials, joint axes and limits."""
    where = _where(desc)
    check_numbers(desc)
    for e in desc.root:
        if e.tag == "link" and e.find("inertial") is not None:
            check_link_inertial(where, str(e.get("name")), e.find("inertial"))
    for name, joint in desc.joints.items():
        jtype = joint.get("type", "")
        axis = joint.find("axis")
        if axis is not None and jtype not in ("fixed", "floating"):
            xyz = _numbers(axis.get("xyz", "1 0 0")) or []
            if len(xyz) != 3 or np.linalg.norm(xyz) < 1e-12:
                raise RobotDescriptionError(
                    f"{where}: joint {name!r} has axis xyz={axis.get('xyz')!r}; valid: three "
                    "numbers giving a non-zero direction, e.g. '0 1 0'"
                )
        _check_limit(where, name, jtype, joint.find("limit"))


def _check_limit(where: str, joint: str, jtype: str, limit: ET.Element | None) -> None:
    if limit is None or jtype in ("fixed", "floating", "planar"):
        return
    values = {
        k: _scalar(where, f"joint {joint!r} <limit {k}>", str(limit.get(k)))
        for k in ("lower", "upper", "effort", "velocity")
        if limit.get(k) is not None
    }
    for key in ("effort", "velocity"):
        if values.get(key, 0.0) < 0:
            raise RobotDescriptionError(
                f"{where}: joint {joint!r} has <limit {key}={values[key]}>; valid: {key} >= 0"
            )
    if jtype != "continuous" and values.get("lower", 0.0) > values.get("upper", 0.0):
        raise RobotDescriptionError(
            f"{where}: joint {joint!r} has <limit lower={values.get('lower', 0.0)} "
            f"upper={values.get('upper', 0.0)}>; valid: lower <= upper"
        )


# ----------------------------------------------------------------------------------- robot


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
        movable = [n for n in robot.symmetry.joint_names if n not in _BASE]
        raise ActuationError(
            f"{where}: no joint is actuated (movable joints: {', '.join(movable) or 'none'}); "
            "valid: at least one joint with <limit effort=...> > 0 or a <biped_opt:actuator> "
            "element"
        )
    _check_feet(where, robot)
    _check_pairs(where, robot)
    _check_mirrored_motion(where, robot, mirrored_inertia)


_BASE = ("base_x", "base_z", "base_pitch")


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
        if model.names[j] not in _BASE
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
