"""The switching time of a two-phase solve: secant steps on the value function's gradient.

With both phase durations fixed (d_1 = t_s, d_2 = T - t_s), ``dJ*/dt_s`` is read from their
multipliers (envelope theorem); :class:`SwitchSearch` takes secant steps on it within the
duration bounds, each a warm-started solve, until the gradient vanishes or points out of a
bound it sits on (stage 3 of :func:`~biped_opt.ocp.staged.staged_solve`).
"""

from __future__ import annotations

import numpy as np

from biped_opt.ocp.solution import Solution, Status
from biped_opt.ocp.stage_attempts import (
    first_success,
    ordered_attempts,
    record_call,
    solution_start_attempts,
    stage_attempts,
    warm_attempts,
)

__all__ = ["SwitchSearch", "switch_gradient"]


def switch_gradient(sol: Solution, d_idx: list[int]) -> float:
    """dJ*/dt_s [1/s] with d_1 = t_s and d_2 = T - t_s fixed by bounds (casadi's lam_x is minus
    the sensitivity of the optimal cost to an active bound: ``-lam_1 + lam_2``)."""
    lam = np.asarray(sol.lam_x, dtype=float)
    return float(-lam[d_idx[0]] + lam[d_idx[1]])


def _rank(sol: Solution) -> tuple[int, float]:
    """Order of the search's solutions: optimal ones first, then the cost.  A step that ends
    at the acceptable level does not replace an optimal solve even when it costs less: it is
    not an optimum (its multipliers, hence its gradient, are those of an unfinished solve)."""
    return (0 if sol.status is Status.OPTIMAL else 1, float(sol.cost))


class SwitchSearch:
    """Secant steps on dJ*/dt_s within the duration bounds (stage 3 of
    :func:`~biped_opt.ocp.staged.staged_solve`).

    Each step is a warm-started solve capped at ``settings.step_iterations``, retried with the
    other options of :func:`stage_attempts` when it fails; once other options have worked (or
    the stage before needed them) they are tried first.  A step that fails with all of them
    ends the search, as do ``settings.max_failed_switch_steps`` steps in a row that do not
    improve the best solve.  The result is the cheapest optimal solve of the search (an
    acceptable one only when none is optimal: :func:`_rank`)."""

    def __init__(self, nlp, solver, durations, bounds, stages, calls, settings) -> None:
        self.nlp, self.durations, self.stages, self.calls = nlp, durations, stages, calls
        self.settings = settings
        if settings.first_solver == "fatrop":  # warm-started steps: IPOPT takes the duals
            attempts = stage_attempts(solver, settings)
        else:
            attempts = ordered_attempts(solver, settings, stages)
        self.order = [
            opts for _, opts in solution_start_attempts(warm_attempts(attempts, settings), settings)
        ]
        self.bounds = [(float(lo[0]), float(hi[0])) for lo, hi in bounds]
        self.d_idx = [int(b.indices[0]) for b in durations]

    def gradient(self, sol: Solution) -> float:
        """dJ*/dt_s [1/s] (:func:`switch_gradient`)."""
        return switch_gradient(sol, self.d_idx)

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
        failed_steps = 0  # steps in a row that did not improve the best
        give_up = self.settings.max_failed_switch_steps
        for _ in range(self.settings.max_switch_steps):
            if give_up is not None and failed_steps >= give_up:
                break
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
            record_call(self.stages, "switch time step", trial, self.calls, **extra)
            t_prev, g_prev, t, g = t, g, t_new, g_new
            if _rank(trial) <= _rank(best):
                best, best_g = trial, g_new
                failed_steps = 0
            else:
                failed_steps += 1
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

        def failed(trial: Solution) -> None:
            record_call(self.stages, "switch time step", trial, self.calls, switch_time=t_new)

        trial, k = first_success(nlp, self.order, self.settings.step_iterations, x0, best, failed)
        if k < 0:
            return None
        if k > 0:  # the retry options worked: try them first from now on
            opts = self.order[k]
            self.order = [opts] + [o for o in self.order if o is not opts]
        return trial
