"""``load_robot``: URDF (built-in, file or example-robot-data) -> planar :class:`Robot`.

Steps: read the URDF and its extensions; replace a 3D floating root and turn continuous joints
into revolute ones; find the plane of motion; add the planar base ``base_x``, ``base_z``,
``base_pitch`` before the root link (so ``nq == nv``, ``q[0:3] = (x, z, pitch)``); for a 3D robot
lock every joint that does not move in the sagittal plane (sagittal reduction); add the loop
closure frames; find the actuators, the feet and the left/right symmetry; solve the reference
configuration.
"""

from __future__ import annotations

from collections.abc import Sequence
from dataclasses import dataclass
from pathlib import Path

import numpy as np
import pinocchio as pin

from biped_opt.errors import RobotDescriptionError, UnknownNameError
from biped_opt.model import urdf_extensions as ux
from biped_opt.model import urdf_rewrite, validation
from biped_opt.model.actuators import ActuatorOverrides, JointValues, resolve_actuators
from biped_opt.model.feet import find_feet
from biped_opt.model.loop_levers import check_lever_scale, scale_loop_levers
from biped_opt.model.planar import BASE_JOINTS
from biped_opt.model.reference import reference_vector, solve_reference
from biped_opt.model.resources import example_robot_data_dir, resolve_robot
from biped_opt.model.robot import FootSpec, LoopClosure, Robot
from biped_opt.model.sagittal import (
    PARALLEL_TOL,
    Y_AXIS,
    JointAxes,
    check_planar_model,
    plane_rotation,
    require_in_plane,
    sagittal_locked_joints,
    world_axes,
)
from biped_opt.model.symmetry import Symmetry, build_symmetry

__all__ = ["BASE_JOINTS", "load_robot"]


# longer than 60 lines only by its docstring, which documents every keyword; the body is short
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
    loop_lever_scale: float = 1.0,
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
    loop_lever_scale: factor > 0 on the output lever of every ``<constraint>`` loop (SoftLegs:
    the foot lever of the ankle four-bar, so the foot turns 1/scale times as fast as the crank
    near the zero posture; :mod:`biped_opt.model.loop_levers`); 1: the URDF's linkage.
    Invalid robots (:mod:`biped_opt.model.validation`) raise a RobotDescriptionError subclass.
    """
    loop_lever_scale = check_lever_scale(loop_lever_scale)
    path, kind = resolve_robot(source)
    desc = ux.read_urdf(path)
    validation.check_description(desc)
    reduce = (kind == "example-robot-data") if sagittal_reduction is None else sagittal_reduction
    masses = ux.link_masses(desc)
    urdf_rewrite.strip_floating_root(desc)
    urdf_rewrite.replace_continuous(desc)

    built = _planar_model(desc, path, reduce)
    model = built.model
    constraints = scale_loop_levers(model, desc.constraints, loop_lever_scale, path)
    loops = _add_loops(model, constraints, path)

    overrides = ActuatorOverrides(torque_limit, motor_inertia, motor_damping)
    actuated, actuators = resolve_actuators(model, desc, built.locked, overrides, srdf, path)
    joint_names = [model.names[j] for j in range(1, model.njoints)]
    robot = Robot(
        name=desc.name,
        model=model,
        urdf_path=path,
        actuated_joints=tuple(actuated),
        actuators=tuple(actuators),
        actuated_v_indices=np.array(
            [model.joints[model.getJointId(j)].idx_v for j in actuated], dtype=int
        ),
        feet=find_feet(model, feet, path),
        loops=loops,
        symmetry=_symmetry(model, actuated, built.axes, joint_pairs),
        passive_joints=tuple(
            n for n in joint_names if n not in BASE_JOINTS and n not in set(actuated)
        ),
        locked_joints=tuple(built.locked),
        source=kind,
        link_masses=masses,
        loop_lever_scale=loop_lever_scale,
        _visual_builder=_visual_builder(built, path),
    )
    validation.check_robot(robot, mirrored_inertia=mirrored_inertia)
    robot._q_reference = solve_reference(robot, desc.reference, path)
    return robot


# ----------------------------------------------------------------------------------- building


@dataclass(frozen=True)
class _PlanarBuild:
    """The planar model and what its visual geometry is built from."""

    full: pin.Model  # with the planar base, before the sagittal reduction
    model: pin.Model  # the planar model (``full`` when nothing was locked)
    xml: str  # URDF text of ``full``
    q_full: np.ndarray  # configuration of ``full`` at which locked joints are held
    locked: list[str]
    lock_ids: list[int]
    reduced: bool
    axes: JointAxes  # world axes of the model's joints at q = neutral


def _planar_model(desc: ux.UrdfDescription, path: Path, reduce: bool) -> _PlanarBuild:
    """Find the plane of motion, add the planar base and, for a 3D robot, lock the joints that
    leave the plane (``reduce``); the model gets its limits and is checked."""
    # plane of motion, from the fixed-base tree at the reference posture
    probe = _build(urdf_rewrite.tree_xml(desc), path)
    rotation, out_of_plane = plane_rotation(
        world_axes(probe, reference_vector(probe, desc.reference))
    )
    if not reduce:
        require_in_plane(path, out_of_plane)

    # full model with the planar base, reduced to the sagittal plane for a 3D robot
    xml_base = urdf_rewrite.with_planar_base(desc, rotation)
    full = _build(xml_base, path)
    q_full = reference_vector(full, desc.reference)
    reduce = reduce and bool(out_of_plane)
    locked = sagittal_locked_joints(full, q_full, desc) if reduce else []
    lock_ids = [full.getJointId(n) for n in locked]
    model = pin.buildReducedModel(full, lock_ids, q_full) if lock_ids else full
    model.name = desc.name
    _set_limits(model, desc.continuous_joints)
    final_axes = check_planar_model(model, path, reduce, locked)
    return _PlanarBuild(full, model, xml_base, q_full, locked, lock_ids, reduce, final_axes)


def _build(xml: str, path: Path) -> pin.Model:
    try:
        return pin.buildModelFromXML(xml)
    except (RuntimeError, ValueError) as exc:
        raise RobotDescriptionError(f"{path}: Pinocchio cannot build the model: {exc}") from None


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


def _symmetry(
    model: pin.Model,
    actuated: Sequence[str],
    axes: JointAxes,
    joint_pairs: Sequence[tuple[str, str]] | None,
) -> Symmetry:
    return build_symmetry(
        joint_names=[model.names[j] for j in range(1, model.njoints)],
        base_joints=BASE_JOINTS,
        actuated=actuated,
        joint_types={model.names[j]: model.joints[j].shortname() for j in range(1, model.njoints)},
        world_axes={n: a for n, (_, a) in axes.items()},
        pairs=None if joint_pairs is None else [tuple(p) for p in joint_pairs],
    )


# ----------------------------------------------------------------------------------- loops


def _add_loops(
    model: pin.Model, constraints: list[ux.ConstraintElement], path: Path
) -> tuple[LoopClosure, ...]:
    frame_names = {f.name for f in model.frames}
    loops = []
    for c in constraints:
        loops.append(_add_loop_frames(model, c, frame_names, path))
        frame_names.update((loops[-1].frame_a, loops[-1].frame_b))
    return tuple(loops)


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
            raise UnknownNameError("link", link, bodies).in_context(
                f"{path}: loop closure {c.name!r}"
            )
        fid = model.getBodyId(link)
        frame = model.frames[fid]
        local = pin.SE3(urdf_rewrite.rotation_rpy(rpy), np.asarray(xyz, dtype=float))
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
    if np.linalg.norm(np.cross(axis_world, Y_AXIS)) > PARALLEL_TOL:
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


# ----------------------------------------------------------------------------------- visuals


def _visual_builder(built: _PlanarBuild, path: Path):
    """A function building the visual GeometryModel on demand (meshes can be slow to load)."""
    dirs = [str(path.parent), str(path.parent.parent), str(path.parent.parent.parent)]
    erd = example_robot_data_dir()
    if erd is not None:
        dirs += [str(erd), str(erd.parent), str(erd.parent.parent)]

    def build() -> pin.GeometryModel | None:
        try:
            if built.reduced and built.lock_ids:
                full = built.full
                geom = pin.buildGeomFromUrdfString(full, built.xml, pin.VISUAL, package_dirs=dirs)
                _, geom = pin.buildReducedModel(full, geom, built.lock_ids, built.q_full)
            else:
                geom = pin.buildGeomFromUrdfString(
                    built.model, built.xml, pin.VISUAL, package_dirs=dirs
                )
        except (RuntimeError, ValueError, OSError):
            return None
        return geom

    return build
