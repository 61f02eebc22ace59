"""Built-in symbolic rigid-body algorithms on CasADi SX, driven by a ``pinocchio.Model``.

Everything here is written from the textbook formulation of the algorithms (Featherstone,
*Rigid Body Dynamics Algorithms*, 2008) in **world coordinates**: spatial motion and force vectors
are 6-vectors ``(linear; angular)`` expressed in the world frame at the world origin.  In this form

* velocities and accelerations add along the tree without coordinate changes,
  ``V_i = V_parent + S_i qd_i``, ``A_i = A_parent + S_i qdd_i + V_i x (S_i qd_i)``
  (``S_i`` is the joint motion subspace mapped to the world; every supported joint has a constant
  motion subspace in its child frame, so ``d/dt S_i = V_i x S_i``);
* forces and (articulated) inertias are summed over sub-trees without coordinate changes.

Numbers taken from the model: ``parents``, ``jointPlacements``, ``inertias``, ``joints[i]``
(type via ``shortname()``, ``idx_q``, ``idx_v``, axis of unaligned joints), ``armature``,
``gravity`` and ``frames``.  Supported joint types: revolute (RX, RY, RZ, unaligned), revolute
unbounded (RUBX, RUBY, RUBZ, unaligned; ``q = (cos, sin)``), prismatic (PX, PY, PZ, unaligned),
free-flyer (``q = (p, quaternion x y z w)``, velocity in the child frame) and planar
(``q = (x, y, cos, sin)``, velocity in the child frame).
"""

from __future__ import annotations

import casadi as ca
import numpy as np

from biped_opt.dynamics.joints import SUPPORTED_JOINTS, joint_info, joint_transform
from biped_opt.dynamics.spatial import BodyInertia, fcross, mcross, skew
from biped_opt.errors import BackendError

__all__ = ["SUPPORTED_JOINTS", "BuiltinAlgorithms"]

SX = ca.SX


class BuiltinAlgorithms:
    """World-frame recursive algorithms for one ``pinocchio.Model`` (see the module docstring)."""

    def __init__(self, model) -> None:
        self.model = model
        self.nq = int(model.nq)
        self.nv = int(model.nv)
        self.joints = [joint_info(model, i) for i in range(1, model.njoints)]
        self.armature = np.array(model.armature, dtype=float).reshape(-1)
        g = model.gravity
        self.gravity = np.concatenate(
            [np.asarray(g.linear).reshape(3), np.asarray(g.angular).reshape(3)]
        )
        self._inertia = []
        for i in range(1, model.njoints):
            Y = model.inertias[i]
            self._inertia.append(
                (
                    float(Y.mass),
                    np.asarray(Y.lever, dtype=float).reshape(3),
                    np.asarray(Y.inertia, dtype=float).reshape(3, 3),
                )
            )
        # children/support sets
        self._support: dict[int, list[int]] = {0: []}
        for j in self.joints:
            self._support[j.index] = self._support[j.parent] + [j.index]

    # ---- kinematics ------------------------------------------------------------------------

    def placements(self, q: SX) -> tuple[dict[int, SX], dict[int, SX]]:
        """World rotation and position of every joint frame, keyed by joint index (0 = world)."""
        oR: dict[int, SX] = {0: SX.eye(3)}
        op: dict[int, SX] = {0: SX.zeros(3, 1)}
        for j in self.joints:
            RJ, pJ = joint_transform(j, q)
            R0 = SX(j.placement_R)
            p0 = SX(j.placement_p)
            R_l = ca.mtimes(R0, RJ)
            p_l = p0 + ca.mtimes(R0, pJ)
            oR[j.index] = ca.mtimes(oR[j.parent], R_l)
            op[j.index] = op[j.parent] + ca.mtimes(oR[j.parent], p_l)
        return oR, op

    def motion_subspaces(self, oR: dict, op: dict) -> dict[int, SX]:
        """World-frame (at the origin) motion subspace ``S_i`` (6 x nv_i) of each joint."""
        S: dict[int, SX] = {}
        for j in self.joints:
            cols = []
            for c in range(j.nv):
                s = j.S_local[:, c]
                ang = ca.mtimes(oR[j.index], SX(s[3:6]))
                lin = ca.mtimes(oR[j.index], SX(s[0:3])) + ca.cross(op[j.index], ang)
                cols.append(ca.vertcat(lin, ang))
            S[j.index] = ca.horzcat(*cols)
        return S

    def body_inertias(self, oR: dict, op: dict) -> dict[int, BodyInertia]:
        out: dict[int, BodyInertia] = {}
        for j, (m, c, I_c) in zip(self.joints, self._inertia, strict=True):
            R = oR[j.index]
            cw = op[j.index] + ca.mtimes(R, SX(c))
            I_w = ca.mtimes(ca.mtimes(R, SX(I_c)), R.T)
            cx = skew(cw)
            ibar = I_w - m * ca.mtimes(cx, cx)
            out[j.index] = BodyInertia(m, m * cw, ibar)
        return out

    def _velocities(self, S: dict, v: SX) -> dict[int, SX]:
        V: dict[int, SX] = {0: SX.zeros(6, 1)}
        for j in self.joints:
            V[j.index] = V[j.parent] + ca.mtimes(S[j.index], v[j.idx_v : j.idx_v + j.nv])
        return V

    def _accelerations(self, S: dict, V: dict, v: SX, a: SX | None, a0: SX) -> dict[int, SX]:
        A: dict[int, SX] = {0: a0}
        for j in self.joints:
            sv = ca.mtimes(S[j.index], v[j.idx_v : j.idx_v + j.nv])
            acc = A[j.parent] + mcross(V[j.parent], sv)
            if a is not None:
                acc = acc + ca.mtimes(S[j.index], a[j.idx_v : j.idx_v + j.nv])
            A[j.index] = acc
        return A

    # ---- dynamics --------------------------------------------------------------------------

    def rnea(self, q: SX, v: SX, a: SX) -> SX:
        """Inverse dynamics ``tau = M(q) a + C(q, v) v + g(q)`` (+ armature * a) [N m | N]."""
        oR, op = self.placements(q)
        S = self.motion_subspaces(oR, op)
        Y = self.body_inertias(oR, op)
        V = self._velocities(S, v)
        A = self._accelerations(S, V, v, a, SX(-self.gravity))
        F: dict[int, SX] = {}
        for j in self.joints:
            i = j.index
            F[i] = Y[i].apply(A[i]) + fcross(V[i], Y[i].apply(V[i]))
        tau = [None] * self.nv
        for j in reversed(self.joints):
            i = j.index
            t = ca.mtimes(S[i].T, F[i])
            for c in range(j.nv):
                k = j.idx_v + c
                tau[k] = t[c] + self.armature[k] * a[k]
            if j.parent > 0:
                F[j.parent] = F[j.parent] + F[i]
        return ca.vertcat(*tau)

    def crba(self, q: SX) -> SX:
        """Joint-space inertia matrix M(q) (+ diag(armature)) [kg m^2 | kg]."""
        oR, op = self.placements(q)
        S = self.motion_subspaces(oR, op)
        Y = self.body_inertias(oR, op)
        Yc = dict(Y)
        for j in reversed(self.joints):
            if j.parent > 0:
                Yc[j.parent] = Yc[j.parent] + Yc[j.index]
        M = SX.zeros(self.nv, self.nv)
        for j in self.joints:
            i = j.index
            Fi = ca.horzcat(*[Yc[i].apply(S[i][:, c]) for c in range(j.nv)])
            for k in self._support[i]:
                jk = self.joints[k - 1]
                blk = ca.mtimes(S[k].T, Fi)
                M[jk.idx_v : jk.idx_v + jk.nv, j.idx_v : j.idx_v + j.nv] = blk
                if k != i:
                    M[j.idx_v : j.idx_v + j.nv, jk.idx_v : jk.idx_v + jk.nv] = blk.T
        for k in range(self.nv):
            if self.armature[k] != 0.0:
                M[k, k] = M[k, k] + self.armature[k]
        return M

    def aba(self, q: SX, v: SX, tau: SX) -> SX:
        """Forward dynamics by the articulated-body algorithm (world frame): a(q, v, tau)."""
        oR, op = self.placements(q)
        S = self.motion_subspaces(oR, op)
        Y = self.body_inertias(oR, op)
        V = self._velocities(S, v)
        IA: dict[int, SX] = {}
        pA: dict[int, SX] = {}
        cb: dict[int, SX] = {}
        for j in self.joints:
            i = j.index
            IA[i] = Y[i].matrix()
            pA[i] = fcross(V[i], Y[i].apply(V[i]))
            cb[i] = mcross(V[j.parent], ca.mtimes(S[i], v[j.idx_v : j.idx_v + j.nv]))
        U: dict[int, SX] = {}
        Dinv: dict[int, SX] = {}
        u: dict[int, SX] = {}
        for j in reversed(self.joints):
            i = j.index
            Ui = ca.mtimes(IA[i], S[i])
            D = ca.mtimes(S[i].T, Ui) + SX(np.diag(self.armature[j.idx_v : j.idx_v + j.nv]))
            if j.nv == 1:
                Di = 1 / D
            else:
                Di = ca.inv(D)
            ui = tau[j.idx_v : j.idx_v + j.nv] - ca.mtimes(S[i].T, pA[i])
            U[i], Dinv[i], u[i] = Ui, Di, ui
            if j.parent > 0:
                UD = ca.mtimes(Ui, Di)
                Ia = IA[i] - ca.mtimes(UD, Ui.T)
                pa = pA[i] + ca.mtimes(Ia, cb[i]) + ca.mtimes(UD, ui)
                IA[j.parent] = IA[j.parent] + Ia
                pA[j.parent] = pA[j.parent] + pa
        A: dict[int, SX] = {0: SX(-self.gravity)}
        acc = [None] * self.nv
        for j in self.joints:
            i = j.index
            Ai = A[j.parent] + cb[i]
            qdd = ca.mtimes(Dinv[i], u[i] - ca.mtimes(U[i].T, Ai))
            A[i] = Ai + ca.mtimes(S[i], qdd)
            for c in range(j.nv):
                acc[j.idx_v + c] = qdd[c]
        return ca.vertcat(*acc)

    # ---- frames ----------------------------------------------------------------------------

    def _frame_data(self, frame_id: int) -> tuple[int, np.ndarray, np.ndarray]:
        f = self.model.frames[frame_id]
        pl = f.placement
        return (
            int(f.parentJoint),
            np.array(pl.rotation, dtype=float),
            np.array(pl.translation).reshape(3),
        )

    def frame_placement(self, q: SX, frame_id: int) -> tuple[SX, SX]:
        jid, R_f, p_f = self._frame_data(frame_id)
        oR, op = self._placements_support(q, jid)
        R = ca.mtimes(oR[jid], SX(R_f))
        p = op[jid] + ca.mtimes(oR[jid], SX(p_f))
        return R, p

    def _placements_support(self, q: SX, jid: int) -> tuple[dict, dict]:
        """Placements of the joints supporting ``jid`` only (cheaper for a single frame)."""
        oR: dict[int, SX] = {0: SX.eye(3)}
        op: dict[int, SX] = {0: SX.zeros(3, 1)}
        for i in self._support[jid]:
            j = self.joints[i - 1]
            RJ, pJ = joint_transform(j, q)
            R0 = SX(j.placement_R)
            R_l = ca.mtimes(R0, RJ)
            p_l = SX(j.placement_p) + ca.mtimes(R0, pJ)
            oR[i] = ca.mtimes(oR[j.parent], R_l)
            op[i] = op[j.parent] + ca.mtimes(oR[j.parent], p_l)
        return oR, op

    def _support_subspaces(self, oR: dict, op: dict, jid: int) -> dict[int, SX]:
        S: dict[int, SX] = {}
        for i in self._support[jid]:
            j = self.joints[i - 1]
            cols = []
            for c in range(j.nv):
                s = j.S_local[:, c]
                ang = ca.mtimes(oR[i], SX(s[3:6]))
                lin = ca.mtimes(oR[i], SX(s[0:3])) + ca.cross(op[i], ang)
                cols.append(ca.vertcat(lin, ang))
            S[i] = ca.horzcat(*cols)
        return S

    def frame_jacobian(self, q: SX, frame_id: int) -> SX:
        """6 x nv Jacobian of the frame, LOCAL_WORLD_ALIGNED: (linear velocity of the frame
        origin; angular velocity), world axes."""
        jid, R_f, p_f = self._frame_data(frame_id)
        oR, op = self._placements_support(q, jid)
        S = self._support_subspaces(oR, op, jid)
        p = op[jid] + ca.mtimes(oR[jid], SX(p_f))
        J = SX.zeros(6, self.nv)
        for i in self._support[jid]:
            j = self.joints[i - 1]
            for c in range(j.nv):
                s = S[i][:, c]
                J[0:3, j.idx_v + c] = s[0:3] + ca.cross(s[3:6], p)
                J[3:6, j.idx_v + c] = s[3:6]
        return J

    def frame_drift(self, q: SX, v: SX, frame_id: int) -> SX:
        """Classical acceleration of the frame at a = 0, LOCAL_WORLD_ALIGNED (= Jdot v)."""
        jid, R_f, p_f = self._frame_data(frame_id)
        oR, op = self._placements_support(q, jid)
        S = self._support_subspaces(oR, op, jid)
        p = op[jid] + ca.mtimes(oR[jid], SX(p_f))
        Vp = SX.zeros(6, 1)
        Ap = SX.zeros(6, 1)
        for i in self._support[jid]:
            j = self.joints[i - 1]
            sv = ca.mtimes(S[i], v[j.idx_v : j.idx_v + j.nv])
            Ap = Ap + mcross(Vp, sv)
            Vp = Vp + sv
        w = Vp[3:6]
        vel_p = Vp[0:3] + ca.cross(w, p)
        lin = Ap[0:3] + ca.cross(Ap[3:6], p) + ca.cross(w, vel_p)
        return ca.vertcat(lin, Ap[3:6])

    def center_of_mass(self, q: SX) -> SX:
        oR, op = self.placements(q)
        total = 0.0
        acc = SX.zeros(3, 1)
        for j, (m, c, _I) in zip(self.joints, self._inertia, strict=True):
            if m == 0.0:
                continue
            acc = acc + m * (op[j.index] + ca.mtimes(oR[j.index], SX(c)))
            total += m
        if total <= 0.0:
            raise BackendError("the model has zero total mass; the centre of mass is undefined")
        return acc / total
