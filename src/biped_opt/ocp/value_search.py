"""The search on an NLP's fixed parameters through inner solves: the driver of
:func:`~biped_opt.ocp.parameter_search.minimise_value_function` on named variable blocks.

When the stage that releases the parameters of :func:`~biped_opt.ocp.staged.staged_solve` does
not end optimal (and :attr:`~biped_opt.ocp.stage_attempts.StagedSettings.parameter_steps` is
positive), :class:`ParameterSearch` minimises the value function J*(parameters, t_s) instead:
each evaluation is a solve with the parameters (and the two durations) fixed, its gradient the
multipliers of the fixed values (envelope theorem).
"""

from __future__ import annotations

from dataclasses import replace as dataclass_replace

import numpy as np

from biped_opt.ocp.parameter_search import Coordinate, SearchSettings, minimise_value_function
from biped_opt.ocp.solution import Solution
from biped_opt.ocp.stage_attempts import solve_stage
from biped_opt.ocp.switch_search import switch_gradient
from biped_opt.vocabulary import Status

__all__ = ["ParameterSearch"]


class ParameterSearch:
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
            g.append(np.array([switch_gradient(sol, self.d_idx)]))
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
            return solve_stage(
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
