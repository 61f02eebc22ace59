"""Stall detection of IPOPT calls (:mod:`biped_opt.ocp.stall`): the rule on synthetic iterate
histories, and on a real solve that it stops (status ``stalled``) or leaves untouched."""

from __future__ import annotations

import casadi as ca
import numpy as np
import pytest

from biped_opt.ocp import (
    Phase,
    Problem,
    SolverOptions,
    Status,
    solve,
    transcribe,
)
from biped_opt.ocp.stall import StallRule


def test_rule_on_synthetic_histories():
    rule = StallRule(window=5, objective_rtol=1e-3, violation_factor=2.0, feasible=1e-6)
    flat = [1.0] * 6
    assert not rule.stalled(flat[:5], [1e-2] * 5)  # not more than a window of iterations yet
    assert rule.stalled(flat, [1e-2] * 6)  # flat objective, violation not falling
    assert rule.stalled(flat, [1e-9] * 6)  # flat objective at a feasible point
    assert not rule.stalled(flat, [1e-2, 1e-2, 1e-2, 1e-2, 1e-2, 4e-3])  # violation halved
    assert not rule.stalled([1.0, 1, 1, 1, 1, 0.998], [1e-9] * 6)  # objective still moving
    assert rule.stalled([1.0, 1, 1, 1, 1, 0.9995], [1e-9] * 6)
    assert not rule.stalled([float("nan")] + flat[1:], [1e-9] * 6)
    assert not StallRule(window=0).stalled(flat * 10, [1.0] * 60)


@pytest.mark.parametrize(
    "kwargs", [{"window": -1}, {"objective_rtol": 0.0}, {"violation_factor": 1.0}]
)
def test_rule_rejects_meaningless_values(kwargs):
    with pytest.raises(ValueError, match="stall"):
        StallRule(**kwargs)


def _rosenbrock_ocp():
    """A static Rosenbrock problem in OCP form (one interval of a constant state): IPOPT needs
    about 20 iterations from (-1.2, 1) and the objective falls slowly in the valley."""
    x, xd = ca.SX.sym("x", 2), ca.SX.sym("xd", 2)
    z, u, p = ca.SX.sym("z", 0), ca.SX.sym("u", 1), ca.SX.sym("p", 0)
    f = ca.Function("F", [x, xd, z, u, p], [xd])
    rosen = (1 - x[0]) ** 2 + 100 * (x[1] - x[0] ** 2) ** 2
    cost = ca.Function("L", [x, u, z, p], [rosen + 1e-3 * ca.sumsqr(u)])
    phase = Phase("static", f, intervals=1, duration=1.0, cost=cost)
    nlp = transcribe(Problem([phase]))
    guess = nlp.guess.copy()
    lay = nlp.phase_layout(phase)
    for block in (lay.x, lay.xc):
        idx = block.indices.reshape(-1, 2)
        guess[idx[:, 0]], guess[idx[:, 1]] = -1.2, 1.0
    return nlp, guess


def test_a_stalled_call_stops_and_a_converging_one_is_unchanged():
    nlp, guess = _rosenbrock_ocp()
    plain = solve(nlp, SolverOptions(tol=1e-10), initial_guess=guess)
    assert plain.status is Status.OPTIMAL and plain.iterations > 8

    # a strict rule never fires on a converging solve: same iterates, same result
    strict = StallRule(window=3, objective_rtol=1e-14, violation_factor=2.0)
    same = solve(nlp, SolverOptions(tol=1e-10, stall=strict), initial_guess=guess)
    assert same.status is Status.OPTIMAL and same.iterations == plain.iterations
    np.testing.assert_array_equal(same.w, plain.w)

    # a rule that calls any 3 iterations without a 1e9-fold objective change a stall
    loose = StallRule(window=3, objective_rtol=1e9, violation_factor=2.0, feasible=1e9)
    stopped = solve(nlp, SolverOptions(tol=1e-10, stall=loose), initial_guess=guess)
    assert stopped.status is Status.STALLED and not stopped.success
    assert "stalled" in stopped.return_status
    assert stopped.iterations == 3


def test_solver_options_reject_a_stall_rule_of_the_wrong_type():
    from biped_opt.errors import SolverError

    with pytest.raises(SolverError, match="stall must be a StallRule"):
        SolverOptions(stall=150)
