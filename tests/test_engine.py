"""The element-derivative engine against the expanded whole-NLP derivatives.

Both engines describe the same NLP; these tests check the values (f, g, Jacobian, Hessian of
the Lagrangian) at seeded random points and that the staged gait solve reaches the same
optimum (objective and active set) with both.
"""

from __future__ import annotations

import dataclasses

import numpy as np
import pytest

from biped_opt.gaits.builder import GaitOptions, build_gait
from biped_opt.gaits.guess import soft_guess_from_rigid
from biped_opt.gaits.solve import DEFAULT_SOLVER, GaitRequest, solve_gait, staged_solve
from biped_opt.model import load_robot
from biped_opt.ocp import solve
from biped_opt.ocp.solver import clear_solver_cache, nlpsol, solver_setup
from biped_opt.ocp.structured import element_derivatives, nlp_functions

EXPANDED = dataclasses.replace(DEFAULT_SOLVER, derivatives="expanded")


@pytest.fixture(scope="module")
def robot():
    return load_robot()


def _reference(nlp):
    """The derivative functions of the expanded engine's solver (the engine before elements)."""
    solver = nlpsol(nlp, EXPANDED.resolved(), False)
    return (solver.get_function(n) for n in ("nlp_grad_f", "nlp_jac_g", "nlp_hess_l"))


@pytest.mark.parametrize(
    ("gait", "actuation"), [("walk", "soft"), ("run", "rigid"), ("walk", "rigid")]
)
def test_element_functions_equal_the_nlp(robot, gait, actuation) -> None:
    """Values, sparsity and derivatives of the assembled element functions equal those of the
    expanded NLP at a random point, random row scaling and random multipliers."""
    nlp = build_gait(robot, gait, actuation, 0.4, 0.01, GaitOptions(intervals=(4, 3))).nlp
    assert nlp.elements is not None
    rng = np.random.default_rng(7)
    w = nlp.guess + 0.1 * rng.standard_normal(nlp.n_w)
    d = 0.5 + rng.random(nlp.n_g)
    lam, sigma = rng.standard_normal(nlp.n_g), 0.7
    derivs = [element_derivatives(e, f"t{i}") for i, e in enumerate(nlp.elements)]
    fns = nlp_functions(derivs, nlp.element_order, nlp.n_w, nlp.c.numel(), nlp.n_g)
    p = np.concatenate([nlp.c_value, d])
    refs = _reference(nlp)
    for fn, ref, args in zip(
        (fns.grad_f, fns.jac_g, fns.hess_lag),
        refs,
        ((w, p), (w, p), (w, p, sigma, lam)),
        strict=True,
    ):
        for out, out_ref in zip(_outs(fn, args), _outs(ref, args), strict=True):
            assert out.sparsity() == out_ref.sparsity(), fn.name()
            scale = max(1.0, float(np.abs(out_ref.nonzeros()).max(initial=0.0)))
            np.testing.assert_allclose(
                np.asarray(out.nonzeros()), np.asarray(out_ref.nonzeros()), atol=1e-12 * scale
            )


def _outs(fn, args):
    out = fn(*args)
    return out if fn.n_out() > 1 else [out]


def _active_set(nlp, sol, tol: float = 1e-5) -> tuple[frozenset, frozenset]:
    """Bounds and inequality rows at which the solution sits (within ``tol``, scaled)."""
    w, g = sol.w, sol.g
    span = np.maximum(1.0, np.abs(w))
    free = nlp.lbx < nlp.ubx
    at_lo = free & (w - nlp.lbx <= tol * span)
    at_hi = free & (nlp.ubx - w <= tol * span)
    ineq = nlp.lbg < nlp.ubg
    gspan = np.maximum(1.0, np.abs(g))
    g_lo = ineq & (g - nlp.lbg <= tol * gspan)
    g_hi = ineq & (nlp.ubg - g <= tol * gspan)
    bounds = frozenset(np.flatnonzero(at_lo)) | frozenset(-1 - np.flatnonzero(at_hi))
    rows = frozenset(np.flatnonzero(g_lo)) | frozenset(-1 - np.flatnonzero(g_hi))
    return bounds, rows


def test_same_optimum_as_the_expanded_engine_rigid_walk(robot) -> None:
    """The rigid walk (0.4 m/s, f_h = 0.01 m, mesh (10, 4)) solved from its default guess with
    each engine: objective within 1e-6 relative, the same active set."""
    opts = GaitOptions(intervals=(10, 4))
    request = GaitRequest("walk", "rigid", 0.4, 0.01)
    sols = []
    for solver in (DEFAULT_SOLVER, EXPANDED):
        clear_solver_cache()
        res = solve_gait(robot, request, opts, solver, verify=False)
        assert res.solution.success, res.solution.status
        sols.append(res.solution)
    new, old = sols
    nlp = build_gait(robot, "walk", "rigid", 0.4, 0.01, opts).nlp
    assert new.cost == pytest.approx(old.cost, rel=1e-6)
    assert _active_set(nlp, new) == _active_set(nlp, old)


def test_soft_walk_optimum_is_the_expanded_engine_optimum(robot) -> None:
    """The soft walk (mesh (10, 4), seeded by the rigid walk, durations fixed at the rigid
    optimum's) with element derivatives; the expanded engine, warm-started there, stays at that
    optimum: objective within 1e-6 relative, the same active set, in a few iterations."""
    opts = GaitOptions(intervals=(10, 4))
    clear_solver_cache()
    rigid = build_gait(robot, "walk", "rigid", 0.4, 0.01, opts)
    seed = staged_solve(rigid, DEFAULT_SOLVER)
    assert seed.success, seed.status
    gp = build_gait(robot, "walk", "soft", 0.4, 0.01, opts)
    soft_guess_from_rigid(gp, seed)
    new = staged_solve(gp, DEFAULT_SOLVER, max_switch_steps=0)
    assert new.success, new.status
    assert solver_setup(gp.nlp)["engine"] == "elements"
    nlp = gp.nlp
    for ph in nlp.problem.phases:
        i = int(nlp.phase_layout(ph).duration.indices[0])
        nlp.lbx[i] = nlp.ubx[i] = new.w[i]
    old = solve(nlp, EXPANDED, warm_start=new)
    assert old.success and old.iterations <= 20
    assert solver_setup(nlp)["engine"] == "expanded"
    assert old.cost == pytest.approx(new.cost, rel=1e-6)
    assert _active_set(nlp, new) == _active_set(nlp, old)
