"""Symbols and constraint builders of a gait OCP (paper eq. (7), (11)).

:class:`GaitSymbols` holds the symbolic state, control and parameter of one gait problem and
builds its pieces: the contact wrench cone and centre of pressure (eq. (11) i-iii), the ground
and clearance rows (eq. (11) vi), boundary constraints on foot poses and invariants, the state
and torque bounds (eq. (11) iv-v) and the cost integrand of eq. (7).
"""

from __future__ import annotations

import casadi as ca
import numpy as np
import pinocchio as pin

from biped_opt.dynamics import ContactSet, Multibody, RigidActuation, SeriesElasticActuation
from biped_opt.gaits.options import GaitOptions
from biped_opt.ocp import BoundaryConstraint, PathConstraint
from biped_opt.vocabulary import Actuation, FootKind

__all__ = ["END_MARGIN", "GaitSymbols", "foot_offsets"]

SX = ca.SX

END_MARGIN = 1e-6
"""Distance of a ground constraint's window from the phase ends [-] (normalised time)."""


def foot_offsets(robot, foot, scale: float = 1.0) -> tuple[float, float]:
    """Heel and toe positions along the sole frame's x axis [m] (heel < 0 < toe), times
    ``scale`` (:attr:`GaitOptions.foot_length_scale`)."""
    heel = _in_sole_frame(robot, foot, foot.heel)
    toe = _in_sole_frame(robot, foot, foot.toe)
    return float(scale * heel[0]), float(scale * toe[0])


def _in_sole_frame(robot, foot, frame: str) -> np.ndarray:
    """Position of ``frame`` in the sole frame of ``foot`` [m] (both on the foot link, so
    constant; read at the reference configuration)."""
    model = robot.model
    data = model.createData()
    pin.framesForwardKinematics(model, data, robot.q_reference())
    sole = data.oMf[model.getFrameId(foot.frame)]
    return np.asarray(sole.actInv(data.oMf[model.getFrameId(frame)].translation), dtype=float)


class GaitSymbols:
    """Symbolic pieces shared by the phases of one gait problem.

    Attributes:
        robot, options: the robot and the modelling choices.
        act: the actuation model (rigid, or series elastic with tied stiffnesses).
        mb: the symbolic multibody model of its links.
        x, u, p: state, control and parameter symbols; q, v: the configuration and velocity
            parts of x.
        feet: the robot's feet by name.
    """

    def __init__(self, robot, actuation: Actuation, options: GaitOptions) -> None:
        self.robot = robot
        self.options = options
        if actuation is Actuation.SOFT:
            self.act = SeriesElasticActuation(robot, tie_symmetric=True)
        else:
            self.act = RigidActuation(robot, rotor_inertia=options.rotor_inertia)
        self.mb = Multibody(self.act.link_model, backend=options.backend)
        self.nx, self.nu, self.np = self.act.nx, self.act.nu, self.act.np
        self.x = SX.sym("x", self.nx)
        self.u = SX.sym("u", self.nu)
        self.p = SX.sym("p", self.np)
        self.feet = {f.name: f for f in robot.feet}
        self.q = self.act.split(self.x).q
        self.v = self.act.split(self.x).v

    # ---------------------------------------------------------------- kinematics
    def frame_z(self, frame: str) -> SX:
        """Height of a frame [m]."""
        return self.mb.frame_position(frame)(self.q)[2]

    def foot_low_points(self, foot) -> SX:
        """Heights of the frames that can touch the ground [m]; on a flat foot with
        ``options.foot_length_scale`` s != 1, of the points at s times their offsets from the
        sole frame."""
        s = float(self.options.foot_length_scale)
        if s == 1.0 or foot.kind != FootKind.FLAT:
            return ca.vertcat(*[self.frame_z(f) for f in foot.contact_frames])
        R = self.mb.frame_rotation(foot.frame)(self.q)
        p = self.mb.frame_position(foot.frame)(self.q)
        heights = []
        for f in foot.contact_frames:
            local = s * _in_sole_frame(self.robot, foot, f)
            heights.append(p[2] + ca.mtimes(R[2, :], SX(local)))
        return ca.vertcat(*heights)

    def contact_set(self, feet: tuple[str, ...]) -> ContactSet:
        """The contacts of the named feet (with the loop closures)."""
        return ContactSet(self.robot, self.mb, feet=feet)

    def foot_pose(self, foot: str) -> SX:
        """(x, z, pitch) of a foot's sole frame [m, m, rad], or (x, z) for a point foot."""
        cs = self.contact_set((foot,))
        return cs.c(self.q)[cs.slices[foot]]

    def invariants(self, contacts: ContactSet) -> SX:
        """Position and velocity invariants of the contacts and loops (eq. (4b))."""
        return contacts.invariants(self.q, self.v)

    # ---------------------------------------------------------------- constraints
    def cost(self, nz: int) -> ca.Function:
        """Integrand ``||u||^2`` [N^2 m^2] of eq. (7); its factor 1 / (m g L) is the problem's
        objective_scale."""
        z = SX.sym("z", nz)
        return ca.Function("torque_squared", [self.x, self.u, z, self.p], [ca.sumsqr(self.u)])

    def wrench_constraint(self, contacts: ContactSet, nz: int) -> PathConstraint | None:
        """Unilateral contact, friction cone and CoP in the sole (eq. (11) i-iii); None without
        feet in contact."""
        z = SX.sym("z", nz)
        rows = []
        mu = self.options.friction
        for name in contacts.foot_names:
            foot = self.feet[name]
            w = z[contacts.slices[name]]
            fx, fz = w[0], w[1]
            rows += [fz, mu * fz - fx, mu * fz + fx]
            if foot.kind == FootKind.FLAT:
                my = w[2]
                heel, toe = foot_offsets(self.robot, foot, self.options.foot_length_scale)
                # CoP offset along the sole = -m_y / f_z, within [heel, toe]
                rows += [-my - heel * fz, toe * fz + my]
        if not rows:
            return None
        fn = ca.Function("contact_wrench", [self.x, self.u, z, self.p], [ca.vertcat(*rows)])
        return PathConstraint("contact_wrench", fn, lower=0.0, upper=np.inf)

    def ground_constraint(
        self,
        feet: tuple[str, ...],
        nz: int,
        clearance: float,
        window: tuple[float, float] | None,
        name: str,
    ) -> PathConstraint:
        """The feet's low points at least ``clearance`` [m] above the ground over ``window``
        (normalised phase time; None: the whole phase) (eq. (11) vi)."""
        z = SX.sym("z", nz)
        rows = ca.vertcat(*[self.foot_low_points(self.feet[f]) for f in feet])
        fn = ca.Function(name, [self.x, self.u, z, self.p], [rows])
        # Never at the phase ends: there the guard or the periodicity already puts the foot on
        # the ground, and an inequality active together with those equalities breaks LICQ.
        lo, hi = window if window is not None else (0.0, 1.0)
        window = (max(lo, END_MARGIN), min(hi, 1.0 - END_MARGIN))
        return PathConstraint(name, fn, lower=clearance, upper=np.inf, window=window)

    def boundary(self, name: str, expr: SX, target) -> BoundaryConstraint:
        """The boundary equality ``expr(x, p) = target``."""
        fn = ca.Function(name, [self.x, self.p], [expr])
        target = np.asarray(target, dtype=float).reshape(-1)
        return BoundaryConstraint(name, fn, lower=target, upper=target)

    # ---------------------------------------------------------------- bounds
    def state_bounds(self) -> tuple[np.ndarray, np.ndarray]:
        """Joint position and speed limits, motor speed limits (eq. (11) iv) [rad, rad/s]."""
        model = self.robot.model
        qlo = np.array(model.lowerPositionLimit, dtype=float)
        qhi = np.array(model.upperPositionLimit, dtype=float)
        qlo[:3], qhi[:3] = -np.inf, np.inf
        qlo[~np.isfinite(qlo) | (qlo < -1e10)] = -np.inf
        qhi[~np.isfinite(qhi) | (qhi > 1e10)] = np.inf
        vlim = np.array(model.velocityLimit, dtype=float)
        if self.options.velocity_limit is not None:
            vlim[:] = float(self.options.velocity_limit)
        vlim[:3] = np.inf
        vlim[~np.isfinite(vlim) | (vlim <= 0) | (vlim > 1e10)] = np.inf
        parts_lo, parts_hi = [qlo], [qhi]
        idx = self.act.actuated_v_indices if hasattr(self.act, "actuated_v_indices") else None
        idx = np.asarray(self.robot.actuated_v_indices if idx is None else idx)
        if self.act.is_elastic:
            # motor angles are not limited (the paper bounds motor torque and speed only); a soft
            # spring under a gravity load needs deflections of a radian or more
            parts_lo.append(np.full(idx.size, -np.inf))
            parts_hi.append(np.full(idx.size, np.inf))
        parts_lo.append(-vlim)
        parts_hi.append(vlim)
        if self.act.is_elastic:
            parts_lo.append(-vlim[idx])
            parts_hi.append(vlim[idx])
        return np.concatenate(parts_lo), np.concatenate(parts_hi)

    def torque_bounds(self) -> tuple[np.ndarray, np.ndarray]:
        """Motor torque limits (eq. (11) v) [N m]."""
        lim = np.array([a.torque_limit for a in self.robot.actuators], dtype=float)
        lim[~np.isfinite(lim) | (lim <= 0)] = np.inf
        return -lim, lim
