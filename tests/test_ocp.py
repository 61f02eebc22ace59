"""Tests of the generic direct-collocation transcriber against problems with known answers."""

from __future__ import annotations

import casadi as ca
import numpy as np
import pytest

from biped_opt.errors import ProblemDefinitionError
from biped_opt.ocp import (
    Block,
    BoundaryConstraint,
    Continuity,
    DirectCollocation,
    FreeDuration,
    Graph,
    Impact,
    Parameter,
    PathConstraint,
    Phase,
    Problem,
    Scheme,
    Solution,
    SolverOptions,
    Status,
    solve,
    transcribe,
)

G = 9.81


def _sym(n: int, name: str) -> ca.SX:
    return ca.SX.sym(name, n)


def dae(nx: int, nz: int, nu: int, n_p: int, residual) -> ca.Function:
    """F(x, xdot, z, u, p) from a python expression builder."""
    x, xd, z, u, p = _sym(nx, "x"), _sym(nx, "xd"), _sym(nz, "z"), _sym(nu, "u"), _sym(n_p, "p")
    return ca.Function("F", [x, xd, z, u, p], [residual(x, xd, z, u, p)])


def path_fn(nx: int, nz: int, nu: int, n_p: int, expr) -> ca.Function:
    x, z, u, p = _sym(nx, "x"), _sym(nz, "z"), _sym(nu, "u"), _sym(n_p, "p")
    return ca.Function("h", [x, u, z, p], [expr(x, u, z, p)])


def state_fn(nx: int, n_p: int, expr) -> ca.Function:
    x, p = _sym(nx, "x"), _sym(n_p, "p")
    return ca.Function("b", [x, p], [expr(x, p)])


def double_integrator(n_p: int = 0) -> ca.Function:
    return dae(2, 0, 1, n_p, lambda x, xd, z, u, p: xd - ca.vertcat(x[1], u))


def energy(n_p: int = 0, extra: float = 0.0) -> ca.Function:
    return path_fn(2, 0, 1, n_p, lambda x, u, z, p: extra + ca.sumsqr(u))


def fix_state(value, n_p: int = 0) -> BoundaryConstraint:
    return BoundaryConstraint("fix", state_fn(2, n_p, lambda x, p: x), value, value)


OPTS = SolverOptions(tol=1e-10, constr_viol_tol=1e-10)


@pytest.mark.parametrize("graph", list(Graph))
def test_min_energy_double_integrator(graph: Graph) -> None:
    """min int u^2, rest-to-rest over distance 1 in 1 s: u = 6 - 12 t, cost 12."""
    n = 40
    ph = Phase(
        "move",
        double_integrator(),
        intervals=n,
        duration=1.0,
        cost=energy(),
        start_constraints=[fix_state([0, 0])],
        end_constraints=[fix_state([1, 0])],
    )
    nlp = transcribe(Problem([ph]), DirectCollocation(3, Scheme.RADAU, graph))
    assert nlp.variables(ph, "u").indices.shape == (n, 1)
    assert nlp.variables(ph, Block.XC).indices.shape == (n, 3, 2)
    sol = solve(nlp, OPTS)
    assert sol.status is Status.OPTIMAL and sol.success
    # piecewise-constant control: the discrete optimum exceeds 12 by O(h^2)
    assert 12.0 < sol.cost < 12.0 * (1 + 2.0 / n**2)
    t = np.linspace(0, 1, 23)
    s = sol.phase("move").sample(t)
    assert np.max(np.abs(s.x[:, 0] - (3 * t**2 - 2 * t**3))) < 2e-3
    assert np.max(np.abs(s.x[:, 1] - (6 * t - 6 * t**2))) < 5e-3
    tm = sol.phase(ph).times[:-1] + 0.5 / n
    assert np.max(np.abs(sol.phase(ph).u[:, 0] - (6 - 12 * tm))) < 0.05
    assert sol.max_constraint_violation < 1e-8


def test_free_final_time_energy_time_tradeoff() -> None:
    """min int (1 + u^2) dt, rest-to-rest over 1: J(T) = T + 12/T^3 -> T = 6^(1/4)^2 = sqrt(6),
    J = 8 / sqrt(6)."""
    ph = Phase(
        "move",
        double_integrator(),
        intervals=40,
        duration=FreeDuration(0.5, 5.0, 1.0),
        cost=energy(extra=1.0),
        start_constraints=[fix_state([0, 0])],
        end_constraints=[fix_state([1, 0])],
    )
    sol = solve(transcribe(Problem([ph]), DirectCollocation(3, Scheme.LEGENDRE)), OPTS)
    assert sol.success
    assert sol.durations["move"] == pytest.approx(np.sqrt(6), rel=1e-3)
    assert sol.cost == pytest.approx(8 / np.sqrt(6), rel=1e-3)


def _bouncing_ball(
    e: float, apex: float, mass: float, method: DirectCollocation, intervals: int = 8
):
    """Drop from a free height h0 (parameter), inelastic impact v+ = -e v-, rise to the apex
    height ``apex``: h0 = apex / e^2; impact at sqrt(2 h0 / g); impulse m (1 + e) sqrt(2 g h0)."""
    fall_dyn = dae(2, 0, 0, 1, lambda x, xd, z, u, p: xd - ca.vertcat(x[1], -G))
    fall = Phase(
        "fall",
        fall_dyn,
        intervals=intervals,
        duration=FreeDuration(0.05, 3.0, 0.5),
        start_constraints=[
            BoundaryConstraint(
                "release", state_fn(2, 1, lambda x, p: ca.vertcat(x[0] - p[0], x[1]))
            )
        ],
        end_constraints=[BoundaryConstraint("touchdown", state_fn(2, 1, lambda x, p: x[0]))],
    )
    rise = Phase(
        "rise",
        fall_dyn,
        intervals=intervals,
        duration=FreeDuration(0.05, 3.0, 0.4),
        end_constraints=[
            BoundaryConstraint(
                "apex", state_fn(2, 1, lambda x, p: ca.vertcat(x[0], x[1])), [apex, 0], [apex, 0]
            )
        ],
    )
    xm, xp, lam, p = _sym(2, "xm"), _sym(2, "xp"), _sym(1, "lam"), _sym(1, "p")
    res = ca.Function(
        "impact",
        [xm, xp, lam, p],
        [ca.vertcat(xp[0] - xm[0], mass * (xp[1] - xm[1]) - lam, xp[1] + e * xm[1])],
    )
    impact = Impact(fall, rise, res, n_impulse=1, impulse_bounds=(0, np.inf))
    prob = Problem([fall, rise], [impact], parameters=[Parameter("h0", 1, 0.1, 10.0, 1.0)])
    return prob, transcribe(prob, method), impact


@pytest.mark.parametrize("scheme", list(Scheme))
def test_bouncing_ball_impact_free_time(scheme: Scheme) -> None:
    e, apex, mass = 0.8, 0.5, 2.0
    prob, nlp, impact = _bouncing_ball(e, apex, mass, DirectCollocation(3, scheme))
    sol = solve(nlp, OPTS)
    assert sol.status is Status.OPTIMAL
    h0 = apex / e**2
    v_minus = np.sqrt(2 * G * h0)
    assert sol.parameters["h0"][0] == pytest.approx(h0, rel=1e-8)
    assert sol.durations["fall"] == pytest.approx(np.sqrt(2 * h0 / G), rel=1e-8)
    assert sol.durations["rise"] == pytest.approx(e * v_minus / G, rel=1e-8)
    assert sol.impulses[impact.label][0] == pytest.approx(mass * (1 + e) * v_minus, rel=1e-8)
    assert sol.phase("rise").t0 == pytest.approx(sol.durations["fall"])
    # the trajectory inside the fall phase is the parabola (exact for c >= 2)
    t = np.linspace(0, sol.durations["fall"], 9)
    assert np.allclose(sol.phase("fall").sample(t).x[:, 0], h0 - 0.5 * G * t**2, atol=1e-9)


def test_two_phases_continuity_total_duration() -> None:
    """Min-energy 0 -> 1 in T = 1 split where the position passes 0.5: by symmetry at t = 0.5."""
    a = Phase(
        "a",
        double_integrator(),
        intervals=20,
        duration=FreeDuration(0.1, 0.9, 0.3),
        cost=energy(),
        start_constraints=[fix_state([0, 0])],
        end_constraints=[BoundaryConstraint("half", state_fn(2, 0, lambda x, p: x[0]), 0.5, 0.5)],
    )
    b = Phase(
        "b",
        double_integrator(),
        intervals=20,
        duration=FreeDuration(0.1, 0.9, 0.7),
        cost=energy(),
        end_constraints=[fix_state([1, 0])],
    )
    prob = Problem([a, b], [Continuity(a, b)], total_duration=1.0)
    nlp = transcribe(prob, DirectCollocation(2, Scheme.RADAU))
    assert nlp.constraint("total_duration").size == 1
    assert nlp.constraint("a->b/continuity").equality
    sol = solve(nlp, OPTS)
    assert sol.success
    assert sol.durations["a"] == pytest.approx(0.5, abs=1e-6)
    assert sol.total_duration == pytest.approx(1.0, abs=1e-12)
    assert sol.cost == pytest.approx(12.0, rel=1e-2)
    sa, sb = sol.phase(a).sample(0.5), sol.phase(b).sample(0.0)
    assert np.allclose(sa.x, sb.x, atol=1e-9)


@pytest.mark.parametrize("scheme", list(Scheme))
def test_path_constraint_window(scheme: Scheme) -> None:
    """Rest at 0 at both ends with p(t) >= 1 only at tau = 0.5: two rest-to-rest halves of
    cost 12 d^2 / (T/2)^3 = 96 each."""
    n = 40
    reach = PathConstraint(
        "reach", path_fn(2, 0, 1, 0, lambda x, u, z, p: x[0]), 1.0, np.inf, window=(0.5, 0.5)
    )
    ph = Phase(
        "stay",
        double_integrator(),
        intervals=n,
        duration=1.0,
        cost=energy(),
        path_constraints=[reach],
        start_constraints=[fix_state([0, 0])],
        end_constraints=[fix_state([0, 0])],
    )
    nlp = transcribe(Problem([ph]), DirectCollocation(3, scheme))
    assert nlp.constraint("stay/path:reach").size == 1
    assert not nlp.constraint("stay/path:reach").equality
    sol = solve(nlp, OPTS)
    assert sol.success
    assert sol.cost == pytest.approx(192.0, rel=1e-2)
    tr = sol.phase(ph)
    assert tr.sample(0.5).x[0, 0] == pytest.approx(1.0, abs=1e-8)
    assert np.all(tr.sample(np.array([0.3, 0.45, 0.55, 0.7])).x[:, 0] < 1.0)


def test_infeasible_problem_returns_status() -> None:
    """Rest-to-rest over 1 in 1 s needs |u| >= 4 somewhere; |u| <= 1 is infeasible."""
    ph = Phase(
        "move",
        double_integrator(),
        intervals=10,
        duration=1.0,
        u_bounds=(-1, 1),
        cost=energy(),
        start_constraints=[fix_state([0, 0])],
        end_constraints=[fix_state([1, 0])],
    )
    sol = solve(transcribe(Problem([ph])), SolverOptions(max_iter=500))
    assert not sol.success
    assert sol.status in (Status.INFEASIBLE, Status.RESTORATION_FAILED)
    assert sol.max_constraint_violation > 1e-2
    name, worst = sol.worst_constraint()
    assert worst == sol.max_constraint_violation and name
    few = solve(transcribe(Problem([ph])), SolverOptions(max_iter=1))
    assert few.status is Status.MAX_ITER


def test_guess_warm_start_and_persistence(tmp_path) -> None:
    prob, nlp, impact = _bouncing_ball(0.7, 0.4, 1.0, DirectCollocation(3, Scheme.RADAU))
    sol = solve(nlp, OPTS)
    assert sol.success and sol.iterations > 2
    again = solve(nlp, OPTS, warm_start=sol)
    assert again.success and again.iterations <= 2
    # a finer mesh and another scheme started from the coarse solution (resampled)
    _, fine, _ = _bouncing_ball(0.7, 0.4, 1.0, DirectCollocation(2, Scheme.LEGENDRE), 13)
    fine_sol = solve(fine, OPTS, initial_guess=sol)
    assert fine_sol.success and fine_sol.iterations <= 3
    with pytest.raises(ProblemDefinitionError):
        solve(fine, OPTS, warm_start=sol)
    path = sol.save(tmp_path / "ball.npz")
    back = Solution.load(path)
    assert back.status is sol.status and back.cost == sol.cost
    assert back.parameters["h0"] == pytest.approx(sol.parameters["h0"])
    t = np.linspace(0, sol.durations["rise"], 5)
    assert np.array_equal(back.phase("rise").sample(t).x, sol.phase("rise").sample(t).x)
    assert solve(nlp, OPTS, initial_guess=back).iterations <= 2
    with pytest.raises(ProblemDefinitionError):
        sol.phase("rise").sample(sol.durations["rise"] * 1.1)
