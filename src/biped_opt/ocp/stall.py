"""Stall detection of an IPOPT call: stop a solve that has stopped making progress.

IPOPT stops on convergence, on its iteration cap or on a numerical failure.  A solve that
neither converges nor fails (the objective flat, the constraint violation no longer falling,
the dual infeasibility oscillating) runs until the cap: in the study's failed soft cases that is
thousands of iterations, minutes each.  A :class:`StallRule` looks at the history of the
iterates IPOPT reports to its iteration callback (objective f and largest constraint violation,
see :mod:`biped_opt.ocp.progress`) and declares the call stalled when, over the last ``window``
iterations,

- the objective changed by at most ``objective_rtol`` relative to ``max(|f|, 1e-8)``, and
- the smallest constraint violation of the window is not ``violation_factor`` times below the
  violation at the window's start (a violation already at or below ``feasible`` counts as no
  progress either: feasibility is not what the solve is still working on).

The callback then asks IPOPT to stop (its ``User_Requested_Stop``); :func:`biped_opt.ocp.solve`
reports the call as :attr:`~biped_opt.vocabulary.Status.STALLED`, a failure like
``max_iter`` that the staged solve retries with its other options.  The rule never changes an
iterate: a solve that converges gives the same result with or without it.
"""

from __future__ import annotations

import math
from collections.abc import Sequence
from dataclasses import dataclass

__all__ = ["StallRule"]


@dataclass(frozen=True)
class StallRule:
    """When an IPOPT call counts as stalled (see the module docstring).

    Attributes:
        window: number of iterations compared (0: never stalled).
        objective_rtol: largest relative change of the objective over the window [-].
        violation_factor: the violation must fall by at least this factor over the window to
            count as progress [-].
        feasible: a constraint violation at or below this is feasible [same units as g].
    """

    window: int = 150
    objective_rtol: float = 1e-3
    violation_factor: float = 2.0
    feasible: float = 1e-6

    def __post_init__(self) -> None:
        if int(self.window) < 0:
            raise ValueError(f"stall window must be >= 0 iterations, got {self.window}")
        if not self.objective_rtol > 0 or not self.violation_factor > 1:
            raise ValueError(
                "stall rule needs objective_rtol > 0 and violation_factor > 1, got "
                f"{self.objective_rtol} and {self.violation_factor}"
            )

    def stalled(self, objective: Sequence[float], violation: Sequence[float]) -> bool:
        """Whether the iterates so far (objective and violation per iteration, oldest first)
        show a stall at the last one."""
        w = int(self.window)
        n = len(objective)
        if w <= 0 or n <= w:
            return False
        f0, f1 = float(objective[n - 1 - w]), float(objective[n - 1])
        if not (math.isfinite(f0) and math.isfinite(f1)):
            return False
        if abs(f1 - f0) > self.objective_rtol * max(abs(f0), 1e-8):
            return False
        v0 = float(violation[n - 1 - w])
        best = min(float(v) for v in violation[n - w :])
        return v0 <= self.feasible or best > v0 / self.violation_factor
