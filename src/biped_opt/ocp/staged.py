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
a dual warm start tries fatrop first.
"""

from __future__ import annotations

from dataclasses import dataclass
from dataclasses import replace as dataclass_replace
from typing import Any, Literal

import numpy as np

from biped_opt.ocp.layout import VariableBlock
from biped_opt.ocp.nlp import NLP
from biped_opt.ocp.options import AlphaForY, SolverOptions
from biped_opt.ocp.solution import Solution
from biped_opt.ocp.solver import guess_from_solution, solve
from biped_opt.ocp.stall import StallRule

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
    """

    attempt_iterations: int = 600
    retry_alpha_for_y: AlphaForY = "safer-min-dual-infeas"
    step_iterations: int = 400
    max_switch_steps: int = 6
    fatrop_iterations: int = 300
    first_solver: Literal["ipopt", "fatrop"] = "ipopt"
    warm_stall: StallRule | None = None


def _warm(attempts: list, settings: StagedSettings) -> list:
    """The attempts with the warm stall rule on those that carry a stall rule."""
    if settings.warm_stall is None:
        return attempts
    rule = settings.warm_stall
    return [
        (x, dataclass_replace(o, stall=rule) if o.stall is not None else o) for x, o in attempts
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
            fatrop = dataclass_replace(solver, nlp_solver="fatrop", stall=None, max_iter=cap)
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
    if start_push is not None and solver.bound_push is None:
        if initial_guess is not None and warm_start is None:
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
                nlp, first_opts, x0, warm_start, stages, calls, first, settings, fatrop_first=cold
            )
        if params and sol.success:
            name = ", ".join(fix_parameters) + " released"
            sol = _solve_with_fallback(nlp, solver, None, sol, stages, calls, name, settings)
        if durations and sol.success:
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
) -> Solution:
    """One stage: the attempts of :func:`stage_attempts` from the same start until one
    converges (with the adaptive barrier strategy: a capped first attempt, fatrop, then the
    monotone strategy with the full iteration budget; fatrop first with ``fatrop_first``); the
    options that solved the stage before go first."""
    attempts = _ordered_attempts(solver, settings, stages, fatrop_first)
    if warm_start is not None:
        attempts = _warm(attempts, settings)
    sol = None
    for suffix, opts in attempts:
        sol = solve(nlp, opts, initial_guess=x0, warm_start=warm_start)
        _record(stages, name + suffix, sol, calls)
        if sol.success:
            break
    return sol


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
        self.order = [opts for _, opts in _warm(attempts, settings)]
        self.bounds = [(float(lo[0]), float(hi[0])) for lo, hi in bounds]
        self.d_idx = [int(b.indices[0]) for b in durations]

    def gradient(self, sol: Solution) -> float:
        """dJ*/dt_s [1/s] with d_1 = t_s and d_2 = T - t_s fixed by bounds (casadi's lam_x is
        minus the sensitivity of the optimal cost to an active bound: ``-lam_1 + lam_2``)."""
        lam = np.asarray(sol.lam_x, dtype=float)
        return float(-lam[self.d_idx[0]] + lam[self.d_idx[1]])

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
