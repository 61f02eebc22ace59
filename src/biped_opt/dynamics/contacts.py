"""Holonomic constraints of a contact phase, paper eq. (4): active feet plus loop closures.

Rows (and multipliers ``w``), in this order:

1. each active foot, in the order given: flat foot 3 rows ``(x, z, pitch)`` of ``Foot.frame``;
   point foot 2 rows ``(x, z)``.  Multipliers: the wrench ``(f_x, f_z, m_y)`` [N, N, N m] (flat)
   or ``(f_x, f_z)`` [N] (point) applied at the frame origin, world axes;
2. each loop closure of ``robot.loops`` (always active): 2 rows, planar position of
   ``frame_b`` minus that of ``frame_a``, ``(x_b - x_a, z_b - z_a)``; multipliers: the force
   [N] (x, z) the ``frame_a`` side applies on the ``frame_b`` side (and its opposite on ``a``).

``c(q)`` gives the raw foot coordinates (x, z, pitch) — the gait code subtracts its targets — and
the loop gaps (zero when closed).  Pitch is ``atan2(R[0, 2], R[0, 0])`` of the frame rotation,
its rate is the world-y angular velocity (row 4 of the LOCAL_WORLD_ALIGNED Jacobian).  ``J`` is
``dc/dq`` (planar models: nq = nv), ``gamma(q, v) = -Jdot v``.
"""

from __future__ import annotations

from collections.abc import Sequence
from functools import cached_property
from typing import Any

import casadi as ca

from biped_opt.dynamics.multibody import Multibody
from biped_opt.errors import BackendError, UnknownNameError
from biped_opt.model.planar import CONTACT_ROWS
from biped_opt.vocabulary import FootKind

SX = ca.SX


class ContactSet:
    """Active feet (given) plus all loop closures of the robot, with their c, J, gamma.

    Args:
        robot: the Robot (design.md): ``robot.feet`` and ``robot.loops`` are read.
        multibody: the :class:`Multibody` of ``robot.model``.
        feet: the active feet, as ``Foot`` objects of ``robot.feet`` or their names.
    """

    def __init__(self, robot, multibody: Multibody, feet: Sequence[Any] = ()) -> None:
        self.robot = robot
        self.mb = multibody
        by_name = {f.name: f for f in robot.feet}
        active = []
        for f in feet:
            name = f if isinstance(f, str) else f.name
            if name not in by_name:
                raise UnknownNameError("foot", name, list(by_name))
            if any(a.name == name for a in active):
                raise BackendError(f"foot {name!r} is listed twice in the contact set")
            active.append(by_name[name])
        self.feet = tuple(active)
        for f in self.feet:
            if f.kind not in CONTACT_ROWS:
                raise BackendError(
                    f"foot {f.name!r} has kind {str(f.kind)!r}; valid: 'flat', 'point'"
                )
            multibody.frame_id(f.frame)
        self.loops = tuple(getattr(robot, "loops", ()))
        for lp in self.loops:
            multibody.frame_id(lp.frame_a)
            multibody.frame_id(lp.frame_b)
        self.slices: dict[str, slice] = {}
        self.row_labels: list[str] = []
        k = 0
        for f in self.feet:
            n = len(CONTACT_ROWS[f.kind])
            self.slices[f.name] = slice(k, k + n)
            comps = ("f_x", "f_z", "m_y")[:n]
            self.row_labels += [f"{f.name}.{c}" for c in comps]
            k += n
        for lp in self.loops:
            self.slices[lp.name] = slice(k, k + 2)
            self.row_labels += [f"{lp.name}.x", f"{lp.name}.z"]
            k += 2
        self.m = k
        nq, nv = multibody.nq, multibody.nv
        self.nq, self.nv = nq, nv
        self._q = ca.SX.sym("q", nq)
        self._v = ca.SX.sym("v", nv)

    def __repr__(self) -> str:
        names = [f.name for f in self.feet]
        return f"ContactSet(feet={names}, loops={len(self.loops)}, m={self.m})"

    @property
    def foot_names(self) -> tuple[str, ...]:
        """Names of the active feet, in row order."""
        return tuple(f.name for f in self.feet)

    # ---- expressions -------------------------------------------------------------------------

    def position_expr(self, q: SX) -> SX:
        rows = []
        for f in self.feet:
            p = self.mb.frame_position(f.frame)(q)
            rows += [p[0], p[2]]
            if f.kind == FootKind.FLAT:
                R = self.mb.frame_rotation(f.frame)(q)
                rows.append(ca.atan2(R[0, 2], R[0, 0]))
        for lp in self.loops:
            d = self.mb.frame_position(lp.frame_b)(q) - self.mb.frame_position(lp.frame_a)(q)
            rows += [d[0], d[2]]
        return ca.vertcat(*rows) if rows else SX(0, 1)

    def jacobian_expr(self, q: SX) -> SX:
        blocks = []
        for f in self.feet:
            J = self.mb.frame_jacobian(f.frame)(q)
            blocks.append(J[list(CONTACT_ROWS[f.kind]), :])
        for lp in self.loops:
            J = self.mb.frame_jacobian(lp.frame_b)(q) - self.mb.frame_jacobian(lp.frame_a)(q)
            blocks.append(J[[0, 2], :])
        return ca.vertcat(*blocks) if blocks else SX(0, self.nv)

    def drift_expr(self, q: SX, v: SX) -> SX:
        """Jdot v (m,) [m/s^2 | rad/s^2]."""
        blocks = []
        for f in self.feet:
            d = self.mb.frame_drift(f.frame)(q, v)
            blocks.append(d[list(CONTACT_ROWS[f.kind])])
        for lp in self.loops:
            d = self.mb.frame_drift(lp.frame_b)(q, v) - self.mb.frame_drift(lp.frame_a)(q, v)
            blocks.append(d[[0, 2]])
        return ca.vertcat(*blocks) if blocks else SX(0, 1)

    # ---- Functions ---------------------------------------------------------------------------

    @cached_property
    def c(self) -> ca.Function:
        """``contact_position(q) -> c`` (m,): foot (x, z[, pitch]) [m, rad], loop gaps [m]."""
        q = self._q
        return ca.Function("contact_position", [q], [ca.cse(self.position_expr(q))], ["q"], ["c"])

    @cached_property
    def J(self) -> ca.Function:
        """``contact_jacobian(q) -> J`` (m x nv) = dc/dq."""
        q = self._q
        return ca.Function("contact_jacobian", [q], [ca.cse(self.jacobian_expr(q))], ["q"], ["J"])

    @cached_property
    def gamma(self) -> ca.Function:
        """``contact_gamma(q, v) -> gamma`` (m,) = -Jdot v, so that J a = gamma (eq. (4a))."""
        q, v = self._q, self._v
        return ca.Function(
            "contact_gamma", [q, v], [ca.cse(-self.drift_expr(q, v))], ["q", "v"], ["gamma"]
        )

    @cached_property
    def invariants(self) -> ca.Function:
        """``contact_invariants(q, v) -> [c; J v]`` (2 m,), eq. (4b)."""
        q, v = self._q, self._v
        expr = ca.vertcat(self.position_expr(q), ca.mtimes(self.jacobian_expr(q), v))
        return ca.Function("contact_invariants", [q, v], [ca.cse(expr)], ["q", "v"], ["I"])
