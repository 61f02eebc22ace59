"""Re-simulation of a solved gait with numeric Pinocchio (:class:`NumericPhaseDynamics`).

The controls are the solved piecewise constant ones and the integrator is classical RK4 with
``substeps`` steps per collocation interval; the touchdown applies the numeric impact map
(eq. (5)) with the post-impact contact set.

* ``resim_drift_local``: every interval is re-simulated from the collocated state at its start
  and compared with the collocated state at its end (a multiple-shooting check of the
  transcription accuracy; small for a correct solution, large when the trajectory does not
  satisfy the dynamics).
* ``resim_drift_halfcycle``: one open-loop simulation of the whole half cycle from the
  collocated initial state, compared at every interval boundary.  Gaits are open-loop unstable,
  so this figure may grow large; it is reported, not judged.  Without Baumgarte stabilisation
  the simulated trajectory may drift off the position/velocity constraints; that drift is
  reported as ``resim_constraint_halfcycle`` (max |c(q) - c(q_0)| and |J v| over the boundaries
  of each phase), so that a large half-cycle drift can be told apart from a constraint blow-up.

State errors are infinity norms of the state difference in the state's own units ([m], [rad],
[m/s], [rad/s]; mixed, not scaled).
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from biped_opt.errors import ProblemDefinitionError
from biped_opt.gaits.numeric_dynamics import NumericPhaseDynamics

__all__ = ["resimulate", "state_labels", "stiffness_parameters"]


def state_labels(gp) -> list[str]:
    """Names of the state components: ``q[<joint>]``, ``theta[<joint>]``, ``v[...]``,
    ``dtheta[...]`` (joint names of ``robot.model``)."""
    model = gp.robot.model
    act = gp.actuation_model
    by_q = {}
    for j in range(1, model.njoints):
        jm = model.joints[j]
        for i in range(jm.nq):
            by_q[jm.idx_q + i] = model.names[j]
    by_v = {}
    for j in range(1, model.njoints):
        jm = model.joints[j]
        for i in range(jm.nv):
            by_v[jm.idx_v + i] = model.names[j]
    qn = [f"q[{by_q.get(i, i)}]" for i in range(model.nq)]
    vn = [f"v[{by_v.get(i, i)}]" for i in range(model.nv)]
    if act.is_elastic:
        an = list(act.actuated_joints)
        return qn + [f"theta[{a}]" for a in an] + vn + [f"dtheta[{a}]" for a in an]
    return qn + vn


def stiffness_parameters(gp, solution) -> np.ndarray | None:
    """The solution's stiffness parameters [N m/rad] (None for rigid actuation)."""
    if not gp.actuation_model.is_elastic:
        return None
    if "stiffness" not in solution.parameters:
        raise ProblemDefinitionError(
            "a series-elastic gait's solution needs the parameter 'stiffness' [N m/rad]; it has "
            f"{list(solution.parameters)}"
        )
    return np.asarray(solution.parameters["stiffness"], dtype=float).reshape(-1)


def _local_drift(gp, solution, models, labels, substeps: int) -> dict:
    """Multiple shooting: every interval from its collocated start state."""
    result: dict = {"phases": {}}
    worst_local = (-1.0, "", "", -1)
    for ph in gp.phases:
        tr = solution.phase(ph.name)
        dyn = models[ph.name]
        errs = np.zeros(tr.intervals)
        for k in range(tr.intervals):
            xe = dyn.rk4(np.asarray(tr.x[k], float), np.asarray(tr.u[k], float), tr.h, substeps)
            diff = np.abs(xe - tr.x[k + 1])
            errs[k] = np.max(diff) if np.all(np.isfinite(diff)) else np.inf
            if errs[k] > worst_local[0]:
                worst_local = (errs[k], labels[int(np.argmax(diff))], ph.name, k)
        result["phases"][ph.name] = {
            "resim_drift_local": float(np.max(errs)),
            "resim_drift_local_per_interval": [float(e) for e in errs],
        }
    result["resim_drift_local"] = float(worst_local[0])
    result["resim_local_worst_state"] = worst_local[1]
    result["resim_local_worst_interval"] = {"phase": worst_local[2], "interval": worst_local[3]}
    return result


@dataclass
class _OpenLoopRun:
    """State of the open-loop half-cycle simulation."""

    x: np.ndarray
    worst: tuple[float, str, str, float]
    """(largest state error, its state label, phase, time [s])."""
    completed: bool = True
    t_reached: float = 0.0


def _impact(gp, solution, dyn: NumericPhaseDynamics, x: np.ndarray) -> tuple[np.ndarray, dict]:
    """The post-impact state of ``x`` and the impact map applied to the collocated pre-impact
    state vs the solved post-impact state and impulse."""
    ph1, ph2 = gp.phases
    trans = gp.problem.transitions[0]
    x_plus, _ = dyn.impact(x)
    tr_prev, tr = solution.phase(ph1.name), solution.phase(ph2.name)
    xp_col, lam_col = dyn.impact(np.asarray(tr_prev.x[-1], float))
    info = {
        "impact_state_error": float(np.max(np.abs(xp_col - tr.x[0]))),
        # None when the solution carries no impulse of this transition
        "impact_impulse_error": float(
            np.max(np.abs(lam_col - np.asarray(solution.impulses[trans.name]).ravel()))
        )
        if lam_col.size and trans.name in solution.impulses
        else None,
    }
    return x_plus, info


def _run_phase(run: _OpenLoopRun, dyn: NumericPhaseDynamics, tr, name: str, substeps, labels):
    """Continue ``run`` through one phase; returns the phase's largest constraint drift."""
    x = run.x
    c0 = dyn.constraint_position(x[: dyn.nq])
    cmax = 0.0
    for k in range(tr.intervals + 1):
        if k > 0:
            try:
                x = dyn.rk4(x, np.asarray(tr.u[k - 1], float), tr.h, substeps)
            except np.linalg.LinAlgError:
                x = np.full_like(x, np.nan)
        diff = np.abs(x - tr.x[k])
        if not np.all(np.isfinite(x)):
            run.completed = False
            break
        run.t_reached = tr.t0 + k * tr.h
        if np.max(diff) > run.worst[0]:
            run.worst = (float(np.max(diff)), labels[int(np.argmax(diff))], name, run.t_reached)
        q, v, _, _ = dyn.split(x)
        if dyn.m:
            cmax = max(
                cmax,
                float(np.max(np.abs(dyn.constraint_position(q) - c0))),
                float(np.max(np.abs(dyn.constraint_jacobian(q) @ v))),
            )
    run.x = x
    return cmax


def _halfcycle_drift(gp, solution, models, labels, substeps: int, phases: dict) -> dict:
    """Open loop over the half cycle, numeric impact at the switch; writes each phase's
    ``resim_constraint_halfcycle`` into ``phases``."""
    ph1, _ = gp.phases
    run = _OpenLoopRun(
        x=np.asarray(solution.phase(ph1.name).x[0], dtype=float),
        worst=(0.0, labels[0], ph1.name, 0.0),
    )
    impact_info = {}
    for i, ph in enumerate(gp.phases):
        dyn = models[ph.name]
        if i == 1:
            run.x, impact_info = _impact(gp, solution, dyn, run.x)
        cmax = _run_phase(run, dyn, solution.phase(ph.name), ph.name, substeps, labels)
        phases[ph.name]["resim_constraint_halfcycle"] = cmax
        if not run.completed:
            break
    out = {
        "resim_drift_halfcycle": run.worst[0],
        "resim_worst_state": run.worst[1],
        "resim_halfcycle_worst_time": run.worst[3],
        "resim_halfcycle_completed": run.completed,
        "resim_halfcycle_time_reached": float(run.t_reached),
        "resim_constraint_halfcycle": max(
            phases[p.name].get("resim_constraint_halfcycle", 0.0) for p in gp.phases
        ),
    }
    out.update(impact_info)
    return out


def resimulate(gp, solution, substeps: int) -> dict:
    """The re-simulation figures of the module docstring; per-phase figures under
    ``phases``."""
    kp = stiffness_parameters(gp, solution)
    labels = state_labels(gp)
    models = {ph.name: NumericPhaseDynamics(gp, gp.contacts[ph.name], kp) for ph in gp.phases}
    result = _local_drift(gp, solution, models, labels, substeps)
    result.update(_halfcycle_drift(gp, solution, models, labels, substeps, result["phases"]))
    return result
