"""The attempts of one stage of :func:`~biped_opt.ocp.staged.staged_solve`: which solvers try
a stage, in which order, and the loop that runs them until one converges.

A stage solved with IPOPT's adaptive barrier strategy is capped at
:attr:`StagedSettings.attempt_iterations`; when it fails, fatrop on the NLP's stage form
(:mod:`biped_opt.ocp.fatrop_solve`) tries it from the same start, then IPOPT's monotone
strategy with the full budget (:func:`stage_attempts`).  Every solver call of the staged solve
and of its searches goes through this module and is a record of the caller's ``stages`` list
(:func:`record_call`).
"""

from __future__ import annotations

from collections.abc import Callable
from dataclasses import dataclass
from dataclasses import replace as dataclass_replace
from typing import Any, Literal

import numpy as np

from biped_opt.ocp.nlp import NLP
from biped_opt.ocp.options import AlphaForY, SolverOptions
from biped_opt.ocp.solution import Solution
from biped_opt.ocp.solver import solve
from biped_opt.ocp.stall import StallRule
from biped_opt.vocabulary import Status

__all__ = [
    "FATROP_SUFFIX",
    "RETRY_SUFFIX",
    "StagedSettings",
    "first_success",
    "ordered_attempts",
    "record_call",
    "solution_start_attempts",
    "solve_stage",
    "stage_attempts",
    "stage_solver_options",
    "warm_attempts",
]

RETRY_SUFFIX = " (monotone retry)"
FATROP_SUFFIX = " (fatrop)"


@dataclass(frozen=True)
class StagedSettings:
    """Iteration caps and the retry rule of :func:`staged_solve`.

    Attributes:
        attempt_iterations: cap of a stage's first attempt with the adaptive barrier strategy
            when a monotone retry follows.
        retry_alpha_for_y: IPOPT's multiplier step rule of the monotone retry.
        step_iterations: cap of one warm-started switching-time step.
        max_switch_steps: largest number of outer switching-time steps.
        max_failed_switch_steps: the search ends after this many steps in a row that do not
            improve its best solve (:class:`~biped_opt.ocp.switch_search.SwitchSearch`); None:
            only ``max_switch_steps`` ends it.
        fatrop_iterations: cap of the fatrop attempt between a failed adaptive attempt and the
            monotone retry (:func:`stage_attempts`); 0: no fatrop attempt.
        first_solver: ``"ipopt"``, or ``"fatrop"``: a solve started without a dual warm start
            tries fatrop before the adaptive IPOPT attempt in its first stage (the stages after
            it begin with the attempt that solved the stage before; the warm-started
            switching-time steps begin with IPOPT, which takes the dual start fatrop does not).
        warm_stall: the stall rule of a first attempt started from a dual warm start (a
            neighbour's solution, a switching-time step) in place of the solver's own
            (:attr:`SolverOptions.stall`); None: the solver's own.
        fatrop_solution_start: (bound push [-], initial barrier parameter [-]) of a fatrop
            attempt that starts from a solution: a stage warm-started from the stage before or
            from a neighbour, a switching-time step, a first stage started with
            ``start_push``.  fatrop takes no duals, so it starts such a point like a guess and
            pushes it off its bounds by its own push (1e-2) unless the push is set; None: the
            solver's options as given.
        parameter_steps: when the released stage does not end optimal, the budget of inner
            solves of the search on the fixed parameters and the switching time
            (:func:`~biped_opt.ocp.parameter_search.minimise_value_function`, each a
            warm-started solve with them fixed, capped at ``step_iterations``); 0: no search.
    """

    attempt_iterations: int = 600
    retry_alpha_for_y: AlphaForY = "safer-min-dual-infeas"
    step_iterations: int = 400
    max_switch_steps: int = 6
    max_failed_switch_steps: int | None = None
    fatrop_iterations: int = 300
    first_solver: Literal["ipopt", "fatrop"] = "ipopt"
    warm_stall: StallRule | None = None
    fatrop_solution_start: tuple[float, float] | None = None
    parameter_steps: int = 0


def warm_attempts(attempts: list, settings: StagedSettings) -> list:
    """The attempts with the warm stall rule on those that carry a stall rule."""
    if settings.warm_stall is None:
        return attempts
    rule = settings.warm_stall
    return [
        (x, dataclass_replace(o, stall=rule) if o.stall is not None else o) for x, o in attempts
    ]


def solution_start_attempts(attempts: list, settings: StagedSettings) -> list:
    """The attempts with :attr:`StagedSettings.fatrop_solution_start` on the fatrop ones."""
    if settings.fatrop_solution_start is None:
        return attempts
    push, mu = (float(v) for v in settings.fatrop_solution_start)
    return [
        (x, dataclass_replace(o, bound_push=push, mu_init=mu) if o.nlp_solver == "fatrop" else o)
        for x, o in attempts
    ]


def stage_solver_options(
    solver: SolverOptions, settings: StagedSettings | None = None
) -> tuple[SolverOptions, SolverOptions | None]:
    """The IPOPT options of a stage's first attempt and of its retry (None: no retry, the
    strategy is not adaptive).

    The stall rule of ``solver`` (:attr:`SolverOptions.stall`) applies to the first attempt
    only, the one a retry follows; the retry, and a stage without one, run to IPOPT's own
    termination (a stalled call counts as failed, and a last attempt that might still reach the
    acceptable level is not cut short)."""
    settings = settings or StagedSettings()
    if solver.mu_strategy != "adaptive" or solver.nlp_solver != "ipopt":
        return dataclass_replace(solver, stall=None), None
    first = dataclass_replace(
        solver, max_iter=min(int(solver.max_iter), int(settings.attempt_iterations))
    )
    retry = dataclass_replace(
        solver, mu_strategy="monotone", alpha_for_y=settings.retry_alpha_for_y, stall=None
    )
    return first, retry


def stage_attempts(
    solver: SolverOptions, settings: StagedSettings | None = None, fatrop_first: bool = False
) -> list[tuple[str, SolverOptions]]:
    """The attempts of one stage, in order, as (label suffix, options): the first attempt;
    when it has a monotone retry (:func:`stage_solver_options`), first fatrop from the same
    start (capped at ``settings.fatrop_iterations``, without the stall rule), then the retry.
    With ``fatrop_first`` (and a fatrop attempt) the fatrop attempt comes before the adaptive
    one.  A stage stops at its first converged attempt."""
    settings = settings or StagedSettings()
    first, retry = stage_solver_options(solver, settings)
    attempts = [("", first)]
    if retry is not None:
        if settings.fatrop_iterations > 0:
            cap = min(int(solver.max_iter), int(settings.fatrop_iterations))
            # IPOPT's start push is IPOPT's: fatrop keeps its own unless
            # StagedSettings.fatrop_solution_start sets one (solution_start_attempts)
            fatrop = dataclass_replace(
                solver, nlp_solver="fatrop", stall=None, max_iter=cap, bound_push=None
            )
            attempts.insert(0 if fatrop_first else 1, (FATROP_SUFFIX, fatrop))
        attempts.append((RETRY_SUFFIX, retry))
    return attempts


def ordered_attempts(
    solver: SolverOptions, settings: StagedSettings, stages: list, fatrop_first: bool = False
) -> list[tuple[str, SolverOptions]]:
    """:func:`stage_attempts`, with the attempt that solved the stage before (the suffix of the
    last record, when that record converged) moved to the front."""
    attempts = stage_attempts(solver, settings, fatrop_first)
    if not stages or stages[-1].get("status") not in ("optimal", "acceptable"):
        return attempts
    last = stages[-1]["stage"]
    # the attempt whose label suffix ends the last record's name; the plain IPOPT attempt
    # (empty suffix, always in the list) when no other suffix does
    named = [k for k, (suffix, _) in enumerate(attempts) if suffix and last.endswith(suffix)]
    k = named[0] if named else next(k for k, (suffix, _) in enumerate(attempts) if not suffix)
    return [attempts[k]] + attempts[:k] + attempts[k + 1 :]


def record_call(stages: list, name: str, sol: Solution, calls: list, **extra: Any) -> None:
    """Append ``sol`` to ``calls`` and its record (stage name, status, iterations, solve time,
    cost, ``extra``) to ``stages``."""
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


def solve_stage(
    nlp: NLP,
    solver: SolverOptions,
    x0: np.ndarray | None,
    warm_start: Solution | None,
    stages: list,
    calls: list,
    name: str,
    settings: StagedSettings,
    fatrop_first: bool = False,
    from_solution: bool = False,
    plain_order: bool = False,
    require_optimal: bool = False,
) -> Solution:
    """One stage: the attempts of :func:`stage_attempts` from the same start until one
    converges (with the adaptive barrier strategy: a capped first attempt, fatrop, then the
    monotone strategy with the full iteration budget; fatrop first with ``fatrop_first``); the
    options that solved the stage before go first.  A start from a solution (``warm_start``,
    or ``from_solution`` for a primal one) runs fatrop from it as
    :attr:`StagedSettings.fatrop_solution_start` says.  ``plain_order``: the attempts in the
    order of :func:`stage_attempts` (not the stage before's first).  ``require_optimal``: an
    attempt that ends acceptable is followed by the next one too (the last attempt's result
    is returned when none ends optimal)."""
    if plain_order:
        attempts = stage_attempts(solver, settings, fatrop_first)
    else:
        attempts = ordered_attempts(solver, settings, stages, fatrop_first)
    if warm_start is not None:
        attempts = warm_attempts(attempts, settings)
    if warm_start is not None or from_solution:
        attempts = solution_start_attempts(attempts, settings)
    sol = None
    for suffix, opts in attempts:
        sol = solve(nlp, opts, initial_guess=x0, warm_start=warm_start)
        record_call(stages, name + suffix, sol, calls)
        if sol.status is Status.OPTIMAL or (sol.success and not require_optimal):
            break
    return sol


def first_success(
    nlp: NLP,
    order: list[SolverOptions],
    cap: int,
    x0: np.ndarray,
    warm_start: Solution,
    on_failure: Callable[[Solution], None],
) -> tuple[Solution, int]:
    """Solve with each of ``order`` in turn, each capped at ``cap`` iterations, from ``x0`` with
    the duals of ``warm_start``, until one converges; ``on_failure`` receives every call that
    did not.  Returns the last call and the index of the options that converged (-1: none)."""
    trial = None
    for k, opts in enumerate(order):
        trial = solve(
            nlp,
            dataclass_replace(opts, max_iter=min(int(opts.max_iter), int(cap))),
            x0,
            warm_start=warm_start,
        )
        if trial.success:
            return trial, k
        on_failure(trial)
    return trial, -1
