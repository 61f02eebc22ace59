"""Solve a walking or running gait end to end and package it as a :class:`GaitResult`.

For series-elastic actuation without a warm start the solve is a two-step homotopy: the rigid
gait of the same stride is solved first (the rigid problem is smaller and better conditioned) and
seeds the soft one (:func:`biped_opt.gaits.guess.soft_guess_from_rigid`).
"""

from __future__ import annotations

import time
from dataclasses import dataclass

import numpy as np

from biped_opt.dynamics import leg_jacobian, vertical_stiffness
from biped_opt.gaits.builder import ActuationKind, GaitOptions, GaitProblem, build_gait
from biped_opt.gaits.guess import soft_guess_from_rigid
from biped_opt.ocp import Solution, SolverOptions, solve
from biped_opt.results import GaitResult


@dataclass(frozen=True)
class GaitRequest:
    """What to solve: gait, actuation [rigid|soft], speed v [m/s], clearance f_h [m]."""

    gait: str = "walk"
    actuation: str = "soft"
    speed: float = 0.4
    clearance: float = 0.01


DEFAULT_SOLVER = SolverOptions(
    max_iter=1500, tol=1e-6, acceptable_tol=1e-4, constraint_scaling=True, objective_scaling=100.0
)
"""IPOPT settings of gait solves: row-equilibrated constraints and a CoT scaled by 100 (the
cost of eq. (7) is O(0.1-1) while the constraint rows are O(1) after equilibration; measured on
SoftLegs soft walking (10, 4): 126 iterations instead of MAX_ITER at 1500 without scaling)."""


def solve_gait(
    robot,
    request: GaitRequest | None = None,
    options: GaitOptions | None = None,
    solver: SolverOptions | None = None,
    warm_start: GaitResult | Solution | None = None,
    verify: bool = True,
) -> GaitResult:
    """Build, solve and measure one gait (never raises because IPOPT did not converge).

    Args:
        robot: a loaded robot.
        request: gait, actuation, speed [m/s] and clearance [m] (default: soft walk 0.4 m/s,
            f_h = 0.01 m).
        options: modelling choices (:class:`GaitOptions`).
        solver: IPOPT options (default :data:`DEFAULT_SOLVER`).
        warm_start: an earlier result (e.g. a neighbouring speed) whose trajectories seed this
            problem (resampled by phase name when the meshes differ).
        verify: re-simulate the solved gait with numeric Pinocchio and check the collocation
            defect on a finer grid (stored under ``meta["verification"]``).

    Returns:
        The :class:`GaitResult`; ``result.status`` tells whether IPOPT converged.
    """
    request = request or GaitRequest()
    options = options or GaitOptions()
    solver = solver or DEFAULT_SOLVER
    t_start = time.perf_counter()
    gp = build_gait(
        robot, request.gait, request.actuation, request.speed, request.clearance, options
    )
    build_s = time.perf_counter() - t_start
    seed = warm_start.solution if isinstance(warm_start, GaitResult) else warm_start
    homotopy = None
    if seed is None and gp.actuation is ActuationKind.SOFT:
        rigid = build_gait(robot, request.gait, "rigid", request.speed, request.clearance, options)
        rigid_sol = solve(rigid.nlp, solver)
        homotopy = {
            "rigid_status": rigid_sol.status.value,
            "rigid_iterations": rigid_sol.iterations,
            "rigid_solve_time_s": rigid_sol.solve_time_s,
        }
        if rigid_sol.success:
            soft_guess_from_rigid(gp, rigid_sol)
    if seed is not None and list(map(tuple, seed.signature)) == gp.nlp.signature():
        # same layout (a neighbouring speed or clearance): primal and dual warm start
        solution = solve(gp.nlp, solver, warm_start=seed)
    else:
        solution = solve(gp.nlp, solver, initial_guess=seed)
    meta = describe_solution(gp, solution)
    meta["build_time_s"] = build_s
    meta["wall_time_s"] = time.perf_counter() - t_start
    if homotopy is not None:
        meta["homotopy"] = homotopy
    meta["warm_started"] = seed is not None
    result = GaitResult(meta=meta, solution=solution)
    if verify and solution.success:
        from biped_opt.gaits.verify import verify_gait

        meta["verification"] = verify_gait(gp, solution)
    return result


def describe_solution(gp: GaitProblem, solution: Solution) -> dict:
    """The metadata and metrics of a solved gait problem (the keys of ``result.json``)."""
    robot = gp.robot
    stride = gp.stride
    act = gp.actuation_model
    ph1, ph2 = gp.phases
    t_s = float(solution.durations[ph1.name])
    T = float(solution.total_duration)
    stiffness = None
    kzz = None
    if act.is_elastic:
        k_param = np.asarray(solution.parameters["stiffness"], dtype=float)
        k_joint = np.asarray(act.stiffness(k_param), dtype=float).reshape(-1)
        stiffness = dict(zip(robot.actuated_joints, k_joint.tolist(), strict=True))
        kzz = stance_vertical_stiffness(gp, solution, k_joint)
    return {
        "robot": robot.name,
        "robot_source": robot.source or (str(robot.urdf_path) if robot.urdf_path else robot.name),
        "gait": stride.gait.value,
        "actuation": gp.actuation.value,
        "speed": stride.speed,
        "clearance": stride.clearance,
        "step_length": stride.step_length,
        "half_period": stride.half_period,
        "leg_length": stride.leg_length,
        "switch_time": t_s,
        "status": solution.status.value,
        "ipopt_status": solution.return_status,
        "cot": float(solution.cost),
        "stiffness": stiffness,
        "kzz": kzz,
        "iterations": int(solution.iterations),
        "solve_time_s": float(solution.solve_time_s),
        "function_evaluation_fraction": float(solution.timings.function_evaluation_fraction),
        "max_constraint_violation": float(solution.max_constraint_violation),
        "worst_constraint": solution.worst_constraint()[0],
        "nq": int(robot.model.nq),
        "nv": int(robot.model.nv),
        "na": int(act.nu),
        "actuated_joints": list(robot.actuated_joints),
        "permutation_q": robot.symmetry.permutation_q().tolist(),
        "phases": [
            {"name": ph1.name, "start": 0.0, "end": t_s, "contacts": list(gp.contacts[ph1.name])},
            {"name": ph2.name, "start": t_s, "end": T, "contacts": list(gp.contacts[ph2.name])},
        ],
        "nlp": {"variables": int(gp.nlp.n_w), "constraints": int(gp.nlp.n_g)},
    }


def stance_vertical_stiffness(
    gp: GaitProblem, solution: Solution, k_joint: np.ndarray, samples: int = 25
) -> dict:
    """K_zz of the stance leg over the half cycle, eq. (15) [N/m]: mean, min, max and series.

    The stance leg is the foot in contact in single support (in double support the foot that
    has just landed, which carries the body into the next step).
    """
    robot = gp.robot
    values, times = [], []
    funcs = {}
    for ph in gp.phases:
        name = gp.stance_foot[ph.name]
        if name is None:
            continue
        foot = robot.foot(name)
        if name not in funcs:
            funcs[name] = leg_jacobian(robot, gp.multibody, foot)
        joints = [robot.actuated_joints.index(j) for j in _leg_joints(robot, foot)]
        traj = solution.phase(ph.name)
        t_local = np.linspace(0.0, traj.duration, samples)
        xs = traj.sample(t_local).x
        for t, x in zip(t_local, xs, strict=True):
            q = x[: robot.model.nq]
            J = np.array(funcs[name](q))
            values.append(float(vertical_stiffness(J, k_joint[joints])))
            times.append(float(traj.t0 + t))
    if not values:
        return None
    arr = np.array(values)
    return {
        "mean": float(arr.mean()),
        "min": float(arr.min()),
        "max": float(arr.max()),
        "t": times,
        "values": values,
    }


def _leg_joints(robot, foot):
    from biped_opt.dynamics import leg_actuated_joints

    return leg_actuated_joints(robot, foot)
