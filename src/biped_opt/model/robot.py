"""The robot model object of biped_opt (contract: docs/design.md, section "model")."""

from __future__ import annotations

from collections.abc import Mapping
from dataclasses import dataclass, field
from pathlib import Path
from typing import Literal

import numpy as np
import pinocchio as pin

from biped_opt.errors import FootError, UnknownNameError
from biped_opt.model.planar import BASE_JOINTS
from biped_opt.model.symmetry import Symmetry
from biped_opt.vocabulary import FootKind

__all__ = ["ActuatorSpec", "Foot", "FootKind", "FootSpec", "LoopClosure", "Robot"]


@dataclass(frozen=True)
class ActuatorSpec:
    """Actuator data of one actuated joint.

    torque_limit [N m] (symmetric: |u| <= torque_limit), motor_inertia [kg m^2] (rotor inertia
    reflected to the joint), motor_damping [N m s/rad] (viscous, eq. (2) and (3)).  sources:
    where each of the three values came from (see :mod:`biped_opt.model.actuators`).
    """

    joint: str
    torque_limit: float
    motor_inertia: float
    motor_damping: float
    sources: Mapping[str, str] = field(default_factory=dict, compare=False)


@dataclass(frozen=True)
class FootSpec:
    """A user's choice of foot frames, the input of :func:`biped_opt.load_robot` (``feet=``).

    side: "left" (first foot) or "right" (second foot).  frame: the sole reference frame (point
    foot: the contact point).  heel/toe: both given -> flat foot with those sole ends, both None ->
    point foot.  Frames may be any frame of the model (link, joint or fixed-joint frames).
    """

    side: Literal["left", "right"]
    frame: str
    heel: str | None = None
    toe: str | None = None


@dataclass(frozen=True)
class Foot:
    """A contact foot of the loaded robot.

    name: "left" or "right".  kind: :class:`~biped_opt.vocabulary.FootKind` ``FLAT`` (wrench
    (f_x, f_z, m_y) at ``frame``) or ``POINT`` (force (f_x, f_z)); its string value is accepted
    and converted.  frame: sole reference frame, for a flat foot the middle of the sole on
    the ground plane.  heel/toe: frames of the sole ends (flat feet), None for point feet.
    """

    name: str
    kind: FootKind
    frame: str
    heel: str | None = None
    toe: str | None = None

    def __post_init__(self) -> None:
        try:
            kind = FootKind(self.kind)
        except ValueError:
            raise FootError(
                f"foot {self.name!r} has kind {self.kind!r}; valid: {[k.value for k in FootKind]}"
            ) from None
        object.__setattr__(self, "kind", kind)

    @property
    def contact_frames(self) -> tuple[str, ...]:
        """The frames that touch the ground: (heel, toe) for a flat foot, (frame,) for a point."""
        if self.kind is FootKind.FLAT:
            return (str(self.heel), str(self.toe))
        return (self.frame,)


@dataclass(frozen=True)
class LoopClosure:
    """A kinematic loop cut at a hinge: the planar positions (x, z) of frame_b and frame_a agree.

    frame_a lies on ``parent_link`` and frame_b on ``child_link`` (both are frames of
    ``robot.model``); axis is the hinge axis in the parent link (y for a planar loop).
    """

    name: str
    frame_a: str
    frame_b: str
    parent_link: str
    child_link: str
    axis: np.ndarray


@dataclass
class Robot:
    """A planar robot: Pinocchio model with the planar base and the biped_opt annotations.

    Build it with :func:`biped_opt.load_robot`.  See docs/design.md for each attribute.
    """

    name: str
    model: pin.Model
    urdf_path: Path | None
    actuated_joints: tuple[str, ...]
    actuators: tuple[ActuatorSpec, ...]
    actuated_v_indices: np.ndarray
    feet: tuple[Foot, ...]
    loops: tuple[LoopClosure, ...]
    symmetry: Symmetry
    passive_joints: tuple[str, ...]
    locked_joints: tuple[str, ...] = ()
    source: str = ""
    link_masses: dict[str, float] = field(default_factory=dict)
    loop_lever_scale: float = 1.0
    _q_reference: np.ndarray = field(default_factory=lambda: np.zeros(0), repr=False)
    _visual_builder: object = field(default=None, repr=False)
    _visual_model: pin.GeometryModel | None = field(default=None, repr=False)
    _visual_built: bool = field(default=False, repr=False)

    @property
    def visual_model(self) -> pin.GeometryModel | None:
        """Visual geometry (``pinocchio.GeometryModel``) of the URDF, built on first access.

        None if the URDF has no visual geometry or its meshes cannot be found.
        """
        if not self._visual_built:
            builder = self._visual_builder
            self._visual_model = builder() if callable(builder) else None
            self._visual_built = True
        return self._visual_model

    def q_reference(self) -> np.ndarray:
        """A standing configuration [m, rad]: loops closed, soles flat on the ground (z = 0).

        Base pitch 0; for SoftLegs knees slightly bent (``<biped_opt:reference>`` in the URDF).
        """
        return self._q_reference.copy()

    @property
    def mass(self) -> float:
        """Total mass [kg]."""
        return float(sum(inertia.mass for inertia in self.model.inertias))

    @property
    def nq(self) -> int:
        """Number of configuration coordinates (== nv for a planar model)."""
        return int(self.model.nq)

    @property
    def nv(self) -> int:
        """Number of velocity coordinates."""
        return int(self.model.nv)

    @property
    def na(self) -> int:
        """Number of actuated joints."""
        return len(self.actuated_joints)

    @property
    def leg_length(self) -> float:
        """Hip axis to sole [m], vertical, with the leg straight (every joint at 0), first foot.

        The hip is the first movable joint on the chain from the root link to the foot frame.
        0.0 if the robot has no feet.
        """
        if not self.feet:
            return 0.0
        model = self.model
        data = model.createData()
        q = pin.neutral(model)
        pin.framesForwardKinematics(model, data, q)
        fid = model.getFrameId(self.feet[0].frame)
        chain = []
        j = model.frames[fid].parentJoint
        while j > 0:
            chain.append(j)
            j = model.parents[j]
        hips = [j for j in reversed(chain) if model.names[j] not in BASE_JOINTS]
        if not hips:
            return 0.0
        d = data.oMf[fid].translation - data.oMi[hips[0]].translation
        return float(abs(d[2]))

    def joint_v_index(self, joint: str) -> int:
        """Index in v (and q) of a 1-DoF joint."""
        if not self.model.existJointName(joint):
            raise UnknownNameError("joint", joint, list(self.model.names)[1:])
        return int(self.model.joints[self.model.getJointId(joint)].idx_v)

    def frame_names(self) -> list[str]:
        """Names of every frame of the model."""
        return [f.name for f in self.model.frames]

    def foot(self, name: str) -> Foot:
        """The foot called ``name`` ("left"/"right")."""
        for f in self.feet:
            if f.name == name:
                return f
        raise UnknownNameError("foot", name, [f.name for f in self.feet])
