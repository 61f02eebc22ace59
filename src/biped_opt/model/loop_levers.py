"""Scaled output levers of a robot's closed loops (a four-bar's transmission ratio as an option).

SoftLegs' ankle four-bar is a parallelogram (crank and foot lever both 0.03 m): the foot turns
with the crank, a 1:1 transmission.  The paper states no ratio, so the ratio is one of our
choices; :func:`scale_loop_levers` varies it.

With scale ``s`` the anchor of every loop closure on its child link (for SoftLegs the
coupler-foot hinge on the foot) moves to ``s`` times its distance from the child link's frame
origin, which the URDF puts on the link's proximal joint axis (the foot hinge): the output
lever becomes ``s`` times as long.  The anchor on the parent link (the coupler's end) is then
placed where the moved child anchor is in the zero configuration, so the loop still closes there
and the coupler's length follows from the new geometry.  Near the zero configuration the output
link turns ``1 / s`` times as fast as the crank, and a crank torque reaches it multiplied by
``s``.  Masses and inertias are not changed.
"""

from __future__ import annotations

import dataclasses
import math
from pathlib import Path

import numpy as np
import pinocchio as pin

from biped_opt.errors import RobotDescriptionError
from biped_opt.model import urdf_extensions as ux

__all__ = ["CLOSED_AT_ZERO_TOL", "check_lever_scale", "scale_loop_levers"]

CLOSED_AT_ZERO_TOL = 1e-9
"""[m] a loop whose lever is scaled must close in the zero configuration to this gap."""


def check_lever_scale(scale: float) -> float:
    """``scale`` as a float; raises RobotDescriptionError unless it is finite and > 0."""
    try:
        value = float(scale)
    except (TypeError, ValueError):
        value = math.nan
    if not math.isfinite(value) or value <= 0.0:
        raise RobotDescriptionError(
            f"loop lever scale must be a finite number > 0 (1: the URDF's linkage), got {scale!r}"
        )
    return value


def _body_pose(model: pin.Model, data: pin.Data, link: str) -> pin.SE3:
    """World placement of a link's body frame (after ``forwardKinematics``)."""
    frame = model.frames[model.getBodyId(link)]
    return data.oMi[frame.parentJoint] * frame.placement


def scale_loop_levers(
    model: pin.Model, constraints: list[ux.ConstraintElement], scale: float, path: Path
) -> list[ux.ConstraintElement]:
    """The loop closures with every child-side lever scaled by ``scale`` (module docstring).

    ``model`` is the planar model the loops belong to (its zero configuration is where the
    anchors are placed).  ``scale`` 1 returns the constraints unchanged.

    Raises:
        RobotDescriptionError: ``scale`` is not finite and > 0, or a loop does not close in the
            zero configuration (then its scaled geometry is not defined).
    """
    scale = check_lever_scale(scale)
    if scale == 1.0 or not constraints:
        return list(constraints)
    data = model.createData()
    pin.forwardKinematics(model, data, pin.neutral(model))
    out = []
    for c in constraints:
        parent = _body_pose(model, data, c.parent_link)
        child = _body_pose(model, data, c.child_link)
        a = parent.act(np.asarray(c.parent_xyz, dtype=float))  # the anchors in the world
        b = child.act(np.asarray(c.child_xyz, dtype=float))
        gap = float(np.linalg.norm((b - a)[[0, 2]]))
        if gap > CLOSED_AT_ZERO_TOL:
            raise RobotDescriptionError(
                f"{path}: loop closure {c.name!r} is open by {gap:.3g} m in the zero "
                "configuration; its lever can be scaled only for a loop that closes there "
                "(leave the loop lever scale at 1)"
            )
        child_xyz = np.asarray(c.child_xyz, dtype=float) * scale
        parent_in_body = parent.actInv(child.act(child_xyz))
        # keep the anchor's y (display offset) as written; move it in the plane of motion
        parent_xyz = np.array([parent_in_body[0], c.parent_xyz[1], parent_in_body[2]])
        out.append(dataclasses.replace(c, parent_xyz=parent_xyz, child_xyz=child_xyz))
    return out
