"""The stiffness parameter of a series-elastic gait and its resolution cap.

The stiffness upper bound is capped so that the fastest spring mode stays resolved by the
collocation mesh (:attr:`GaitOptions.resolution`): unresolved spring modes let the optimiser
exploit the discretisation error.
"""

from __future__ import annotations

from collections.abc import Sequence

import numpy as np
import pinocchio as pin
import scipy.linalg as sla

from biped_opt.errors import ProblemDefinitionError
from biped_opt.gaits.options import GaitOptions
from biped_opt.model.loops import loop_jacobian
from biped_opt.ocp import DirectCollocation, Parameter

__all__ = ["resolved_stiffness", "spring_mode_frequency", "stiffness_parameter"]


def spring_mode_frequency(robot, k_joint, q: np.ndarray | None = None) -> float:
    """Highest natural frequency of the series-elastic robot, linearised about rest [rad/s].

    The undamped, gravity-free linearisation of eq. (3) about the posture ``q`` (default: the
    reference posture) with the floating base free and only the loop closures imposed:
    ``omega^2`` are the generalised eigenvalues of the spring stiffness
    ``[S^T K S, -S^T K; -K S, K]`` against the mass ``diag(M(q), I_m)`` on the null space of the
    loop Jacobian.  Contacts only remove degrees of freedom, so by eigenvalue interlacing this
    flight value bounds the frequency of every contact phase from above.

    Args:
        robot: a loaded robot with actuator motor inertias.
        k_joint: stiffness of every actuated joint, in ``robot.actuated_joints`` order [N m/rad].
        q: configuration [m, rad] (default ``robot.q_reference()``).

    Returns:
        The largest omega [rad/s].
    """
    model = robot.model
    data = model.createData()
    q = robot.q_reference() if q is None else np.asarray(q, dtype=float)
    M = pin.crba(model, data, q)
    M = np.triu(M) + np.triu(M, 1).T
    nv = model.nv
    act_v = np.asarray(robot.actuated_v_indices, dtype=int)
    na = act_v.size
    k = np.asarray(k_joint, dtype=float).reshape(-1)
    if k.size != na:
        raise ProblemDefinitionError(f"k_joint has {k.size} entries; the robot has {na} actuators")
    S = np.zeros((na, nv))
    S[np.arange(na), act_v] = 1.0
    I_m = np.array([a.motor_inertia for a in robot.actuators], dtype=float)
    if np.any(I_m <= 0):
        raise ProblemDefinitionError("spring modes need a positive motor inertia on every actuator")
    K = np.diag(k)
    stiffness = np.block([[S.T @ K @ S, -S.T @ K], [-K @ S, K]])
    mass = sla.block_diag(M, np.diag(I_m))
    J = loop_jacobian(robot, q) if robot.loops else np.zeros((0, nv))
    N = sla.null_space(np.hstack([J, np.zeros((J.shape[0], na))]))
    w2 = sla.eigh(N.T @ stiffness @ N, N.T @ mass @ N, eigvals_only=True)
    return float(np.sqrt(max(float(w2.max()), 0.0)))


def resolved_stiffness(robot, act, step: float, h: float) -> np.ndarray:
    """Largest stiffness per parameter that keeps the spring modes resolved [N m/rad].

    ``omega_max(k) h <= step`` on an interval of length h [s], omega_max from
    :func:`spring_mode_frequency`.  omega_max^2 grows monotonically with every k (the spring
    energy is a sum of non-negative terms), so bounding the box corner bounds the whole box.  The
    corner's shape is set per parameter by the frequency of that parameter's springs alone, and
    the corner is then scaled so that the modes of all springs together sit at the limit
    (omega^2 is homogeneous of degree one in k).
    """
    P = np.asarray(act.parameter_map, dtype=float)
    target = (step / h) ** 2
    shape = np.empty(P.shape[1])
    for i in range(P.shape[1]):
        shape[i] = target / spring_mode_frequency(robot, P[:, i]) ** 2
    return shape * target / spring_mode_frequency(robot, P @ shape) ** 2


def stiffness_parameter(
    robot, act, options: GaitOptions, durations: Sequence[float], intervals: Sequence[int]
) -> Parameter:
    """The stiffness parameter k [N m/rad] of a series-elastic gait.

    Its upper bound is ``options.stiffness_bounds[1]`` capped by :func:`resolved_stiffness` on
    the longest interval of the nominal mesh (the guessed durations [s] over the intervals), its
    lower bound at most half the upper, its guess ``options.stiffness_guess`` clipped to them.
    """
    klo, khi = options.stiffness_bounds
    khi = np.full(act.np, float(khi))
    if options.resolution is not None:
        step = DirectCollocation(options.degree, options.scheme).resolved_step(options.resolution)
        h = max(d / n for d, n in zip(durations, intervals, strict=True))
        khi = np.minimum(khi, resolved_stiffness(robot, act, step, h))
    klo = np.minimum(np.full(act.np, float(klo)), 0.5 * khi)
    return Parameter(
        "stiffness", act.np, lower=klo, upper=khi, guess=np.clip(options.stiffness_guess, klo, khi)
    )
