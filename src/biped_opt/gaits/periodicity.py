"""The periodicity of a half cycle under the symmetry Pi (paper eq. (6), (10)).

Periodicity projection Z of eq. (10): directions not implied by the invariants that hold at both
ends of the half cycle (stance foot through walking, loop closures always).  Any Z whose columns
complement the invariants' row space gives the same feasible set (the invariants hold at both
ends), so Z is computed at a posture that does not depend on the stride (then the NLP graph does
not either and solvers are shared across speeds).
"""

from __future__ import annotations

from collections.abc import Sequence

import casadi as ca
import numpy as np

from biped_opt.dynamics import ContactSet
from biped_opt.errors import ProblemDefinitionError
from biped_opt.gaits.constraints import GaitSymbols

__all__ = ["periodicity_projection", "projection_state", "state_permutation"]


def state_permutation(robot, act) -> np.ndarray:
    """Pi on the full state of the actuation model ``act`` (eq. (6)): the legs swapped in q,
    the motor angles, v and the motor speeds."""
    sym = robot.symmetry
    blocks = [sym.permutation_q()]
    if act.is_elastic:
        blocks.append(sym.permutation_actuated())
    blocks.append(sym.permutation_v())
    if act.is_elastic:
        blocks.append(sym.permutation_actuated())
    n = sum(b.shape[0] for b in blocks)
    out = np.zeros((n, n))
    k = 0
    for b in blocks:
        out[k : k + b.shape[0], k : k + b.shape[0]] = b
        k += b.shape[0]
    return out


def projection_state(b: GaitSymbols) -> np.ndarray:
    """The robot's reference posture at rest (springs undeflected), as a state [m, rad, m/s,
    rad/s]: it does not depend on speed or clearance, so neither does the NLP's graph."""
    q = ca.DM(np.asarray(b.robot.q_reference(), dtype=float))
    v = ca.DM.zeros(b.robot.model.nv)
    if b.act.is_elastic:
        x = b.act.join(q, v, b.act.chi(q), ca.DM.zeros(b.act.na))
    else:
        x = b.act.join(q, v)
    return np.asarray(ca.DM(x), dtype=float).reshape(-1)


def periodicity_projection(
    b: GaitSymbols,
    preserved: ContactSet,
    skip_rows: Sequence[int],
    x0: np.ndarray,
    excluded: Sequence[int] = (0,),
) -> np.ndarray:
    """Null-space basis Z of the invariants' Jacobian w.r.t. the periodic states (eq. (10)).

    The rows of invariants that depend on the excluded forward position (the stance foot's x)
    are not implied by the periodicity and are kept out of the Jacobian, and its columns of the
    ``excluded`` states (those the periodicity leaves out) are dropped.

    Raises:
        ProblemDefinitionError: the invariants are dependent at ``x0`` (a singular posture).
    """
    inv = b.invariants(preserved)
    keep = [i for i in range(inv.shape[0]) if i not in skip_rows]
    if not keep:
        return np.eye(b.nx - len(excluded))
    jac = ca.Function("dinv", [b.x], [ca.jacobian(inv[keep], b.x)])
    A = np.array(jac(x0))
    A = np.delete(A, list(excluded), axis=1)
    _, s, vt = np.linalg.svd(A)
    rank = int(np.sum(s > 1e-9 * max(1.0, s[0])))
    if rank != len(keep):
        raise ProblemDefinitionError(
            f"the invariants that hold through the half cycle are dependent at the initial "
            f"state (rank {rank} < {len(keep)}): the robot is in a singular configuration"
        )
    return vt[rank:].T
