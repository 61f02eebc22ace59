"""Warm starts across actuations: the rigid -> soft lift and the soft -> rigid lowering."""

from __future__ import annotations

import copy

import numpy as np
import pytest

from biped_opt import load_robot
from biped_opt.errors import ProblemDefinitionError
from biped_opt.gaits.builder import GaitOptions, build_gait
from biped_opt.gaits.guess import lift_across_actuations, soft_guess_from_rigid
from biped_opt.gaits.solve import DEFAULT_SOLVER, staged_solve
from biped_opt.ocp import Scheme

ARGS = {
    "feet": [("left", "foot_a"), ("right", "foot_b")],
    "joint_pairs": [("hip_a", "hip_b"), ("knee_a", "knee_b")],
    "motor_inertia": 0.01,
    "motor_damping": 0.05,
}
MESH = GaitOptions(intervals=(6, 3), scheme=Scheme.LEGENDRE)
OTHER = GaitOptions(intervals=(8, 4), scheme=Scheme.LEGENDRE)


@pytest.fixture(scope="module")
def robot():
    return load_robot("pointfoot_biped", **ARGS)


@pytest.fixture(scope="module")
def rigid_solution(robot):
    gp = build_gait(robot, "walk", "rigid", 0.4, 0.01, MESH)
    return staged_solve(gp, DEFAULT_SOLVER, stages=[])


def test_same_mesh_lift_is_the_solvers_own_seed(robot, rigid_solution):
    internal = build_gait(robot, "walk", "soft", 0.4, 0.01, MESH)
    soft_guess_from_rigid(internal, rigid_solution)
    lifted = build_gait(robot, "walk", "soft", 0.4, 0.01, MESH)
    assert lift_across_actuations(lifted, rigid_solution) is None
    np.testing.assert_array_equal(lifted.nlp.guess, internal.nlp.guess)


def test_lift_then_lower_gives_back_the_rigid_gait(robot, rigid_solution):
    """On a Legendre mesh (no collocation point on the interval ends) lowering the lifted soft
    trajectories gives the rigid controls back: u = K (theta - chi) + B v + S tau_rotor undoes
    tau = u - B v - S tau_rotor at every collocation point."""
    soft_other = build_gait(robot, "walk", "soft", 0.4, 0.01, OTHER)
    soft = lift_across_actuations(soft_other, rigid_solution)  # another mesh: a Solution
    na, nq = robot.na, robot.nq
    for name, tr in soft.phases.items():
        assert (
            tr.x.shape[1] == 2 * nq + 2 * na
            and tr.intervals == rigid_solution.phases[name].intervals
        )
    assert soft.parameters["stiffness"].size == 2
    rigid_other = build_gait(robot, "walk", "rigid", 0.4, 0.01, OTHER)
    back = lift_across_actuations(rigid_other, soft)
    for name, tr in back.phases.items():
        ref = rigid_solution.phases[name]
        np.testing.assert_array_equal(tr.x, ref.x)
        np.testing.assert_array_equal(tr.xc, ref.xc)
        np.testing.assert_allclose(tr.u, ref.u, rtol=0, atol=1e-9 * np.max(np.abs(ref.u)))
    assert back.parameters == {}


def test_a_seed_of_its_own_actuation_is_returned_as_is(robot, rigid_solution):
    gp = build_gait(robot, "walk", "rigid", 0.4, 0.01, OTHER)
    assert lift_across_actuations(gp, rigid_solution) is rigid_solution


def test_seeds_of_another_gait_or_robot_are_refused(robot, rigid_solution):
    run = build_gait(robot, "run", "soft", 0.4, 0.01, GaitOptions(intervals=(4, 6)))
    with pytest.raises(ProblemDefinitionError, match="must be a result of the same gait"):
        lift_across_actuations(run, rigid_solution)
    other = copy.deepcopy(rigid_solution)
    for tr in other.phases.values():
        tr.x, tr.xc = tr.x[:, 1:], tr.xc[..., 1:]
    walk = build_gait(robot, "walk", "soft", 0.4, 0.01, MESH)
    with pytest.raises(ProblemDefinitionError, match=r"same robot \(7 coordinates, 4 actuators\)"):
        lift_across_actuations(walk, other)


def test_a_result_without_duals_is_a_primal_start(robot, monkeypatch):
    """``GaitResult.primal_only``: the same trajectories without duals, which ``solve`` uses as
    a primal start (``initial_guess``), not as IPOPT's dual warm start."""
    import biped_opt.gaits.solve as gait_solve

    first = gait_solve.solve(build_gait(robot, "walk", "rigid", 0.4, 0.01, MESH), verify=False)
    assert first.status.converged and first.solution.lam_x is not None
    primal = first.primal_only()
    assert primal.solution.lam_x is None and primal.solution.lam_g is None
    assert first.solution.lam_x is not None  # the original keeps its duals
    np.testing.assert_array_equal(primal.solution.w, first.solution.w)
    assert primal.meta == first.meta and primal.meta is not first.meta

    calls = []
    real = gait_solve.staged_solve

    def spy(problem, solver, **kwargs):
        calls.append([k for k in ("warm_start", "initial_guess") if kwargs.get(k) is not None])
        return real(problem, solver, **kwargs)

    monkeypatch.setattr(gait_solve, "staged_solve", spy)
    for seed in (first, primal):
        gp = build_gait(robot, "walk", "rigid", 0.42, 0.01, MESH)
        assert gait_solve.solve(gp, warm_start=seed, verify=False).status.converged
    assert calls == [["warm_start"], ["initial_guess"]]


class _FirstStage(Exception):
    """Ends a solve once its first stage's name is known."""


def _first_stage(monkeypatch, robot, options, warm_start) -> str:
    """The name of the first stage of a soft walk solved from ``warm_start``."""
    import biped_opt.ocp.staged as ocp_staged
    from biped_opt.gaits.solve import GaitRequest, solve_gait

    names = []

    def spy(nlp, opts, x0, warm, stages, calls, name, *args, **kwargs):
        names.append(name)
        raise _FirstStage

    with monkeypatch.context() as m, pytest.raises(_FirstStage):
        m.setattr(ocp_staged, "solve_stage", spy)
        request = GaitRequest("walk", "soft", 0.4, 0.01)
        solve_gait(robot, request, options, warm_start=warm_start, verify=False)
    return names[0]


def test_a_soft_solution_on_another_mesh_starts_with_its_stiffness_free(
    robot, rigid_solution, monkeypatch
):
    """With SOLUTION_START_RELEASES_STIFFNESS a start of the soft actuation (another mesh, no
    duals), which carries a stiffness, leaves it free in the first stage; a rigid start lifted
    into the soft states carries only a guess of it and the first stage fixes it.  By default
    (off) both fix it first."""
    import biped_opt.gaits.solve as gait_solve

    soft_other = build_gait(robot, "walk", "soft", 0.4, 0.01, OTHER)
    soft = lift_across_actuations(soft_other, rigid_solution)  # a soft Solution on (8, 4)
    fixed = "fixed durations and stiffness"
    assert _first_stage(monkeypatch, robot, MESH, soft) == fixed
    monkeypatch.setattr(gait_solve, "SOLUTION_START_RELEASES_STIFFNESS", True)
    assert _first_stage(monkeypatch, robot, MESH, soft) == "fixed durations"
    assert _first_stage(monkeypatch, robot, OTHER, rigid_solution) == fixed
