"""A gait started from a solution without usable duals (another mesh) keeps that start near the
bounds it sits on: its first stage runs with :data:`~biped_opt.gaits.solve.
PRIMAL_START_BOUND_PUSH`, every other start with IPOPT's own push (point-foot rigid walk)."""

from __future__ import annotations

from dataclasses import replace

import pytest

import biped_opt.ocp.stage_attempts as stage_attempts
from biped_opt import GaitOptions, load_robot
from biped_opt.errors import SolverError
from biped_opt.gaits.solve import DEFAULT_SOLVER, PRIMAL_START_BOUND_PUSH, GaitRequest, solve_gait
from biped_opt.model import FootSpec
from biped_opt.ocp import SolverOptions
from tests.pointfoot import POINTFOOT

FEET = [FootSpec("left", "foot_a"), FootSpec("right", "foot_b")]
PAIRS = [("hip_a", "hip_b"), ("knee_a", "knee_b")]
COARSE = GaitOptions(intervals=(6, 2), degree=3)
RIGID = GaitRequest("walk", "rigid", 0.4, 0.01)


class _Seen(Exception):
    """Ends a solve after its first IPOPT call has been recorded."""


def _first_call(monkeypatch, robot, request, options, warm_start) -> tuple[float | None, bool]:
    """(bound push, dual warm start) of the first stage's first call."""
    seen = []

    def spy(nlp, opts, *args, **kwargs):
        seen.append((opts.bound_push, kwargs.get("warm_start") is not None))
        raise _Seen

    monkeypatch.setattr(stage_attempts, "solve", spy)
    with pytest.raises(_Seen):
        solve_gait(robot, request, options, warm_start=warm_start, verify=False)
    monkeypatch.undo()
    return seen[0]


def test_only_a_start_from_a_solution_on_another_mesh_is_pushed_less(monkeypatch):
    robot = load_robot(POINTFOOT, feet=FEET, joint_pairs=PAIRS)
    coarse = solve_gait(robot, RIGID, COARSE, verify=False)
    assert coarse.success
    finer = replace(COARSE, degree=5)
    # another mesh: a primal start, pushed by PRIMAL_START_BOUND_PUSH
    assert _first_call(monkeypatch, robot, RIGID, finer, coarse) == (PRIMAL_START_BOUND_PUSH, False)
    # the same mesh: primal and dual warm start (IPOPT's warm-start pushes)
    near = replace(RIGID, speed=0.42)
    assert _first_call(monkeypatch, robot, near, COARSE, coarse) == (None, True)
    # the default guess
    assert _first_call(monkeypatch, robot, RIGID, COARSE, None) == (None, False)
    # a rigid gait lifted into a soft one is not a solution of the soft problem
    soft = replace(RIGID, actuation="soft")
    unresolved = replace(finer, resolution=None)  # the test robot has no motor inertia
    assert _first_call(monkeypatch, robot, soft, unresolved, coarse) == (None, False)


def test_the_push_is_ipopts_and_checked():
    opts = replace(DEFAULT_SOLVER, bound_push=1e-8).ipopt(warm=False)
    for name in ("bound_push", "bound_frac", "slack_bound_push", "slack_bound_frac"):
        assert opts[name] == 1e-8
    assert "bound_push" not in DEFAULT_SOLVER.ipopt(warm=False)
    for bad in (0.0, -1e-3, 0.6):
        with pytest.raises(SolverError, match=r"bound_push must lie in \(0, 0.5\]"):
            SolverOptions(bound_push=bad)
