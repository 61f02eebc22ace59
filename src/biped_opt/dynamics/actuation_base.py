"""Common part of the actuation models: sizes, actuated indices, selection matrix, layout API.

Reads from the robot (see docs/design.md, section model): ``robot.model``,
``robot.actuated_joints`` (order of u, theta and k), ``robot.actuators`` (``motor_inertia``
[kg m^2], ``motor_damping`` [N m s/rad], ``torque_limit`` [N m]) and
``robot.actuated_v_indices``.
"""

from __future__ import annotations

from abc import ABC, abstractmethod
from dataclasses import dataclass

import casadi as ca
import numpy as np
import pinocchio as pin

from biped_opt.dynamics.state_layout import StateLayout
from biped_opt.errors import BackendError, UnknownNameError
from biped_opt.vocabulary import Actuation as ActuationKind

__all__ = ["Actuation", "ActuationKind", "StateSplit"]

SX = ca.SX


@dataclass(frozen=True)
class StateSplit:
    """Symbolic pieces of a state (``theta``/``dtheta`` are None for rigid actuation)."""

    q: SX
    v: SX
    theta: SX | None
    dtheta: SX | None


class Actuation(ABC):
    """Common part of the actuation models (not instantiated directly).

    ``kind`` is the model's :class:`biped_opt.vocabulary.Actuation` (``RIGID`` or ``SOFT``, the
    names gaits and results use).
    """

    kind: ActuationKind

    def __init__(self, robot) -> None:
        model = robot.model
        self.robot = robot
        self.nq = int(model.nq)
        self.nv = int(model.nv)
        self.actuated_joints: tuple[str, ...] = tuple(robot.actuated_joints)
        self.na = len(self.actuated_joints)
        if len(robot.actuators) != self.na:
            raise BackendError(
                f"robot has {self.na} actuated joints but {len(robot.actuators)} actuator specs; "
                "they must correspond one to one"
            )
        q_idx, v_idx = [], []
        for name in self.actuated_joints:
            if not model.existJointName(name):
                raise UnknownNameError("joint", name, list(model.names))
            jm = model.joints[model.getJointId(name)]
            if jm.nq != 1 or jm.nv != 1:
                raise BackendError(
                    f"actuated joint {name!r} has nq={jm.nq}, nv={jm.nv}; actuated joints must be "
                    "1-DoF revolute or prismatic joints (nq = nv = 1)"
                )
            q_idx.append(int(jm.idx_q))
            v_idx.append(int(jm.idx_v))
        self.actuated_q_indices = np.array(q_idx, dtype=int)
        self.actuated_v_indices = np.array(v_idx, dtype=int)
        given = np.asarray(robot.actuated_v_indices, dtype=int).reshape(-1)
        if not np.array_equal(given, self.actuated_v_indices):
            raise BackendError(
                f"robot.actuated_v_indices {given.tolist()} disagree with the model's idx_v of "
                f"the actuated joints {self.actuated_v_indices.tolist()}"
            )
        self.motor_inertia = np.array([float(a.motor_inertia) for a in robot.actuators])
        self.motor_damping = np.array([float(a.motor_damping) for a in robot.actuators])
        self.torque_limit = np.array([float(a.torque_limit) for a in robot.actuators])
        # selection matrix S (na x nv): chi_dot = S v, generalised force = S^T u
        self.S = np.zeros((self.na, self.nv))
        self.S[np.arange(self.na), self.actuated_v_indices] = 1.0
        self.nu = self.na
        self.np = 0

    # ---- layout ------------------------------------------------------------------------------

    @property
    @abstractmethod
    def nx(self) -> int:
        """Number of states."""

    @property
    def is_elastic(self) -> bool:
        """Whether the model is series-elastic (``kind`` is ``Actuation.SOFT``)."""
        return self.kind is ActuationKind.SOFT

    @property
    def layout(self) -> StateLayout:
        """Where q, v (and theta, dtheta) sit in the state (:class:`StateLayout`)."""
        return StateLayout(self.nq, self.nv, self.na, self.is_elastic)

    @abstractmethod
    def split(self, x: SX) -> StateSplit:
        """Split a state (or a state derivative, same layout) into its blocks."""

    @abstractmethod
    def join(self, q: SX, v: SX, theta: SX | None = None, dtheta: SX | None = None) -> SX:
        """Inverse of :meth:`split`."""

    def chi(self, q: SX) -> SX:
        """Positions of the actuated joints chi [rad] (paper section 2.1)."""
        return ca.vertcat(*[q[int(i)] for i in self.actuated_q_indices])

    def actuated_velocity(self, v: SX) -> SX:
        return ca.vertcat(*[v[int(i)] for i in self.actuated_v_indices])

    def scatter(self, t: SX) -> SX:
        """S^T t: an na-vector placed on the actuated dofs of an nv-vector."""
        out = [SX(0)] * self.nv
        for k, i in enumerate(self.actuated_v_indices):
            out[int(i)] = t[k]
        return ca.vertcat(*out)

    def stiffness(self, p: SX) -> SX:
        """Full per-joint stiffness k (na,) [N m/rad] from the parameter vector p."""
        raise BackendError(f"{type(self).__name__} has no stiffness parameters (np = 0)")

    def link_armature(self) -> np.ndarray:
        """Inertia added to the diagonal of M on each dof (nv,) [kg m^2]."""
        return np.zeros(self.nv)

    @property
    def link_model(self) -> pin.Model:
        """The ``pinocchio.Model`` whose inertias the link dynamics use (``robot.model``)."""
        return self.robot.model

    @abstractmethod
    def state_names(self) -> list[str]:
        """Names of the state entries."""
