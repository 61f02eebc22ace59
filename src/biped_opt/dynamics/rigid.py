"""Rigid actuation, paper eqs. (1)-(2): ``x = [q, v]``, ``xdot = [qdot, a]``, ``nx = nq + nv``."""

from __future__ import annotations

from functools import cached_property

import casadi as ca
import numpy as np
import pinocchio as pin

from biped_opt.dynamics.actuation_base import SX, Actuation, ActuationKind, StateSplit
from biped_opt.errors import BackendError
from biped_opt.vocabulary import RotorInertia

__all__ = ["RigidActuation"]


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

    kind = ActuationKind.RIGID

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
        lay = self.layout
        return StateSplit(lay.take(x, "q"), lay.take(x, "v"), None, None)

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
