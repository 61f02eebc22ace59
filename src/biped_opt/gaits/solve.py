"""Solve a walking or running gait end to end and package it as a :class:`GaitResult`.

For series-elastic actuation without a warm start the solve is a two-step homotopy: the rigid
gait of the same stride is solved first (the rigid problem is smaller and better conditioned) and
seeds the soft one (:func:`biped_opt.gaits.guess.soft_guess_from_rigid`).
"""

from __future__ import annotations

import time
from dataclasses import dataclass
from dataclasses import replace as dataclass_replace

import numpy as np

from biped_opt.dynamics import leg_jacobian, vertical_stiffness
from biped_opt.gaits.bounds import active_bounds
from biped_opt.gaits.builder import ActuationKind, GaitOptions, GaitProblem, build_gait
from biped_opt.gaits.guess import lift_across_actuations, soft_guess_from_rigid
from biped_opt.gaits.metrics import gait_metrics
from biped_opt.ocp import Solution, SolverOptions, solve
from biped_opt.result_robot import robot_record
from biped_opt.results import GaitResult


@dataclass(frozen=True)
class GaitRequest:
    """What to solve: gait, actuation [rigid|soft], speed v [m/s], clearance f_h [m]."""

    gait: str = "walk"
    actuation: str = "soft"
    speed: float = 0.4
    clearance: float = 0.01


DEFAULT_SOLVER = SolverOptions(
    max_iter=1500,
    tol=1e-6,
    acceptable_tol=1e-4,
    constraint_scaling=True,
    mu_strategy="adaptive",
)
"""IPOPT settings of gait solves: row-equilibrated constraints (rigid walk (10, 4): 57 instead of
85 iterations).  The objective is not scaled: with IPOPT's ``obj_scaling_factor`` = 100 the soft
walk (24, 8) stalls at a constraint violation of 1e-6 (MAX_ITER), unscaled it is optimal in 340
iterations.  The barrier parameter follows IPOPT's adaptive strategy: on the standard points at
0.4 m/s the monotone strategy needed 81 (rigid walk), 285 to 1500 (soft walk fixed-k stage,
depending on round-off: it stalls with line-search step sizes near 5e-4 at mu = 1e-7) and 1447
(rigid run) iterations, the adaptive one 79, 102 and about 400."""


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
            problem (resampled by phase name when the meshes differ; a result of the other
            actuation is lifted first, :func:`~biped_opt.gaits.guess.lift_across_actuations`).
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
    warm_started = seed is not None
    if seed is not None:  # a result of the other actuation is lifted into this one's states
        seed = lift_across_actuations(gp, seed)  # None: written into gp.nlp.guess (same mesh)
    homotopy = None
    stages: list[dict] = []
    if not warm_started and gp.actuation is ActuationKind.SOFT:
        rigid = build_gait(robot, request.gait, "rigid", request.speed, request.clearance, options)
        rigid_sol = staged_solve(rigid, solver, stages=[])
        homotopy = {
            "rigid_status": rigid_sol.status.value,
            "rigid_iterations": rigid_sol.iterations,
            "rigid_solve_time_s": rigid_sol.solve_time_s,
            "rigid_cot": float(rigid_sol.cost),
        }
        if rigid_sol.success:
            soft_guess_from_rigid(gp, rigid_sol)
    if seed is not None and list(map(tuple, seed.signature)) == gp.nlp.signature():
        # same layout (a neighbouring speed or clearance): primal and dual warm start
        solution = staged_solve(gp, solver, warm_start=seed, stages=stages)
    else:
        solution = staged_solve(gp, solver, initial_guess=seed, stages=stages)
    meta = describe_solution(gp, solution)
    meta["robot_record"] = robot_record(robot)
    meta["build_time_s"] = build_s
    meta["wall_time_s"] = time.perf_counter() - t_start
    if homotopy is not None:
        meta["homotopy"] = homotopy
    meta["warm_started"] = warm_started
    meta["stages"] = stages
    switch = [st for st in stages if st["stage"] == "switch time result"]
    meta["switch_time_gradient"] = switch[-1]["switch_gradient"] if switch else None
    result = GaitResult(meta=meta, solution=solution)
    if verify and solution.success:
        from biped_opt.gaits.verify import verify_gait

        meta["verification"] = verify_gait(gp, solution)
    return result


def _fixed(nlp, indices, values):
    """Fix variables by equal bounds; returns what restores them."""
    saved = [(int(i), float(nlp.lbx[i]), float(nlp.ubx[i])) for i in indices]
    for i, v in zip(indices, values, strict=True):
        nlp.lbx[i] = nlp.ubx[i] = float(v)
    return saved


def _restore(nlp, saved) -> None:
    for i, lo, hi in saved:
        nlp.lbx[i], nlp.ubx[i] = lo, hi


def _record(stages: list, name: str, sol: Solution, calls: list, **extra) -> None:
    calls.append(sol)
    stages.append(
        {
            "stage": name,
            "status": sol.status.value,
            "iterations": int(sol.iterations),
            "solve_time_s": float(sol.solve_time_s),
            "cost": float(sol.cost),
            **extra,
        }
    )


def _summed_timings(calls: list[Solution]):
    fields = ("t_wall_total", "nlp_f", "nlp_g", "nlp_grad_f", "nlp_jac_g", "nlp_hess_l")
    tot = {f: float(sum(getattr(c.timings, f) for c in calls)) for f in (*fields, "solver_setup")}
    return dataclass_replace(calls[-1].timings, **tot)


def staged_solve(
    gp: GaitProblem,
    solver: SolverOptions,
    initial_guess: Solution | None = None,
    warm_start: Solution | None = None,
    stages: list | None = None,
    max_switch_steps: int = 6,
) -> Solution:
    """Solve a gait NLP in stages that IPOPT handles well, then optimise the switching time.

    Measured on SoftLegs walking (24, 8): with the phase durations free IPOPT needs 672
    iterations for the rigid gait from the default guess (and fails on (32, 10) with
    Error_In_Step_Computation), and the soft gait hits MAX_ITER; with the durations fixed the
    same problems solve in 51 (rigid) and, with k also fixed first, 340 + 51 (soft) iterations.
    So:

    1. the durations (and, on a cold soft start, the stiffness k) are fixed at their start
       values and the NLP is solved;
    2. a fixed k is released (warm start);
    3. the switching time t_s is optimised in an outer loop: ``dJ*/dt_s`` is read from the
       multipliers of the fixed durations (envelope theorem; the total duration T_h is fixed, so
       the second duration is ``T_h - t_s``), and secant steps on it are taken within the
       duration bounds, each a warm-started solve, until the gradient vanishes or points out of
       a bound it sits on.

    Args:
        gp: the gait problem.
        solver: IPOPT options.
        initial_guess: a solution to start from (default: ``gp.nlp.guess``).
        warm_start: a solution of the same layout (primal and dual warm start).
        stages: a list that receives one record per IPOPT call.
        max_switch_steps: largest number of outer t_s steps.

    Returns:
        The final :class:`Solution`, with ``iterations`` and timings summed over the stages.
    """
    from biped_opt.ocp import Block
    from biped_opt.ocp.solver import guess_from_solution

    stages = [] if stages is None else stages
    nlp = gp.nlp
    if warm_start is not None:
        x0 = np.asarray(warm_start.w, dtype=float).copy()
    elif initial_guess is not None:
        x0 = guess_from_solution(nlp, initial_guess)
    else:
        x0 = nlp.guess.copy()
    dur = [nlp.phase_layout(ph).duration for ph in gp.phases]
    free_time = all(d is not None for d in dur) and len(dur) == 2
    d_idx = [int(d.indices[0]) for d in dur] if free_time else []
    k_all = []
    for prm in gp.problem.parameters:
        if prm.name == "stiffness":
            k_all += [int(i) for i in nlp.variables(prm, Block.PARAMETER).indices]
    k_idx = k_all if gp.actuation is ActuationKind.SOFT and warm_start is None else []
    total = gp.problem.total_duration
    if free_time and total is not None and np.sum(x0[d_idx]) > 0:
        # a neighbour's durations, rescaled to this stride's half period
        x0[d_idx] = x0[d_idx] * (float(total) / float(np.sum(x0[d_idx])))
    original = [(i, float(nlp.lbx[i]), float(nlp.ubx[i])) for i in d_idx + k_all]

    calls: list[Solution] = []
    first = "fixed durations" + (" and stiffness" if k_idx else "")
    try:
        x0 = np.clip(x0, nlp.lbx, nlp.ubx)
        saved = _fixed(nlp, d_idx + k_idx, x0[d_idx + k_idx])
        sol = _solve_with_fallback(nlp, solver, x0, warm_start, stages, calls, first)
        if k_idx:
            _restore(nlp, [r for r in saved if r[0] in k_idx])
            if sol.success:
                sol = _solve_with_fallback(
                    nlp, solver, None, sol, stages, calls, "stiffness released"
                )
        if free_time and sol.success:
            sol = _optimise_switch_time(
                nlp,
                solver,
                sol,
                original,
                d_idx,
                stages,
                calls,
                max_switch_steps,
            )
    finally:
        _restore(nlp, original)
    return dataclass_replace(
        sol, iterations=int(sum(c.iterations for c in calls)), timings=_summed_timings(calls)
    )


ADAPTIVE_ATTEMPT_ITERATIONS = 600
"""Iteration cap of a stage's first attempt with the adaptive barrier strategy when a monotone
retry follows (see :func:`_solve_with_fallback`)."""


RETRY_ALPHA_FOR_Y = "safer-min-dual-infeas"
"""Multiplier step rule of the monotone retry.  Measured on the soft run at 0.5 m/s,
f_h 0.01 m, warm-started from 0.45 m/s: IPOPT's default rule (the primal step size) stalls at a
constraint violation of 1e-8 with the dual infeasibility oscillating between 1e-4 and 30
(MAX_ITER after 1500 monotone iterations); with the step that minimises the dual infeasibility
the retry is acceptable after 267 iterations (278 with the unsafeguarded ``min-dual-infeas``)."""


def _solve_with_fallback(nlp, solver, x0, warm_start, stages, calls, name) -> Solution:
    """One stage: IPOPT with ``solver``; with the adaptive barrier strategy, a failed attempt
    (capped at :data:`ADAPTIVE_ATTEMPT_ITERATIONS`) is retried from the same start with the
    monotone strategy and the full iteration budget.

    Why: which strategy converges depends on round-off.  Measured at 0.4 m/s, f_h 0.01 m: the
    soft walk's fixed-k stage is optimal with the adaptive strategy in 102 iterations and hits
    MAX_ITER with the monotone one (line-search steps near 5e-4 at mu = 1e-7); the soft run's
    fixed-k stage with the builtin backend hits MAX_ITER adaptive and converges monotone.
    """
    first, retry = stage_solver_options(solver)
    sol = solve(nlp, first, initial_guess=x0, warm_start=warm_start)
    _record(stages, name, sol, calls)
    if not sol.success and retry is not None:
        sol = solve(nlp, retry, initial_guess=x0, warm_start=warm_start)
        _record(stages, name + " (monotone retry)", sol, calls)
    return sol


def stage_solver_options(solver: SolverOptions) -> tuple[SolverOptions, SolverOptions | None]:
    """The IPOPT options of a stage's first attempt and of its retry (None: no retry)."""
    if solver.mu_strategy != "adaptive":
        return solver, None
    first = dataclass_replace(
        solver, max_iter=min(int(solver.max_iter), ADAPTIVE_ATTEMPT_ITERATIONS)
    )
    return first, dataclass_replace(solver, mu_strategy="monotone", alpha_for_y=RETRY_ALPHA_FOR_Y)


SWITCH_STEP_ITERATIONS = 400
"""Iteration cap of one warm-started switching-time step (a failed step is discarded and the
best solution so far kept).  In the session-3 study the converged steps took at most 150
iterations (optimal) and 1256 (acceptable); 10 steps hit the 1500 cap, 2.5 min each."""


def _switch_gradient(sol: Solution, d_idx) -> float:
    """dJ*/dt_s [1/s] with d_1 = t_s and d_2 = T_h - t_s fixed by bounds (casadi's lam_x is
    minus the sensitivity of the optimal cost to an active bound: ``-lam_1 + lam_2``)."""
    lam = np.asarray(sol.lam_x, dtype=float)
    return float(-lam[d_idx[0]] + lam[d_idx[1]])


def _optimise_switch_time(nlp, solver, sol, original, d_idx, stages, calls, max_steps):
    """Secant steps on dJ*/dt_s within the duration bounds; returns the best solution.

    Each step is a warm-started solve capped at :data:`SWITCH_STEP_ITERATIONS`, retried with
    the stage retry options (:func:`stage_solver_options`) when it fails; once the retry
    options have worked (or the stage before needed them) they are tried first.  A step that
    fails with both ends the search."""
    order = [o for o in stage_solver_options(solver) if o is not None]
    if stages and stages[-1]["stage"].endswith("(monotone retry)"):
        order.reverse()  # the stage before needed the retry options: start with them
    bounds = {i: (lo, hi) for i, lo, hi in original}
    T = float(sol.w[d_idx[0]] + sol.w[d_idx[1]])
    lo = max(bounds[d_idx[0]][0], T - bounds[d_idx[1]][1])
    hi = min(bounds[d_idx[0]][1], T - bounds[d_idx[1]][0])
    span = hi - lo
    t = float(sol.w[d_idx[0]])
    g = _switch_gradient(sol, d_idx)
    stages[-1].update(switch_time=t, switch_gradient=g)
    best, best_g = sol, g
    t_prev = g_prev = None
    edge = 1e-9 * max(1.0, span)
    for _ in range(max_steps):
        stationary = abs(g) * span <= 1e-4 * max(abs(best.cost), 1e-12)
        if (t >= hi - edge and g <= 0) or (t <= lo + edge and g >= 0) or stationary:
            break
        # steps are bounded by the shorter phase: a warm start converges from a flight phase
        # made 25 % longer, not from one doubled (soft run 0.5 m/s: a first step of 0.1 span
        # doubled the 0.036 s flight and the warm-started solve hit its iteration cap)
        shorter = min(t, T - t)
        if t_prev is not None and g != g_prev:
            step = -g * (t - t_prev) / (g - g_prev)
        else:
            step = -np.sign(g) * min(0.1 * span, 0.25 * shorter)
        cap = min(0.25 * span, 0.5 * shorter)
        t_new = float(np.clip(t + np.clip(step, -cap, cap), lo, hi))
        if abs(t_new - t) <= edge:
            break
        nlp.lbx[d_idx[0]] = nlp.ubx[d_idx[0]] = t_new
        nlp.lbx[d_idx[1]] = nlp.ubx[d_idx[1]] = T - t_new
        x0 = np.clip(np.asarray(best.w, dtype=float), nlp.lbx, nlp.ubx)
        trial = None
        for k, opts in enumerate(order):
            if trial is not None:
                _record(stages, "switch time step", trial, calls, switch_time=t_new)
            capped = dataclass_replace(
                opts, max_iter=min(int(opts.max_iter), SWITCH_STEP_ITERATIONS)
            )
            trial = solve(nlp, capped, initial_guess=x0, warm_start=best)
            if trial.success:
                if k > 0:  # the retry options worked: try them first from now on
                    order = [opts] + [o for o in order if o is not opts]
                break
        if not trial.success:
            _record(stages, "switch time step", trial, calls, switch_time=t_new)
            break
        g_new = _switch_gradient(trial, d_idx)
        _record(stages, "switch time step", trial, calls, switch_time=t_new, switch_gradient=g_new)
        t_prev, g_prev, t, g = t, g, t_new, g_new
        if trial.cost <= best.cost:
            best, best_g = trial, g_new
    stages.append(
        {
            "stage": "switch time result",
            "switch_time": float(best.w[d_idx[0]]),
            "switch_gradient": best_g,
            "bounds": [lo, hi],
        }
    )
    return best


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
        },
        "active_bounds": active_bounds(gp, solution),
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
