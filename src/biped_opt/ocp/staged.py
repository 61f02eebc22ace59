"""Staged solve of a two-phase NLP with free durations: fixed blocks first, then continuation.

1. The phase durations (when the problem has exactly two phases, both of free duration) and
   the parameter blocks named by the caller are fixed at their start values and the NLP is
   solved;
2. the fixed parameters are released (warm start);
3. the switching time t_s (the first duration; the second is ``T - t_s`` with T their sum at the
   solution) is optimised in an outer loop: ``dJ*/dt_s`` is read from the multipliers of the
   fixed durations (envelope theorem), and secant steps on it are taken within the duration
   bounds, each a warm-started solve, until the gradient vanishes or points out of a bound it
   sits on.

Every solver call is a record in ``stages``; the bounds of every block touched are restored
when the solve ends, also on an exception.  Which solvers try a stage, in which order, is
:mod:`biped_opt.ocp.stage_attempts` (adaptive IPOPT, fatrop on the NLP's stage form, monotone
IPOPT; fatrop first with ``StagedSettings.first_solver="fatrop"`` in a solve started without a
dual warm start); step 3 is :mod:`biped_opt.ocp.switch_search`.  With
``StagedSettings.parameter_steps`` a released stage that does not end optimal is followed,
instead of step 3, by a search on the fixed parameters and t_s through inner solves with them
fixed (:mod:`biped_opt.ocp.value_search`).
"""

from __future__ import annotations

from dataclasses import replace as dataclass_replace

import numpy as np

from biped_opt.errors import SolverError
from biped_opt.ocp.layout import VariableBlock
from biped_opt.ocp.nlp import NLP
from biped_opt.ocp.options import SolverOptions
from biped_opt.ocp.solution import Solution
from biped_opt.ocp.solver import guess_from_solution
from biped_opt.ocp.stage_attempts import (
    StagedSettings,
    solve_stage,
    stage_attempts,
    stage_solver_options,
)
from biped_opt.ocp.switch_search import SwitchSearch
from biped_opt.ocp.value_search import ParameterSearch
from biped_opt.vocabulary import Status

__all__ = [
    "StagedSettings",
    "stage_attempts",
    "stage_solver_options",
    "staged_solve",
    "switch_blocks",
]


def switch_blocks(nlp: NLP) -> list[VariableBlock]:
    """The two duration blocks whose boundary time :func:`staged_solve` optimises: those of a
    problem of exactly two phases, both of free duration; else empty."""
    layouts = [nlp.phase_layout(ph) for ph in nlp.problem.phases]
    if len(layouts) != 2 or any(lay.duration is None for lay in layouts):
        return []
    return [lay.duration for lay in layouts]


def _summed_timings(calls: list[Solution]):
    fields = ("t_wall_total", "nlp_f", "nlp_g", "nlp_grad_f", "nlp_jac_g", "nlp_hess_l")
    tot = {f: float(sum(getattr(c.timings, f) for c in calls)) for f in (*fields, "solver_setup")}
    return dataclass_replace(calls[-1].timings, **tot)


def _start(nlp: NLP, initial_guess: Solution | None, warm_start: Solution | None) -> np.ndarray:
    if warm_start is not None:
        return np.asarray(warm_start.w, dtype=float).copy()
    if initial_guess is not None:
        return guess_from_solution(nlp, initial_guess)
    return nlp.guess.copy()


def _hold(nlp: NLP, params: list[VariableBlock], x0: np.ndarray, trust: float | None) -> None:
    """Fix ``params`` at their values in ``x0`` (``trust`` None) or bound them to
    [x0 / trust, x0 trust] within their own bounds."""
    for b in params:
        value = x0[b.indices]
        if trust is None:
            nlp.fix(b, value)
            continue
        if not trust > 1.0 or np.any(value <= 0.0):
            raise SolverError(
                f"parameter_trust must be a ratio > 1 around positive start values, got "
                f"{trust!r} with start values {np.ravel(value).tolist()}"
            )
        lo, hi = nlp.bounds_of(b)
        nlp.set_bounds(b, np.maximum(lo, value / trust), np.minimum(hi, value * trust))


def staged_solve(
    nlp: NLP,
    solver: SolverOptions,
    initial_guess: Solution | None = None,
    warm_start: Solution | None = None,
    fix_parameters: tuple[str, ...] = (),
    stages: list | None = None,
    settings: StagedSettings | None = None,
    start_push: float | None = None,
    parameter_trust: float | None = None,
) -> Solution:
    """Solve ``nlp`` in the stages of this module.

    Args:
        nlp: the transcribed problem (its bounds are changed during the solve and restored).
        solver: IPOPT options.
        initial_guess: a solution to start from (default: ``nlp.guess``).
        warm_start: a solution of the same layout (primal and dual warm start).
        fix_parameters: names of the parameters fixed in the first stage, then released.
        stages: a list that receives one record per IPOPT call.
        settings: iteration caps and retry rule (:class:`StagedSettings`).
        start_push: IPOPT's bound push (:attr:`SolverOptions.bound_push`) of the first stage
            when it starts from ``initial_guess`` without duals and ``solver`` leaves the push
            at None; the later stages start from duals and use ``solver`` as given.
        parameter_trust: ratio rho > 1: in the first stage the parameters of
            ``fix_parameters`` are bounded to [p0 / rho, p0 rho] (within their own bounds;
            p0 > 0 their start values) instead of fixed.  None: fixed.

    Returns:
        The final :class:`Solution`, with ``iterations`` and timings summed over the stages.
    """
    settings = settings or StagedSettings()
    first_opts = solver
    primal = start_push is not None and initial_guess is not None and warm_start is None
    if primal and solver.bound_push is None:
        first_opts = dataclass_replace(solver, bound_push=float(start_push))
    stages = [] if stages is None else stages
    x0 = _start(nlp, initial_guess, warm_start)
    durations = switch_blocks(nlp)
    params = [nlp.parameter_block(name) for name in fix_parameters]
    d_idx = [int(b.indices[0]) for b in durations]
    total = nlp.problem.total_duration
    if durations and total is not None and np.sum(x0[d_idx]) > 0:
        # a neighbour's durations, rescaled to this problem's total duration
        x0[d_idx] = x0[d_idx] * (float(total) / float(np.sum(x0[d_idx])))
    bounds = [nlp.bounds_of(b) for b in durations]
    calls: list[Solution] = []
    held = "" if parameter_trust is None else f" within x{parameter_trust:g}"
    first = "fixed durations" + "".join(f" and {name}{held}" for name in fix_parameters)
    with nlp.kept_bounds(durations):
        x0 = np.clip(x0, nlp.lbx, nlp.ubx)
        for b in durations:
            nlp.fix(b, x0[b.indices])
        cold = warm_start is None and settings.first_solver == "fatrop"
        with nlp.kept_bounds(params):
            _hold(nlp, params, x0, parameter_trust)
            sol = solve_stage(
                nlp,
                first_opts,
                x0,
                warm_start,
                stages,
                calls,
                first,
                settings,
                fatrop_first=cold,
                from_solution=primal,
            )
        searched = False
        if params and sol.success:
            fixed = sol
            name = ", ".join(fix_parameters) + " released"
            sol = solve_stage(nlp, solver, None, sol, stages, calls, name, settings)
            if sol.status is not Status.OPTIMAL and settings.parameter_steps > 0:
                search = ParameterSearch(nlp, solver, params, durations, bounds, settings)
                sol = search.run(fixed, sol, stages, calls, ", ".join(fix_parameters))
                searched = True
        if durations and sol.success and not searched:
            search = SwitchSearch(nlp, solver, durations, bounds, stages, calls, settings)
            sol = search.run(sol)
    return dataclass_replace(
        sol, iterations=int(sum(c.iterations for c in calls)), timings=_summed_timings(calls)
    )
