"""Tests of the generic direct-collocation transcriber against problems with known answers."""

from __future__ import annotations

import dataclasses
import math

import casadi as ca
import numpy as np
import pytest

from biped_opt.errors import ProblemDefinitionError
from biped_opt.ocp import (
    Block,
    BoundaryConstraint,
    Continuity,
    CycleConstraint,
    DirectCollocation,
    FreeDuration,
    Graph,
    Hessian,
    Impact,
    Parameter,
    PathConstraint,
    Periodicity,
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


# ---------------------------------------------------------------------- collocation coefficients
@pytest.mark.parametrize("scheme", list(Scheme))
@pytest.mark.parametrize("degree", [1, 2, 3, 4, 5])
def test_collocation_coefficients_exact_on_polynomials(scheme: Scheme, degree: int) -> None:
    m = DirectCollocation(degree, scheme)
    rng = np.random.default_rng(degree)
    coeffs = rng.normal(size=degree + 1)  # random polynomial of degree c
    poly = np.polynomial.Polynomial(coeffs)
    vals = poly(m.nodes)
    assert np.allclose(vals @ m.derivative_matrix, poly.deriv()(m.tau), atol=1e-10)
    assert vals @ m.end_weights == pytest.approx(poly(1.0), abs=1e-10)
    exact_deg = 2 * degree - 1 if scheme is Scheme.LEGENDRE else 2 * degree - 2
    q = np.polynomial.Polynomial(rng.normal(size=exact_deg + 1))
    integral = q.integ()(1.0) - q.integ()(0.0)
    assert m.quadrature_weights @ q(m.tau) == pytest.approx(integral, abs=1e-10)
    assert m.endpoint_coincides == (scheme is Scheme.RADAU)


@pytest.mark.parametrize("scheme", list(Scheme))
@pytest.mark.parametrize("degree", [1, 2, 4, 5])
def test_all_degrees_solve_double_integrator(scheme: Scheme, degree: int) -> None:
    n = 30
    ph = Phase(
        "move",
        double_integrator(),
        intervals=n,
        duration=1.0,
        cost=energy(),
        start_constraints=[fix_state([0, 0])],
        end_constraints=[fix_state([1, 0])],
    )
    sol = solve(transcribe(Problem([ph]), DirectCollocation(degree, scheme)), OPTS)
    assert sol.success
    assert sol.cost == pytest.approx(12.0, rel=5e-3)


# ---------------------------------------------------------------------- convergence order
def _pendulum_ivp_error(
    n: int, method: DirectCollocation, theta0: float, duration: float, reference: np.ndarray
) -> float:
    f = dae(2, 0, 0, 0, lambda x, xd, z, u, p: xd - ca.vertcat(x[1], -ca.sin(x[0])))
    ph = Phase(
        "swing", f, intervals=n, duration=duration, start_constraints=[fix_state([theta0, 0.0])]
    )
    sol = solve(transcribe(Problem([ph]), method), SolverOptions(tol=1e-12, constr_viol_tol=1e-13))
    assert sol.success and sol.max_constraint_violation < 1e-12
    return float(np.max(np.abs(sol.phase(ph).x[-1] - reference)))


@pytest.mark.parametrize(
    ("scheme", "degree", "order", "meshes"),
    [
        (Scheme.RADAU, 2, 3, (4, 8, 16, 32)),
        (Scheme.LEGENDRE, 2, 4, (4, 8, 16, 32)),
        (Scheme.RADAU, 3, 5, (3, 6, 12)),
        (Scheme.LEGENDRE, 3, 6, (3, 6, 12)),
    ],
)
def test_convergence_order(scheme: Scheme, degree: int, order: int, meshes) -> None:
    """End-point error of theta'' = -sin(theta) falls like h^(2c-1) (Radau) / h^(2c) (Legendre)."""
    from scipy.integrate import solve_ivp

    theta0, duration = 1.2, 3.0
    ref = solve_ivp(
        lambda t, y: [y[1], -np.sin(y[0])],
        (0, duration),
        [theta0, 0.0],
        method="DOP853",
        rtol=1e-13,
        atol=1e-13,
    ).y[:, -1]
    errors = [
        _pendulum_ivp_error(n, DirectCollocation(degree, scheme), theta0, duration, ref)
        for n in meshes
    ]
    slope = -np.polyfit(np.log(meshes), np.log(errors), 1)[0]
    assert slope == pytest.approx(order, abs=0.35), (errors, slope)


# ---------------------------------------------------------------------- DAE with a multiplier
def cartesian_pendulum(mass: float, length: float, nu: int) -> ca.Function:
    """Point mass on a rigid massless rod, Cartesian coordinates, multiplier lambda [N/m]:
    m a = -lambda r (+ u e_x) - m g e_z, index reduced to r . a + |v|^2 = 0."""

    def res(x, xd, z, u, p):
        force_x = u[0] if nu else 0
        return ca.vertcat(
            xd[0] - x[2],
            xd[1] - x[3],
            mass * xd[2] + z[0] * x[0] - force_x,
            mass * xd[3] + z[0] * x[1] + mass * G,
            x[0] * xd[2] + x[1] * xd[3] + x[2] ** 2 + x[3] ** 2,
        )

    return dae(4, 1, nu, 0, res)


def pendulum_invariants(length: float) -> ca.Function:
    """(4b): position and velocity level invariants of the rod."""
    return state_fn(
        4, 0, lambda x, p: ca.vertcat(x[0] ** 2 + x[1] ** 2 - length**2, x[0] * x[2] + x[1] * x[3])
    )


def test_dae_pendulum_multiplier() -> None:
    """Released at rest from theta0: compare the Cartesian DAE solution with the angle ODE and
    the multiplier with the rod tension m (g cos(theta) + L theta'^2) / L."""
    from scipy.integrate import solve_ivp

    mass, length, theta0, duration = 1.5, 0.8, 1.0, 1.2
    x0 = [length * np.sin(theta0), -length * np.cos(theta0), 0.0, 0.0]
    start = [
        BoundaryConstraint("invariants", pendulum_invariants(length)),
        BoundaryConstraint(
            "release",
            state_fn(4, 0, lambda x, p: ca.vertcat(x[0], x[2])),
            [x0[0], 0.0],
            [x0[0], 0.0],
        ),
    ]
    ph = Phase(
        "swing",
        cartesian_pendulum(mass, length, 0),
        intervals=30,
        duration=duration,
        start_constraints=start,
        x_bounds=([-2, -2, -10, -10], [2, 0, 10, 10]),
    )
    nlp = transcribe(Problem([ph]), DirectCollocation(3, Scheme.RADAU))
    nlp.set_phase_guess(ph, states=np.array(x0), algebraic=np.array([mass * G / length]))
    sol = solve(nlp, OPTS)
    assert sol.success
    jac = nlp.equality_jacobian(sol.w)
    assert jac.shape[0] == jac.shape[1] and np.linalg.matrix_rank(jac) == jac.shape[0]
    t = np.linspace(0, duration, 17)
    ref = solve_ivp(
        lambda s, y: [y[1], -G / length * np.sin(y[0])],
        (0, duration),
        [theta0, 0.0],
        t_eval=t,
        rtol=1e-12,
        atol=1e-12,
    ).y
    s = sol.phase(ph).sample(t)
    assert np.allclose(s.x[:, 0], length * np.sin(ref[0]), atol=2e-6)
    assert np.allclose(s.x[:, 1], -length * np.cos(ref[0]), atol=2e-6)
    tension = mass * (G * np.cos(ref[0]) + length * ref[1] ** 2) / length
    # z is the degree c-1 Lagrange polynomial through the collocation values: O(h^c) in between
    assert np.allclose(s.z[:, 0], tension, rtol=5e-4)
    # drift of the position invariant stays at the discretisation error level
    radius = np.hypot(sol.phase(ph).x[:, 0], sol.phase(ph).x[:, 1])
    assert np.max(np.abs(radius - length)) < 1e-6


# ---------------------------------------------------------------------- periodicity
def _lq_boundary_solution(a_mat, b_mat, e0, et, e, duration):
    """Exact optimum of min int |u|^2, x' = A x + B u, E0 x(0) + ET x(T) = e (Pontryagin:
    u = -B^T p / 2, p' = -A^T p, p(0) = -E0^T nu, p(T) = ET^T nu): returns x(t), u(t) callables."""
    from scipy.linalg import expm

    n, m = a_mat.shape[0], e.size
    ham = np.block([[a_mat, -0.5 * b_mat @ b_mat.T], [np.zeros((n, n)), -a_mat.T]])
    phi = expm(ham * duration)
    # unknowns [x0, p0, nu]
    rows = [
        np.hstack([e0 + et @ phi[:n, :n], et @ phi[:n, n:], np.zeros((m, m))]),
        np.hstack([np.zeros((n, n)), np.eye(n), e0.T]),
        np.hstack([phi[n:, :n], phi[n:, n:], -et.T]),
    ]
    sol = np.linalg.solve(np.vstack(rows), np.concatenate([e, np.zeros(2 * n)]))
    y0 = sol[: 2 * n]

    def trajectory(t):
        """(state, costate) on a uniform grid t = linspace(0, T, k) (by stepping)."""
        step = expm(ham * (t[1] - t[0]))
        ys = [y0]
        for _ in t[1:]:
            ys.append(step @ ys[-1])
        return np.array(ys)

    def state(t):
        return trajectory(t)[:, :n]

    def control(t):
        return -0.5 * trajectory(t)[:, n:] @ b_mat

    return state, control


def _swap_problem(n: int, method: DirectCollocation):
    """Forward coordinate s (excluded from periodicity) and two coupled oscillators a, b that
    swap roles after the half period: x(0) = Pi x(T) on (a, b, vs, va, vb)."""
    omega2, kappa, amp, dist, duration = 4.0, 1.0, 0.5, 0.3, 1.0
    a_mat = np.zeros((6, 6))
    a_mat[:3, 3:] = np.eye(3)
    a_mat[4, 1:3] = [-omega2 - kappa, kappa]
    a_mat[5, 1:3] = [kappa, -omega2 - kappa]
    b_mat = np.vstack([np.zeros((3, 3)), np.eye(3)])
    f = dae(
        6,
        0,
        3,
        0,
        lambda x, xd, z, u, p: xd - (ca.mtimes(ca.DM(a_mat), x) + ca.mtimes(ca.DM(b_mat), u)),
    )
    cost = path_fn(6, 0, 3, 0, lambda x, u, z, p: ca.sumsqr(u))
    perm = np.eye(6)[[0, 2, 1, 3, 5, 4]]
    start = BoundaryConstraint(
        "start", state_fn(6, 0, lambda x, p: ca.vertcat(x[0], x[1])), [0.0, amp], [0.0, amp]
    )
    xs, xe, pp = _sym(6, "xs"), _sym(6, "xe"), _sym(0, "p")
    step = CycleConstraint("step", ca.Function("step", [xs, xe, pp], [xe[0] - xs[0]]), dist, dist)
    ph = Phase("half", f, intervals=n, duration=duration, cost=cost, start_constraints=[start])
    prob = Problem([ph], periodicity=Periodicity(perm, excluded=[0]), cycle_constraints=[step])
    # exact answer
    e0 = np.zeros((8, 6))
    et = np.zeros((8, 6))
    e0[0, 0] = 1
    e0[1, 1] = 1
    sel = [1, 2, 3, 4, 5]
    e0[2:7, :] = np.eye(6)[sel]
    et[2:7, :] = -perm[sel]
    e0[7, 0], et[7, 0] = -1, 1
    e = np.array([0, amp, 0, 0, 0, 0, 0, dist])
    exact = _lq_boundary_solution(a_mat, b_mat, e0, et, e, duration)
    return prob, transcribe(prob, method), exact


def test_periodic_swap_symmetry_against_exact_lq() -> None:
    prob, nlp, (state, control) = _swap_problem(40, DirectCollocation(3, Scheme.RADAU))
    assert nlp.constraint("periodicity").size == 5
    sol = solve(nlp, OPTS)
    assert sol.success
    t = np.linspace(0, 1, 21)
    ref_x = state(t)
    exact_cost = np.trapezoid(
        np.sum(control(np.linspace(0, 1, 2001)) ** 2, axis=1), np.linspace(0, 1, 2001)
    )
    assert sol.cost == pytest.approx(exact_cost, rel=2e-3)
    assert np.max(np.abs(sol.phase("half").sample(t).x - ref_x)) < 2e-3 * np.abs(ref_x).max()
    x0, xt = sol.phase("half").x[0], sol.phase("half").x[-1]
    assert xt[0] - x0[0] == pytest.approx(0.3, abs=1e-10)
    assert np.allclose(x0[[1, 2, 4, 5]], xt[[2, 1, 5, 4]], atol=1e-10)


def test_legendre_and_radau_agree() -> None:
    sols = [solve(_swap_problem(30, DirectCollocation(3, s))[1], OPTS) for s in Scheme]
    assert all(s.success for s in sols)
    assert sols[0].cost == pytest.approx(sols[1].cost, rel=1e-6)
    t = np.linspace(0, 1, 13)
    xa, xb = (s.phase("half").sample(t).x for s in sols)
    assert np.max(np.abs(xa - xb)) < 1e-6


def _periodic_pendulum(projection, n: int = 20):
    """Forced Cartesian pendulum (DAE, invariants imposed once at the start) over a half period
    with the mirror symmetry x(0) = Pi x(T_h), Pi = diag(-1, 1, -1, 1), amplitude fixed by
    px(0) = -L sin(theta0). T_h is the natural half period of that amplitude, so the optimum is
    the free swing from rest at the extreme (u = 0)."""
    from scipy.special import ellipk

    mass, length, theta0 = 1.0, 1.0, 0.9
    t_half = 2 * np.sqrt(length / G) * ellipk(np.sin(theta0 / 2) ** 2)
    px0, py0 = -length * np.sin(theta0), -length * np.cos(theta0)
    start = [
        BoundaryConstraint("invariants", pendulum_invariants(length)),
        BoundaryConstraint("amplitude", state_fn(4, 0, lambda x, p: x[0]), px0, px0),
    ]
    cost = path_fn(4, 1, 1, 0, lambda x, u, z, p: ca.sumsqr(u))
    ph = Phase(
        "swing",
        cartesian_pendulum(mass, length, 1),
        intervals=n,
        duration=t_half,
        cost=cost,
        start_constraints=start,
        x_bounds=([-2, -2, -10, -10], [2, 0, 10, 10]),
    )
    prob = Problem([ph], periodicity=Periodicity(np.diag([-1.0, 1, -1, 1]), projection=projection))
    nlp = transcribe(prob, DirectCollocation(3, Scheme.RADAU))

    def guess(t):
        th = theta0 * np.cos(np.pi * t / t_half)
        dth = -theta0 * np.pi / t_half * np.sin(np.pi * t / t_half)
        return [
            length * np.sin(-th),
            -length * np.cos(th),
            -length * np.cos(th) * dth,
            -length * np.sin(th) * dth,
        ]

    nlp.set_phase_guess(ph, states=guess, algebraic=np.array([mass * G / length]))
    return nlp, (mass, length, theta0, px0, py0)


def test_periodicity_projection_gives_full_row_rank() -> None:
    """(10): Z spans the tangent space of the invariants at x(0); the equality Jacobian then has
    full row rank, and a duplicated direction in Z makes it rank deficient by exactly one."""
    px0, py0 = -np.sin(0.9), -np.cos(0.9)
    # null space of d(c, J v)/dx at (px0, py0, 0, 0): tangential position and velocity
    z_mat = np.array([[py0, 0], [-px0, 0], [0, py0], [0, -px0]])
    nlp, (mass, length, theta0, _, _) = _periodic_pendulum(z_mat)
    sol = solve(nlp, OPTS)
    assert sol.success
    assert sol.cost < 1e-6  # free swing up to the discretisation error
    tr = sol.phase("swing")
    # starts near rest at the extreme (the start speed is only O(sqrt(period error)) small:
    # the half period depends quadratically on it)
    assert np.allclose(tr.x[0], [px0, py0, 0, 0], atol=5e-3)
    bottom = tr.sample(tr.duration / 2).x[0]
    assert bottom[:2] == pytest.approx([0.0, -length], abs=1e-3)
    assert np.hypot(bottom[2], bottom[3]) == pytest.approx(
        np.sqrt(2 * G * length * (1 - np.cos(theta0))), rel=1e-4
    )
    # the multiplier is the rod tension per length, m (g cos(theta) + |v|^2 / l) / l, at the
    # first collocation point (just after the release, so close to m g cos(theta0) / l)
    px, py, vx, vy = tr.xc[0, 0]
    tension = mass * (G * (-py / length) + (vx**2 + vy**2) / length) / length
    assert sol.phase("swing").z[0, 0, 0] == pytest.approx(tension, rel=1e-4)
    assert tension == pytest.approx(mass * G * np.cos(theta0) / length, rel=3e-3)
    jac = nlp.equality_jacobian(sol.w)
    sv = np.linalg.svd(jac, compute_uv=False)
    assert jac.shape[0] < jac.shape[1]
    assert sv[-1] > 1e-8 * sv[0]  # full row rank (measured ratio ~1e-5)
    assert np.linalg.matrix_rank(jac) == jac.shape[0]
    # a redundant row: one direction of Z imposed twice
    redundant, _ = _periodic_pendulum(np.hstack([z_mat, z_mat[:, :1]]))
    assert redundant.n_g == nlp.n_g + 1 and redundant.n_w == nlp.n_w
    jac_r = redundant.equality_jacobian(sol.w)
    sv_r = np.linalg.svd(jac_r, compute_uv=False)
    assert sv_r[-1] < 1e-14 * sv_r[0]
    assert np.linalg.matrix_rank(jac_r) == jac_r.shape[0] - 1
    # without projection the 4 periodicity rows are nearly implied by the start invariants
    full, _ = _periodic_pendulum(None)
    sol_full = solve(full, OPTS, initial_guess=sol)
    sv_f = np.linalg.svd(full.equality_jacobian(sol_full.w), compute_uv=False)
    assert sv_f[-1] / sv_f[0] < 1e-2 * sv[-1] / sv[0]


# ---------------------------------------------------------------------- options, sizes, errors
@pytest.mark.parametrize(
    "options",
    [
        SolverOptions(linear_solver="spral"),
        SolverOptions(hessian=Hessian.LIMITED_MEMORY, tol=1e-9),
        SolverOptions(expand=False),
    ],
)
def test_solver_options_variants(options: SolverOptions) -> None:
    ph = Phase(
        "move",
        double_integrator(),
        intervals=20,
        duration=1.0,
        cost=energy(),
        start_constraints=[fix_state([0, 0])],
        end_constraints=[fix_state([1, 0])],
    )
    sol = solve(transcribe(Problem([ph])), options)
    assert sol.success
    assert sol.cost == pytest.approx(12.0, rel=1e-2)
    t = sol.timings
    assert t.t_wall_total > 0 and t.nlp_jac_g > 0 and 0 < t.function_evaluation_fraction < 1


def _synthetic_phase(name: str, nq: int, nz: int, nu: int, n: int, seed: int) -> Phase:
    """A gait-sized nonlinear implicit DAE: M(q) a + sin terms = B u + J^T z, J a = -q."""
    rng = np.random.default_rng(seed)
    mq = rng.normal(size=(nq, nq))
    jm = ca.DM(rng.normal(size=(nz, nq)))
    bm = ca.DM(rng.normal(size=(nq, nu)))

    def res(x, xd, z, u, p):
        q, v, a = x[:nq], x[nq:], xd[nq:]
        mass = ca.DM(np.eye(nq)) + ca.DM(mq) * ca.cos(ca.repmat(q, 1, nq) - ca.repmat(q.T, nq, 1))
        return ca.vertcat(
            xd[:nq] - v,
            ca.mtimes(mass, a) + ca.sin(q) * p[0] - ca.mtimes(bm, u) - ca.mtimes(jm.T, z),
            ca.mtimes(jm, a) + ca.mtimes(jm, q),
        )

    return Phase(
        name,
        dae(2 * nq, nz, nu, 1, res),
        intervals=n,
        duration=FreeDuration(0.1, 1.0, 0.4),
        cost=path_fn(2 * nq, nz, nu, 1, lambda x, u, z, p: ca.sumsqr(u)),
    )


@pytest.mark.parametrize("graph", list(Graph))
def test_gait_sized_build_is_fast(graph: Graph) -> None:
    """~40 states, 30 intervals, 2 phases: the transcription builds in well under a second."""
    a = _synthetic_phase("a", 20, 6, 14, 30, 0)
    b = _synthetic_phase("b", 20, 8, 14, 30, 1)
    prob = Problem(
        [a, b],
        [Continuity(a, b)],
        parameters=[Parameter("k", 1, 0.1, 10, 1)],
        periodicity=Periodicity(excluded=[0]),
    )
    nlp = transcribe(prob, DirectCollocation(3, Scheme.RADAU, graph))
    assert nlp.build_time_s < 2.0
    assert nlp.n_w == 2 * (31 * 40 + 90 * 40 + 14 * 30 + 1) + 90 * 6 + 90 * 8 + 1
    f, g = nlp.evaluate(nlp.guess)
    assert g.shape == (nlp.n_g,) and np.isfinite(g).all()


def test_layout_accessors_and_guess() -> None:
    ph = Phase(
        "move",
        double_integrator(1),
        intervals=5,
        duration=FreeDuration(0.5, 2.0, 1.0),
        cost=energy(1),
        x_bounds=([-1, -3], [2, 3]),
    )
    k = Parameter("k", 1, 0.0, 5.0, 2.0)
    nlp = transcribe(Problem([ph], parameters=[k]), DirectCollocation(2, Scheme.LEGENDRE))
    assert nlp.variables(ph, "x").indices.shape == (6, 2)
    assert nlp.variables(k).indices.shape == (1,)
    assert nlp.guess[nlp.variables(k).indices][0] == 2.0
    assert nlp.lbx[nlp.variables(ph, "xc").indices][..., 1].min() == -3
    nlp.set_phase_guess(ph, states=lambda t: [t, 1.0], controls=lambda t: [t], duration=1.5)
    times = nlp.node_times(ph, Block.XC)
    assert np.allclose(nlp.value(nlp.guess, ph, "xc")[..., 0], times)
    assert np.allclose(nlp.value(nlp.guess, ph, "u")[:, 0], (np.arange(5) + 0.5) * 0.3)
    with pytest.raises(ProblemDefinitionError):
        nlp.variables(ph, "nonsense")
    with pytest.raises(ProblemDefinitionError):
        nlp.set_guess(ph, "x", np.zeros((3, 2)))


def test_problem_definition_errors() -> None:
    f = double_integrator()
    a = Phase("a", f, intervals=4)
    b = Phase("b", f, intervals=4)
    with pytest.raises(ProblemDefinitionError, match="transitions"):
        Problem([a, b])
    with pytest.raises(ProblemDefinitionError, match="consecutive"):
        Problem([a, b], [Continuity(b, a)])
    with pytest.raises(ProblemDefinitionError, match="unique"):
        Problem([a, Phase("a", f)], [Continuity(a, a)])
    with pytest.raises(ProblemDefinitionError, match="rows"):
        Problem([Phase("bad", dae(2, 0, 1, 0, lambda x, xd, z, u, p: xd[0]))])
    with pytest.raises(ProblemDefinitionError, match="input"):
        Problem([Phase("p", double_integrator(2))])  # expects 2 parameters, none declared
    with pytest.raises(ProblemDefinitionError, match="FreeDuration"):
        FreeDuration(1.0, 0.5)
    with pytest.raises(ProblemDefinitionError, match="window"):
        PathConstraint("w", energy(), 0, 1, window=(0.8, 0.2))
    with pytest.raises(ProblemDefinitionError, match="scheme"):
        DirectCollocation(3, "radau")  # type: ignore[arg-type]
    with pytest.raises(ProblemDefinitionError, match="projection"):
        Problem([a], periodicity=Periodicity(projection=np.eye(3)))
    with pytest.raises(ProblemDefinitionError, match="total_duration"):
        Problem([a], total_duration=2.0)


def test_constraint_scaling_keeps_solution_and_unscaled_duals() -> None:
    """Row equilibration changes what IPOPT sees, not the answer: same optimum, same impulse,
    and the reported multipliers are those of the unscaled constraints (KKT stationarity)."""
    from biped_opt.ocp.solver import row_scaling

    e, apex, mass = 0.8, 0.5, 2.0
    _, nlp_a, impact = _bouncing_ball(e, apex, mass, DirectCollocation(3, Scheme.RADAU))
    _, nlp_b, _ = _bouncing_ball(e, apex, mass, DirectCollocation(3, Scheme.RADAU))
    plain = solve(nlp_a, OPTS)
    scaled = solve(nlp_b, dataclasses.replace(OPTS, constraint_scaling=True))
    assert plain.success and scaled.success
    scale = row_scaling(nlp_b, nlp_b.guess)
    assert not np.allclose(scale, 1.0)  # the rows really were rescaled
    assert scaled.parameters["h0"][0] == pytest.approx(plain.parameters["h0"][0], rel=1e-7)
    assert scaled.impulses[impact.label][0] == pytest.approx(
        plain.impulses[impact.label][0], rel=1e-7
    )
    np.testing.assert_allclose(scaled.lam_g, plain.lam_g, rtol=1e-5, atol=1e-7)


def _pade(m: int, n: int, z: complex) -> complex:
    f = math.factorial
    num = sum(f(m + n - j) * f(m) / (f(m + n) * f(j) * f(m - j)) * z**j for j in range(m + 1))
    den = sum(f(m + n - j) * f(n) / (f(m + n) * f(j) * f(n - j)) * (-z) ** j for j in range(n + 1))
    return num / den


@pytest.mark.parametrize("scheme", list(Scheme))
@pytest.mark.parametrize("degree", [1, 2, 3, 4, 5])
def test_stability_function_is_the_pade_approximant(scheme: Scheme, degree: int) -> None:
    """Radau IIA: (c-1, c) Pade approximant of exp(z); Gauss-Legendre: (c, c)."""
    col = DirectCollocation(degree=degree, scheme=scheme)
    m = degree - 1 if scheme is Scheme.RADAU else degree
    for z in [0.3j, 1.7j, -2.0 + 0.5j, 4.0j]:
        assert col.stability_function(z)[0] == pytest.approx(_pade(m, degree, z), rel=1e-9)
    steps = [DirectCollocation(c, scheme).resolved_step(1e-3) for c in (2, 3, 4, 5)]
    assert steps == sorted(steps)  # a higher degree resolves faster oscillations per interval
    y = col.resolved_step(1e-3)
    assert abs(col.stability_function(1j * y)[0] - np.exp(1j * y)) == pytest.approx(1e-3, rel=1e-6)
    with pytest.raises(ProblemDefinitionError, match="tolerance"):
        col.resolved_step(0.0)
