"""Joints for the builtin backend: the supported Pinocchio joint types, their constant motion
subspaces in the child frame, and their transforms as functions of q (CasADi SX)."""

from __future__ import annotations

from dataclasses import dataclass

import casadi as ca
import numpy as np
import pinocchio as pin

from biped_opt.dynamics.spatial import AXES, quat_matrix, rot_axis
from biped_opt.errors import BackendError

SX = ca.SX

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


@dataclass
class JointInfo:
    """One joint of the model as the builtin algorithms read it."""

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
    jm = model.joints[i]
    jd = jm.createData()
    jm.calc(jd, pin.neutral(model))
    S = np.asarray(jd.S, dtype=float).reshape(6)
    axis = S[3:6] if angular else S[0:3]
    return axis / np.linalg.norm(axis)


def joint_info(model, i: int) -> JointInfo:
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
        axis = AXES[kind[-1]]
        S[3:6, 0] = axis
    elif kind in ("JointModelRUBX", "JointModelRUBY", "JointModelRUBZ"):
        axis = AXES[kind[-1]]
        S[3:6, 0] = axis
    elif kind in ("JointModelRevoluteUnaligned", "JointModelRevoluteUnboundedUnaligned"):
        axis = _unaligned_axis(model, i, angular=True)
        S[3:6, 0] = axis
    elif kind in ("JointModelPX", "JointModelPY", "JointModelPZ"):
        axis = AXES[kind[-1]]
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
    return JointInfo(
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


def joint_transform(j: JointInfo, q: SX) -> tuple[SX, SX]:
    """(R, p) of the joint's child frame in its parent joint frame (before the placement)."""
    qj = q[j.idx_q : j.idx_q + j.nq]
    zero3 = SX.zeros(3, 1)
    k = j.kind
    if k in ("JointModelRX", "JointModelRY", "JointModelRZ", "JointModelRevoluteUnaligned"):
        return rot_axis(j.axis, ca.cos(qj[0]), ca.sin(qj[0])), zero3
    if k in ("JointModelRUBX", "JointModelRUBY", "JointModelRUBZ"):
        return rot_axis(j.axis, qj[0], qj[1]), zero3
    if k == "JointModelRevoluteUnboundedUnaligned":
        return rot_axis(j.axis, qj[0], qj[1]), zero3
    if k in ("JointModelPX", "JointModelPY", "JointModelPZ", "JointModelPrismaticUnaligned"):
        return SX.eye(3), SX(j.axis) * qj[0]
    if k == "JointModelFreeFlyer":
        return quat_matrix(qj[3], qj[4], qj[5], qj[6]), qj[0:3]
    if k == "JointModelPlanar":
        return rot_axis(AXES["Z"], qj[2], qj[3]), ca.vertcat(qj[0], qj[1], 0)
    raise BackendError(f"unsupported joint type {k}")  # unreachable: checked in joint_info
