"""Cartesian stiffness of a leg, paper eq. (15): ``K_L = J_L^{+T} K J_L^{+}``.

Choice of ``J_L`` (see :func:`leg_jacobian`): the planar rows ``(x, z)`` (optionally ``pitch``)
of the foot frame's LOCAL_WORLD_ALIGNED Jacobian with respect to the leg's actuated joints,
with the floating base held fixed (its columns dropped) and the axes those of the **world**, so
that ``K_zz`` is the stiffness along gravity.  When the leg contains loop closures (e.g. a
four-bar ankle), the passive joints are eliminated through the loop constraints
(``J_loop dq = 0``): ``dq_internal = N dchi`` with ``[J_loop; S] N = [0; I]``, and
``J_L = J_foot N`` restricted to the leg's actuated columns.
"""

from __future__ import annotations

from collections.abc import Sequence

import casadi as ca
import numpy as np

from biped_opt.errors import BackendError
from biped_opt.model.planar import BASE_JOINTS

SX = ca.SX

PLANAR_BASE_JOINTS = BASE_JOINTS
"""The planar base joints, whose columns the leg Jacobian drops (see the module docstring)."""


def cartesian_stiffness(J_L, k):
    """Cartesian stiffness ``K_L = J_L^{+T} diag(k) J_L^{+}`` (eq. (15)).

    Args:
        J_L: leg Jacobian, 2 x n_l (x, z) or 3 x n_l (x, z, pitch) [m/rad | 1]; numpy or CasADi.
        k: joint stiffness (n_l,) [N m/rad].

    Returns:
        K_L (2 x 2 [N/m] or 3 x 3), numpy when both inputs are numeric, CasADi otherwise.
        ``J_L^+`` is the Moore-Penrose pseudo-inverse; the CasADi version uses
        ``J^T (J J^T)^-1`` (full row rank, n_l >= rows).
    """
    if isinstance(J_L, (ca.SX, ca.MX)) or isinstance(k, (ca.SX, ca.MX)):
        J = J_L if isinstance(J_L, (ca.SX, ca.MX)) else ca.DM(np.asarray(J_L, dtype=float))
        if J.shape[0] > J.shape[1]:
            raise BackendError(
                f"symbolic Cartesian stiffness needs rows <= columns of J_L; got {J.shape}"
            )
        kk = k if isinstance(k, (ca.SX, ca.MX)) else ca.DM(np.asarray(k, dtype=float))
        pinv = ca.mtimes(J.T, ca.inv(ca.mtimes(J, J.T)))
        return ca.mtimes(ca.mtimes(pinv.T, ca.diag(kk)), pinv)
    J = np.asarray(J_L, dtype=float)
    kk = np.asarray(k, dtype=float).reshape(-1)
    if kk.shape[0] != J.shape[1]:
        raise BackendError(f"k has {kk.shape[0]} entries but J_L has {J.shape[1]} columns")
    pinv = np.linalg.pinv(J)
    return pinv.T @ np.diag(kk) @ pinv


def vertical_stiffness(J_L, k):
    """``K_zz`` [N/m]: the (z, z) element of :func:`cartesian_stiffness` (row 1: x, z[, pitch])."""
    return cartesian_stiffness(J_L, k)[1, 1]


def leg_actuated_joints(robot, foot) -> tuple[str, ...]:
    """Actuated joints of the leg of ``foot``: those that move the foot frame or a loop frame
    attached to the foot's kinematic branch (every actuated joint with the foot's joint, or one
    of the loop frames' joints of that branch, in its subtree)."""
    model = robot.model
    fid = model.getFrameId(foot.frame)
    foot_joint = int(model.frames[fid].parentJoint)
    support = set(model.supports[foot_joint]) if foot_joint > 0 else set()
    # joints whose subtree contains a loop frame on the foot's branch count as well
    branch_joints = {foot_joint}
    for lp in getattr(robot, "loops", ()):
        ja = int(model.frames[model.getFrameId(lp.frame_a)].parentJoint)
        jb = int(model.frames[model.getFrameId(lp.frame_b)].parentJoint)
        if ja in support or jb in support or ja == foot_joint or jb == foot_joint:
            branch_joints |= {ja, jb}
    movers: set[int] = set()
    for j in branch_joints:
        movers |= set(int(i) for i in model.supports[j])
    out = []
    for name in robot.actuated_joints:
        jid = int(model.getJointId(name))
        if jid in movers:
            out.append(name)
    if not out:
        raise BackendError(f"no actuated joint moves foot {foot.name!r}")
    return tuple(out)


def leg_jacobian(robot, multibody, foot, rows: Sequence[int] = (0, 2)) -> ca.Function:
    """``leg_jacobian_<foot>(q) -> J_L`` (len(rows) x n_l): see the module docstring.

    Args:
        robot: the Robot; multibody: its :class:`Multibody`; foot: a ``Foot`` of ``robot.feet``.
        rows: LOCAL_WORLD_ALIGNED rows of the foot frame: (0, 2) = (x, z), (0, 2, 4) adds pitch.
    """
    model = robot.model
    nv = model.nv
    q = SX.sym("q", model.nq)
    names = leg_actuated_joints(robot, foot)
    base = [
        int(model.joints[model.getJointId(n)].idx_v)
        for n in PLANAR_BASE_JOINTS
        if model.existJointName(n)
    ]
    internal = [i for i in range(nv) if i not in base]
    Jf = multibody.frame_jacobian(foot.frame)(q)[list(rows), :]
    act_v = [int(model.joints[model.getJointId(n)].idx_v) for n in robot.actuated_joints]
    loops = tuple(getattr(robot, "loops", ()))
    if loops:
        Jl = ca.vertcat(
            *[
                (multibody.frame_jacobian(lp.frame_b)(q) - multibody.frame_jacobian(lp.frame_a)(q))[
                    [0, 2], :
                ]
                for lp in loops
            ]
        )
        Sel = np.zeros((len(act_v), nv))
        Sel[np.arange(len(act_v)), act_v] = 1.0
        A = ca.vertcat(Jl[:, internal], SX(Sel[:, internal]))
        if A.shape[0] != A.shape[1]:
            raise BackendError(
                f"cannot eliminate passive joints: {len(internal)} internal dofs but "
                f"{Jl.shape[0]} loop rows + {len(act_v)} actuated joints"
            )
        rhs = ca.vertcat(SX.zeros(Jl.shape[0], len(act_v)), SX.eye(len(act_v)))
        N = ca.solve(A, rhs)  # internal dofs per unit actuated rate
        JL_all = ca.mtimes(Jf[:, internal], N)
        cols = [robot.actuated_joints.index(n) for n in names]
        JL = JL_all[:, cols]
    else:
        cols = [int(model.joints[model.getJointId(n)].idx_v) for n in names]
        JL = Jf[:, cols]
    return ca.Function(f"leg_jacobian_{foot.name}", [q], [JL], ["q"], ["J_L"])
