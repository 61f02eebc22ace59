"""Robot models: URDF (+ loop closures, actuators) -> planar Pinocchio model with annotations.

See docs/design.md, section "model", for the contract.
"""

from biped_opt.model.loader import BASE_JOINTS, load_robot
from biped_opt.model.loops import close_loops, loop_jacobian, loop_residual
from biped_opt.model.planar import PLANAR_ROWS, frame_planar_jacobian, frame_planar_pose
from biped_opt.model.robot import ActuatorSpec, Foot, FootSpec, LoopClosure, Robot
from biped_opt.model.symmetry import Symmetry

__all__ = [
    "BASE_JOINTS",
    "PLANAR_ROWS",
    "ActuatorSpec",
    "Foot",
    "FootSpec",
    "LoopClosure",
    "Robot",
    "Symmetry",
    "close_loops",
    "frame_planar_jacobian",
    "frame_planar_pose",
    "load_robot",
    "loop_jacobian",
    "loop_residual",
]
