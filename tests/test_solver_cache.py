"""Solvers shared between NLPs of one structure, in memory and through the derivative cache.

The NLP's numbers that vary between the cases of a study (objective scale, total duration,
duration guesses, boundary targets) are parameters and bounds, not part of the expression
graph; these tests check that a solver created for one set of numbers solves another set
exactly as a fresh solver would, against the analytic optimum.
"""

from __future__ import annotations

import dataclasses

import casadi as ca
import numpy as np
import pytest

from biped_opt.errors import SolverError
from biped_opt.gaits.builder import GaitOptions, build_gait
from biped_opt.gaits.solve import DEFAULT_SOLVER, staged_solve
from biped_opt.ocp import (
    BoundaryConstraint,
    FreeDuration,
    Phase,
    Problem,
    SolverOptions,
    solve,
    transcribe,
)
from biped_opt.ocp.solver import CACHE_ENV, clear_solver_cache, solver_setup

OPTS = SolverOptions(tol=1e-10, constr_viol_tol=1e-10)
EXPANDED = dataclasses.replace(OPTS, derivatives="expanded")
N = 12


def optimum(distance: float, duration: float, scale: float) -> float:
    """Exact optimum with u piecewise constant on N equal intervals (the collocation is exact
    for this problem): scale * 12 d^2 / T^3 * N^2 / (N^2 - 1)."""
    return scale * 12.0 * distance**2 / duration**3 * N**2 / (N**2 - 1)


def _rest_to_rest(distance: float, duration: float, scale: float, guess: float):
    """min scale * int u^2 dt, x'' = u, from rest at 0 to rest at ``distance`` in ``duration``
    (a free duration fixed by ``total_duration``), u piecewise constant on N intervals."""
    x, xd = ca.SX.sym("x", 2), ca.SX.sym("xd", 2)
    z, u, p = ca.SX.sym("z", 0), ca.SX.sym("u", 1), ca.SX.sym("p", 0)
    dyn = ca.Function("F", [x, xd, z, u, p], [xd - ca.vertcat(x[1], u)])
    cost = ca.Function("L", [x, u, z, p], [ca.sumsqr(u)])
    state = ca.Function("b", [x, p], [x])
    phase = Phase(
        "move",
        dyn,
        intervals=N,
        duration=FreeDuration(0.1, 10.0, guess),
        cost=cost,
        start_constraints=[BoundaryConstraint("start", state, [0, 0], [0, 0])],
        end_constraints=[BoundaryConstraint("end", state, [distance, 0], [distance, 0])],
    )
    return transcribe(Problem([phase], total_duration=duration, objective_scale=scale))


def test_one_solver_serves_nlps_that_differ_in_numbers() -> None:
    clear_solver_cache()
    a = _rest_to_rest(1.0, 1.0, 1.0, guess=0.7)
    b = _rest_to_rest(2.0, 1.5, 3.0, guess=2.0)
    assert a.structure_key() == b.structure_key()
    assert not np.allclose(a.c_value, b.c_value)
    sa = solve(a, OPTS)
    assert solver_setup(a)["source"] == "generated"
    assert sa.cost == pytest.approx(optimum(1.0, 1.0, 1.0), rel=1e-8)
    sb = solve(b, OPTS)
    assert solver_setup(b)["source"] == "memory"
    assert sb.success and sb.cost == pytest.approx(optimum(2.0, 1.5, 3.0), rel=1e-8)
    assert sb.durations["move"] == pytest.approx(1.5)
    clear_solver_cache()
    fresh = solve(b, OPTS)
    assert solver_setup(b)["source"] == "generated"
    np.testing.assert_allclose(sb.w, fresh.w, atol=1e-9)


def test_options_only_the_callers_read_share_one_solver() -> None:
    """first_solver and stall are read by the staged solve and the progress observer, not by
    IPOPT: options that differ only in them reuse the solver; max_iter makes another."""
    from biped_opt.ocp.solver import cached_solver
    from biped_opt.ocp.stall import StallRule

    clear_solver_cache()
    nlp = _rest_to_rest(1.0, 1.0, 1.0, guess=0.7)
    assert solve(nlp, OPTS).success
    first = cached_solver(nlp, OPTS)
    assert first is not None
    for same in (
        dataclasses.replace(OPTS, first_solver="fatrop"),
        dataclasses.replace(OPTS, stall=StallRule()),
    ):
        assert cached_solver(nlp, same) is first
        sol = solve(nlp, same)
        assert sol.success and sol.cost == pytest.approx(optimum(1.0, 1.0, 1.0), rel=1e-8)
    other = dataclasses.replace(OPTS, max_iter=50)
    assert cached_solver(nlp, other) is None
    assert solve(nlp, other).success
    assert cached_solver(nlp, other) not in (None, first)


def test_objective_scale_must_be_positive() -> None:
    with pytest.raises(Exception, match="objective_scale"):
        _rest_to_rest(1.0, 1.0, 0.0, guess=1.0)
    with pytest.raises(SolverError, match="mu_strategy"):
        SolverOptions(mu_strategy="fast")
    with pytest.raises(SolverError, match="alpha_for_y must be one of .*safer-min-dual-infeas"):
        SolverOptions(alpha_for_y="fastest")


@pytest.mark.parametrize("rule", ["primal", "safer-min-dual-infeas", "min-dual-infeas"])
def test_multiplier_step_rules_reach_the_exact_optimum(rule) -> None:
    nlp = _rest_to_rest(1.0, 1.2, 2.0, guess=1.0)
    opts = dataclasses.replace(OPTS, alpha_for_y=rule, mu_strategy="monotone")
    assert opts.ipopt(False)["alpha_for_y"] == rule
    sol = solve(nlp, opts)
    assert sol.success
    assert sol.cost == pytest.approx(optimum(1.0, 1.2, 2.0), rel=1e-8)


def test_derivative_cache_on_disk(tmp_path, monkeypatch) -> None:
    """Expanded whole-NLP derivatives: a new process (here: emptied memory caches) loads them
    from ``$BIPED_OPT_CACHE`` instead of generating them, and a damaged file is regenerated."""
    monkeypatch.setenv(CACHE_ENV, str(tmp_path))
    clear_solver_cache()
    a = _rest_to_rest(1.0, 1.0, 1.0, guess=1.0)
    solve(a, EXPANDED)
    assert solver_setup(a)["source"] == "generated"
    files = sorted(tmp_path.glob("*.casadi"))
    assert len(files) == 3 and all(a.structure_key() in f.name for f in files)
    clear_solver_cache()
    b = _rest_to_rest(0.5, 2.0, 1.0, guess=1.0)
    sb = solve(b, EXPANDED)
    assert solver_setup(b)["source"] == "disk"
    assert sb.cost == pytest.approx(optimum(0.5, 2.0, 1.0), rel=1e-8)
    files[0].write_bytes(b"not a casadi function")
    clear_solver_cache()
    c = _rest_to_rest(0.5, 2.0, 1.0, guess=1.0)
    sc = solve(c, EXPANDED)
    assert solver_setup(c)["source"] == "generated"
    assert sc.cost == pytest.approx(sb.cost, rel=1e-10)
    ca.Function.load(str(files[0]))  # rewritten with a valid function
    clear_solver_cache()


@pytest.mark.parametrize(("gait", "actuation"), [("walk", "soft"), ("run", "rigid")])
def test_gait_graph_does_not_depend_on_speed_or_clearance(gait: str, actuation: str) -> None:
    """Speed and clearance value change numbers only; f_h = 0 drops the clearance rows."""
    from biped_opt.model import load_robot

    robot = load_robot()
    opts = GaitOptions(intervals=(6, 4))
    keys = [
        build_gait(robot, gait, actuation, v, f_h, opts).nlp.structure_key()
        for v, f_h in ((0.3, 0.01), (0.55, 0.03), (0.3, 0.0))
    ]
    assert keys[0] == keys[1] != keys[2]


def test_shared_gait_solver_matches_a_fresh_one() -> None:
    """A rigid walk at 0.35 m/s solved with the solvers made at 0.3 m/s equals the solve with
    new solvers (objective scale, stride, projection and bounds all reach the shared one)."""
    from biped_opt.model import load_robot

    robot = load_robot()
    opts = GaitOptions(intervals=(10, 4))
    clear_solver_cache()
    first = build_gait(robot, "walk", "rigid", 0.3, 0.01, opts)
    assert staged_solve(first, DEFAULT_SOLVER).success
    second = build_gait(robot, "walk", "rigid", 0.35, 0.01, opts)
    shared = staged_solve(second, DEFAULT_SOLVER)
    assert solver_setup(second.nlp)["source"] == "memory"
    clear_solver_cache()
    again = build_gait(robot, "walk", "rigid", 0.35, 0.01, opts)
    fresh = staged_solve(again, DEFAULT_SOLVER)
    assert shared.success and fresh.success
    assert shared.cost == pytest.approx(fresh.cost, rel=1e-8)
    np.testing.assert_allclose(shared.w, fresh.w, atol=1e-6)
