"""The metadata and metrics of a solved gait problem: the keys of ``result.json``."""

from __future__ import annotations

import numpy as np

from biped_opt.dynamics import leg_actuated_joints, leg_jacobian, vertical_stiffness
from biped_opt.gaits.bounds import active_bounds
from biped_opt.gaits.builder import GaitProblem
from biped_opt.gaits.metrics import gait_metrics
from biped_opt.ocp import Solution

__all__ = ["describe_solution", "stance_vertical_stiffness"]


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
        "gait": str(stride.gait),
        "actuation": gp.actuation.value,
        "speed": stride.speed,
        "clearance": stride.clearance,
        "step_length": stride.step_length,
        "half_period": stride.half_period,
        "leg_length": stride.leg_length,
        "switch_time": t_s,
        "status": solution.status.value,
        "ipopt_status": solution.return_status,
        "cot": float(solution.cost),  # alias of effort_cot (eq. (7), N m s)
        **gait_metrics(gp, solution),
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
        "model": {
            "rotor_inertia": gp.options.rotor_inertia.value,
            "velocity_limit": gp.options.velocity_limit,
            "min_phase_fraction": float(gp.options.min_phase_fraction),
            "spring_resolution": gp.options.resolution,
        },
        "active_bounds": active_bounds(gp, solution),
    }


def stance_vertical_stiffness(
    gp: GaitProblem, solution: Solution, k_joint: np.ndarray, samples: int = 25
) -> dict | None:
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
        joints = [robot.actuated_joints.index(j) for j in leg_actuated_joints(robot, foot)]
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
