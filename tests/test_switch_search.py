"""The switching-time search keeps the cheapest optimal solve (`ocp.switch_search`).

The search runs on a known value function J*(t_s) = (t_s - 0.5)^2 on t_s in [0.1, 0.9]
(T = 1 s), its steps stubbed: each returns J* and its gradient at the new switching time, as
the multipliers of the fixed durations would.
"""

from __future__ import annotations

from types import SimpleNamespace

import numpy as np
import pytest

from biped_opt.ocp.solution import Status
from biped_opt.ocp.switch_search import SwitchSearch


def _solution(
    t: float, status: Status = Status.OPTIMAL, offset: float = 0.0, g: float | None = None
):
    g = 2.0 * (t - 0.5) if g is None else g  # dJ*/dt_s = -lam_1 + lam_2
    return SimpleNamespace(
        status=status,
        cost=(t - 0.5) ** 2 + offset,
        w=np.array([t, 1.0 - t]),
        lam_x=np.array([-g, 0.0]),
        iterations=10,
        solve_time_s=0.1,
    )


class _Search(SwitchSearch):
    """A SwitchSearch whose steps are the known value function; the first step ends at the
    acceptable level far below it (an unfinished solve)."""

    def __init__(self) -> None:  # no NLP: the steps are stubbed
        self.stages, self.calls = [{}], []
        self.settings = SimpleNamespace(max_switch_steps=4, max_failed_switch_steps=None)
        self.bounds = [(0.1, 0.9), (0.1, 0.9)]
        self.d_idx = [0, 1]
        self.times: list[float] = []

    def step(self, best, t_new, T):
        self.times.append(t_new)
        if len(self.times) == 1:
            return _solution(t_new, Status.ACCEPTABLE, offset=-1.0)
        return _solution(t_new)


def test_an_acceptable_step_does_not_replace_an_optimal_solve():
    search = _Search()
    best = search.run(_solution(0.3))
    assert len(search.times) >= 2  # the search went on past the acceptable step
    assert best.status is Status.OPTIMAL
    assert best.cost == pytest.approx(0.0, abs=1e-12) and best.w[0] == pytest.approx(0.5)
    assert search.stages[-1]["stage"] == "switch time result"
    assert search.stages[-1]["switch_time"] == pytest.approx(0.5)
    steps = [s["status"] for s in search.stages if s.get("stage") == "switch time step"]
    assert steps[0] == "acceptable" and set(steps[1:]) == {"optimal"}


def test_an_acceptable_start_is_replaced_by_an_optimal_step_even_a_dearer_one():
    class FromAcceptable(_Search):
        def step(self, best, t_new, T):
            self.times.append(t_new)
            return _solution(t_new)

    search = FromAcceptable()
    start = _solution(0.3, Status.ACCEPTABLE, offset=-1.0)
    best = search.run(start)
    assert best.status is Status.OPTIMAL and best.cost > start.cost


def test_the_search_ends_after_steps_in_a_row_that_do_not_improve_it():
    class NeverBetter(_Search):
        def step(self, best, t_new, T):
            self.times.append(t_new)
            # each step on a dearer branch whose gradient still points the same way
            return _solution(t_new, offset=1.0, g=-0.4)

    search = NeverBetter()
    search.settings = SimpleNamespace(max_switch_steps=6, max_failed_switch_steps=2)
    start = _solution(0.3)
    assert search.run(start) is start and len(search.times) == 2
    search = NeverBetter()
    search.settings = SimpleNamespace(max_switch_steps=6, max_failed_switch_steps=None)
    search.run(start)
    assert len(search.times) > 2  # without the rule the steps go on
