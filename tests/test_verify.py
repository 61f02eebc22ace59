"""Verification of solved gaits (biped_opt.gaits.verify): numeric re-simulation and fine defect."""

from __future__ import annotations

import json
import math

import numpy as np
import pytest

from biped_opt import load_robot
from biped_opt.gaits.builder import GaitOptions, build_gait
from biped_opt.gaits.fine_defect import lagrange_values_and_derivatives
from biped_opt.gaits.verify import NumericPhaseDynamics, perturbed_controls, verify_gait
from biped_opt.ocp import SolverOptions, solve

SPEED, CLEARANCE = 0.4, 0.01
# IPOPT needs many iterations to meet tol = 1e-8 on this NLP (dual infeasibility ~1e-4 after 300);
# the checks need a dynamically consistent (feasible) trajectory, not optimality, so stop at the
# first iterates that are feasible to 1e-9 with a moderate overall error.
FEASIBLE = SolverOptions(
    max_iter=300,
    acceptable_tol=1e-2,
    acceptable_iter=2,
    extra=(("acceptable_constr_viol_tol", 1e-9),),
)


@pytest.fixture(scope="module")
def robot():
    return load_robot("softlegs")


def _feasible(sol):
    assert sol.max_constraint_violation < 1e-6, (
        f"the solve did not reach a feasible point ({sol.status}, violation "
        f"{sol.max_constraint_violation:.2e} in {sol.worst_constraint()}); the verification "
        "tests need a dynamically consistent trajectory"
    )


@pytest.fixture(scope="module")
def coarse(robot):
    gp = build_gait(robot, "walk", "rigid", SPEED, CLEARANCE, GaitOptions(intervals=(12, 5)))
    sol = solve(gp.nlp, FEASIBLE)
    _feasible(sol)
    return gp, sol, verify_gait(gp, sol)


@pytest.fixture(scope="module")
def fine(robot, coarse):
    gp = build_gait(robot, "walk", "rigid", SPEED, CLEARANCE, GaitOptions(intervals=(24, 10)))
    # started from the coarse solution: the same gait, resolved on the finer mesh
    sol = solve(gp.nlp, FEASIBLE, initial_guess=coarse[1])
    _feasible(sol)
    return gp, sol, verify_gait(gp, sol)


def _random_state(gp, rng):
    act = gp.actuation_model
    q = gp.robot.q_reference() + 0.1 * rng.standard_normal(act.nq)
    v = rng.standard_normal(act.nv)
    if act.is_elastic:
        chi = q[act.actuated_q_indices]
        theta = chi + 0.05 * rng.standard_normal(act.na)
        dtheta = rng.standard_normal(act.na)
        return np.concatenate([q, theta, v, dtheta])
    return np.concatenate([q, v])


@pytest.mark.parametrize("actuation", ["rigid", "soft"])
def test_numeric_dynamics_match_casadi_explicit_and_impact(robot, actuation):
    gp = build_gait(robot, "walk", actuation, SPEED, CLEARANCE, GaitOptions(intervals=(3, 2)))
    rng = np.random.default_rng(7)
    act = gp.actuation_model
    for phase in gp.phases:
        ref = gp.dynamics[phase.name]
        for _ in range(4):
            p = rng.uniform(20.0, 200.0, act.np)
            x = _random_state(gp, rng)
            u = rng.uniform(-3.0, 3.0, act.nu)
            num = NumericPhaseDynamics(gp, gp.contacts[phase.name], p)
            xd, w = num.xdot(x, u)
            xd_ref, w_ref = (np.array(o).ravel() for o in ref.explicit(x, u, p))
            assert np.allclose(xd, xd_ref, rtol=1e-8, atol=1e-8), np.abs(xd - xd_ref).max()
            assert np.allclose(w, w_ref, rtol=1e-8, atol=1e-8), np.abs(w - w_ref).max()
            q = x[: act.nq]
            cs = ref.contacts
            assert np.allclose(num.constraint_position(q), np.array(cs.c(q)).ravel(), atol=1e-10)
            assert np.allclose(num.constraint_jacobian(q), np.array(cs.J(q)), atol=1e-10)
    # numeric impact map satisfies the NLP's implicit impact residual (eq. (5))
    trans = gp.problem.transitions[0]
    after = gp.phases[1].name
    for _ in range(3):
        p = rng.uniform(20.0, 200.0, act.np)
        x = _random_state(gp, rng)
        xp, lam = NumericPhaseDynamics(gp, gp.contacts[after], p).impact(x)
        r = np.array(trans.residual(x, xp, lam, p)).ravel()
        assert np.abs(r).max() < 1e-9


def test_lagrange_derivative_is_exact_on_polynomials():
    nodes = np.array([0.0, 0.155, 0.645, 1.0])
    s = np.linspace(0.01, 0.99, 7)
    val, der = lagrange_values_and_derivatives(nodes, s)
    coeffs = np.array([0.3, -1.2, 2.0, 0.7])  # cubic, exactly representable
    assert np.allclose(val @ np.polyval(coeffs, nodes), np.polyval(coeffs, s), atol=1e-13)
    assert np.allclose(der @ np.polyval(coeffs, nodes), np.polyval(np.polyder(coeffs), s))


def test_solved_gait_verifies(coarse):
    gp, sol, res = coarse
    json.dumps(res, allow_nan=False)  # JSON-able, finite
    ph1, ph2 = (p.name for p in gp.phases)
    # multiple shooting: the transcription reproduces the numeric dynamics
    assert res["resim_drift_local"] < 1e-3
    # ... and the figure is the transcription error, not the RK4 error
    res40 = verify_gait(gp, sol, substeps=40)
    assert math.isclose(res40["resim_drift_local"], res["resim_drift_local"], rel_tol=1e-2)
    # the open-loop run starts like the first shooting interval and completes
    assert res["resim_halfcycle_completed"]
    first = res["phases"][ph1]["resim_drift_local_per_interval"][0]
    assert res["resim_drift_halfcycle"] >= first * (1 - 1e-6)
    assert res["resim_worst_state"].split("[")[0] in ("q", "v")
    # the numeric impact map of the solved pre-impact state gives the solved post-impact state
    assert res["impact_state_error"] < 1e-6 and res["impact_impulse_error"] < 1e-6
    # at the collocation points the residual is the NLP's (zero); between them it is small
    assert res["collocation_defect_max"] < 1e-6
    assert res["fine_defect_max"] < 0.2  # [N m] on 6 N m actuators, [m/s^2]
    assert res["fine_defect_rms"] < res["fine_defect_max"]
    assert res["phases"][ph2]["fine_points"] == 5 * 8


def test_local_drift_and_defect_decrease_with_the_mesh(coarse, fine):
    _, _, rc = coarse
    _, _, rf = fine
    ratio = rc["resim_drift_local"] / rf["resim_drift_local"]
    order = math.log2(ratio)
    # Radau IIA c = 3: local error O(h^(2c)) at the interval end (global 2c - 1); the two meshes
    # solve slightly different NLPs, so ask for a clear decrease of at least O(h^3)
    assert order > 3.0, (rc["resim_drift_local"], rf["resim_drift_local"], order)
    assert rf["fine_defect_max"] < 0.5 * rc["fine_defect_max"]


def test_verification_detects_wrong_controls(coarse):
    gp, sol, res = coarse
    ph1 = gp.phases[0].name
    k = 5
    bad = perturbed_controls(sol, ph1, k, np.r_[1.0, np.zeros(gp.actuation_model.nu - 1)])
    rb = verify_gait(gp, bad)
    assert rb["resim_drift_local"] > 1e3 * res["resim_drift_local"]
    local, local_bad = (r["phases"][ph1]["resim_drift_local_per_interval"] for r in (res, rb))
    assert rb["phases"][ph1]["resim_drift_local"] == local_bad[k]
    others = [i for i in range(len(local)) if i != k]
    assert np.allclose(np.take(local_bad, others), np.take(local, others), rtol=1e-12)
    # the link residual is linear in u: the fine defect moves by exactly 1 N m
    d = res["phases"][ph1]["fine_defect_max"]
    assert 1.0 - d <= rb["fine_defect_max"] <= 1.0 + d
    assert rb["resim_drift_halfcycle"] > res["resim_drift_halfcycle"]
