"""Independent verification of a solved gait.

Three checks, all numeric and all independent of the NLP's own constraint evaluation:

1. **Re-simulation with numeric Pinocchio** (:mod:`biped_opt.gaits.resimulation`, with the
   dynamics of :mod:`biped_opt.gaits.numeric_dynamics`).  The constrained dynamics of each phase
   (eqs. (1)-(4)) are rebuilt from ``pinocchio.crba``, ``pinocchio.nonLinearEffects`` and frame
   Jacobians, integrated with RK4 under the solved controls, with the numeric impact map
   (eq. (5)) at the touchdown: ``resim_drift_local`` (every interval from its collocated start,
   judged) and ``resim_drift_halfcycle`` (open loop over the half cycle, reported).
2. **Collocation defect on a finer grid** (:mod:`biped_opt.gaits.fine_defect`): the implicit DAE
   residual the NLP collocated (eq. (8)), evaluated between the collocation points.
3. **Loop closures** (:mod:`biped_opt.gaits.loop_closure`): the position gap and gap rate of
   every loop closure (eq. (4b) of the loops) at every state of the solution; a linkage counts
   as closed when the gap stays within :data:`LOOP_GAP_LIMIT`.

:func:`verify_gait` returns the JSON-able record of all three;
:class:`biped_opt.results.verification.Verification` is its typed form and holds the verdict.
"""

from __future__ import annotations

import copy

import numpy as np

from biped_opt.errors import ProblemDefinitionError
from biped_opt.gaits.fine_defect import fine_defect
from biped_opt.gaits.loop_closure import loop_closure_residual
from biped_opt.gaits.numeric_dynamics import NumericPhaseDynamics
from biped_opt.gaits.resimulation import resimulate, state_labels
from biped_opt.results.verification import DRIFT_LIMIT, LOOP_GAP_LIMIT

__all__ = [
    "CONSISTENT_DRIFT",
    "LOOP_GAP_LIMIT",
    "NumericPhaseDynamics",
    "loop_closure_residual",
    "perturbed_controls",
    "state_labels",
    "verify_gait",
]

CONSISTENT_DRIFT = DRIFT_LIMIT
"""Largest local re-simulation drift (max state error within one interval, in the state's own
units) of a gait that is treated as dynamically consistent
(:data:`biped_opt.results.verification.DRIFT_LIMIT`)."""


def verify_gait(gp, solution, substeps: int = 20, fine_factor: int = 8) -> dict:
    """Re-simulate a solved gait with numeric Pinocchio and check its collocation defect.

    Args:
        gp: the :class:`~biped_opt.gaits.builder.GaitProblem` that was solved.
        solution: its :class:`~biped_opt.ocp.Solution` (any status; the checks read the numbers).
        substeps: RK4 steps per collocation interval.
        fine_factor: residual evaluation points strictly inside every interval.

    Returns:
        A JSON-able dict: ``resim_drift_local`` (max over intervals of the infinity-norm
        state error after re-simulating each interval from its collocated start),
        ``resim_drift_halfcycle``
        (max state error of the open-loop half-cycle simulation), ``resim_worst_state`` (the state
        component of that maximum), ``resim_local_worst_state``, ``resim_constraint_halfcycle``,
        ``impact_state_error`` / ``impact_impulse_error`` (numeric impact map of the collocated
        pre-impact state vs the solved post-impact state and impulse), ``fine_defect_max`` /
        ``fine_defect_rms`` (implicit DAE residual between the collocation points, mixed units),
        ``loop_gap`` / ``loop_gap_rate`` / ``loops_closed`` (:func:`loop_closure_residual`),
        and ``phases``: the same per phase.  See the module docstring;
        :meth:`Verification.from_dict <biped_opt.results.verification.Verification.from_dict>`
        gives the typed record.
    """
    if int(substeps) < 1 or int(fine_factor) < 1:
        raise ProblemDefinitionError(
            f"substeps and fine_factor must be positive integers; got {substeps}, {fine_factor}"
        )
    missing = [ph.name for ph in gp.phases if ph.name not in solution.phases]
    if missing:
        raise ProblemDefinitionError(
            f"solution lacks the phases {missing}; it has {list(solution.phases)}"
        )
    sim = resimulate(gp, solution, int(substeps))
    fine = fine_defect(gp, solution, int(fine_factor))
    loops = loop_closure_residual(gp, solution)
    phases = sim.pop("phases")
    for name, vals in fine.items():
        phases[name].update(vals)
        phases[name].update(loops["phases"][name])
    n_total = sum(v["fine_points"] for v in fine.values())
    rms = np.sqrt(
        sum(v["fine_defect_rms"] ** 2 * v["fine_points"] for v in fine.values()) / n_total
    )
    out = dict(sim)
    out["fine_defect_max"] = float(max(v["fine_defect_max"] for v in fine.values()))
    out["fine_defect_rms"] = float(rms)
    out["collocation_defect_max"] = float(max(v["collocation_defect_max"] for v in fine.values()))
    out["loop_gap"] = loops["loop_gap"]
    out["loop_gap_rate"] = loops["loop_gap_rate"]
    out["loops_closed"] = loops["loops_closed"]
    out["substeps"] = int(substeps)
    out["fine_factor"] = int(fine_factor)
    out["phases"] = phases
    return out


def perturbed_controls(solution, phase: str, interval: int, delta: np.ndarray | float):
    """A deep copy of ``solution`` with ``delta`` [N m] added to the controls of one interval
    (for checking that :func:`verify_gait` detects a trajectory that violates the dynamics)."""
    out = copy.deepcopy(solution)
    tr = out.phase(phase)
    if not 0 <= interval < tr.intervals:
        raise ProblemDefinitionError(
            f"interval {interval} out of range for phase {phase!r} (0..{tr.intervals - 1})"
        )
    u = np.array(tr.u, dtype=float, copy=True)
    u[interval] = u[interval] + np.asarray(delta, dtype=float)
    tr.u = u
    return out
