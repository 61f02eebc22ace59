"""Energy metrics and verdict of a solved gait.

Two costs of transport, which are different quantities:

* ``effort_cot`` -- the objective of "Analysis of series elasticity in locomotion of a planar
  bipedal robot", eq. (7), which that paper calls its Cost of Transport:
  ``J = int ||u||^2 dt / (m g L)`` over the half cycle, in [N m s] (squared torque per weight
  and distance, a proxy of electrical energy, not dimensionless).  ``result.json`` also writes
  it as ``cot``.
* ``mechanical_cot`` -- the dimensionless mechanical Cost of Transport of the legged-locomotion
  literature: positive mechanical work of the actuators per weight and distance,
  ``W+ / (m g L)`` with ``W+ = sum_i int max(u_i omega_i, 0) dt`` [J] (each actuator's positive
  work; negative work of one joint does not pay for another's positive work).  ``omega`` is the
  motor velocity: the joint rate for rigid actuation, ``dtheta`` for series-elastic actuation
  (the power the motor delivers, not what the spring passes on).
* ``absolute_work`` -- ``sum_i int |u_i omega_i| dt`` [J].

The integrals are computed on a fine resampling of the solution (midpoint rule on
``samples_per_interval`` points of every collocation interval: the states from their collocation
polynomial, the controls piecewise constant), not on the collocation quadrature, whose nodes
cannot see where ``u_i omega_i`` changes sign.
"""

from __future__ import annotations

from collections.abc import Mapping
from typing import Any

import numpy as np

from biped_opt.gaits.stride import GRAVITY
from biped_opt.ocp.collocation import lagrange_matrix
from biped_opt.results.metrics import EFFORT_COT_UNIT
from biped_opt.results.verification import (
    DEFECT_LIMIT,
    DRIFT_LIMIT,
    LOOP_GAP_LIMIT,
    Verification,
    weight_torque,
)
from biped_opt.vocabulary import Status, is_converged

__all__ = [
    "DEFECT_LIMIT",
    "DRIFT_LIMIT",
    "EFFORT_COT_UNIT",
    "EXIT_ACCEPTABLE",
    "EXIT_UNVERIFIED",
    "LOOP_GAP_LIMIT",
    "gait_metrics",
    "gait_verdict",
    "motor_power",
    "phase_power",
    "relative_defect",
    "work",
]

SAMPLES_PER_INTERVAL = 16


def work(dt: np.ndarray, power: np.ndarray) -> tuple[float, float]:
    """Positive and absolute work [J] of per-actuator powers sampled at midpoints.

    Args:
        dt: (n,) widths of the integration cells [s].
        power: (n, na) power of each actuator at the cell midpoints [W].

    Returns:
        ``(sum_i int max(P_i, 0) dt, sum_i int |P_i| dt)``.
    """
    p = np.asarray(power, dtype=float).reshape(len(dt), -1)
    w = np.asarray(dt, dtype=float)[:, None]
    return float(np.sum(np.maximum(p, 0.0) * w)), float(np.sum(np.abs(p) * w))


def motor_power(gp, solution, samples_per_interval: int = SAMPLES_PER_INTERVAL):
    """Cell widths [s] and actuator powers ``u_i omega_i`` [W] on a fine midpoint grid.

    omega is the joint rate (rigid) or the motor rate dtheta (series elastic).  Returns
    ``(dt (n,), power (n, na))`` over both phases of the half cycle.
    """
    act = gp.actuation_model
    robot = gp.robot
    lay = act.layout
    if act.is_elastic:
        omega_idx = np.arange(lay.nx)[lay.dtheta]
    else:
        omega_idx = lay.v.start + np.asarray(robot.actuated_v_indices, dtype=int)
    parts = [
        phase_power(solution.phase(ph.name), omega_idx, samples_per_interval) for ph in gp.phases
    ]
    return np.concatenate([p[0] for p in parts]), np.vstack([p[1] for p in parts])


def phase_power(traj, omega_idx, samples_per_interval: int = SAMPLES_PER_INTERVAL):
    """Cell widths [s] and powers ``u_i x[omega_idx[i]]`` [W] of one phase trajectory on the
    midpoints of ``samples_per_interval`` equal cells per collocation interval (states from the
    interval's collocation polynomial, controls piecewise constant)."""
    omega_idx = np.asarray(omega_idx, dtype=int)
    s = (np.arange(samples_per_interval) + 0.5) / samples_per_interval
    L = lagrange_matrix(np.concatenate([[0.0], traj.tau]), s)  # (M, c + 1)
    dts, powers = [], []
    for k in range(traj.intervals):
        pts = np.vstack([traj.x[k][None, :], traj.xc[k]])
        omega = (L @ pts)[:, omega_idx]
        powers.append(omega * np.asarray(traj.u[k], dtype=float)[None, :])
        dts.append(np.full(samples_per_interval, traj.h / samples_per_interval))
    return np.concatenate(dts), np.vstack(powers)


def gait_metrics(gp, solution) -> dict[str, Any]:
    """The energy metrics of a solved gait (module docstring): keys ``effort_cot`` [N m s],
    ``effort_cot_unit``, ``mechanical_cot`` [-], ``positive_work`` [J], ``absolute_work`` [J],
    ``mass`` [kg]."""
    dt, power = motor_power(gp, solution)
    positive, absolute = work(dt, power)
    mass = float(gp.robot.mass)
    distance = float(gp.stride.step_length)
    return {
        "effort_cot": float(solution.cost),
        "effort_cot_unit": EFFORT_COT_UNIT,
        "mechanical_cot": positive / (mass * GRAVITY * distance),
        "positive_work": positive,
        "absolute_work": absolute,
        "mass": mass,
    }


# ------------------------------------------------------------------------------- verdict

# The limits of a verified gait (DRIFT_LIMIT, DEFECT_LIMIT, LOOP_GAP_LIMIT) and the checks
# against them are defined in biped_opt.results.verification and re-exported here.

EXIT_ACCEPTABLE = 3
"""Exit status of ``biped-opt solve`` when IPOPT stopped at its acceptable level (verified)."""

EXIT_UNVERIFIED = 4
"""Exit status of ``biped-opt solve`` when the solve converged but the verification failed."""


def relative_defect(meta: Mapping[str, Any]) -> float | None:
    """The fine-grid dynamics defect relative to ``m g l`` (see :data:`DEFECT_LIMIT`)."""
    ver = meta.get("verification")
    if not ver:
        return None
    scale = weight_torque(meta.get("mass"), meta.get("leg_length"))
    return Verification.from_dict(ver).relative_defect(scale)


def gait_verdict(meta: Mapping[str, Any]) -> tuple[str, int]:
    """One line saying how the solve ended, whether the gait is verified, which bounds are
    active; and the exit status of ``biped-opt solve`` (0 optimal and verified or not checked,
    1 failed, :data:`EXIT_ACCEPTABLE`, :data:`EXIT_UNVERIFIED`)."""
    status = meta.get("status")
    converged = is_converged(status)
    head = (str(status) if converged else f"failed ({status})") + _stages_text(meta.get("stages"))
    record = meta.get("verification")
    failed = False
    if record:
        checks = Verification.from_dict(record).checks(
            weight_torque(meta.get("mass"), meta.get("leg_length"))
        )
        failed = not all(c.ok for c in checks)
        verdict = ("NOT verified" if failed else "verified") + (
            f" ({', '.join(c.text() for c in checks)})"
        )
    else:
        verdict = "not verified (check skipped)" if converged else "not verified"
    line = f"{head}; {verdict}; active bounds: {_bounds_text(meta.get('active_bounds') or {})}"
    if not converged:
        return line, 1
    if record and failed:
        return line, EXIT_UNVERIFIED
    return line, EXIT_ACCEPTABLE if status == Status.ACCEPTABLE else 0


def _stages_text(stages) -> str:
    """ " (IPOPT calls: 2 max_iter, 3 optimal)" when some call of a staged solve did not end
    optimal, else ""."""
    statuses = [st["status"] for st in stages or () if "status" in st]
    if all(st == Status.OPTIMAL for st in statuses):
        return ""
    counts = {st: statuses.count(st) for st in dict.fromkeys(statuses)}
    return " (IPOPT calls: " + ", ".join(f"{n} {st}" for st, n in counts.items()) + ")"


def _bounds_text(bounds: Mapping[str, Any]) -> str:
    """The active bounds of :func:`biped_opt.gaits.bounds.active_bounds` in a few words."""
    parts = []
    durations = list((bounds.get("durations") or {}).values())
    if durations and durations[0].get("active"):
        parts.append(f"switch time at its {durations[0]['active']} bound")
    stiff = {k: v["active"] for k, v in (bounds.get("stiffness") or {}).items() if v.get("active")}
    if stiff:
        parts.append("stiffness " + ", ".join(f"{k} {v}" for k, v in stiff.items()))
    states = bounds.get("states") or []
    speed = sorted({s["variable"] for s in states if s["variable"].startswith(("v[", "dtheta["))})
    position = sorted({s["variable"] for s in states} - set(speed))
    torques = sorted({s["variable"] for s in bounds.get("torques") or []})
    for name, items in (
        ("velocity limits", speed),
        ("position limits", position),
        ("torque limits", torques),
    ):
        if items:
            parts.append(f"{name} " + ", ".join(items))
    return "; ".join(parts) if parts else "none"
