"""Constrained dynamics of a contact phase (eqs. (1)-(4), (8)) and the impact map (eq. (5)).

Implicit residual ``F(x, xdot, w, u, p)`` (``nx + m`` rows; rows follow the state layout, then
the constraint rows):

* rigid  ``[qdot - v;  rnea(q, v, a) + I_m a_act + B v_act - S^T u - J^T w;  J a - gamma]``
* SEA    ``[qdot - v;  thetadot - dtheta;  rnea(q, v, a) - S^T K (theta - chi) - J^T w;
  I theta_ddot + B dtheta + K (theta - chi) - u;  J a - gamma]``

It is built from RNEA, never from the mass matrix, so it stays cheap to differentiate.
The explicit form ``f(x, u, p) -> (xdot, w)`` solves the KKT system
``[M  -J^T; J  0] [a; w] = [tau - h; gamma]`` with ``M`` from CRBA (+ armature for rigid
actuation) and ``h = rnea(q, v, 0)`` by an LDL^T Schur-complement solve
(:func:`biped_opt.dynamics.linalg.kkt_solve`).

Both need ``nq == nv`` (planar models: ``qdot = v``).
"""

from __future__ import annotations

from functools import cached_property

import casadi as ca
import numpy as np

from biped_opt.dynamics.actuation import Actuation
from biped_opt.dynamics.contacts import ContactSet
from biped_opt.dynamics.linalg import kkt_solve
from biped_opt.dynamics.multibody import Multibody
from biped_opt.errors import BackendError

SX = ca.SX


def _check(mb: Multibody, act: Actuation, contacts: ContactSet) -> None:
    if mb.nq != mb.nv:
        raise BackendError(
            f"constrained dynamics needs nq == nv (qdot = v, a planar model); got nq={mb.nq}, "
            f"nv={mb.nv}: load the robot with the planar base (design.md)"
        )
    if act.nq != mb.nq or act.nv != mb.nv:
        raise BackendError(
            f"actuation model is for nq={act.nq}, nv={act.nv} but the multibody has "
            f"nq={mb.nq}, nv={mb.nv}"
        )
    if contacts.mb is not mb and contacts.mb.model is not mb.model:
        raise BackendError("the contact set was built for a different multibody model")
    if act.link_model is not mb.model:
        raise BackendError(
            "the multibody was built on another model than the actuation's link model (the "
            "rigid motor inertia sits on the links with RotorInertia.LINK): build it as "
            "Multibody(act.link_model), or use RotorInertia.ARMATURE on robot.model"
        )


class _Common:
    def __init__(self, mb: Multibody, act: Actuation, contacts: ContactSet) -> None:
        _check(mb, act, contacts)
        self.mb = mb
        self.act = act
        self.contacts = contacts
        self.nx = act.nx
        self.nu = act.nu
        self.np = act.np
        self.m = contacts.m
        self.nq, self.nv = mb.nq, mb.nv
        self._arm = act.link_armature()

    def _mass_matrix(self, q: SX) -> SX:
        M = self.mb.crba(q)
        if np.any(self._arm != 0):
            M = M + SX(np.diag(self._arm))
        return M

    def _link_inverse_dynamics(self, q: SX, v: SX, a: SX) -> SX:
        tau = self.mb.rnea(q, v, a)
        if np.any(self._arm != 0):
            tau = tau + ca.DM(self._arm) * a
        return tau


class ConstrainedDynamics(_Common):
    """Dynamics of one contact phase (actuation model + active contacts + loop closures).

    Attributes:
        implicit: ``F(x, xdot, w, u, p) -> r`` (nx + m rows), see the module docstring.
        explicit: ``f(x, u, p) -> (xdot, w)``.
        nx, nu, np, m: sizes of state, control, parameters, multipliers.
    """

    @cached_property
    def implicit(self) -> ca.Function:
        act, con = self.act, self.contacts
        x = SX.sym("x", self.nx)
        xdot = SX.sym("xdot", self.nx)
        w = SX.sym("w", self.m)
        u = SX.sym("u", self.nu)
        p = SX.sym("p", self.np)
        s, sd = act.split(x), act.split(xdot)
        q, v, a = s.q, s.v, sd.v
        J = con.jacobian_expr(q)
        link = self._link_inverse_dynamics(q, v, a) - act.link_force(x, u, p)
        if self.m:
            link = link - ca.mtimes(J.T, w)
        rows = [sd.q - v]
        if act.is_elastic:
            rows += [sd.theta - s.dtheta, link, act.motor_residual(x, sd.dtheta, u, p)]
        else:
            rows += [link]
        if self.m:
            rows.append(ca.mtimes(J, a) + con.drift_expr(q, v))
        r = ca.cse(ca.vertcat(*rows))
        return ca.Function("F", [x, xdot, w, u, p], [r], ["x", "xdot", "w", "u", "p"], ["r"])

    @cached_property
    def explicit(self) -> ca.Function:
        act, con = self.act, self.contacts
        x = SX.sym("x", self.nx)
        u = SX.sym("u", self.nu)
        p = SX.sym("p", self.np)
        s = act.split(x)
        q, v = s.q, s.v
        M = self._mass_matrix(q)
        h = self.mb.nle(q, v)
        rhs = act.link_force(x, u, p) - h
        J = con.jacobian_expr(q)
        gamma = -con.drift_expr(q, v)
        a, w = kkt_solve(M, J, rhs, gamma)
        if act.is_elastic:
            xdot = act.join(v, a, s.dtheta, act.motor_acceleration(x, u, p))
        else:
            xdot = act.join(v, a)
        xdot, w = ca.cse([xdot, w])
        return ca.Function("f", [x, u, p], [xdot, w], ["x", "u", "p"], ["xdot", "w"])


class ImpactMap(_Common):
    """Inelastic, non-sliding impact, eq. (5), for the post-impact contact set.

    ``contacts_after`` is the full contact set after the impact (the hitting foot, the feet
    already on the ground, and the loops).  Generalised velocity jump
    ``M(q) (v+ - v-) = J(q)^T Lambda``, ``J(q) v+ = 0``; ``q``, and for SEA ``theta`` and
    ``dtheta``, are continuous.  For rigid actuation ``M`` includes the motor inertia on the
    actuated dofs.  ``Lambda``: impulses [N s | N m s], layout of ``contacts_after``.

    Attributes:
        implicit: ``impact(x_minus, x_plus, Lambda, p) -> r`` (nx + m rows):
            ``[q+ - q-; (theta+ - theta-;) M (v+ - v-) - J^T Lambda; (dtheta+ - dtheta-;) J v+]``.
        explicit: ``impact_map(x_minus, p) -> (x_plus, Lambda)`` from the KKT system.
    """

    @cached_property
    def implicit(self) -> ca.Function:
        act, con = self.act, self.contacts
        xm = SX.sym("x_minus", self.nx)
        xp = SX.sym("x_plus", self.nx)
        lam = SX.sym("Lambda", self.m)
        p = SX.sym("p", self.np)
        sm, sp = act.split(xm), act.split(xp)
        q = sm.q
        M = self._mass_matrix(q)
        J = con.jacobian_expr(q)
        mom = ca.mtimes(M, sp.v - sm.v)
        if self.m:
            mom = mom - ca.mtimes(J.T, lam)
        rows = [sp.q - sm.q]
        if act.is_elastic:
            rows += [sp.theta - sm.theta, mom, sp.dtheta - sm.dtheta]
        else:
            rows += [mom]
        if self.m:
            rows.append(ca.mtimes(J, sp.v))
        r = ca.cse(ca.vertcat(*rows))
        return ca.Function(
            "impact", [xm, xp, lam, p], [r], ["x_minus", "x_plus", "Lambda", "p"], ["r"]
        )

    @cached_property
    def explicit(self) -> ca.Function:
        act, con = self.act, self.contacts
        xm = SX.sym("x_minus", self.nx)
        p = SX.sym("p", self.np)
        sm = act.split(xm)
        q = sm.q
        M = self._mass_matrix(q)
        J = con.jacobian_expr(q)
        # M dv - J^T Lambda = 0, J dv = -J v-
        dv, lam = kkt_solve(M, J, SX.zeros(self.nv, 1), -ca.mtimes(J, sm.v))
        vp = sm.v + dv
        if act.is_elastic:
            xp = act.join(q, vp, sm.theta, sm.dtheta)
        else:
            xp = act.join(q, vp)
        xp, lam = ca.cse([xp, lam])
        return ca.Function("impact_map", [xm, p], [xp, lam], ["x_minus", "p"], ["x_plus", "Lambda"])
