"""The value-function search of :mod:`biped_opt.ocp.parameter_search` on functions with known
minima: it reaches them to the gradient tolerance, stops on a bound the gradient pushes against,
steps times in their ratio coordinate and shrinks its trust region where evaluations fail."""

from __future__ import annotations

import numpy as np

from biped_opt.ocp.parameter_search import (
    Coordinate,
    SearchSettings,
    minimise_value_function,
)


def _evaluator(f, grad, fails=lambda x: False):
    def evaluate(x, payload):
        return None if fails(x) else (f(x), grad(x), x.copy())

    return evaluate


def _run(f, grad, x0, lower, upper, coords, fails=lambda x: False, steps=60):
    x0 = np.asarray(x0, dtype=float)
    return minimise_value_function(
        x0,
        (f(x0), grad(x0), x0),
        _evaluator(f, grad, fails),
        np.asarray(lower, dtype=float),
        np.asarray(upper, dtype=float),
        coords,
        tol=1e-8,
        settings=SearchSettings(max_steps=steps),
    )


def test_a_curved_valley_in_log_coordinates_is_solved_to_the_tolerance():
    # J = (log x1 - log 2)^2 + 5 (log x2 - 2 log x1)^2: minimum at x = (2, 4)
    def f(x):
        a, b = np.log(x)
        return (a - np.log(2.0)) ** 2 + 5.0 * (b - 2.0 * a) ** 2

    def grad(x):
        a, b = np.log(x)
        da = 2.0 * (a - np.log(2.0)) - 20.0 * (b - 2.0 * a)
        db = 10.0 * (b - 2.0 * a)
        return np.array([da / x[0], db / x[1]])

    out = _run(f, grad, [5.0, 1.0], [0.1, 0.1], [100.0, 100.0], [Coordinate()] * 2)
    assert out.converged and out.steps < 60
    np.testing.assert_allclose(out.x, [2.0, 4.0], rtol=1e-6)
    assert out.projected_gradient <= 1e-8
    costs = [h["cost"] for h in out.history if h["accepted"]]
    assert all(b < a for a, b in zip(costs, costs[1:], strict=False))  # accepted steps descend


def test_a_bound_that_holds_a_parameter_ends_the_search_there():
    # J = (x1 - 4)^2 + (x2 - 20)^2 on [1, 10]^2: x2 rests on its upper bound
    def f(x):
        return (x[0] - 4.0) ** 2 + (x[1] - 20.0) ** 2

    def grad(x):
        return np.array([2.0 * (x[0] - 4.0), 2.0 * (x[1] - 20.0)])

    out = _run(f, grad, [2.0, 3.0], [1.0, 1.0], [10.0, 10.0], [Coordinate()] * 2)
    assert out.converged
    np.testing.assert_allclose(out.x, [4.0, 10.0], rtol=1e-7)
    assert out.gradient[1] < -1.0  # held by the bound, not stationary


def test_a_time_is_stepped_in_its_ratio_and_failed_solves_shrink_the_region():
    # J = (t - 0.3)^2 + (k - 3)^2, t in (0, 1) of total 1; solves fail for k > 3.05
    def f(x):
        return (x[0] - 0.3) ** 2 + (x[1] - 3.0) ** 2

    def grad(x):
        return np.array([2.0 * (x[0] - 0.3), 2.0 * (x[1] - 3.0)])

    coords = [Coordinate("ratio", 1.0), Coordinate()]
    out = _run(f, grad, [0.8, 1.0], [0.05, 0.5], [0.95, 50.0], coords, fails=lambda x: x[1] > 3.05)
    assert out.converged
    assert any(h["cost"] is None for h in out.history)  # failed solves were met
    np.testing.assert_allclose(out.x, [0.3, 3.0], rtol=1e-6)
    # a search whose budget ends on a failed solve reports the gradient of its best point
    short = _run(f, grad, [0.8, 1.0], [0.05, 0.5], [0.95, 50.0], coords,
                 fails=lambda x: x[1] > 1.1, steps=4)  # fmt: skip
    assert not short.converged and short.history[-1]["cost"] is None
    assert short.projected_gradient == np.max(np.abs(short.gradient)) > 0
    # the ratio coordinate round-trips
    c = Coordinate("ratio", 2.0)
    assert abs(c.to_x(c.to_z(0.7)) - 0.7) < 1e-12
    assert abs(c.dx_dz(0.7) - (c.to_x(c.to_z(0.7) + 1e-7) - 0.7) / 1e-7) < 1e-6


def test_a_start_that_is_stationary_needs_no_step():
    def f(x):
        return float((x[0] - 2.0) ** 2)

    def grad(x):
        return np.array([2.0 * (x[0] - 2.0)])

    out = _run(f, grad, [2.0], [1.0], [3.0], [Coordinate()])
    assert out.converged and out.steps == 0 and len(out.history) == 1
