"""Actuation models: rigid (paper eqs. (1)-(2)) and series-elastic (paper eq. (3)).

Both read from the robot (see docs/design.md, section model): ``robot.model``,
``robot.actuated_joints`` (order of u, theta and k), ``robot.actuators`` (``motor_inertia``
[kg m^2], ``motor_damping`` [N m s/rad]), ``robot.actuated_v_indices`` and, for the tied
stiffness option, ``robot.symmetry.joint_pairs``.

State layouts:

* rigid: ``x = [q, v]``, ``xdot = [qdot, a]``; ``nx = nq + nv``.
* SEA:   ``x = [q, theta, v, dtheta]``, ``xdot = [qdot, thetadot, a, theta_ddot]``;
  ``nx = nq + nv + 2 na`` (``theta``: motor positions [rad], one per actuated joint).

The models live in :mod:`.actuation_base` (common part), :mod:`.rigid` and
:mod:`.series_elastic`; this module gathers them.  ``Actuation.kind`` is a
:class:`biped_opt.vocabulary.Actuation` (imported here as ``ActuationKind``).
"""

from __future__ import annotations

from biped_opt.dynamics.actuation_base import Actuation, ActuationKind, StateSplit
from biped_opt.dynamics.rigid import RigidActuation
from biped_opt.dynamics.series_elastic import SeriesElasticActuation
from biped_opt.vocabulary import RotorInertia

__all__ = [
    "Actuation",
    "ActuationKind",
    "RigidActuation",
    "RotorInertia",
    "SeriesElasticActuation",
    "StateSplit",
]
