"""Solve a walking or running gait problem and package it as a :class:`GaitResult`.

Build and solve are two steps: :func:`~biped_opt.gaits.builder.build_gait` makes the problem
(to inspect or change, e.g. its bounds), :func:`solve` solves that very problem object;
:func:`solve_gait` does both for a :class:`GaitRequest`.

For series-elastic actuation without a warm start the solve is a two-step homotopy: the rigid
gait of the same stride is solved first (the rigid problem is smaller and better conditioned) and
seeds the soft one (:func:`biped_opt.gaits.guess.soft_guess_from_rigid`).  Each NLP is solved in
stages (:func:`biped_opt.ocp.staged.staged_solve`); on a cold soft start the stiffness is fixed
in the first stage.
"""

from __future__ import annotations

import time
from dataclasses import dataclass

from biped_opt.gaits.builder import GaitOptions, GaitProblem, build_gait
from biped_opt.gaits.describe import describe_solution, stance_vertical_stiffness
from biped_opt.gaits.guess import lift_across_actuations, soft_guess_from_rigid
from biped_opt.gaits.verify import verify_gait
from biped_opt.ocp import Solution, SolverOptions
from biped_opt.ocp import staged as ocp_staged
from biped_opt.ocp.stall import StallRule
from biped_opt.results import GaitResult
from biped_opt.results.robot import robot_record
from biped_opt.vocabulary import Actuation, Gait

__all__ = [
    "ADAPTIVE_ATTEMPT_ITERATIONS",
    "DEFAULT_SOLVER",
    "PRIMAL_START_BOUND_PUSH",
    "RETRY_ALPHA_FOR_Y",
    "SWITCH_FAILED_STEPS",
    "SWITCH_STEP_ITERATIONS",
    "GaitRequest",
    "describe_solution",
    "solve",
    "solve_gait",
    "stage_solver_options",
    "staged_solve",
    "stance_vertical_stiffness",
]

STIFFNESS = "stiffness"
"""Name of the stiffness parameter of a soft gait problem."""


@dataclass(frozen=True)
class GaitRequest:
    """What to solve: gait, actuation [rigid|soft], speed v [m/s], clearance f_h [m]."""

    gait: Gait | str = Gait.WALK
    actuation: Actuation | str = Actuation.SOFT
    speed: float = 0.4
    clearance: float = 0.01


DEFAULT_SOLVER = SolverOptions(
    max_iter=1500,
    tol=1e-6,
    acceptable_tol=1e-4,
    constraint_scaling=True,
    mu_strategy="adaptive",
    stall=StallRule(window=150, objective_rtol=1e-3),
)
"""IPOPT settings of gait solves: row-equilibrated constraints (rigid walk (10, 4): 57 instead of
85 iterations).  The objective is not scaled: with IPOPT's ``obj_scaling_factor`` = 100 the soft
walk (24, 8) stalls at a constraint violation of 1e-6 (MAX_ITER), unscaled it is optimal in 340
iterations.  The barrier parameter follows IPOPT's adaptive strategy: on the standard points at
0.4 m/s the monotone strategy needed 81 (rigid walk), 285 to 1500 (soft walk fixed-k stage,
depending on round-off: it stalls with line-search step sizes near 5e-4 at mu = 1e-7) and 1447
(rigid run) iterations, the adaptive one 79, 102 and about 400.

A first attempt that stalls (objective within 0.1 % over 150 iterations while the constraint
violation does not halve, :class:`~biped_opt.ocp.stall.StallRule`) is stopped and its stage
moves on to fatrop and then to the monotone retry, which run without the rule
(:func:`~biped_opt.ocp.stage_attempts.stage_attempts`).  On the soft run at 0.4 m/s, f_h 0.01 m,
the adaptive "stiffness released" attempt sits at mu = 1e-11 with line-search cutbacks and
watchdog steps, its objective within 0.03 % from iteration 60 to its cap of 600; the rule stops
it at iteration 215 and the retry gives the same gait as before.  The retry itself must not
carry the rule: it reaches the acceptable level after 201 iterations with its objective within
0.1 % for more than 150 of them."""

PRIMAL_START_BOUND_PUSH = 1e-8
"""IPOPT's bound push (:attr:`~biped_opt.ocp.SolverOptions.bound_push`) of the first stage of a
gait started from a solution of the same actuation without usable duals (another mesh: a
refinement round, a library gait, a neighbour on another mesh), unless the solver options set
one.  IPOPT's default, 1e-2, moves such a start off the bounds it sits on, a clearance row of
0.01 m by 0.01 m, and can move the solve to another local optimum: the rigid walk at 0.15 m/s,
f_h 0.01 m, solved on (48, 16) intervals at degree 5 from its (24, 8) optimum (CoT 0.1011) ends
at 0.1222 in 48 iterations with the default push and at 0.1007 in 26 with 1e-8 (mu_init 1e-4
alone: 0.1222 again).  Starts without a solution (the default guess, a lifted rigid gait) keep
IPOPT's default."""

SOLUTION_START_RELEASES_STIFFNESS = False
"""Whether a soft gait started from a solution of its own actuation on another mesh (a
refinement round, a library gait) is solved with its stiffness free from the first stage
instead of first with it fixed at the start's value (as a start without a solution is: a lifted
rigid gait carries no stiffness optimum).  Off: on the soft run at 0.25 m/s, f_h = 0.01 m, at
degree 3, the free start reaches the same optimum on (12, 60) from the (6, 30) one (CoT
0.1853013, every stiffness to 4 digits) in 68 iterations and 86 s instead of 116 + 64 and
213 s, but on (24, 120) from that (12, 60) optimum another, 14 % dearer one (optimal in 103
iterations, 287 s: CoT 0.2069, k = 49 / 68 / 31 N m/rad, drift 2.1e-3) where the fixed start
ends at 0.1820 (k = 10.4 / 16.9 / 8.4 N m/rad, acceptable after 1990 iterations, 31 minutes)."""

SOLUTION_START_STIFFNESS_TRUST: float | None = None
"""Ratio rho > 1: a soft gait started from a solution of its own actuation on another mesh
(with :data:`SOLUTION_START_RELEASES_STIFFNESS` off) is solved first with its stiffness within
[k0 / rho, k0 rho] of the start's k0 instead of fixed at it, then released.  None: fixed.
Off: on the soft run at 0.25 m/s, f_h = 0.01 m, degree 3, with rho = 1.5 the (12, 60) round from
the (6, 30) optimum (CoT 0.2383, every stiffness on its cap) took 1771 iterations and 673 s (its
first stage: fatrop and adaptive IPOPT to their caps, the monotone retry acceptable after 820)
and ended acceptable at CoT 0.1755, where the fixed start is optimal at 0.1853 in 180
iterations and 213 s; the (24, 120) round from that point failed after 676 iterations and
1199 s (the bounded stage ends at CoT 1.06, the released one at fatrop's cap, IPOPT stalled,
its monotone retry failed)."""

ADAPTIVE_ATTEMPT_ITERATIONS = 600
"""Iteration cap of a stage's first attempt with the adaptive barrier strategy when a monotone
retry follows.  Which strategy converges depends on round-off: at 0.4 m/s, f_h 0.01 m the soft
walk's fixed-k stage is optimal with the adaptive strategy in 102 iterations and hits MAX_ITER
with the monotone one (line-search steps near 5e-4 at mu = 1e-7); the soft run's fixed-k stage
with the builtin backend hits MAX_ITER adaptive and converges monotone."""

RETRY_ALPHA_FOR_Y = "safer-min-dual-infeas"
"""Multiplier step rule of the monotone retry.  On the soft run at 0.5 m/s, f_h 0.01 m,
warm-started from 0.45 m/s: IPOPT's default rule (the primal step size) stalls at a constraint
violation of 1e-8 with the dual infeasibility oscillating between 1e-4 and 30 (MAX_ITER after
1500 monotone iterations); with the step that minimises the dual infeasibility the retry is
acceptable after 267 iterations (278 with the unsafeguarded ``min-dual-infeas``)."""

SWITCH_FAILED_STEPS = 2
"""The switching-time search of a gait solve ends after this many steps in a row that do not
improve it (:attr:`~biped_opt.ocp.stage_attempts.StagedSettings.max_failed_switch_steps`).  In
24 solved gaits whose searches took steps (rigid and soft runs, f_h 0.01-0.03 m, meshes up to
(24, 120)), the rule ends 3 searches early; its best is then 0.04 % and 0.01 % dearer in two
rigid runs (0.6 and 0.65 m/s, f_h 0.03 m), and the soft runs at 0.8 and 0.9 m/s (f_h 0.01 m)
lose none of it: there every one of 4 to 9 steps (86 % of the solve time of the (6, 30) round
at 0.9 m/s, 84 % of the (12, 60) round) ended dearer than the released stage, 0.4586-0.6352
against 0.4486 on (12, 60), each warm-started step on another branch."""

SWITCH_STEP_ITERATIONS = 400
"""Iteration cap of one warm-started switching-time step (a failed step is discarded and the
best solution so far kept).  In the reduced study grid the converged steps took at most 150
iterations (optimal) and 1256 (acceptable); steps that hit the 1500 cap took 2.5 min each."""


FATROP_ATTEMPT_ITERATIONS = 300
"""Iteration cap of the fatrop attempt of a stage whose adaptive IPOPT attempt failed or
stalled (before the monotone retry).  On the soft run at 0.4 m/s, f_h 0.01 m (builtin backend)
fatrop solved the fixed-k stage from the rigid gait in 53 iterations and the released stage in
47, both optimal (IPOPT: stalled, then acceptable after 129 and 275 monotone iterations); 0
switches the attempt off."""


WARM_STALL: StallRule | None = StallRule(window=40, objective_rtol=1e-3)
"""Stall rule of the first attempt of a stage started from a dual warm start (a neighbouring
gait, a switching-time step), in place of :data:`DEFAULT_SOLVER`'s 150-iteration window (None:
that one).  A warm start that converges keeps making progress and is never stopped by it; one
that stalls reaches the next attempt (fatrop) 110 iterations sooner.  Measured at f_h 0.01 m on
the default meshes, each gait warm-started from the solved one 0.05 m/s slower (0.02 m/s for
the standard points), the same optima to 7 digits with both windows: soft running 0.45 ->
0.6 m/s 356 iterations and 79 s against 1027 and 157 s (every IPOPT attempt stalls, then
fatrop converges in 37-54); the standard soft run 0.38 -> 0.4 m/s 96 iterations and 23 s
against 209 and 36 s; the soft walk at 0.6 m/s from the default start (its stiffness-released
stage is warm-started by the fixed-stiffness one) 435 iterations and 58 s against 836 and
103 s; soft walking 0.45 -> 0.6 m/s, the soft walks at 0.2 and 0.4 m/s from the default start
and the standard soft walk, rigid walk and rigid run warm starts: no attempt stalls, the same
iterations."""

FATROP_SOLUTION_START: tuple[float, float] | None = None
"""(bound push, initial barrier parameter) of a fatrop attempt started from a solution
(:attr:`~biped_opt.ocp.stage_attempts.StagedSettings.fatrop_solution_start`; None: fatrop's
push 1e-2 and the solver's ``mu_init``)."""

PARAMETER_STEPS = 0
"""Budget of inner solves of the stiffness and switching-time search that follows a
stiffness-released stage that did not end optimal
(:attr:`~biped_opt.ocp.stage_attempts.StagedSettings.parameter_steps`; 0: no search).  Off: it has
not converged a refined soft run.  On the soft run at 0.25 m/s, f_h 0.01 m, degree 5 on (6, 30)
(both cores busy), started at the fixed-stiffness optimum at the stiffness where the released
stage ends acceptable (CoT 0.2300 against that stage's 0.2358), six inner solves (fatrop first,
46-54 iterations and 76-141 s each when they converge) lowered the CoT to 0.2286 in 24 minutes
while the projected gradient fell from 5e-3 to 1e-3 per N m/rad (tolerance 1e-6); one step
cost 14 minutes (fatrop failed after 289 iterations, both IPOPT attempts ended acceptable).
With IPOPT first an inner solve took 1.5-3 minutes (its warm start stalls or ends acceptable
after 78-312 iterations)."""

FIRST_SOLVER: dict[Gait, str] = {Gait.WALK: "ipopt", Gait.RUN: "fatrop"}
"""Solver of the first stage of a gait solve started without a dual warm start (from the
default guess, a lifted rigid gait or a resampled one;
:attr:`~biped_opt.ocp.stage_attempts.StagedSettings.first_solver`).
Measured at f_h 0.01 m on the default meshes from the default guess (the same optimum to 1e-9
either way): rigid run 0.2 / 0.4 / 0.8 m/s 83 / 59 / 86 iterations with fatrop first against
134 / 163 / 168 with IPOPT first; the soft run at 0.4 m/s 97 soft iterations against 422 (its
adaptive IPOPT attempt stalls after 322 and fatrop then solves the stage).  On walks fatrop is
slower per iteration, needs more iterations (rigid walk 88 against 49) and fails in the soft
walk's stiffness-released stage (docs/performance.md), so walks start with IPOPT."""


def _settings(
    max_switch_steps: int = 6, gait: Gait | str = Gait.WALK, first_solver: str | None = None
) -> ocp_staged.StagedSettings:
    """The staged-solve settings of gait solves (this module's constants, read at call time;
    ``first_solver``: :attr:`SolverOptions.first_solver`, None for :data:`FIRST_SOLVER`)."""
    return ocp_staged.StagedSettings(
        attempt_iterations=ADAPTIVE_ATTEMPT_ITERATIONS,
        retry_alpha_for_y=RETRY_ALPHA_FOR_Y,
        step_iterations=SWITCH_STEP_ITERATIONS,
        max_switch_steps=max_switch_steps,
        max_failed_switch_steps=SWITCH_FAILED_STEPS,
        fatrop_iterations=FATROP_ATTEMPT_ITERATIONS,
        # a user's own gait schedule starts with IPOPT
        first_solver=first_solver or FIRST_SOLVER.get(gait, "ipopt"),
        warm_stall=WARM_STALL,
        fatrop_solution_start=FATROP_SOLUTION_START,
        parameter_steps=PARAMETER_STEPS,
    )


def stage_solver_options(solver: SolverOptions) -> tuple[SolverOptions, SolverOptions | None]:
    """The IPOPT options of a stage's first attempt and of its retry (None: no retry)."""
    return ocp_staged.stage_solver_options(solver, _settings())


def staged_solve(
    gp: GaitProblem,
    solver: SolverOptions,
    initial_guess: Solution | None = None,
    warm_start: Solution | None = None,
    stages: list | None = None,
    max_switch_steps: int = 6,
    start_push: float | None = None,
    solution_start: bool = False,
) -> Solution:
    """Solve a gait NLP in stages that IPOPT handles well, then optimise the switching time
    (:func:`biped_opt.ocp.staged.staged_solve`; a soft gait started from neither a dual warm
    start nor a solution of its own actuation has its stiffness fixed in the first stage).

    Measured on SoftLegs walking (24, 8): with the phase durations free IPOPT needs 672
    iterations for the rigid gait from the default guess (and fails on (32, 10) with
    Error_In_Step_Computation), and the soft gait hits MAX_ITER; with the durations fixed the
    same problems solve in 51 (rigid) and, with k also fixed first, 340 + 51 (soft) iterations.

    Args:
        gp: the gait problem.
        solver: IPOPT options.
        initial_guess: a solution to start from (default: ``gp.nlp.guess``).
        warm_start: a solution of the same layout (primal and dual warm start).
        stages: a list that receives one record per IPOPT call.
        max_switch_steps: largest number of outer t_s steps.
        start_push: IPOPT's bound push of the first stage started from ``initial_guess``
            (:func:`biped_opt.ocp.staged.staged_solve`; None: the solver's).
        solution_start: ``initial_guess`` is a solution of this actuation (another mesh, no
            usable duals): with :data:`SOLUTION_START_RELEASES_STIFFNESS` a soft gait is
            then solved with its stiffness free from the first stage.

    Returns:
        The final :class:`Solution`, with ``iterations`` and timings summed over the stages.
    """
    from_solution = solution_start and initial_guess is not None
    own = from_solution and SOLUTION_START_RELEASES_STIFFNESS
    cold_soft = gp.actuation is Actuation.SOFT and warm_start is None and not own
    trust = SOLUTION_START_STIFFNESS_TRUST if cold_soft and from_solution else None
    return ocp_staged.staged_solve(
        gp.nlp,
        solver,
        initial_guess=initial_guess,
        warm_start=warm_start,
        fix_parameters=(STIFFNESS,) if cold_soft else (),
        stages=stages,
        settings=_settings(max_switch_steps, gp.stride.gait, solver.first_solver),
        start_push=start_push,
        parameter_trust=trust,
    )


def solve(
    problem: GaitProblem,
    solver: SolverOptions | None = None,
    warm_start: GaitResult | Solution | None = None,
    verify: bool = True,
) -> GaitResult:
    """Solve the gait problem ``problem`` as built (bounds and guess as they are now) and
    measure it (never raises because IPOPT did not converge).

    Args:
        problem: from :func:`~biped_opt.gaits.builder.build_gait`; never rebuilt.  A cold soft
            start first solves the rigid problem of the same stride and options and writes its
            lifted solution into ``problem.nlp.guess``.
        solver: IPOPT options (default :data:`DEFAULT_SOLVER`).
        warm_start: an earlier result (e.g. a neighbouring speed) whose trajectories seed this
            problem (resampled by phase name when the meshes differ; a result of the other
            actuation is lifted first, :func:`~biped_opt.gaits.guess.lift_across_actuations`).
            Its duals start IPOPT too when the layouts agree; a result without duals
            (:meth:`~biped_opt.results.GaitResult.primal_only`) is a primal start only, solved
            like a start without a dual warm start (running: fatrop first).
        verify: re-simulate the solved gait with numeric Pinocchio and check the collocation
            defect on a finer grid (stored under ``meta["verification"]``).

    Returns:
        The :class:`GaitResult`; ``result.status`` tells whether IPOPT converged.  Its
        ``wall_time_s`` counts the build (``problem.build_time_s``) and this solve; the
        verification comes after.
    """
    t_start = time.perf_counter()
    solver = solver or DEFAULT_SOLVER
    seed = warm_start.solution if isinstance(warm_start, GaitResult) else warm_start
    warm_started = seed is not None
    own = seed
    if seed is not None:  # a result of the other actuation is lifted into this one's states
        # None: written into problem.nlp.guess (same mesh)
        seed = lift_across_actuations(problem, seed)
    # a solution of this actuation (another mesh, no duals) is started where it is
    own_start = seed is not None and seed is own
    push = PRIMAL_START_BOUND_PUSH if own_start else None
    homotopy = None
    stages: list[dict] = []
    if not warm_started and problem.actuation is Actuation.SOFT:
        homotopy = _rigid_seed(problem, solver)
    duals = seed is not None and seed.lam_x is not None and seed.lam_g is not None
    if duals and list(map(tuple, seed.signature)) == problem.nlp.signature():
        # same layout (a neighbouring speed or clearance): primal and dual warm start
        solution = staged_solve(problem, solver, warm_start=seed, stages=stages)
    else:
        solution = staged_solve(
            problem,
            solver,
            initial_guess=seed,
            stages=stages,
            start_push=push,
            solution_start=own_start,
        )
    meta = describe_solution(problem, solution)
    meta["robot_record"] = robot_record(problem.robot)
    meta["build_time_s"] = problem.build_time_s
    meta["wall_time_s"] = problem.build_time_s + (time.perf_counter() - t_start)
    if homotopy is not None:
        meta["homotopy"] = homotopy
    meta["warm_started"] = warm_started
    meta["stages"] = stages
    switch = [st for st in stages if st["stage"] == "switch time result"]
    meta["switch_time_gradient"] = switch[-1]["switch_gradient"] if switch else None
    result = GaitResult.from_meta(meta, solution)
    if verify and solution.success:
        result.verification = verify_gait(problem, solution)
    return result


def solve_gait(
    robot,
    request: GaitRequest | None = None,
    options: GaitOptions | None = None,
    solver: SolverOptions | None = None,
    warm_start: GaitResult | Solution | None = None,
    verify: bool = True,
) -> GaitResult:
    """Build (:func:`~biped_opt.gaits.builder.build_gait`) and :func:`solve` one gait.

    Args:
        robot: a loaded robot.
        request: gait, actuation, speed [m/s] and clearance [m] (default: soft walk 0.4 m/s,
            f_h = 0.01 m).
        options: modelling choices (:class:`GaitOptions`).
        solver, warm_start, verify: as for :func:`solve`.
    """
    request = request or GaitRequest()
    gp = build_gait(
        robot, request.gait, request.actuation, request.speed, request.clearance, options
    )
    return solve(gp, solver, warm_start, verify)


def _rigid_seed(gp: GaitProblem, solver: SolverOptions) -> dict:
    """Solve the rigid gait of ``gp``'s stride and options and write the lifted solution into
    ``gp.nlp.guess`` when it converged; returns the ``homotopy`` record."""
    stride = gp.stride
    rigid = build_gait(
        gp.robot, stride.gait, Actuation.RIGID, stride.speed, stride.clearance, gp.options
    )
    rigid_sol = staged_solve(rigid, solver, stages=[])
    if rigid_sol.success:
        soft_guess_from_rigid(gp, rigid_sol)
    return {
        "rigid_status": rigid_sol.status.value,
        "rigid_iterations": rigid_sol.iterations,
        "rigid_solve_time_s": rigid_sol.solve_time_s,
        "rigid_cot": float(rigid_sol.cost),
    }
