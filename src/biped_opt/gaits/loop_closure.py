"""The loop-closure residual of a solved gait: how far its closed linkages open.

The position gap and gap rate of every loop closure (eq. (4b) of the loops) at every
interval-boundary and collocation state of the solution, in numeric Pinocchio; a linkage counts
as closed when the gap stays within :data:`~biped_opt.results.verification.LOOP_GAP_LIMIT`.
"""

from __future__ import annotations

import numpy as np

from biped_opt.gaits.numeric_dynamics import NumericPhaseDynamics
from biped_opt.gaits.resimulation import stiffness_parameters
from biped_opt.results.verification import LOOP_GAP_LIMIT

__all__ = ["LOOP_GAP_LIMIT", "loop_closure_residual"]


def loop_closure_residual(gp, solution) -> dict:
    """Largest loop-closure residuals of a solution over all its states.

    Every interval-boundary state ``x_k`` and every collocation state of every phase is checked
    with numeric Pinocchio: the position gap ``|(x_b - x_a, z_b - z_a)|_inf`` [m] and the gap
    rate ``|(J_b - J_a) v|_inf`` [m/s] of each loop of ``robot.loops`` (eq. (4b) of the loops).

    Returns:
        ``loop_gap`` [m], ``loop_gap_rate`` [m/s] (both 0 for a robot without loops),
        ``loops_closed`` (``loop_gap <= LOOP_GAP_LIMIT``) and per phase ``{"loop_gap",
        "loop_gap_rate"}`` under ``phases``.
    """
    loops_only = NumericPhaseDynamics(gp, (), stiffness_parameters(gp, solution))
    out: dict = {"phases": {}}
    gap = rate = 0.0
    for ph in gp.phases:
        tr = solution.phase(ph.name)
        states = np.vstack(
            [np.asarray(tr.x, float), np.asarray(tr.xc, float).reshape(-1, tr.x.shape[1])]
        )
        g = r = 0.0
        if loops_only.m:
            for x in states:
                q, v, _, _ = loops_only.split(x)
                g = max(g, float(np.max(np.abs(loops_only.constraint_position(q)))))
                r = max(r, float(np.max(np.abs(loops_only.constraint_jacobian(q) @ v))))
        out["phases"][ph.name] = {"loop_gap": g, "loop_gap_rate": r}
        gap, rate = max(gap, g), max(rate, r)
    out["loop_gap"] = gap
    out["loop_gap_rate"] = rate
    out["loops_closed"] = bool(gap <= LOOP_GAP_LIMIT)
    return out
