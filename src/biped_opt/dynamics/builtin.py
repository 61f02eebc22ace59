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

from dataclasses import dataclass

import casadi as ca
import numpy as np

from biped_opt.errors import BackendError

SX = ca.SX

_AXES = {
    "X": np.array([1.0, 0.0, 0.0]),
    "Y": np.array([0.0, 1.0, 0.0]),
    "Z": np.array([0.0, 0.0, 1.0]),
}

SUPPORTED_JOINTS = (
    "JointModelRX",
    "JointModelRY",
    "JointModelRZ",
    "JointModelRevoluteUnaligned",
    "JointModelRUBX",
    "JointModelRUBY",
    "JointModelRUBZ",
    "JointModelRevoluteUnboundedUnaligned",
    "JointModelPX",
    "JointModelPY",
    "JointModelPZ",
    "JointModelPrismaticUnaligned",
    "JointModelFreeFlyer",
    "JointModelPlanar",
)


# --------------------------------------------------------------------------------------------
# small SX helpers
# --------------------------------------------------------------------------------------------


def _skew(w: SX) -> SX:
    return ca.vertcat(
        ca.horzcat(0, -w[2], w[1]),
        ca.horzcat(w[2], 0, -w[0]),
        ca.horzcat(-w[1], w[0], 0),
    )


def _rot_axis(axis: np.ndarray, c: SX, s: SX) -> SX:
    """Rotation about a unit ``axis`` by the angle whose cosine/sine are ``c``/``s`` (Rodrigues)."""
    a = np.asarray(axis, dtype=float)
    if np.allclose(a, _AXES["X"]):
        return ca.vertcat(ca.horzcat(1, 0, 0), ca.horzcat(0, c, -s), ca.horzcat(0, s, c))
    if np.allclose(a, _AXES["Y"]):
        return ca.vertcat(ca.horzcat(c, 0, s), ca.horzcat(0, 1, 0), ca.horzcat(-s, 0, c))
    if np.allclose(a, _AXES["Z"]):
        return ca.vertcat(ca.horzcat(c, -s, 0), ca.horzcat(s, c, 0), ca.horzcat(0, 0, 1))
    k = SX(_skew_np(a))
    return SX.eye(3) + s * k + (1 - c) * ca.mtimes(k, k)


def _skew_np(w: np.ndarray) -> np.ndarray:
    return np.array([[0.0, -w[2], w[1]], [w[2], 0.0, -w[0]], [-w[1], w[0], 0.0]])


def _quat_matrix(x: SX, y: SX, z: SX, w: SX) -> SX:
    """Rotation matrix of the quaternion ``(x, y, z, w)`` (unit quaternion assumed, as Eigen)."""
    return ca.vertcat(
        ca.horzcat(1 - 2 * (y * y + z * z), 2 * (x * y - z * w), 2 * (x * z + y * w)),
        ca.horzcat(2 * (x * y + z * w), 1 - 2 * (x * x + z * z), 2 * (y * z - x * w)),
        ca.horzcat(2 * (x * z - y * w), 2 * (y * z + x * w), 1 - 2 * (x * x + y * y)),
    )


def _mcross(a: SX, b: SX) -> SX:
    """Spatial motion cross product ``a x b`` of 6-vectors (linear; angular)."""
    v, w = a[0:3], a[3:6]
    v2, w2 = b[0:3], b[3:6]
    return ca.vertcat(ca.cross(w, v2) + ca.cross(v, w2), ca.cross(w, w2))


def _fcross(a: SX, f: SX) -> SX:
    """Spatial force cross product ``a x* f`` (motion a, force f; both (linear; angular))."""
    v, w = a[0:3], a[3:6]
    lin, ang = f[0:3], f[3:6]
    return ca.vertcat(ca.cross(w, lin), ca.cross(w, ang) + ca.cross(v, lin))


@dataclass
class _BodyInertia:
    """Spatial inertia about the world origin: mass [kg], first moment h = m c [kg m], and the
    rotational inertia about the origin Ibar [kg m^2]."""

    mass: float | SX
    h: SX
    ibar: SX

    def apply(self, m: SX) -> SX:
        v, w = m[0:3], m[3:6]
        f = self.mass * v - ca.cross(self.h, w)
        n = ca.cross(self.h, v) + ca.mtimes(self.ibar, w)
        return ca.vertcat(f, n)

    def matrix(self) -> SX:
        hx = _skew(self.h)
        return ca.vertcat(
            ca.horzcat(self.mass * SX.eye(3), -hx),
            ca.horzcat(hx, self.ibar),
        )

    def __add__(self, other: _BodyInertia) -> _BodyInertia:
        return _BodyInertia(self.mass + other.mass, self.h + other.h, self.ibar + other.ibar)


@dataclass
class _JointInfo:
    index: int
    parent: int
    kind: str
    axis: np.ndarray | None
    idx_q: int
    idx_v: int
    nq: int
    nv: int
    placement_R: np.ndarray
    placement_p: np.ndarray
    S_local: np.ndarray  # 6 x nv, constant in the child frame


def _unaligned_axis(model, i: int, angular: bool) -> np.ndarray:
    """Axis of an unaligned joint, read from its (constant) motion subspace at the neutral
    configuration (the Python bindings do not expose ``axis`` for every unaligned joint type)."""
    import pinocchio as pin  # noqa: PLC0415

    jm = model.joints[i]
    jd = jm.createData()
    jm.calc(jd, pin.neutral(model))
    S = np.asarray(jd.S, dtype=float).reshape(6)
    axis = S[3:6] if angular else S[0:3]
    return axis / np.linalg.norm(axis)


def _joint_info(model, i: int) -> _JointInfo:
    jm = model.joints[i]
    kind = jm.shortname()
    if kind not in SUPPORTED_JOINTS:
        name = model.names[i]
        raise BackendError(
            f"joint {name!r} has type {kind}, which the builtin backend does not support; "
            f"supported types: {', '.join(SUPPORTED_JOINTS)} (or use backend='pinocchio')"
        )
    axis = None
    nv = jm.nv
    S = np.zeros((6, nv))
    if kind in ("JointModelRX", "JointModelRY", "JointModelRZ"):
        axis = _AXES[kind[-1]]
        S[3:6, 0] = axis
    elif kind in ("JointModelRUBX", "JointModelRUBY", "JointModelRUBZ"):
        axis = _AXES[kind[-1]]
        S[3:6, 0] = axis
    elif kind in ("JointModelRevoluteUnaligned", "JointModelRevoluteUnboundedUnaligned"):
        axis = _unaligned_axis(model, i, angular=True)
        S[3:6, 0] = axis
    elif kind in ("JointModelPX", "JointModelPY", "JointModelPZ"):
        axis = _AXES[kind[-1]]
        S[0:3, 0] = axis
    elif kind == "JointModelPrismaticUnaligned":
        axis = _unaligned_axis(model, i, angular=False)
        S[0:3, 0] = axis
    elif kind == "JointModelFreeFlyer":
        S[:, :] = np.eye(6)
    elif kind == "JointModelPlanar":
        S[0, 0] = 1.0
        S[1, 1] = 1.0
        S[5, 2] = 1.0
    placement = model.jointPlacements[i]
    return _JointInfo(
        index=i,
        parent=int(model.parents[i]),
        kind=kind,
        axis=axis,
        idx_q=int(jm.idx_q),
        idx_v=int(jm.idx_v),
        nq=int(jm.nq),
        nv=int(nv),
        placement_R=np.array(placement.rotation, dtype=float),
        placement_p=np.array(placement.translation, dtype=float).reshape(3),
        S_local=S,
    )


def _joint_transform(j: _JointInfo, q: SX) -> tuple[SX, SX]:
    """(R, p) of the joint's child frame in its parent joint frame (before the placement)."""
    qj = q[j.idx_q : j.idx_q + j.nq]
    zero3 = SX.zeros(3, 1)
    k = j.kind
    if k in ("JointModelRX", "JointModelRY", "JointModelRZ", "JointModelRevoluteUnaligned"):
        return _rot_axis(j.axis, ca.cos(qj[0]), ca.sin(qj[0])), zero3
    if k in ("JointModelRUBX", "JointModelRUBY", "JointModelRUBZ"):
        return _rot_axis(j.axis, qj[0], qj[1]), zero3
    if k == "JointModelRevoluteUnboundedUnaligned":
        return _rot_axis(j.axis, qj[0], qj[1]), zero3
    if k in ("JointModelPX", "JointModelPY", "JointModelPZ", "JointModelPrismaticUnaligned"):
        return SX.eye(3), SX(j.axis) * qj[0]
    if k == "JointModelFreeFlyer":
        return _quat_matrix(qj[3], qj[4], qj[5], qj[6]), qj[0:3]
    if k == "JointModelPlanar":
        return _rot_axis(_AXES["Z"], qj[2], qj[3]), ca.vertcat(qj[0], qj[1], 0)
    raise BackendError(f"unsupported joint type {k}")  # unreachable: checked in _joint_info


# --------------------------------------------------------------------------------------------
# the algorithms
# --------------------------------------------------------------------------------------------


class BuiltinAlgorithms:
    """World-frame recursive algorithms for one ``pinocchio.Model`` (see the module docstring)."""

    def __init__(self, model) -> None:
        self.model = model
        self.nq = int(model.nq)
        self.nv = int(model.nv)
        self.joints = [_joint_info(model, i) for i in range(1, model.njoints)]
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
            RJ, pJ = _joint_transform(j, q)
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

    def body_inertias(self, oR: dict, op: dict) -> dict[int, _BodyInertia]:
        out: dict[int, _BodyInertia] = {}
        for j, (m, c, I_c) in zip(self.joints, self._inertia, strict=True):
            R = oR[j.index]
            cw = op[j.index] + ca.mtimes(R, SX(c))
            I_w = ca.mtimes(ca.mtimes(R, SX(I_c)), R.T)
            cx = _skew(cw)
            ibar = I_w - m * ca.mtimes(cx, cx)
            out[j.index] = _BodyInertia(m, m * cw, ibar)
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
            acc = A[j.parent] + _mcross(V[j.parent], sv)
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
            F[i] = Y[i].apply(A[i]) + _fcross(V[i], Y[i].apply(V[i]))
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
            pA[i] = _fcross(V[i], Y[i].apply(V[i]))
            cb[i] = _mcross(V[j.parent], ca.mtimes(S[i], v[j.idx_v : j.idx_v + j.nv]))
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
            RJ, pJ = _joint_transform(j, q)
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
            Ap = Ap + _mcross(Vp, sv)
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
