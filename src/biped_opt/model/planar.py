"""Numeric planar frame quantities and the plane's row conventions (Pinocchio, no CasADi).

The planar rows of a frame quantity are ``(x, z, pitch)`` = rows ``(0, 2, 4)`` of the
``LOCAL_WORLD_ALIGNED`` 6-vector (linear; angular), see docs/design.md.
"""

from __future__ import annotations

import math

import numpy as np
import pinocchio as pin

from biped_opt.vocabulary import FootKind

GRAVITY = 9.81
"""Gravity acceleration [m/s^2], along -z."""

BASE_JOINTS = ("base_x", "base_z", "base_pitch")
"""Names of the three planar base joints the loader inserts before the URDF root link
(``q[0:3] = (x [m], z [m], pitch [rad])``)."""

PLANAR_ROWS = (0, 2, 4)
"""Rows (x, z, pitch) of a LOCAL_WORLD_ALIGNED 6-vector."""

CONTACT_ROWS: dict[FootKind, tuple[int, ...]] = {
    FootKind.FLAT: PLANAR_ROWS,
    FootKind.POINT: PLANAR_ROWS[:2],
}
"""LOCAL_WORLD_ALIGNED rows a foot contact constrains: (x, z, pitch) flat, (x, z) point."""


def frame_planar_pose(model: pin.Model, data: pin.Data, q: np.ndarray, frame: str) -> np.ndarray:
    """Planar pose ``(x [m], z [m], pitch [rad])`` of a frame in the world at configuration q.

    pitch is the rotation about +y: for R = R_y(pitch), pitch = atan2(R[0, 2], R[0, 0]).
    """
    fid = model.getFrameId(frame)
    pin.framesForwardKinematics(model, data, q)
    M = data.oMf[fid]
    R = M.rotation
    return np.array([M.translation[0], M.translation[2], math.atan2(R[0, 2], R[0, 0])])


def frame_planar_jacobian(
    model: pin.Model, data: pin.Data, q: np.ndarray, frame: str
) -> np.ndarray:
    """Planar Jacobian (3 x nv) of a frame: rows (x, z, pitch) of the LWA frame Jacobian."""
    fid = model.getFrameId(frame)
    J = pin.computeFrameJacobian(model, data, q, fid, pin.LOCAL_WORLD_ALIGNED)
    return J[list(PLANAR_ROWS), :]
