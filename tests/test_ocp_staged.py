"""The staged strategy of :mod:`biped_opt.ocp.staged` on a small generic two-phase problem (no
robot): named blocks are fixed in the first stage and released after, the switching time is
optimised, and every bound is as before when the solve ends, also when it fails."""

from __future__ import annotations

import dataclasses

import casadi as ca
import numpy as np
import pytest

from biped_opt.errors import SolverError
from biped_opt.ocp import (
    BoundaryConstraint,
    Continuity,
    FreeDuration,
    Parameter,
    Phase,
    Problem,
    SolverOptions,
    transcribe,
)
from biped_opt.ocp import stage_attempts as ocp_attempts
from biped_opt.ocp import staged as ocp_staged

OPTS = SolverOptions(tol=1e-10, constr_viol_tol=1e-10)


def _two_phase_nlp():
    """Move a double integrator from rest at 0 to rest at the parameter ``target`` in a total
    time of 2 s over two phases of free duration; cost: int u^2 (first phase weighted 4x)
    plus (target - 1)^2."""
    x, xd = ca.SX.sym("x", 2), ca.SX.sym("xd", 2)
    z, u, p = ca.SX.sym("z", 0), ca.SX.sym("u", 1), ca.SX.sym("p", 1)
    f = ca.Function("F", [x, xd, z, u, p], [xd - ca.vertcat(x[1], u)])

    def cost(w):
        return ca.Function("L", [x, u, z, p], [w * ca.sumsqr(u) + 0.5 * (p - 1.0) ** 2])

    start = BoundaryConstraint("rest", ca.Function("b", [x, p], [x]), [0, 0], [0, 0])
    end = BoundaryConstraint("goal", ca.Function("e", [x, p], [x - ca.vertcat(p, 0)]))
    one = Phase("one", f, intervals=6, duration=FreeDuration(0.3, 1.7, 1.0), cost=cost(4.0),
                start_constraints=[start])  # fmt: skip
    two = Phase("two", f, intervals=6, duration=FreeDuration(0.3, 1.7, 1.0), cost=cost(1.0),
                end_constraints=[end])  # fmt: skip
    target = Parameter("target", lower=0.5, upper=2.0, guess=1.5)
    problem = Problem([one, two], [Continuity(one, two)], [target], total_duration=2.0)
    return transcribe(problem)


def test_fixed_blocks_are_released_and_the_bounds_restored(monkeypatch):
    nlp = _two_phase_nlp()
    lbx, ubx = nlp.lbx.copy(), nlp.ubx.copy()
    k = nlp.parameter_block("target").indices
    d = [nlp.duration_block(name).indices[0] for name in ("one", "two")]
    seen = []
    real = ocp_attempts.solve

    def spy(nlp_, *args, **kwargs):
        seen.append((nlp_.lbx[k].item(), nlp_.ubx[k].item(), nlp_.lbx[d].copy(), nlp_.ubx[d]))
        return real(nlp_, *args, **kwargs)

    monkeypatch.setattr(ocp_attempts, "solve", spy)
    stages: list[dict] = []
    sol = ocp_staged.staged_solve(nlp, OPTS, fix_parameters=("target",), stages=stages)
    names = [st["stage"] for st in stages]
    assert names[:2] == ["fixed durations and target", "target released"]
    assert names[-1] == "switch time result" and "switch time step" in names
    # first stage: target and durations fixed at the guess; then target free, durations fixed
    assert seen[0][0] == seen[0][1] == 1.5
    assert np.array_equal(seen[0][2], seen[0][3])
    assert seen[1][:2] == (0.5, 2.0) and np.array_equal(seen[1][2], seen[1][3])
    assert sol.success
    assert 0.5 - 1e-8 <= sol.parameters["target"][0] < 1.4  # released: moved off its guess
    assert sol.iterations == sum(st["iterations"] for st in stages[:-1])
    # the heavier first phase gets the shorter time: the search moved t_s from 1 s down
    assert sol.durations["one"] < 0.95
    assert np.array_equal(nlp.lbx, lbx) and np.array_equal(nlp.ubx, ubx)


def test_a_trust_ratio_bounds_the_parameters_of_the_first_stage(monkeypatch):
    nlp = _two_phase_nlp()
    lbx, ubx = nlp.lbx.copy(), nlp.ubx.copy()
    k = nlp.parameter_block("target").indices
    seen = []
    real = ocp_attempts.solve

    def spy(nlp_, *args, **kwargs):
        seen.append((nlp_.lbx[k].item(), nlp_.ubx[k].item()))
        return real(nlp_, *args, **kwargs)

    monkeypatch.setattr(ocp_attempts, "solve", spy)
    stages: list[dict] = []
    sol = ocp_staged.staged_solve(
        nlp, OPTS, fix_parameters=("target",), stages=stages, parameter_trust=1.2
    )
    assert [st["stage"] for st in stages[:2]] == [
        "fixed durations and target within x1.2",
        "target released",
    ]
    # first stage: 1.5 / 1.2 <= target <= min(1.5 * 1.2, its upper bound 2); then released
    assert seen[0] == pytest.approx((1.25, 1.8)) and seen[1] == (0.5, 2.0)
    first = stages[0]
    assert first["status"] == "optimal" and first["cost"] > stages[1]["cost"]
    full = ocp_staged.staged_solve(nlp, OPTS, fix_parameters=("target",))
    assert sol.parameters["target"][0] == pytest.approx(full.parameters["target"][0], abs=1e-6)
    assert sol.cost == pytest.approx(full.cost, rel=1e-8)
    assert np.array_equal(nlp.lbx, lbx) and np.array_equal(nlp.ubx, ubx)
    with pytest.raises(SolverError, match="ratio > 1"):
        ocp_staged.staged_solve(nlp, OPTS, fix_parameters=("target",), parameter_trust=1.0)
    assert np.array_equal(nlp.lbx, lbx) and np.array_equal(nlp.ubx, ubx)


def test_bounds_are_restored_when_a_stage_raises(monkeypatch):
    nlp = _two_phase_nlp()
    lbx, ubx = nlp.lbx.copy(), nlp.ubx.copy()
    calls = []

    def failing(nlp_, *args, **kwargs):
        calls.append(nlp_.lbx.copy())
        raise RuntimeError("solver broke")

    monkeypatch.setattr(ocp_attempts, "solve", failing)
    with pytest.raises(RuntimeError, match="solver broke"):
        ocp_staged.staged_solve(nlp, OPTS, fix_parameters=("target",))
    assert len(calls) == 1 and not np.array_equal(calls[0], lbx)  # fixed while solving
    assert np.array_equal(nlp.lbx, lbx) and np.array_equal(nlp.ubx, ubx)


def test_fixed_context_and_named_blocks():
    nlp = _two_phase_nlp()
    target = nlp.parameter_block("target")
    before = nlp.bounds_of(target)
    with nlp.fixed({target: 1.2}):
        assert nlp.bounds_of(target) == (np.array([1.2]), np.array([1.2]))
    assert np.array_equal(nlp.bounds_of(target)[0], before[0])
    assert np.array_equal(nlp.bounds_of(target)[1], before[1])
    assert [b.owner for b in ocp_staged.switch_blocks(nlp)] == ["one", "two"]
    with pytest.raises(Exception, match="no variable block"):
        nlp.parameter_block("stiffness")


def test_stage_solver_options_retry_only_for_the_adaptive_strategy():
    adaptive = SolverOptions(mu_strategy="adaptive", max_iter=2000)
    settings = ocp_staged.StagedSettings(attempt_iterations=50)
    first, retry = ocp_staged.stage_solver_options(adaptive, settings)
    assert first.max_iter == 50 and retry.mu_strategy == "monotone"
    assert retry.alpha_for_y == settings.retry_alpha_for_y and retry.max_iter == 2000
    assert ocp_staged.stage_solver_options(OPTS) == (OPTS, None)


def test_the_stall_rule_applies_to_first_attempts_only():
    from biped_opt.ocp.stall import StallRule

    rule = StallRule(window=50)
    first, retry = ocp_staged.stage_solver_options(
        SolverOptions(mu_strategy="adaptive", stall=rule)
    )
    assert first.stall == rule and retry is not None and retry.stall is None
    only, none = ocp_staged.stage_solver_options(SolverOptions(mu_strategy="monotone", stall=rule))
    assert none is None and only.stall is None


def test_stage_attempts_put_fatrop_between_the_adaptive_attempt_and_the_retry():
    from biped_opt.ocp.stall import StallRule

    adaptive = SolverOptions(mu_strategy="adaptive", max_iter=2000, stall=StallRule())
    settings = ocp_staged.StagedSettings(attempt_iterations=50, fatrop_iterations=70)
    attempts = ocp_staged.stage_attempts(adaptive, settings)
    assert [suffix for suffix, _ in attempts] == ["", " (fatrop)", " (monotone retry)"]
    fatrop = attempts[1][1]
    assert fatrop.nlp_solver == "fatrop" and fatrop.max_iter == 70 and fatrop.stall is None
    assert attempts[0][1].nlp_solver == attempts[2][1].nlp_solver == "ipopt"
    no_fatrop = dataclasses.replace(settings, fatrop_iterations=0)
    assert [s for s, _ in ocp_staged.stage_attempts(adaptive, no_fatrop)] == [
        "",
        " (monotone retry)",
    ]
    assert ocp_staged.stage_attempts(OPTS) == [("", OPTS)]  # monotone: one attempt


@pytest.mark.parametrize("warm", [False, True])
def test_fatrop_first_begins_a_cold_solve_and_ipopt_the_warm_steps(monkeypatch, warm):
    """``first_solver="fatrop"``: a solve without a dual warm start tries fatrop first, the stage
    after it begins with what solved the stage before, and the switching-time steps begin with
    IPOPT; a warm-started solve begins with IPOPT.  (The spy solves every call with IPOPT: the
    order of the attempts is what is tested.)"""
    nlp = _two_phase_nlp()
    adaptive = dataclasses.replace(OPTS, mu_strategy="adaptive")
    calls: list[tuple[str, str]] = []
    real = ocp_attempts.solve

    def spy(nlp_, opts, *args, **kwargs):
        calls.append(opts.nlp_solver)
        return real(nlp_, dataclasses.replace(opts, nlp_solver="ipopt"), *args, **kwargs)

    settings = ocp_staged.StagedSettings(first_solver="fatrop")
    start = ocp_staged.staged_solve(nlp, adaptive) if warm else None
    monkeypatch.setattr(ocp_attempts, "solve", spy)
    stages: list[dict] = []
    sol = ocp_staged.staged_solve(
        nlp, adaptive, warm_start=start, fix_parameters=("target",), stages=stages,
        settings=settings,
    )  # fmt: skip
    assert sol.success
    names = [st["stage"] for st in stages]
    solves = [n for n in names if n != "switch time result"]  # one record per call
    steps = [c for c, n in zip(calls, solves, strict=True) if n == "switch time step"]
    assert steps and set(steps) == {"ipopt"}
    if warm:
        assert calls[:2] == ["ipopt", "ipopt"]
        assert names[:2] == ["fixed durations and target", "target released"]
    else:
        assert calls[:2] == ["fatrop", "fatrop"]
        assert names[:2] == ["fixed durations and target (fatrop)", "target released (fatrop)"]
    default = ocp_staged.stage_attempts(adaptive, settings)
    assert [s for s, _ in default] == ["", " (fatrop)", " (monotone retry)"]
    first = ocp_staged.stage_attempts(adaptive, settings, fatrop_first=True)
    assert [s for s, _ in first] == [" (fatrop)", "", " (monotone retry)"]


@pytest.mark.parametrize("warm", [False, True])
def test_warm_started_attempts_take_the_warm_stall_rule(monkeypatch, warm):
    """``StagedSettings.warm_stall`` replaces the stall rule of the attempts started from a
    dual warm start (the first stage of a warm solve, the released stage, the switching-time
    steps); a cold first stage keeps the solver's own rule, and attempts without a rule (the
    monotone retry, fatrop) get none."""
    from biped_opt.ocp.stall import StallRule

    own, short = StallRule(window=150), StallRule(window=7)
    adaptive = dataclasses.replace(OPTS, mu_strategy="adaptive", stall=own)
    nlp = _two_phase_nlp()
    start = ocp_staged.staged_solve(nlp, adaptive) if warm else None
    seen: list[tuple[bool, StallRule | None]] = []
    real = ocp_attempts.solve

    def spy(nlp_, opts, *args, **kwargs):
        seen.append((kwargs.get("warm_start") is not None, opts.stall))
        return real(nlp_, opts, *args, **kwargs)

    monkeypatch.setattr(ocp_attempts, "solve", spy)
    settings = ocp_staged.StagedSettings(warm_stall=short)
    sol = ocp_staged.staged_solve(
        nlp, adaptive, warm_start=start, fix_parameters=("target",), settings=settings
    )
    assert sol.success and len(seen) >= 2
    assert seen[0] == (warm, short if warm else own)  # the first stage
    assert all(rule == short for is_warm, rule in seen if is_warm)  # every warm call
    assert ocp_staged.StagedSettings().warm_stall is None  # the generic default: own rule


def test_fatrop_attempts_from_a_solution_take_the_solution_start(monkeypatch):
    """``StagedSettings.fatrop_solution_start`` sets the bound push and barrier of the fatrop
    attempts that start from a solution (the released stage, the switching-time steps, a first
    stage started with ``start_push``); fatrop from the problem's guess keeps the solver's, and
    IPOPT attempts are unchanged.  fatrop_options passes the push on as fatrop's own."""
    from biped_opt.ocp.fatrop_solve import fatrop_options

    nlp = _two_phase_nlp()
    adaptive = dataclasses.replace(OPTS, mu_strategy="adaptive")
    seen: list[tuple[str, float | None, float]] = []
    real = ocp_attempts.solve

    def spy(nlp_, opts, *args, **kwargs):
        seen.append((opts.nlp_solver, opts.bound_push, opts.mu_init))
        return real(nlp_, dataclasses.replace(opts, nlp_solver="ipopt"), *args, **kwargs)

    monkeypatch.setattr(ocp_attempts, "solve", spy)
    start = (1e-8, 1e-4)
    settings = ocp_staged.StagedSettings(first_solver="fatrop", fatrop_solution_start=start)
    cold = ocp_staged.staged_solve(nlp, adaptive, fix_parameters=("target",), settings=settings)
    assert cold.success
    assert seen[0] == ("fatrop", None, adaptive.mu_init)  # from the guess
    assert seen[1] == ("fatrop", *start)  # the released stage, from the first one's solution
    seen.clear()
    primal = ocp_staged.staged_solve(
        nlp, adaptive, initial_guess=cold, settings=settings, start_push=1e-6
    )
    assert primal.success and seen[0] == ("fatrop", *start)
    assert all((push, mu) == start for s, push, mu in seen if s == "fatrop")
    ipopt = [(push, mu) for s, push, mu in seen if s == "ipopt"]  # the switching-time steps
    assert ipopt and set(ipopt) == {(None, adaptive.mu_init)}
    pushed = fatrop_options(dataclasses.replace(adaptive, bound_push=1e-8))
    assert pushed["bound_push"] == pushed["bound_frac"] == 1e-8
    assert "bound_push" not in fatrop_options(adaptive)


def test_a_released_stage_that_fails_is_followed_by_the_parameter_search(monkeypatch):
    """``StagedSettings.parameter_steps``: when the released stage does not end optimal, the
    fixed parameter and the switching time are searched through inner solves with both fixed;
    the search ends optimal at the optimum of a direct solve with everything free (the target
    on its lower bound, the switching time on the lower end of its range: J*(t_s) is concave)."""
    from biped_opt.ocp.solver import solve
    from biped_opt.vocabulary import Status

    nlp = _two_phase_nlp()
    reference = solve(nlp, OPTS)
    assert reference.status is Status.OPTIMAL
    real = ocp_attempts.solve
    count = {"n": 0}

    def released_fails(nlp_, opts, *args, **kwargs):
        count["n"] += 1
        sol = real(nlp_, opts, *args, **kwargs)
        return dataclasses.replace(sol, status=Status.MAX_ITER) if count["n"] == 2 else sol

    monkeypatch.setattr(ocp_attempts, "solve", released_fails)
    stages: list[dict] = []
    settings = ocp_staged.StagedSettings(parameter_steps=40)
    sol = ocp_staged.staged_solve(
        nlp, OPTS, fix_parameters=("target",), stages=stages, settings=settings
    )
    result = [st for st in stages if st["stage"] == "target search result"]
    assert result and result[0]["converged"] and result[0]["projected_gradient"] <= OPTS.tol
    assert sol.status is Status.OPTIMAL
    assert abs(sol.cost - reference.cost) <= 1e-6 * abs(reference.cost)
    blk = nlp.parameter_block("target")
    np.testing.assert_allclose(sol.w[blk.indices], reference.w[blk.indices], rtol=1e-6)
    d0 = int(ocp_staged.switch_blocks(nlp)[0].indices[0])
    assert abs(sol.w[d0] - reference.w[d0]) <= 1e-6
    assert stages[-1]["stage"] == "switch time result"
    # without a budget the failed released stage is the result
    count["n"] = 0
    off = ocp_staged.staged_solve(nlp, OPTS, fix_parameters=("target",))
    assert off.status is Status.MAX_ITER


def test_inner_solves_of_the_search_go_on_past_an_acceptable_attempt(monkeypatch):
    """An inner solve of the search must end optimal (its multipliers give the gradient): an
    attempt that ends acceptable is followed by the next one; with ``first_solver="fatrop"``
    every inner solve tries fatrop first.  (The spy solves every call with IPOPT and reports
    each fatrop attempt after the released stage as acceptable.)"""
    from biped_opt.ocp.solver import solve
    from biped_opt.vocabulary import Status

    nlp = _two_phase_nlp()
    reference = solve(nlp, OPTS)
    adaptive = dataclasses.replace(OPTS, mu_strategy="adaptive")
    real = ocp_attempts.solve
    count = {"n": 0}

    def spy(nlp_, opts, *args, **kwargs):
        count["n"] += 1
        sol = real(nlp_, dataclasses.replace(opts, nlp_solver="ipopt"), *args, **kwargs)
        if 2 <= count["n"] <= 4:  # the released stage's three attempts
            return dataclasses.replace(sol, status=Status.MAX_ITER)
        if count["n"] > 4 and opts.nlp_solver == "fatrop":
            return dataclasses.replace(sol, status=Status.ACCEPTABLE)
        return sol

    monkeypatch.setattr(ocp_attempts, "solve", spy)
    stages: list[dict] = []
    settings = ocp_staged.StagedSettings(first_solver="fatrop", parameter_steps=40)
    sol = ocp_staged.staged_solve(
        nlp, adaptive, fix_parameters=("target",), stages=stages, settings=settings
    )
    steps = [st for st in stages if st["stage"].startswith("target step")]
    assert len(steps) >= 4
    for first, second in zip(steps[::2], steps[1::2], strict=True):
        assert (first["stage"], first["status"]) == ("target step (fatrop)", "acceptable")
        assert (second["stage"], second["status"]) == ("target step", "optimal")
    assert sol.status is Status.OPTIMAL
    assert abs(sol.cost - reference.cost) <= 1e-6 * abs(reference.cost)
