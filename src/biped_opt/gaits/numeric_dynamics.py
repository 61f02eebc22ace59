"""Constrained dynamics and impact map of a contact set in numeric Pinocchio (eqs. (1)-(5)).

Built from ``pinocchio.crba``, ``pinocchio.nonLinearEffects``, frame Jacobians
(``LOCAL_WORLD_ALIGNED`` rows (0, 2, 4) of a flat foot, (0, 2) of a point foot, (x, z) of
``frame_b`` minus ``frame_a`` of each loop) and the frame classical accelerations at zero joint
acceleration (the drift ``Jdot v``) -- not from the CasADi functions of the NLP, so that
:mod:`biped_opt.gaits.verify` checks a solution independently.  The KKT system
``[M -J^T; J 0] [a; w] = [tau - h; -Jdot v]`` is solved with numpy; the actuation is rigid
(eqs. (1)-(2): the motor inertia on the driven links or as armature, as the actuation model
places it, and ``S^T (u - B v_act)``) or series elastic (eq. (3): links driven by
``S^T K (theta - chi)``, motors ``I theta_ddot + B theta_dot + K (theta - chi) = u``).  No
Baumgarte stabilisation: the contacts are imposed at the acceleration level only, as in the NLP.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
import pinocchio as pin

from biped_opt.dynamics.state_layout import StateLayout
from biped_opt.errors import ProblemDefinitionError
from biped_opt.model.planar import CONTACT_ROWS
from biped_opt.vocabulary import FootKind

__all__ = ["NumericPhaseDynamics"]

_LWA = pin.ReferenceFrame.LOCAL_WORLD_ALIGNED


@dataclass(frozen=True)
class _Row:
    """Constraint block: ``sign_b * frame_b (rows) - frame_a (rows)`` (frame_a optional)."""

    frame_b: int
    frame_a: int | None
    rows: tuple[int, ...]


class NumericPhaseDynamics:
    """Constrained dynamics and impact map of one contact set, in numeric Pinocchio.

    Args:
        gp: the :class:`~biped_opt.gaits.builder.GaitProblem` (robot, actuation model).
        feet: names of the feet in contact (the loops of ``robot.loops`` are always active).
        parameters: the NLP parameter vector p (the stiffness parameters for SEA, empty for
            rigid); ``k = actuation_model.parameter_map @ p`` [N m/rad].

    Wrench layout and sign follow design.md: ``M a + h = tau + J^T w``.
    """

    def __init__(self, gp, feet: tuple[str, ...], parameters: np.ndarray | None = None) -> None:
        robot = gp.robot
        self.act = gp.actuation_model
        self.model = self.act.link_model  # robot.model, with rigid rotors on their links
        self.data = self.model.createData()
        self.nq, self.nv = int(self.model.nq), int(self.model.nv)
        if self.nq != self.nv:
            raise ProblemDefinitionError(
                f"verification needs a planar model with nq == nv; got nq={self.nq}, nv={self.nv}"
            )
        self.blocks = self._constraint_blocks(robot, feet)
        self.m = sum(len(b.rows) for b in self.blocks)
        self.na = self.act.na
        self.idx_q = np.asarray(self.act.actuated_q_indices, dtype=int)
        self.idx_v = np.asarray(self.act.actuated_v_indices, dtype=int)
        self.inertia = np.array([float(a.motor_inertia) for a in robot.actuators])
        self.damping = np.array([float(a.motor_damping) for a in robot.actuators])
        self.elastic = bool(self.act.is_elastic)
        p = np.zeros(0) if parameters is None else np.asarray(parameters, float).reshape(-1)
        self.k = self._spring_stiffness(p) if self.elastic else None
        self.armature = np.asarray(self.act.link_armature(), dtype=float)

    def _constraint_blocks(self, robot, feet: tuple[str, ...]) -> tuple[_Row, ...]:
        """The rows of the feet in contact, then of every loop closure of ``robot.loops``."""
        by_name = {f.name: f for f in robot.feet}
        blocks: list[_Row] = []
        for name in feet:
            if name not in by_name:
                raise ProblemDefinitionError(
                    f"unknown foot {name!r} in the contact set; feet: {list(by_name)}"
                )
            foot = by_name[name]
            blocks.append(_Row(self._fid(foot.frame), None, CONTACT_ROWS[FootKind(foot.kind)]))
        for lp in getattr(robot, "loops", ()):
            blocks.append(_Row(self._fid(lp.frame_b), self._fid(lp.frame_a), (0, 2)))
        return tuple(blocks)

    def _spring_stiffness(self, p: np.ndarray) -> np.ndarray:
        """``k = parameter_map @ p`` [N m/rad] of the series-elastic actuators."""
        P = np.asarray(self.act.parameter_map, dtype=float)
        if p.size != P.shape[1]:
            raise ProblemDefinitionError(
                f"series-elastic verification needs {P.shape[1]} stiffness parameters "
                f"(parameter_map {P.shape}); got {p.size}"
            )
        if np.any(self.inertia <= 0):
            raise ProblemDefinitionError(
                "series-elastic simulation needs a positive motor_inertia on every actuator; "
                f"got {self.inertia.tolist()}"
            )
        return P @ p

    def _fid(self, name: str) -> int:
        if not self.model.existFrame(name):
            raise ProblemDefinitionError(f"frame {name!r} is not in the model")
        return int(self.model.getFrameId(name))

    # ---- state layout ---------------------------------------------------------------------
    def split(self, x: np.ndarray):
        """(q, v, theta, dtheta) of a state (theta/dtheta None for rigid)."""
        lay = StateLayout(self.nq, self.nv, self.na, self.elastic)
        return lay.take(x, "q"), lay.take(x, "v"), lay.take(x, "theta"), lay.take(x, "dtheta")

    # ---- kinematics -----------------------------------------------------------------------
    def constraint_jacobian(self, q: np.ndarray) -> np.ndarray:
        """J (m x nv) of the active contacts and loops at q (forward kinematics done here)."""
        model, data = self.model, self.data
        pin.computeJointJacobians(model, data, q)
        out = np.zeros((self.m, self.nv))
        r = 0
        for b in self.blocks:
            J = pin.getFrameJacobian(model, data, b.frame_b, _LWA)
            if b.frame_a is not None:
                J = J - pin.getFrameJacobian(model, data, b.frame_a, _LWA)
            n = len(b.rows)
            out[r : r + n] = J[list(b.rows)]
            r += n
        return out

    def constraint_drift(self, q: np.ndarray, v: np.ndarray) -> np.ndarray:
        """Jdot v (m,) [m/s^2 | rad/s^2]: frame classical accelerations at a = 0."""
        model, data = self.model, self.data
        pin.forwardKinematics(model, data, q, v, np.zeros(self.nv))
        out = np.zeros(self.m)
        r = 0
        for b in self.blocks:
            acc = pin.getFrameClassicalAcceleration(model, data, b.frame_b, _LWA).vector
            if b.frame_a is not None:
                acc = acc - pin.getFrameClassicalAcceleration(model, data, b.frame_a, _LWA).vector
            n = len(b.rows)
            out[r : r + n] = acc[list(b.rows)]
            r += n
        return out

    def constraint_position(self, q: np.ndarray) -> np.ndarray:
        """c(q) (m,): foot (x, z[, pitch]) [m, rad] and loop gaps (x_b - x_a, z_b - z_a) [m]."""
        model, data = self.model, self.data
        pin.framesForwardKinematics(model, data, q)
        out = np.zeros(self.m)
        r = 0
        for b in self.blocks:
            Mb = data.oMf[b.frame_b]
            vals = [Mb.translation[0], Mb.translation[2]]
            if b.frame_a is not None:
                Ma = data.oMf[b.frame_a]
                vals = [vals[0] - Ma.translation[0], vals[1] - Ma.translation[2]]
            elif len(b.rows) == 3:
                R = Mb.rotation
                vals.append(np.arctan2(R[0, 2], R[0, 0]))
            n = len(b.rows)
            out[r : r + n] = vals
            r += n
        return out

    def mass_matrix(self, q: np.ndarray) -> np.ndarray:
        """Link mass matrix (+ the rigid motor inertia, on the links or as armature) [kg m^2]."""
        M = np.array(pin.crba(self.model, self.data, q))
        M = np.triu(M) + np.triu(M, 1).T  # crba may fill the upper triangle only
        return M + np.diag(self.armature)

    # ---- dynamics -------------------------------------------------------------------------
    def _kkt(self, M, J, rhs_a, rhs_c):
        nv, m = self.nv, self.m
        K = np.zeros((nv + m, nv + m))
        K[:nv, :nv] = M
        K[:nv, nv:] = -J.T
        K[nv:, :nv] = J
        sol = np.linalg.solve(K, np.concatenate([rhs_a, rhs_c]))
        return sol[:nv], sol[nv:]

    def xdot(self, x: np.ndarray, u: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """(xdot, w) of the constrained dynamics at state x, motor torques u [N m]."""
        q, v, theta, dtheta = self.split(x)
        M = self.mass_matrix(q)
        h = np.array(pin.nonLinearEffects(self.model, self.data, q, v))
        tau = np.zeros(self.nv)
        if self.elastic:
            spring = self.k * (theta - q[self.idx_q])
            tau[self.idx_v] = spring
            theta_ddot = (u - self.damping * dtheta - spring) / self.inertia
        else:
            tau[self.idx_v] = u - self.damping * v[self.idx_v]
        J = self.constraint_jacobian(q)
        drift = self.constraint_drift(q, v)
        a, w = self._kkt(M, J, tau - h, -drift)
        if self.elastic:
            return np.concatenate([v, dtheta, a, theta_ddot]), w
        return np.concatenate([v, a]), w

    def impact(self, x_minus: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """Inelastic impact, eq. (5): (x_plus, Lambda [N s | N m s]) with this contact set."""
        q, v, theta, dtheta = self.split(x_minus)
        M = self.mass_matrix(q)
        J = self.constraint_jacobian(q)
        dv, lam = self._kkt(M, J, np.zeros(self.nv), -J @ v)
        x_plus = x_minus.copy()
        nq, na = self.nq, self.na
        off = nq + na if self.elastic else nq
        x_plus[off : off + self.nv] = v + dv
        return x_plus, lam

    def rk4(self, x: np.ndarray, u: np.ndarray, duration: float, steps: int) -> np.ndarray:
        """Classical RK4 over ``duration`` [s] in ``steps`` equal steps, u constant."""
        dt = duration / steps
        for _ in range(steps):
            k1 = self.xdot(x, u)[0]
            k2 = self.xdot(x + 0.5 * dt * k1, u)[0]
            k3 = self.xdot(x + 0.5 * dt * k2, u)[0]
            k4 = self.xdot(x + dt * k3, u)[0]
            x = x + (dt / 6.0) * (k1 + 2 * k2 + 2 * k3 + k4)
        return x
