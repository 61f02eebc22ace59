"""Gait builders, the solve API, results files and the solve/play commands."""

from __future__ import annotations

import json
import math

import numpy as np
import pytest

from biped_opt.cli import main
from biped_opt.errors import ProblemDefinitionError, ResultFileError
from biped_opt.gaits.builder import GaitOptions, build_gait
from biped_opt.gaits.solve import GaitRequest, solve_gait
from biped_opt.gaits.stride import GRAVITY, STRIDE_LAW, Gait, stride_from_speed
from biped_opt.model import load_robot
from biped_opt.ocp import Block
from biped_opt.results.gait_result import REQUIRED_KEYS, GaitResult

SMALL = GaitOptions(intervals=(10, 4), backend="builtin")


@pytest.fixture(scope="module")
def robot():
    return load_robot("softlegs")


@pytest.fixture(scope="module")
def rigid_walk(robot):
    return solve_gait(robot, GaitRequest("walk", "rigid", 0.4, 0.01), SMALL)


@pytest.mark.parametrize("gait", ["walk", "run"])
@pytest.mark.parametrize("speed", [0.1, 0.4, 1.0])
def test_stride_law_eq14(gait, speed):
    leg = 0.34
    s = stride_from_speed(gait, speed, 0.01, leg)
    alpha, beta = STRIDE_LAW[Gait(gait)]
    # eq. (14) with L normalised by l and T_h by sqrt(l / g): a dimensionless speed
    v_hat = (s.step_length / leg) / (s.half_period / math.sqrt(leg / GRAVITY))
    assert math.isclose(s.step_length / leg, alpha * v_hat**beta, rel_tol=1e-12)
    assert math.isclose(s.step_length / s.half_period, speed, rel_tol=1e-12)
    assert math.isclose(s.normalised_speed, v_hat, rel_tol=1e-12)


@pytest.mark.parametrize(
    "args, words",
    [
        (("hop", 0.4, 0.0, 0.3), "walk, run"),
        (("walk", -1.0, 0.0, 0.3), "positive"),
        (("walk", 0.4, -0.1, 0.3), ">= 0"),
    ],
)
def test_stride_bad_input(args, words):
    with pytest.raises(ProblemDefinitionError, match=words):
        stride_from_speed(*args)


def test_bad_actuation_is_named(robot):
    with pytest.raises(ProblemDefinitionError, match="rigid"):
        build_gait(robot, "walk", "springy", 0.4, 0.01, SMALL)


@pytest.mark.parametrize("gait", ["walk", "run"])
def test_guess_satisfies_start_constraints_and_projection(robot, gait):
    gp = build_gait(robot, gait, "soft", 0.4, 0.01, SMALL)
    nlp = gp.nlp
    # the key postures put the feet and the four-bar loops exactly where the start asks
    # (position rows; the interpolated velocities are not made consistent)
    x0 = nlp.value(nlp.guess, gp.phases[0], Block.X)[0]
    bc = gp.phases[0].start_constraints[0]
    residual = np.array(bc.function(x0, np.zeros(3))).ravel() - np.asarray(bc.lower).ravel()
    n_pos = 7 if gait == "walk" else 1
    np.testing.assert_allclose(residual[:n_pos], 0.0, atol=1e-8)
    Z = gp.problem.periodicity.projection
    # Z is orthonormal and drops exactly the invariant directions that hold at both ends:
    # walking: stance foot (z, pitch, 3 velocities) + 2 loops x (2 positions + 2 velocities);
    # running: the loops only.
    dropped = 13 if gait == "walk" else 8
    nx = gp.actuation_model.nx
    assert Z.shape == (nx - 1, nx - 1 - dropped)
    np.testing.assert_allclose(Z.T @ Z, np.eye(Z.shape[1]), atol=1e-10)
    # the state permutation is an involution that swaps the legs
    P = gp.state_permutation
    np.testing.assert_allclose(P @ P, np.eye(nx))
    # k is a decision variable with the tied left/right layout (3 pairs)
    assert nlp.variables(gp.problem.parameters[0], Block.PARAMETER).size == 3


def test_spring_mode_frequency_matches_linearised_dynamics(robot):
    """omega_max of the gravity-free eigenproblem = the fastest eigenvalue of the numeric flight
    dynamics (numeric Pinocchio, loops at acceleration level) linearised about rest, stiff k."""
    from biped_opt.gaits.builder import spring_mode_frequency
    from biped_opt.gaits.verify import NumericPhaseDynamics

    gp = build_gait(robot, "run", "soft", 0.4, 0.01, SMALL)
    rng = np.random.default_rng(3)
    for _ in range(3):
        kp = rng.uniform(50.0, 200.0, size=3)  # stiff: gravity is a small perturbation
        k_joint = np.asarray(gp.actuation_model.parameter_map) @ kp
        dyn = NumericPhaseDynamics(gp, (), kp)
        q = robot.q_reference()
        nq, na = robot.model.nq, len(robot.actuated_joints)
        chi = q[[robot.joint_v_index(j) for j in robot.actuated_joints]]
        x = np.concatenate([q, chi, np.zeros(robot.model.nv + na)])
        u = np.zeros(na)
        A = np.zeros((x.size, x.size))
        for i in range(x.size):
            e = np.zeros(x.size)
            e[i] = 1e-6
            A[:, i] = (dyn.xdot(x + e, u)[0] - dyn.xdot(x - e, u)[0]) / 2e-6
        fastest = np.max(np.abs(np.linalg.eigvals(A)))
        assert nq == robot.model.nv  # planar base: q and v have the same layout
        assert spring_mode_frequency(robot, k_joint) == pytest.approx(fastest, rel=1e-2)
        # omega^2 is homogeneous of degree one in k
        assert spring_mode_frequency(robot, 4 * k_joint) == pytest.approx(
            2 * spring_mode_frequency(robot, k_joint), rel=1e-9
        )


@pytest.mark.parametrize("degree", [3, 5])
def test_stiffness_bound_keeps_spring_modes_resolved(robot, degree):
    """The k cap puts the fastest spring mode at the scheme's resolved step on the guess mesh."""
    from biped_opt.gaits.builder import spring_mode_frequency
    from biped_opt.ocp import DirectCollocation

    for intervals in [(8, 4), (32, 8)]:
        opts = GaitOptions(
            intervals=intervals, degree=degree, stiffness_bounds=(1e-3, 1e6), backend="builtin"
        )
        gp = build_gait(robot, "walk", "soft", 0.4, 0.01, opts)
        k_max = gp.problem.parameters[0].arrays()[1]
        T = gp.stride.half_period
        t1 = opts.first_fraction(gp.schedule) * T
        h = max(t1 / intervals[0], (T - t1) / intervals[1])
        k_joint = np.asarray(gp.actuation_model.parameter_map) @ k_max
        step = DirectCollocation(degree).resolved_step(opts.resolution)
        assert spring_mode_frequency(robot, k_joint) * h == pytest.approx(step, rel=1e-9)


def test_rigid_walk_converges_and_verifies(rigid_walk):
    r = rigid_walk
    assert r.success, (r.status, r.meta["ipopt_status"])
    assert r.meta["stiffness"] is None
    assert 0.0 < r.cot < 5.0
    assert 0.0 < r.meta["switch_time"] < r.half_period
    assert r.meta["max_constraint_violation"] < 1e-6
    v = r.meta["verification"]
    assert v["resim_drift_local"] < 1e-3
    assert v["impact_state_error"] < 1e-6
    # the half cycle ends where the symmetric image of its start is (periodicity, eq. (6))
    t = np.array([0.0, r.half_period])
    s = r.sample(t)
    P = np.array(r.meta["permutation_q"])
    q0, qT = s["q"][0], s["q"][1]
    np.testing.assert_allclose((P @ qT)[1:], q0[1:], atol=1e-6)
    assert qT[0] - q0[0] == pytest.approx(r.meta["step_length"], abs=1e-6)


def test_equality_jacobian_has_full_row_rank_at_a_solved_walk(robot, rigid_walk):
    """LICQ at the optimum: no redundant equality (periodicity projected by Z, eq. (10))."""
    gp = build_gait(robot, "walk", "rigid", 0.4, 0.01, SMALL)
    J = gp.nlp.equality_jacobian(rigid_walk.solution.w)
    assert J.shape[0] < J.shape[1]
    sv = np.linalg.svd(J, compute_uv=False)
    assert sv[-1] > 1e-10 * sv[0]
    assert np.linalg.matrix_rank(J) == J.shape[0]


def test_result_round_trip(rigid_walk, tmp_path):
    rigid_walk.save(tmp_path / "res")
    back = GaitResult.load(tmp_path / "res")
    for key in REQUIRED_KEYS:
        assert back.meta[key] == rigid_walk.meta[key]
    t = np.linspace(0.0, rigid_walk.half_period, 17)
    np.testing.assert_allclose(back.sample(t)["x"], rigid_walk.sample(t)["x"])
    np.testing.assert_allclose(back.sample(t)["u"], rigid_walk.sample(t)["u"])


def test_result_load_errors(tmp_path):
    with pytest.raises(ResultFileError, match="result.json"):
        GaitResult.load(tmp_path)
    (tmp_path / "result.json").write_text("{not json")
    (tmp_path / "result.npz").write_bytes(b"")
    with pytest.raises(ResultFileError, match="not valid JSON"):
        GaitResult.load(tmp_path)


def test_warm_start_from_neighbour_is_cheaper(robot, rigid_walk):
    near = solve_gait(
        robot, GaitRequest("walk", "rigid", 0.42, 0.01), SMALL, warm_start=rigid_walk, verify=False
    )
    assert near.success
    assert near.meta["iterations"] < rigid_walk.meta["iterations"]


def test_solve_and_play_commands(tmp_path):
    out = tmp_path / "walk"
    code = main(
        [
            "solve",
            "--actuation",
            "rigid",
            "--intervals",
            "10",
            "4",
            "--backend",
            "builtin",
            "--out",
            str(out),
        ]
    )
    assert code == 0
    meta = json.loads((out / "result.json").read_text())
    for key in REQUIRED_KEYS:
        assert key in meta
    assert meta["status"] == "optimal" or meta["status"] == "acceptable"
    assert meta["gait"] == "walk" and meta["actuation"] == "rigid"
    html = tmp_path / "walk.html"
    assert main(["play", str(out), "--html", str(html)]) == 0
    assert html.stat().st_size > 10_000


def test_solve_command_reports_bad_input(capsys):
    assert main(["solve", "--speed", "-1"]) == 2
    assert "speed" in capsys.readouterr().err


def test_custom_point_foot_urdf_walks(tmp_path):
    """A robot that is not SoftLegs (point feet, no left/right names) solves a walking gait."""
    from pathlib import Path

    urdf = Path(__file__).parent / "data" / "pointfoot_biped.urdf"
    out = tmp_path / "custom"
    args = [
        "solve",
        "--robot",
        str(urdf),
        "--foot",
        "left=foot_a",
        "--foot",
        "right=foot_b",
        "--pair",
        "hip_a:hip_b",
        "--pair",
        "knee_a:knee_b",
        "--actuation",
        "rigid",
        "--backend",
        "builtin",
        "--out",
        str(out),
    ]
    assert main(args) == 0
    back = GaitResult.load(out)
    assert back.success
    assert back.meta["robot"] == "pointfoot_biped"
    assert back.meta["verification"]["resim_drift_local"] < 1e-2
    assert back.meta["phases"][1]["contacts"] == ["left", "right"]


def test_failed_adaptive_stage_is_retried_with_fatrop_then_monotone(robot, rigid_walk, monkeypatch):
    """A stage whose adaptive-barrier attempt fails (here: capped at 3 iterations) is solved
    again from the same start with fatrop (here capped at 3 iterations; on this coarse mesh it
    does not return and is killed at its time limit, shortened here) and then with the monotone
    strategy, and the result equals the plain solve's optimum."""
    import biped_opt.gaits.solve as gsolve
    import biped_opt.ocp.fatrop_solve as fsolve

    monkeypatch.setattr(gsolve, "ADAPTIVE_ATTEMPT_ITERATIONS", 3)
    monkeypatch.setattr(gsolve, "FATROP_ATTEMPT_ITERATIONS", 3)
    monkeypatch.setattr(fsolve, "TIMEOUT_BASE_S", 5.0)
    gp = build_gait(robot, "walk", "rigid", 0.4, 0.01, SMALL)
    stages: list[dict] = []
    sol = gsolve.staged_solve(gp, gsolve.DEFAULT_SOLVER, stages=stages)
    assert stages[0]["status"] == "max_iter" and stages[0]["iterations"] == 3
    assert stages[1]["stage"] == "fixed durations (fatrop)"
    assert stages[1]["status"] in ("max_iter", "max_time")
    assert stages[2]["stage"] == "fixed durations (monotone retry)"
    assert stages[2]["status"] in ("optimal", "acceptable")
    assert sol.success
    assert sol.cost == pytest.approx(rigid_walk.meta["cot"], rel=1e-3)


def test_fatrop_attempt_ends_a_stage_it_solves(robot, monkeypatch):
    """When the adaptive attempt fails and fatrop converges (the default mesh), no monotone
    retry follows and the gait is the plain solve's optimum."""
    import biped_opt.gaits.solve as gsolve

    gp = build_gait(robot, "walk", "rigid", 0.4, 0.01)
    plain = gsolve.staged_solve(gp, gsolve.DEFAULT_SOLVER, stages=[])
    monkeypatch.setattr(gsolve, "ADAPTIVE_ATTEMPT_ITERATIONS", 3)
    stages: list[dict] = []
    sol = gsolve.staged_solve(gp, gsolve.DEFAULT_SOLVER, stages=stages)
    assert stages[1]["stage"] == "fixed durations (fatrop)"
    assert stages[1]["status"] == "optimal"
    assert stages[2]["stage"] != "fixed durations (monotone retry)"
    assert sol.success and plain.success
    assert sol.cost == pytest.approx(plain.cost, rel=1e-4)


def test_retry_options_are_monotone_with_the_dual_infeasibility_step():
    import biped_opt.gaits.solve as gsolve

    first, retry = gsolve.stage_solver_options(gsolve.DEFAULT_SOLVER)
    assert first.mu_strategy == "adaptive"
    assert first.max_iter == gsolve.ADAPTIVE_ATTEMPT_ITERATIONS
    assert retry.mu_strategy == "monotone" and retry.alpha_for_y == "safer-min-dual-infeas"
    assert retry.max_iter == gsolve.DEFAULT_SOLVER.max_iter
    assert retry.ipopt(False)["alpha_for_y"] == "safer-min-dual-infeas"
    # a monotone solver has no retry
    assert gsolve.stage_solver_options(retry) == (retry, None)


def test_failed_switch_step_is_retried_then_ends_the_search(robot, monkeypatch):
    """A switching-time step that fails with the first options is retried with fatrop and
    the monotone options; when all fail (here: capped at 2 iterations) the search stops and the
    best solution so far (the fixed-duration stage's) is returned."""
    import biped_opt.gaits.solve as gsolve

    monkeypatch.setattr(gsolve, "SWITCH_STEP_ITERATIONS", 2)
    gp = build_gait(robot, "walk", "rigid", 0.4, 0.01, SMALL)
    stages: list[dict] = []
    sol = gsolve.staged_solve(gp, gsolve.DEFAULT_SOLVER, stages=stages)
    steps = [st for st in stages if st["stage"] == "switch time step"]
    assert [(st["status"], st["iterations"]) for st in steps] == [("max_iter", 2)] * 3
    assert steps[0]["switch_time"] == steps[1]["switch_time"] == steps[2]["switch_time"]
    assert sol.success and sol.cost == pytest.approx(stages[0]["cost"], rel=1e-12)
    assert stages[-1]["switch_time"] == pytest.approx(
        float(sol.w[gp.nlp.phase_layout(gp.phases[0]).duration.indices[0]])
    )
