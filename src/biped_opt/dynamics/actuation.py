"""Actuation models: rigid (paper eqs. (1)-(2)) and series-elastic (paper eq. (3)).

Both read from the robot (see docs/design.md, section model): ``robot.model``,
``robot.actuated_joints`` (order of u, theta and k), ``robot.actuators`` (``motor_inertia``
[kg m^2], ``motor_damping`` [N m s/rad]), ``robot.actuated_v_indices`` and, for the tied
stiffness option, ``robot.symmetry.joint_pairs``.

State layouts:

* rigid: ``x = [q, v]``, ``xdot = [qdot, a]``; ``nx = nq + nv``.
* SEA:   ``x = [q, theta, v, dtheta]``, ``xdot = [qdot, thetadot, a, theta_ddot]``;
  ``nx = nq + nv + 2 na`` (``theta``: motor positions [rad], one per actuated joint).
"""

from __future__ import annotations

from abc import ABC, abstractmethod
from dataclasses import dataclass
from functools import cached_property

import casadi as ca
import numpy as np
import pinocchio as pin

from biped_opt.errors import BackendError, SymmetryError, UnknownNameError
from biped_opt.vocabulary import RotorInertia

SX = ca.SX


@dataclass(frozen=True)
class StateSplit:
    """Symbolic pieces of a state (``theta``/``dtheta`` are None for rigid actuation)."""

    q: SX
    v: SX
    theta: SX | None
    dtheta: SX | None


class Actuation(ABC):
    """Common part of the actuation models (not instantiated directly)."""

    kind: str = ""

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
        return self.kind == "sea"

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


class RigidActuation(Actuation):
    """Rigid actuators, eqs. (1)-(2): the motor rotates with its link.

    Link equation (nv rows):
    ``M_R(q) a + C_R(q, v) v + g(q) + B_R v = S^T u + J^T w``, ``B = diag(motor damping)`` on
    the actuated dofs.  ``M_R`` and ``C_R`` hold the motor inertia ``I_m`` as ``rotor_inertia``
    says (:class:`RotorInertia`; default the paper's ``LINK`` model).  ``x = [q, v]``, ``u`` =
    motor torques [N m], no parameters (``np = 0``).

    Args:
        robot: the Robot (design.md).
        rotor_inertia: where ``I_m`` enters (:class:`RotorInertia` or its value).
    """

    kind = "rigid"

    def __init__(self, robot, rotor_inertia: RotorInertia | str = RotorInertia.LINK) -> None:
        super().__init__(robot)
        try:
            self.rotor_inertia = RotorInertia(rotor_inertia)
        except ValueError:
            raise BackendError(
                f"unknown rotor inertia model {rotor_inertia!r}; valid: "
                f"{[r.value for r in RotorInertia]}"
            ) from None
        model = robot.model
        self._on_link = np.array(
            [
                self.rotor_inertia is RotorInertia.LINK
                and model.joints[model.getJointId(j)].shortname().startswith("JointModelR")
                for j in self.actuated_joints
            ],
            dtype=bool,
        )

    @property
    def nx(self) -> int:
        return self.nq + self.nv

    def split(self, x: SX) -> StateSplit:
        return StateSplit(x[0 : self.nq], x[self.nq : self.nq + self.nv], None, None)

    def join(self, q, v, theta=None, dtheta=None):
        return ca.vertcat(q, v)

    def link_armature(self) -> np.ndarray:
        """``I_m`` on the actuated dofs whose rotor is not on the link (nv,) [kg m^2]
        (``ARMATURE``, and prismatic joints under ``LINK``)."""
        arm = np.zeros(self.nv)
        arm[self.actuated_v_indices] = np.where(self._on_link, 0.0, self.motor_inertia)
        return arm

    @cached_property
    def link_model(self) -> pin.Model:
        """``robot.model`` with each revolute rotor's inertia on its driven body (``LINK``).

        The rotor is a massless thin disc about the joint axis ``a`` (joint frame):
        ``I_m (a a^T + (E - a a^T) / 2)`` is added to the body's rotational inertia.  Massless,
        it adds the same tensor about every point, and only ``a^T I a = I_m`` acts in the plane.
        """
        if not np.any(self._on_link):
            return self.robot.model
        model = self.robot.model.copy()
        data = model.createData()
        pin.forwardKinematics(model, data, pin.neutral(model))
        for name, inertia, on_link in zip(
            self.actuated_joints, self.motor_inertia, self._on_link, strict=True
        ):
            if not on_link or inertia == 0.0:
                continue
            jid = model.getJointId(name)
            axis = np.asarray(data.joints[jid].S, dtype=float).reshape(6, -1)[3:6, 0]
            axis = axis / np.linalg.norm(axis)
            aa = np.outer(axis, axis)
            rotor = inertia * (aa + 0.5 * (np.eye(3) - aa))
            body = model.inertias[jid]
            model.inertias[jid] = pin.Inertia(
                body.mass, body.lever.copy(), body.inertia.copy() + rotor
            )
        return model

    def rotor_force(self, q: np.ndarray, v: np.ndarray, a: np.ndarray) -> np.ndarray:
        """Generalised force of the motor inertia at a numeric state (nv,) [N m, N]: eq. (1)'s
        link-side inertial terms minus those of the bare links, ``rnea`` of
        :attr:`link_model` (+ armature) minus ``rnea`` of ``robot.model``."""
        (bare, d_bare), (with_rotor, d_rotor) = self._rnea_data
        tau = pin.rnea(with_rotor, d_rotor, q, v, a) - pin.rnea(bare, d_bare, q, v, a)
        return np.asarray(tau, dtype=float) + self.link_armature() * np.asarray(a, dtype=float)

    @cached_property
    def _rnea_data(self):
        """(model, data) of the bare links and of :attr:`link_model`, made once."""
        return tuple((m, m.createData()) for m in (self.robot.model, self.link_model))

    def link_force(self, x: SX, u: SX, p: SX) -> SX:
        """Generalised actuation force on the links, S^T (u - B v_act) [N m]."""
        s = self.split(x)
        return self.scatter(u - ca.DM(self.motor_damping) * self.actuated_velocity(s.v))

    def state_names(self) -> list[str]:
        names = [f"q[{i}]" for i in range(self.nq)] + [f"v[{i}]" for i in range(self.nv)]
        return names


class SeriesElasticActuation(Actuation):
    """Series elastic actuators, eq. (3), gyroscopic motor/link coupling neglected.

    Link (nv rows): ``M_S(q) a + C_S v + g = S^T K (theta - chi) + J^T w`` (no motor inertia and no
    damping on the links).  Motors (na rows): ``I theta_ddot + B theta_dot + K (theta - chi) = u``.
    ``K = diag(k)``; ``k = stiffness(p)`` with ``p`` the symbolic parameter vector.

    Args:
        robot: the Robot (design.md).
        tie_symmetric: if True, the left and right joints of each ``robot.symmetry.joint_pairs``
            pair share one stiffness parameter (paper section 2.4); actuated joints in no pair keep
            their own.  Parameters are ordered by the first appearance of a joint (or its pair) in
            ``robot.actuated_joints``.
    """

    kind = "sea"

    def __init__(self, robot, tie_symmetric: bool = True) -> None:
        super().__init__(robot)
        self.tie_symmetric = bool(tie_symmetric)
        P = np.zeros((self.na, self.na))
        labels: list[str] = []
        if self.tie_symmetric:
            partner: dict[str, str] = {}
            for a, b in robot.symmetry.joint_pairs:
                partner[a] = b
                partner[b] = a
            col_of: dict[str, int] = {}
            for i, name in enumerate(self.actuated_joints):
                other = partner.get(name)
                if other is not None and other not in self.actuated_joints:
                    raise SymmetryError(
                        f"actuated joint {name!r} is paired with {other!r}, which is not actuated; "
                        "tie_symmetric needs both joints of a pair actuated (or use "
                        "tie_symmetric=False)"
                    )
                if other is not None and other in col_of:
                    col = col_of[other]
                else:
                    col = len(labels)
                    labels.append(name if other is None else f"{name}|{other}")
                col_of[name] = col
                P[i, col] = 1.0
            P = P[:, : len(labels)]
        else:
            P = np.eye(self.na)
            labels = list(self.actuated_joints)
        self.parameter_map = P
        self.parameter_labels: tuple[str, ...] = tuple(labels)
        self.np = P.shape[1]

    @property
    def nx(self) -> int:
        return self.nq + self.nv + 2 * self.na

    def split(self, x: SX) -> StateSplit:
        nq, na, nv = self.nq, self.na, self.nv
        return StateSplit(
            x[0:nq],
            x[nq + na : nq + na + nv],
            x[nq : nq + na],
            x[nq + na + nv : nq + 2 * na + nv],
        )

    def join(self, q, v, theta=None, dtheta=None):
        if theta is None or dtheta is None:
            raise BackendError("a series-elastic state needs theta and dtheta")
        return ca.vertcat(q, theta, v, dtheta)

    def stiffness(self, p: SX) -> SX:
        """k = P p (na,) [N m/rad], P = ``parameter_map`` (na x np)."""
        if p.shape[0] != self.np:
            raise BackendError(
                f"stiffness parameter vector has {p.shape[0]} entries; need {self.np}"
            )
        return ca.mtimes(ca.DM(self.parameter_map), p)

    def deflection(self, x: SX) -> SX:
        """delta = theta - chi [rad]."""
        s = self.split(x)
        return s.theta - self.chi(s.q)

    def link_force(self, x: SX, u: SX, p: SX) -> SX:
        """S^T K (theta - chi) [N m]."""
        return self.scatter(self.stiffness(p) * self.deflection(x))

    def motor_residual(self, x: SX, theta_ddot: SX, u: SX, p: SX) -> SX:
        """I theta_ddot + B theta_dot + K (theta - chi) - u [N m] (eq. (3), second line)."""
        s = self.split(x)
        return (
            ca.DM(self.motor_inertia) * theta_ddot
            + ca.DM(self.motor_damping) * s.dtheta
            + self.stiffness(p) * self.deflection(x)
            - u
        )

    def motor_acceleration(self, x: SX, u: SX, p: SX) -> SX:
        """theta_ddot = I^-1 (u - B theta_dot - K (theta - chi)) [rad/s^2]."""
        if np.any(self.motor_inertia <= 0):
            raise BackendError(
                "series-elastic forward dynamics needs a positive motor_inertia on every actuator; "
                f"got {self.motor_inertia.tolist()}"
            )
        s = self.split(x)
        return (
            u - ca.DM(self.motor_damping) * s.dtheta - self.stiffness(p) * self.deflection(x)
        ) / ca.DM(self.motor_inertia)

    def state_names(self) -> list[str]:
        return (
            [f"q[{i}]" for i in range(self.nq)]
            + [f"theta[{j}]" for j in self.actuated_joints]
            + [f"v[{i}]" for i in range(self.nv)]
            + [f"dtheta[{j}]" for j in self.actuated_joints]
        )
