"""``load_robot``: URDF (built-in, file or example-robot-data) -> planar :class:`Robot`.

Steps: read the URDF and its extensions; replace a 3D floating root and turn continuous joints
into revolute ones; find the plane of motion; add the planar base ``base_x``, ``base_z``,
``base_pitch`` before the root link (so ``nq == nv``, ``q[0:3] = (x, z, pitch)``); for a 3D robot
lock every joint that does not move in the sagittal plane (sagittal reduction); add the loop
closure frames; find the actuators, the feet and the left/right symmetry; solve the reference
configuration.
"""

from __future__ import annotations

import math
from collections.abc import Sequence
from pathlib import Path

import numpy as np
import pinocchio as pin

from biped_opt.errors import RobotDescriptionError, UnknownNameError
from biped_opt.model import urdf_extensions as ux
from biped_opt.model import validation
from biped_opt.model.actuators import ActuatorOverrides, JointValues, resolve_actuators
from biped_opt.model.planar import frame_planar_jacobian, frame_planar_pose
from biped_opt.model.resources import example_robot_data_dir, resolve_robot
from biped_opt.model.robot import Foot, FootSpec, LoopClosure, Robot
from biped_opt.model.symmetry import build_symmetry, split_side

BASE_JOINTS = ux.BASE_JOINTS
_REVOLUTE = ("JointModelRX", "JointModelRY", "JointModelRZ", "JointModelRevoluteUnaligned")
_PRISMATIC = ("JointModelPX", "JointModelPY", "JointModelPZ", "JointModelPrismaticUnaligned")
_Y = np.array([0.0, 1.0, 0.0])
_PARALLEL_TOL = 1e-6


def load_robot(
    source: str | Path = "softlegs",
    *,
    feet: Sequence[FootSpec | tuple[str, str]] | None = None,
    joint_pairs: Sequence[tuple[str, str]] | None = None,
    sagittal_reduction: bool | None = None,
    srdf: str | Path | None = None,
    motor_inertia: JointValues = None,
    motor_damping: JointValues = None,
    torque_limit: JointValues = None,
    mirrored_inertia: bool = True,
) -> Robot:
    """Load a robot as a planar model.

    source: ``"softlegs"`` (built-in), a URDF path, or an example-robot-data robot name
    (``<prefix>/share/example-robot-data/robots/<name>_description/urdf/<name>.urdf``).
    feet: the two feet, left first, as :class:`FootSpec` or ``(side, frame)`` (point foot);
    default: found from frame names (``<side>_sole``/``_heel``/``_toe`` -> flat foot, a ``sole``
    frame alone -> point foot).  joint_pairs: left/right joint pairs; every non-base joint must
    be in one (mid-plane joints as ``(j, j)``); default: derived from the joint names.
    sagittal_reduction: lock every joint that does not move in the x–z plane; default True for
    example-robot-data robots, False otherwise (then such a joint is an error).
    srdf: an SRDF whose ``<rotor_params>`` give rotor inertia and gear ratio (reflected motor
    inertia = rotor inertia x gear ratio^2, read by ``pinocchio.loadRotorParameters``).
    motor_inertia [kg m^2] (reflected to the joint), motor_damping [N m s/rad], torque_limit
    [N m]: one value for every actuator or ``{joint: value}``; they beat the SRDF, which beats
    the URDF (``<biped_opt:actuator>``, ``<transmission>``, ``<limit effort>``); see
    :mod:`biped_opt.model.actuators` for the full order.
    mirrored_inertia: require mirrored link inertias on the two legs (see
    :func:`biped_opt.model.validation.check_robot`; off only for a slightly asymmetric robot).
    Invalid robots (:mod:`biped_opt.model.validation`) raise a RobotDescriptionError subclass.
    """
    path, kind = resolve_robot(source)
    desc = ux.read_urdf(path)
    validation.check_description(desc)
    reduce = (kind == "example-robot-data") if sagittal_reduction is None else sagittal_reduction
    masses = ux.link_masses(desc)
    ux.strip_floating_root(desc)
    ux.replace_continuous(desc)

    # -- plane of motion, from the fixed-base tree at the reference posture
    probe = _build(ux.tree_xml(desc), path)
    q_probe = _reference_vector(probe, desc.reference)
    axes = _world_axes(probe, q_probe)
    rotation, out_of_plane = _plane(probe, axes)
    if out_of_plane and not reduce:
        name, axis, jtype = out_of_plane[0]
        raise RobotDescriptionError(
            f"{path}: {jtype} joint {name!r} has world axis {np.round(axis, 4).tolist()} at the "
            "reference configuration, which does not keep the robot in the sagittal plane x–z "
            "(valid: revolute axes parallel to y, prismatic axes perpendicular to y; "
            f"{len(out_of_plane)} joint(s) violate this: {[o[0] for o in out_of_plane][:10]}); "
            "for a 3D robot load it with sagittal_reduction=True to lock these joints"
        )

    # -- full model with the planar base
    xml_base = ux.with_planar_base(desc, rotation)
    full = _build(xml_base, path)
    q_full = _reference_vector(full, desc.reference)
    locked: list[str] = []
    reduce = reduce and bool(out_of_plane)
    if reduce:
        # a 3D robot: lock the joints leaving the plane, and the passive joints that are not in
        # a kinematic loop (fingers, mimic joints: they would be unactuated free DoFs)
        full_axes = _world_axes(full, q_full)
        in_loops = _loop_joints(full, desc.constraints)
        actuated_names = (
            {a.joint for a in desc.actuators}
            if desc.actuators
            else {
                full.names[j]
                for j in range(1, full.njoints)
                if full.effortLimit[full.joints[j].idx_v : full.joints[j].idx_v + 1].sum() > 0
            }
        )
        for jid in range(1, full.njoints):
            name = full.names[jid]
            if name in BASE_JOINTS:
                continue
            kind_j, axis = full_axes[name]
            passive_free = name not in actuated_names and name not in in_loops
            if not _in_plane(kind_j, axis) or passive_free:
                locked.append(name)
        lock_ids = [full.getJointId(n) for n in locked]
        model = pin.buildReducedModel(full, lock_ids, q_full) if lock_ids else full
    else:
        lock_ids = []
        model = full
    model.name = desc.name

    _set_limits(model, desc.continuous_joints)
    joint_names = [model.names[j] for j in range(1, model.njoints)]
    for j in range(1, model.njoints):
        if model.joints[j].nq != 1 or model.joints[j].nv != 1:
            raise RobotDescriptionError(
                f"{path}: joint {model.names[j]!r} ({model.joints[j].shortname()}) has "
                f"{model.joints[j].nq} coordinates; a planar model needs 1-DoF joints only"
            )
    if reduce and len(joint_names) == len(BASE_JOINTS):
        raise RobotDescriptionError(
            f"{path}: no joint moves in the sagittal plane x–z (all {len(locked)} were locked)"
        )
    final_axes = _world_axes(model, pin.neutral(model))
    bad = [(n, a, k) for n, (k, a) in final_axes.items() if not _in_plane(k, a)]
    if bad:  # cannot happen after the checks above, kept as a guard against new joint kinds
        raise RobotDescriptionError(f"{path}: joints {[b[0] for b in bad]} leave the x–z plane")

    # -- loop closures
    frame_names = {f.name for f in model.frames}
    loops = []
    for c in desc.constraints:
        loops.append(_add_loop_frames(model, c, frame_names, path))
        frame_names.update((loops[-1].frame_a, loops[-1].frame_b))

    # -- actuators
    overrides = ActuatorOverrides(torque_limit, motor_inertia, motor_damping)
    actuated, actuators = resolve_actuators(model, desc, locked, overrides, srdf, path)
    actuated_v = np.array([model.joints[model.getJointId(j)].idx_v for j in actuated], dtype=int)
    passive = tuple(n for n in joint_names if n not in BASE_JOINTS and n not in set(actuated))

    # -- feet and symmetry
    robot_feet = _feet(model, feet, path)
    types = {model.names[j]: model.joints[j].shortname() for j in range(1, model.njoints)}
    symmetry = build_symmetry(
        joint_names=joint_names,
        base_joints=BASE_JOINTS,
        actuated=actuated,
        joint_types=types,
        world_axes={n: a for n, (_, a) in final_axes.items()},
        pairs=None if joint_pairs is None else [tuple(p) for p in joint_pairs],
    )

    visual_builder = _visual_builder(full, model, xml_base, path, lock_ids, q_full, reduce)
    robot = Robot(
        name=desc.name,
        model=model,
        urdf_path=path,
        actuated_joints=tuple(actuated),
        actuators=tuple(actuators),
        actuated_v_indices=actuated_v,
        feet=robot_feet,
        loops=tuple(loops),
        symmetry=symmetry,
        passive_joints=passive,
        locked_joints=tuple(locked),
        source=kind,
        link_masses=masses,
        _visual_builder=visual_builder,
    )
    validation.check_robot(robot, mirrored_inertia=mirrored_inertia)
    robot._q_reference = _solve_reference(robot, desc.reference, path)
    return robot


# ----------------------------------------------------------------------------------- building


def _build(xml: str, path: Path) -> pin.Model:
    try:
        return pin.buildModelFromXML(xml)
    except (RuntimeError, ValueError) as exc:
        raise RobotDescriptionError(f"{path}: Pinocchio cannot build the model: {exc}") from None


def _reference_vector(model: pin.Model, reference: dict[str, float]) -> np.ndarray:
    q = pin.neutral(model)
    for name, value in reference.items():
        if model.existJointName(name):
            jid = model.getJointId(name)
            if model.joints[jid].nq == 1:
                q[model.joints[jid].idx_q] = value
    return q


def _world_axes(model: pin.Model, q: np.ndarray) -> dict[str, tuple[str, np.ndarray]]:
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


def _in_plane(kind: str, axis: np.ndarray, normal: np.ndarray = _Y) -> bool:
    if kind == "revolute":
        return bool(np.linalg.norm(np.cross(axis, normal)) < _PARALLEL_TOL)
    if kind == "prismatic":
        return bool(abs(float(np.dot(axis, normal))) < _PARALLEL_TOL)
    return False


def _plane(
    model: pin.Model, axes: dict[str, tuple[str, np.ndarray]]
) -> tuple[np.ndarray | None, list[tuple[str, np.ndarray, str]]]:
    """Rotation that brings the robot's plane normal to y (None if already y), joints off-plane.

    If some revolute axis is parallel to y, the normal is y; otherwise, if every revolute axis
    is parallel to one direction n, the robot is planar about n and is rotated so that n -> y.
    """
    revolute = [a for k, a in axes.values() if k == "revolute"]
    normal = _Y
    if revolute and not any(_in_plane("revolute", a) for a in revolute):
        normal = revolute[0]
    off = [(n, a, k) for n, (k, a) in axes.items() if not _in_plane(k, a, normal)]
    if off or np.linalg.norm(np.cross(normal, _Y)) < _PARALLEL_TOL:
        if off:
            off = [(n, a, k) for n, (k, a) in axes.items() if not _in_plane(k, a, _Y)]
        return None, off
    return _rotation_to_y(normal), []


def _rotation_to_y(n: np.ndarray) -> np.ndarray:
    """The smallest rotation R with R n = y (Rodrigues)."""
    n = n / np.linalg.norm(n)
    v = np.cross(n, _Y)
    s, c = np.linalg.norm(v), float(np.dot(n, _Y))
    if s < 1e-12:
        return np.eye(3) if c > 0 else np.diag([1.0, 1.0, 1.0])  # n = -y is fine as it is
    K = np.array([[0, -v[2], v[1]], [v[2], 0, -v[0]], [-v[1], v[0], 0]]) / s
    angle = math.atan2(s, c)
    return np.eye(3) + math.sin(angle) * K + (1 - math.cos(angle)) * K @ K


def _loop_joints(model: pin.Model, constraints: list[ux.ConstraintElement]) -> set[str]:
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


def _set_limits(model: pin.Model, continuous: list[str]) -> None:
    """Base and continuous joints: unbounded position; base: unbounded velocity, zero effort."""
    lower, upper = model.lowerPositionLimit.copy(), model.upperPositionLimit.copy()
    vel, eff = model.velocityLimit.copy(), model.effortLimit.copy()
    for name in (*BASE_JOINTS, *continuous):
        if not model.existJointName(name):
            continue
        j = model.joints[model.getJointId(name)]
        lower[j.idx_q], upper[j.idx_q] = -np.inf, np.inf
        if name in BASE_JOINTS:
            vel[j.idx_v], eff[j.idx_v] = np.inf, 0.0
    model.lowerPositionLimit, model.upperPositionLimit = lower, upper
    model.velocityLimit, model.effortLimit = vel, eff


def _with_context(err: UnknownNameError, context: str) -> UnknownNameError:
    err.args = (f"{context}: {err.args[0]}",)
    return err


def _add_loop_frames(
    model: pin.Model, c: ux.ConstraintElement, names: set[str], path: Path
) -> LoopClosure:
    placements = []
    for link, xyz, rpy in (
        (c.parent_link, c.parent_xyz, c.parent_rpy),
        (c.child_link, c.child_xyz, c.child_rpy),
    ):
        if not model.existBodyName(link):
            bodies = [f.name for f in model.frames if f.type == pin.FrameType.BODY]
            raise _with_context(
                UnknownNameError("link", link, bodies), f"{path}: loop closure {c.name!r}"
            )
        fid = model.getBodyId(link)
        frame = model.frames[fid]
        local = pin.SE3(ux.rotation_rpy(rpy), np.asarray(xyz, dtype=float))
        placements.append((fid, frame.parentJoint, frame.placement * local))
    frame_a, frame_b = f"{c.name}_a", f"{c.name}_b"
    for fname in (frame_a, frame_b):
        if fname in names:
            raise RobotDescriptionError(
                f"{path}: loop closure {c.name!r} needs frame name {fname!r}, already used"
            )
    for fname, (fid, joint, placement) in zip((frame_a, frame_b), placements, strict=True):
        model.addFrame(pin.Frame(fname, joint, fid, placement, pin.FrameType.OP_FRAME))
    # axis in the world at q = 0 must be y for a planar loop
    data = model.createData()
    pin.framesForwardKinematics(model, data, pin.neutral(model))
    axis_world = data.oMf[model.getFrameId(frame_a)].rotation @ c.axis
    if np.linalg.norm(np.cross(axis_world, _Y)) > 1e-6:
        raise RobotDescriptionError(
            f"{path}: loop closure {c.name!r} has axis {np.round(axis_world, 4).tolist()} in the "
            "world; a planar loop needs a hinge axis parallel to y"
        )
    return LoopClosure(
        name=c.name,
        frame_a=frame_a,
        frame_b=frame_b,
        parent_link=c.parent_link,
        child_link=c.child_link,
        axis=c.axis.copy(),
    )


# ----------------------------------------------------------------------------------- feet

_FOOT_SUFFIXES = ("_link", "_frame", "link", "frame")


def _foot_role(stem: str) -> str | None:
    s = stem.lower()
    for suffix in _FOOT_SUFFIXES:
        if s.endswith(suffix) and s != suffix:
            s = s[: -len(suffix)].rstrip("_")
            break
    return s if s in ("sole", "heel", "toe") else None


def _feet(
    model: pin.Model, specs: Sequence[FootSpec | tuple[str, str]] | None, path: Path
) -> tuple[Foot, ...]:
    frames = [f.name for f in model.frames]
    if specs is not None:
        given = [s if isinstance(s, FootSpec) else FootSpec(*s) for s in specs]
        sides = [s.side for s in given]
        if sorted(sides) != ["left", "right"]:
            raise RobotDescriptionError(
                f"feet must be one 'left' and one 'right' foot, got sides {sides}"
            )
        out = []
        for s in sorted(given, key=lambda f: 0 if f.side == "left" else 1):
            for role, name in (("frame", s.frame), ("heel", s.heel), ("toe", s.toe)):
                if name is not None and not model.existFrame(name):
                    raise _with_context(
                        UnknownNameError("frame", name, frames), f"{s.side} foot {role}"
                    )
            if (s.heel is None) != (s.toe is None):
                raise RobotDescriptionError(
                    f"{s.side} foot: give both heel and toe frames (flat foot) or neither "
                    "(point foot)"
                )
            kind = "flat" if s.heel is not None else "point"
            out.append(Foot(s.side, kind, s.frame, s.heel, s.toe))
        return tuple(out)
    found: dict[str, dict[str, list[str]]] = {"left": {}, "right": {}}
    for name in frames:
        for side, stem in split_side(name):
            role = _foot_role(stem)
            if role is not None:
                found[side].setdefault(role, []).append(name)
                break
    if not found["left"] and not found["right"]:
        return ()
    out = []
    for side in ("left", "right"):
        roles = found[side]
        if "sole" not in roles:
            other = "right" if side == "left" else "left"
            raise RobotDescriptionError(
                f"{path}: found foot frames for the {other} side ({found[other]}) but no "
                f"'{side}_sole' frame; name both feet explicitly (feet=[FootSpec('left', FRAME), "
                "FootSpec('right', FRAME)] or --foot left=FRAME --foot right=FRAME)"
            )
        sole = roles["sole"][0]
        if "heel" in roles and "toe" in roles:
            out.append(Foot(side, "flat", sole, roles["heel"][0], roles["toe"][0]))
        else:
            out.append(Foot(side, "point", sole))
    return tuple(out)


# ----------------------------------------------------------------------------------- reference


def _solve_reference(robot: Robot, reference: dict[str, float], path: Path) -> np.ndarray:
    """Gauss-Newton on loops + feet on the ground (z = 0, flat soles), base pitch fixed at 0.

    First only the base height and the passive joints move; if that cannot close every residual,
    every joint but base_x and base_pitch moves (minimum-norm steps from the nominal posture).
    """
    model = robot.model
    data = model.createData()
    q0 = _reference_vector(model, reference)
    lo, hi = model.lowerPositionLimit, model.upperPositionLimit
    q0 = np.where(np.isfinite(lo) & (q0 < lo), lo, q0)
    q0 = np.where(np.isfinite(hi) & (q0 > hi), hi, q0)

    def residual(q: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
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
            if foot.kind == "flat":
                rows.append(np.array([p[1], p[2]]))
                jac.append(J[1:3])
            else:
                rows.append(np.array([p[1]]))
                jac.append(J[1:2])
        if not rows:
            return np.zeros(0), np.zeros((0, model.nv))
        return np.concatenate(rows), np.vstack(jac)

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
        for _ in range(100):
            r, J = residual(q)
            if r.size == 0 or np.max(np.abs(r)) < 1e-12:
                return q
            dq = np.zeros(model.nv)
            dq[free] = -np.linalg.lstsq(J[:, free], r, rcond=None)[0]
            q = q + dq
        best = q
    r, _ = residual(best)
    raise RobotDescriptionError(
        f"{path}: could not find a reference configuration with closed loops and soles flat on "
        f"the ground (residual {np.max(np.abs(r)):.3g}); check the loop closure origins and "
        "the <biped_opt:reference> joint positions"
    )


# ----------------------------------------------------------------------------------- visuals


def _visual_builder(
    full: pin.Model,
    model: pin.Model,
    xml: str,
    path: Path,
    lock_ids: list[int],
    q_lock: np.ndarray,
    reduced: bool,
):
    """A function building the visual GeometryModel on demand (meshes can be slow to load)."""
    dirs = [str(path.parent), str(path.parent.parent), str(path.parent.parent.parent)]
    erd = example_robot_data_dir()
    if erd is not None:
        dirs += [str(erd), str(erd.parent), str(erd.parent.parent)]

    def build() -> pin.GeometryModel | None:
        try:
            if reduced and lock_ids:
                geom = pin.buildGeomFromUrdfString(full, xml, pin.VISUAL, package_dirs=dirs)
                _, geom = pin.buildReducedModel(full, geom, lock_ids, q_lock)
            else:
                geom = pin.buildGeomFromUrdfString(model, xml, pin.VISUAL, package_dirs=dirs)
        except (RuntimeError, ValueError, OSError):
            return None
        return geom

    return build
