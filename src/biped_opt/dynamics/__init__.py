"""Symbolic multibody dynamics (CasADi) of a planar biped: the only place building them.

See docs/design.md, section dynamics, for the contract.
"""

from biped_opt.dynamics.actuation import (
    Actuation,
    RigidActuation,
    RotorInertia,
    SeriesElasticActuation,
)
from biped_opt.dynamics.constrained import ConstrainedDynamics, ImpactMap
from biped_opt.dynamics.contacts import ContactSet
from biped_opt.dynamics.multibody import (
    BACKENDS,
    Multibody,
    pinocchio_casadi_available,
    resolve_backend,
)
from biped_opt.dynamics.stiffness import (
    cartesian_stiffness,
    leg_actuated_joints,
    leg_jacobian,
    vertical_stiffness,
)

__all__ = [
    "BACKENDS",
    "Actuation",
    "ConstrainedDynamics",
    "ContactSet",
    "ImpactMap",
    "Multibody",
    "RigidActuation",
    "RotorInertia",
    "SeriesElasticActuation",
    "cartesian_stiffness",
    "leg_actuated_joints",
    "leg_jacobian",
    "pinocchio_casadi_available",
    "resolve_backend",
    "vertical_stiffness",
]
