"""Series elastic actuation, paper eq. (3): ``x = [q, theta, v, dtheta]``,
``xdot = [qdot, thetadot, a, theta_ddot]``, ``nx = nq + nv + 2 na`` (``theta``: motor positions
[rad], one per actuated joint); stiffness parameters ``p`` (tied across the left/right pairs of
``robot.symmetry.joint_pairs`` by default)."""

from __future__ import annotations

import casadi as ca
import numpy as np

from biped_opt.dynamics.actuation_base import SX, Actuation, ActuationKind, StateSplit
from biped_opt.errors import BackendError, SymmetryError

__all__ = ["SeriesElasticActuation"]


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

    kind = ActuationKind.SOFT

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
        lay = self.layout
        return StateSplit(
            lay.take(x, "q"), lay.take(x, "v"), lay.take(x, "theta"), lay.take(x, "dtheta")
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
