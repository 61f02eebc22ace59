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

Every IPOPT call is a record in ``stages``; the bounds of every block touched are restored when
the solve ends, also on an exception.  A stage solved with the adaptive barrier strategy that
fails is tried again from the same start with fatrop on the NLP's stage form
(:mod:`biped_opt.ocp.fatrop_solve`), then with IPOPT's monotone strategy
(:func:`stage_attempts`); with ``StagedSettings.first_solver="fatrop"`` a solve started without
a dual warm start tries fatrop first.  With ``StagedSettings.parameter_steps`` a released stage
that does not end optimal is followed by a search on the fixed parameters and t_s through
inner solves with them fixed (:mod:`biped_opt.ocp.parameter_search`) instead of step 3.
"""

from __future__ import annotations

from dataclasses import dataclass
from dataclasses import replace as dataclass_replace
from typing import Any, Literal

import numpy as np

from biped_opt.ocp.layout import VariableBlock
from biped_opt.ocp.nlp import NLP
from biped_opt.ocp.options import AlphaForY, SolverOptions
from biped_opt.ocp.parameter_search import Coordinate, SearchSettings, minimise_value_function
from biped_opt.ocp.solution import Solution
from biped_opt.ocp.solver import guess_from_solution, solve
from biped_opt.ocp.stall import StallRule
from biped_opt.vocabulary import Status

__all__ = [
    "StagedSettings",
    "stage_attempts",
    "stage_solver_options",
    "staged_solve",
    "switch_blocks",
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
    fatrop_iterations: int = 300
    first_solver: Literal["ipopt", "fatrop"] = "ipopt"
    warm_stall: StallRule | None = None
    fatrop_solution_start: tuple[float, float] | None = None
    parameter_steps: int = 0


def _warm(attempts: list, settings: StagedSettings) -> list:
    """The attempts with the warm stall rule on those that carry a stall rule."""
    if settings.warm_stall is None:
        return attempts
    rule = settings.warm_stall
    return [
        (x, dataclass_replace(o, stall=rule) if o.stall is not None else o) for x, o in attempts
    ]


def _from_solution(attempts: list, settings: StagedSettings) -> list:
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
            # StagedSettings.fatrop_solution_start sets one (_from_solution)
            fatrop = dataclass_replace(
                solver, nlp_solver="fatrop", stall=None, max_iter=cap, bound_push=None
            )
            attempts.insert(0 if fatrop_first else 1, (FATROP_SUFFIX, fatrop))
        attempts.append((RETRY_SUFFIX, retry))
    return attempts


def _ordered_attempts(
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


def switch_blocks(nlp: NLP) -> list[VariableBlock]:
    """The two duration blocks whose boundary time :func:`staged_solve` optimises: those of a
    problem of exactly two phases, both of free duration; else empty."""
    layouts = [nlp.phase_layout(ph) for ph in nlp.problem.phases]
    if len(layouts) != 2 or any(lay.duration is None for lay in layouts):
        return []
    return [lay.duration for lay in layouts]


def _record(stages: list, name: str, sol: Solution, calls: list, **extra: Any) -> None:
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


def _start(nlp: NLP, initial_guess: Solution | None, warm_start: Solution | None) -> np.ndarray:
    if warm_start is not None:
        return np.asarray(warm_start.w, dtype=float).copy()
    if initial_guess is not None:
        return guess_from_solution(nlp, initial_guess)
    return nlp.guess.copy()


def staged_solve(
    nlp: NLP,
    solver: SolverOptions,
    initial_guess: Solution | None = None,
    warm_start: Solution | None = None,
    fix_parameters: tuple[str, ...] = (),
    stages: list | None = None,
    settings: StagedSettings | None = None,
    start_push: float | None = None,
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
    first = "fixed durations" + "".join(f" and {name}" for name in fix_parameters)
    with nlp.kept_bounds(durations):
        x0 = np.clip(x0, nlp.lbx, nlp.ubx)
        for b in durations:
            nlp.fix(b, x0[b.indices])
        cold = warm_start is None and settings.first_solver == "fatrop"
        with nlp.fixed({b: x0[b.indices] for b in params}):
            sol = _solve_with_fallback(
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
            sol = _solve_with_fallback(nlp, solver, None, sol, stages, calls, name, settings)
            if sol.status is not Status.OPTIMAL and settings.parameter_steps > 0:
                search = _ParameterSearch(nlp, solver, params, durations, bounds, settings)
                sol = search.run(fixed, sol, stages, calls, ", ".join(fix_parameters))
                searched = True
        if durations and sol.success and not searched:
            search = _SwitchSearch(nlp, solver, durations, bounds, stages, calls, settings)
            sol = search.run(sol)
    return dataclass_replace(
        sol, iterations=int(sum(c.iterations for c in calls)), timings=_summed_timings(calls)
    )


def _solve_with_fallback(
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
        attempts = _ordered_attempts(solver, settings, stages, fatrop_first)
    if warm_start is not None:
        attempts = _warm(attempts, settings)
    if warm_start is not None or from_solution:
        attempts = _from_solution(attempts, settings)
    sol = None
    for suffix, opts in attempts:
        sol = solve(nlp, opts, initial_guess=x0, warm_start=warm_start)
        _record(stages, name + suffix, sol, calls)
        if sol.status is Status.OPTIMAL or (sol.success and not require_optimal):
            break
    return sol


def _switch_gradient(sol: Solution, d_idx: list[int]) -> float:
    """dJ*/dt_s [1/s] with d_1 = t_s and d_2 = T - t_s fixed by bounds (casadi's lam_x is minus
    the sensitivity of the optimal cost to an active bound: ``-lam_1 + lam_2``)."""
    lam = np.asarray(sol.lam_x, dtype=float)
    return float(-lam[d_idx[0]] + lam[d_idx[1]])


class _SwitchSearch:
    """Secant steps on dJ*/dt_s within the duration bounds (stage 3 of the module).

    Each step is a warm-started solve capped at ``settings.step_iterations``, retried with the
    other options of :func:`stage_attempts` when it fails; once other options have worked (or
    the stage before needed them) they are tried first.  A step that fails with all of them
    ends the search."""

    def __init__(self, nlp, solver, durations, bounds, stages, calls, settings) -> None:
        self.nlp, self.durations, self.stages, self.calls = nlp, durations, stages, calls
        self.settings = settings
        if settings.first_solver == "fatrop":  # warm-started steps: IPOPT takes the duals
            attempts = stage_attempts(solver, settings)
        else:
            attempts = _ordered_attempts(solver, settings, stages)
        self.order = [opts for _, opts in _from_solution(_warm(attempts, settings), settings)]
        self.bounds = [(float(lo[0]), float(hi[0])) for lo, hi in bounds]
        self.d_idx = [int(b.indices[0]) for b in durations]

    def gradient(self, sol: Solution) -> float:
        """dJ*/dt_s [1/s] (:func:`_switch_gradient`)."""
        return _switch_gradient(sol, self.d_idx)

    def run(self, sol: Solution) -> Solution:
        """The best solution of the search started at ``sol``."""
        d0, d1 = self.d_idx
        (lo0, hi0), (lo1, hi1) = self.bounds
        T = float(sol.w[d0] + sol.w[d1])
        lo, hi = max(lo0, T - hi1), min(hi0, T - lo1)
        span = hi - lo
        t = float(sol.w[d0])
        g = self.gradient(sol)
        self.stages[-1].update(switch_time=t, switch_gradient=g)
        best, best_g = sol, g
        t_prev = g_prev = None
        edge = 1e-9 * max(1.0, span)
        for _ in range(self.settings.max_switch_steps):
            stationary = abs(g) * span <= 1e-4 * max(abs(best.cost), 1e-12)
            if (t >= hi - edge and g <= 0) or (t <= lo + edge and g >= 0) or stationary:
                break
            # steps are bounded by the shorter phase: a warm start converges from a phase made
            # 25 % longer, not from one doubled (a soft run's 0.036 s flight doubled by a first
            # step of 0.1 span made the warm-started solve hit its iteration cap)
            shorter = min(t, T - t)
            if t_prev is not None and g != g_prev:
                step = -g * (t - t_prev) / (g - g_prev)
            else:
                step = -np.sign(g) * min(0.1 * span, 0.25 * shorter)
            cap = min(0.25 * span, 0.5 * shorter)
            t_new = float(np.clip(t + np.clip(step, -cap, cap), lo, hi))
            if abs(t_new - t) <= edge:
                break
            trial = self.step(best, t_new, T)
            if trial is None:
                break
            g_new = self.gradient(trial)
            extra = {"switch_time": t_new, "switch_gradient": g_new}
            _record(self.stages, "switch time step", trial, self.calls, **extra)
            t_prev, g_prev, t, g = t, g, t_new, g_new
            if trial.cost <= best.cost:
                best, best_g = trial, g_new
        self.stages.append(
            {
                "stage": "switch time result",
                "switch_time": float(best.w[d0]),
                "switch_gradient": best_g,
                "bounds": [lo, hi],
            }
        )
        return best

    def step(self, best: Solution, t_new: float, T: float) -> Solution | None:
        """The warm-started solve at switching time ``t_new`` (None when it failed with every
        option set; each failed attempt is recorded)."""
        nlp = self.nlp
        nlp.fix(self.durations[0], t_new)
        nlp.fix(self.durations[1], T - t_new)
        x0 = np.clip(np.asarray(best.w, dtype=float), nlp.lbx, nlp.ubx)
        trial = None
        for k, opts in enumerate(self.order):
            if trial is not None:
                _record(self.stages, "switch time step", trial, self.calls, switch_time=t_new)
            cap = min(int(opts.max_iter), int(self.settings.step_iterations))
            trial = solve(nlp, dataclass_replace(opts, max_iter=cap), x0, warm_start=best)
            if trial.success:
                if k > 0:  # the retry options worked: try them first from now on
                    self.order = [opts] + [o for o in self.order if o is not opts]
                return trial
        _record(self.stages, "switch time step", trial, self.calls, switch_time=t_new)
        return None


class _ParameterSearch:
    """The search of :attr:`StagedSettings.parameter_steps`: the parameters fixed in the first
    stage (and the switching time, when the problem has two free durations) minimised through
    inner solves with all of them fixed, the gradient from their multipliers.

    It starts at the released stage's parameters when that stage converged (acceptable) and its
    inner solve there is cheaper than the first stage, else at the first stage's solution.  A
    search whose projected gradient reaches ``solver.tol`` ends optimal (a KKT point of the NLP
    with the parameters free); otherwise the cheaper of its best point and the released stage's
    result is returned, the former as acceptable when its gradient is within
    ``solver.acceptable_tol``, else as MAX_ITER."""

    def __init__(self, nlp, solver, params, durations, bounds, settings) -> None:
        self.nlp, self.params, self.durations, self.settings = nlp, params, durations, settings
        cap = min(int(solver.max_iter), int(settings.step_iterations))
        self.solver = dataclass_replace(solver, max_iter=cap)
        self.tol, self.acceptable = float(solver.tol), float(solver.acceptable_tol)
        self.sizes = [int(b.indices.size) for b in params]
        self.d_idx = [int(b.indices[0]) for b in durations]
        self.bounds = bounds
        self.total = 0.0  # T = t_s + (T - t_s) of the durations, set by run()

    def _values(self, sol: Solution) -> np.ndarray:
        w = np.asarray(sol.w, dtype=float)
        x = [w[b.indices] for b in self.params]
        if self.durations:
            x.append(w[self.d_idx[:1]])
        return np.concatenate(x)

    def _gradient(self, sol: Solution) -> np.ndarray:
        """dJ*/dx from the multipliers of the fixed values (casadi's lam_x is minus the
        sensitivity of the optimal cost to an active bound)."""
        lam = np.asarray(sol.lam_x, dtype=float)
        g = [-lam[b.indices] for b in self.params]
        if self.durations:
            g.append(np.array([_switch_gradient(sol, self.d_idx)]))
        return np.concatenate(g)

    def _inner(self, x, start: Solution, stages, calls, name) -> Solution:
        nlp, k = self.nlp, 0
        values = {}
        for b, n in zip(self.params, self.sizes, strict=True):
            values[b] = x[k : k + n]
            k += n
        if self.durations:
            nlp.fix(self.durations[0], float(x[-1]))
            nlp.fix(self.durations[1], self.total - float(x[-1]))
        # an inner solve must end optimal (the envelope gradient needs a KKT point); it starts
        # from a solution, with the solver of a cold start first (fatrop on running: IPOPT's
        # warm start of a refined soft run stalls or ends acceptable after 78-312 iterations)
        with nlp.fixed(values):
            return _solve_with_fallback(
                nlp,
                self.solver,
                None,
                start,
                stages,
                calls,
                name,
                self.settings,
                fatrop_first=self.settings.first_solver == "fatrop",
                plain_order=True,
                require_optimal=True,
            )

    def run(self, fixed: Solution, released: Solution, stages, calls, label: str) -> Solution:
        """The search from the first stage's ``fixed`` and the released stage's result."""
        nlp = self.nlp
        lo = np.concatenate([nlp.bounds_of(b)[0] for b in self.params])
        hi = np.concatenate([nlp.bounds_of(b)[1] for b in self.params])
        coords = [Coordinate("log") if v > 0 else Coordinate("linear") for v in lo]
        if self.durations:
            w = np.asarray(fixed.w, dtype=float)
            self.total = float(w[self.d_idx[0]] + w[self.d_idx[1]])
            (lo0, hi0), (lo1, hi1) = [(float(a[0]), float(b[0])) for a, b in self.bounds]
            lo = np.append(lo, max(lo0, self.total - hi1))
            hi = np.append(hi, min(hi0, self.total - lo1))
            coords.append(Coordinate("ratio", self.total))
        name = f"{label} step"
        start = fixed
        if released.success:
            trial = self._inner(self._values(released), released, stages, calls, name)
            if trial.status is Status.OPTIMAL and trial.cost < fixed.cost:
                start = trial

        def evaluate(x, best):
            sol = self._inner(x, best, stages, calls, name)
            if sol.status is not Status.OPTIMAL:
                return None
            return float(sol.cost), self._gradient(sol), sol

        x0 = self._values(start)
        outcome = minimise_value_function(
            x0,
            (float(start.cost), self._gradient(start), start),
            evaluate,
            lo,
            hi,
            coords,
            self.tol,
            SearchSettings(max_steps=int(self.settings.parameter_steps)),
        )
        best: Solution = outcome.payload
        record = {
            "stage": f"{label} search result",
            "converged": bool(outcome.converged),
            "steps": int(outcome.steps),
            "projected_gradient": outcome.projected_gradient,
            "values": [float(v) for v in outcome.x],
            "cost": float(outcome.cost),
        }
        stages.append(record)
        if self.durations:
            stages.append(
                {
                    "stage": "switch time result",
                    "switch_time": float(outcome.x[-1]),
                    "switch_gradient": float(outcome.gradient[-1]),
                    "bounds": [float(lo[-1]), float(hi[-1])],
                }
            )
        if outcome.converged:
            return best
        if released.success and released.cost <= best.cost:
            return released
        status = Status.ACCEPTABLE
        if outcome.projected_gradient > self.acceptable:
            status = Status.MAX_ITER
        return dataclass_replace(best, status=status)
