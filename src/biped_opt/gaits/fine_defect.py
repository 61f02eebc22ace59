"""The collocation defect of a solved gait on a grid finer than the collocation points.

The phase's implicit DAE residual ``phase.dynamics(x, xdot, z, u, p)`` (the function the NLP
collocated, eq. (8)) is evaluated at ``fine_factor`` points strictly inside every interval, with
``x`` from the interval's collocation polynomial, ``xdot`` its exact derivative (the Lagrange
basis through ``[0, tau_1..tau_c]`` differentiated analytically), ``z`` the Lagrange polynomial
through the collocation points and ``u`` the interval's control.  At the collocation points
themselves the residual is what the NLP drove to zero (``collocation_defect_max``, for
reference); between them it measures how well the polynomial solves the DAE.  The residual rows
carry the units of their equations ([rad/s] or [m/s] kinematic rows, [N m] or [N] force rows,
[m/s^2] or [rad/s^2] constraint rows); per-block maxima are given per phase.
"""

from __future__ import annotations

import numpy as np

from biped_opt.errors import ProblemDefinitionError

__all__ = ["fine_defect", "lagrange_values_and_derivatives", "parameter_vector", "row_blocks"]


def parameter_vector(gp, solution) -> np.ndarray:
    """The NLP parameter vector p of a solution, in the order of ``gp.problem.parameters``."""
    parts = []
    for par in gp.problem.parameters:
        if par.name not in solution.parameters:
            raise ProblemDefinitionError(
                f"solution has no parameter {par.name!r}; it has {list(solution.parameters)}"
            )
        parts.append(np.asarray(solution.parameters[par.name], dtype=float).reshape(-1))
    return np.concatenate(parts) if parts else np.zeros(0)


def lagrange_values_and_derivatives(nodes: np.ndarray, s: np.ndarray):
    """Lagrange basis through ``nodes`` and its derivative at ``s``: two (len(s), n) arrays."""
    n = nodes.size
    val = np.ones((s.size, n))
    der = np.zeros((s.size, n))
    for j in range(n):
        others = [nodes[m] for m in range(n) if m != j]
        denom = np.prod([nodes[j] - t for t in others])
        factors = np.stack([s - t for t in others], axis=1) if others else np.ones((s.size, 0))
        val[:, j] = np.prod(factors, axis=1) / denom
        for i in range(len(others)):
            rest = np.delete(factors, i, axis=1)
            der[:, j] += np.prod(rest, axis=1) / denom
    return val, der


def row_blocks(gp, phase) -> list[tuple[str, slice]]:
    """Named row blocks of the implicit residual (layout of ConstrainedDynamics.implicit)."""
    act = gp.actuation_model
    nq, nv, na = act.nq, act.nv, act.na
    nz = phase.nz
    if act.is_elastic:
        out = [
            ("kinematic", slice(0, nq + na)),
            ("link_dynamics", slice(nq + na, nq + na + nv)),
            ("motor_dynamics", slice(nq + na + nv, nq + 2 * na + nv)),
        ]
        # rows are [qdot - v; thetadot - dtheta; link; motor; J a - gamma]
        k = nq + na + nv + na
    else:
        out = [("kinematic", slice(0, nq)), ("link_dynamics", slice(nq, nq + nv))]
        k = nq + nv
    if nz:
        out.append(("constraint_acceleration", slice(k, k + nz)))
    return out


def _fine_residual(phase, tr, p: np.ndarray, fine_factor: int) -> np.ndarray:
    """The DAE residual (n, rows) at ``fine_factor`` midpoints of every interval."""
    N, h = tr.intervals, tr.h
    nodes = np.concatenate([[0.0], tr.tau])
    s = (np.arange(fine_factor) + 0.5) / fine_factor
    Lx, dLx = lagrange_values_and_derivatives(nodes, s)
    Lz = lagrange_values_and_derivatives(np.asarray(tr.tau), s)[0]
    X, XD, Z, U = [], [], [], []
    for k in range(N):
        pts = np.vstack([tr.x[k][None, :], tr.xc[k]])
        X.append(Lx @ pts)
        XD.append(dLx @ pts / h)
        Z.append(Lz @ tr.z[k] if phase.nz else np.zeros((fine_factor, 0)))
        U.append(np.repeat(tr.u[k][None, :], fine_factor, axis=0))
    X, XD, Z, U = (np.vstack(a) for a in (X, XD, Z, U))
    n = X.shape[0]
    F = phase.dynamics.map(n)
    return np.array(F(X.T, XD.T, Z.T, U.T, np.repeat(p[:, None], n, axis=1))).T


def _collocation_residual(phase, tr, p: np.ndarray) -> np.ndarray:
    """The same residual at the collocation points (what the NLP constrained)."""
    nodes = np.concatenate([[0.0], tr.tau])
    _, dLc = lagrange_values_and_derivatives(nodes, np.asarray(tr.tau))
    Rc = []
    Fc = phase.dynamics.map(len(tr.tau))
    for k in range(tr.intervals):
        pts = np.vstack([tr.x[k][None, :], tr.xc[k]])
        xd = dLc @ pts / tr.h
        pc = np.repeat(p[:, None], len(tr.tau), axis=1)
        uc = np.repeat(tr.u[k][:, None], len(tr.tau), axis=1)
        Rc.append(np.array(Fc(tr.xc[k].T, xd.T, tr.z[k].T, uc, pc)).T)
    return np.vstack(Rc)


def fine_defect(gp, solution, fine_factor: int) -> dict:
    """Per phase name: ``fine_defect_max``, ``fine_defect_rms``, ``fine_defect_blocks`` (max
    per row block), ``fine_defect_worst_row``, ``collocation_defect_max`` and ``fine_points``
    (see the module docstring for the units)."""
    p = parameter_vector(gp, solution)
    out = {}
    for phase in gp.phases:
        tr = solution.phase(phase.name)
        R = _fine_residual(phase, tr, p, fine_factor)
        Rc = _collocation_residual(phase, tr, p)
        blocks = {name: float(np.max(np.abs(R[:, sl]))) for name, sl in row_blocks(gp, phase)}
        worst_row = int(np.unravel_index(np.argmax(np.abs(R)), R.shape)[1])
        out[phase.name] = {
            "fine_defect_max": float(np.max(np.abs(R))),
            "fine_defect_rms": float(np.sqrt(np.mean(R**2))),
            "fine_defect_blocks": blocks,
            "fine_defect_worst_row": worst_row,
            "collocation_defect_max": float(np.max(np.abs(Rc))),
            "fine_points": int(R.shape[0]),
        }
    return out
