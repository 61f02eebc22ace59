"""The stage form of gait NLPs and the fatrop solve on it.

The stage form must be the same NLP: at seeded random points its rows are the original rows
(up to the sign of the dynamics rows) and the added rows vanish on copies; its Jacobian has the
block pattern a Riccati solver needs (rows local to a stage, dynamics rows with a +1 on one
next-stage state) and its Lagrangian Hessian is block diagonal over the stages.  IPOPT on it
reaches the original optimum, and so does fatrop.
"""

from __future__ import annotations

import dataclasses
import io

import casadi as ca
import numpy as np
import pytest

from biped_opt.errors import SolverError
from biped_opt.gaits.builder import GaitOptions, build_gait
from biped_opt.gaits.solve import DEFAULT_SOLVER
from biped_opt.model import load_robot
from biped_opt.ocp import SolverOptions, solve
from biped_opt.ocp.progress import LogLines, ProgressPrinter, reporting
from biped_opt.ocp.stage_form import stage_form
from biped_opt.ocp.staged import switch_blocks
from biped_opt.ocp.structured import element_derivatives, nlp_functions
from biped_opt.vocabulary import Status

SMALL = GaitOptions(intervals=(6, 3))


@pytest.fixture(scope="module")
def robot():
    return load_robot()


def _functions(elements, order, n_w, n_c, n_g):
    derivs = [element_derivatives(e, f"t{i}") for i, e in enumerate(elements)]
    return nlp_functions(derivs, order, n_w, n_c, n_g)


def _stage_of_columns(form) -> np.ndarray:
    stage = np.zeros(form.n_y, dtype=np.int64)
    start = 0
    for s, (nx, nu) in enumerate(zip(form.nx, form.nu, strict=True)):
        stage[start : start + nx + nu] = s
        start += nx + nu
    return stage


@pytest.mark.parametrize(("gait", "actuation"), [("walk", "soft"), ("run", "rigid")])
def test_stage_form_is_the_same_nlp(robot, gait, actuation) -> None:
    nlp = build_gait(robot, gait, actuation, 0.4, 0.01, SMALL).nlp
    form = stage_form(nlp)
    n_c = int(nlp.c.numel())
    orig = _functions(nlp.elements, nlp.element_order, nlp.n_w, n_c, nlp.n_g)
    staged = _functions(form.elements, form.order, form.n_y, n_c, form.n_g)
    rng = np.random.default_rng(3)
    w = nlp.guess + 0.1 * rng.standard_normal(nlp.n_w)
    y = form.y_from_w(w)
    assert np.array_equal(form.w_from_y(y), w)
    p0 = np.concatenate([nlp.c_value, np.ones(nlp.n_g)])
    ps = np.concatenate([nlp.c_value, np.ones(form.n_g)])
    f0, _ = orig.grad_f(w, p0)
    fs, _ = staged.grad_f(y, ps)
    assert float(fs) == pytest.approx(float(f0), rel=1e-12, abs=1e-14)
    g0 = np.asarray(orig.jac_g(w, p0)[0]).ravel()
    gs, jac = staged.jac_g(y, ps)
    gs = np.asarray(gs).ravel()
    kept = form.row_src >= 0
    assert np.allclose(gs[kept], form.sign[kept] * g0[form.row_src[kept]], rtol=1e-12, atol=1e-12)
    assert np.all(gs[~kept] == 0.0)  # identity dynamics and copy ties hold on copies
    assert sorted(form.row_src[kept].tolist()) == list(range(nlp.n_g))  # every row kept once
    # block pattern: each row lives in one stage; a dynamics row also has +1 on one state of
    # the next stage, and nothing else there
    col_stage = _stage_of_columns(form)
    dyn = form.dynamics_rows()
    row_stage = np.repeat(
        np.arange(len(form.nx)),
        [form.ng[s] + (form.nx[s + 1] if s + 1 < len(form.nx) else 0) for s in range(len(form.nx))],
    )
    jac = ca.DM(jac)
    jt = jac.sparsity().T
    ci, ri, nz = jt.colind(), jt.row(), np.asarray(jac.T.nonzeros())
    for r in range(form.n_g):
        cols = np.asarray(ri[ci[r] : ci[r + 1]])
        vals = nz[ci[r] : ci[r + 1]]
        here = col_stage[cols] == row_stage[r]
        if dyn[r]:
            nxt = cols[~here]
            assert nxt.size == 1 and col_stage[nxt[0]] == row_stage[r] + 1, r
            assert vals[~here][0] == 1.0
        else:
            assert np.all(here), r
    lam = rng.standard_normal(form.n_g)
    hess = ca.DM(staged.hess_lag(y, ps, 0.7, lam))
    hr, hc = hess.sparsity().get_triplet()
    assert np.array_equal(col_stage[np.asarray(hr)], col_stage[np.asarray(hc)])


def test_fatrop_reaches_the_ipopt_optimum(robot) -> None:
    """The rigid walk's fixed-duration stage on the default mesh (the total-duration row is
    then a constant, which the fatrop path releases): fatrop and IPOPT end optimal at the same
    cost."""
    nlp = build_gait(robot, "walk", "rigid", 0.4, 0.01).nlp
    values = {b: nlp.guess[b.indices] for b in switch_blocks(nlp)}
    stream = io.StringIO()
    with nlp.fixed(values):
        ref = solve(nlp, DEFAULT_SOLVER)
        with reporting(ProgressPrinter(stream, interval=0.0)):
            got = solve(nlp, dataclasses.replace(DEFAULT_SOLVER, nlp_solver="fatrop"))
    assert ref.status is Status.OPTIMAL
    assert got.status is Status.OPTIMAL, got.return_status
    # progress lines from fatrop's iteration log, one per line of it: 0, 1, ... (its log also
    # shows the converged point as one more line than the iterations reported)
    lines = stream.getvalue().splitlines()
    assert all("stage 1 (fatrop) iteration" in line for line in lines)
    numbers = [int(line.split("iteration")[1].split()[0]) for line in lines]
    assert numbers == list(range(len(lines)))
    assert got.iterations + 1 <= len(lines) <= got.iterations + 2
    assert got.cost == pytest.approx(ref.cost, rel=1e-5)
    assert got.max_constraint_violation <= 1e-7
    assert np.all(np.isfinite(got.lam_g)) and np.all(np.isfinite(got.lam_x))


def test_fatrop_solves_the_nlp_it_is_given_not_the_first_of_its_structure(robot) -> None:
    """Two rigid walks of one structure (0.4 and 0.3 m/s: the same expressions, other row bounds
    for the stride and the total duration).  fatrop's solver, made for the first, solves the
    second to IPOPT's optimum and satisfies the second's own rows (with the first's row bounds
    the fixed total-duration row is violated and the solve ends infeasible)."""
    first = build_gait(robot, "walk", "rigid", 0.4, 0.01).nlp
    nlp = build_gait(robot, "walk", "rigid", 0.3, 0.01).nlp
    assert nlp.structure_key() == first.structure_key()
    assert not np.array_equal(nlp.lbg, first.lbg)
    fatrop = dataclasses.replace(DEFAULT_SOLVER, nlp_solver="fatrop")
    with first.fixed({b: first.guess[b.indices] for b in switch_blocks(first)}):
        solve(first, fatrop)  # makes the structure's solver (one per structure and options)
    with nlp.fixed({b: nlp.guess[b.indices] for b in switch_blocks(nlp)}):
        ref = solve(nlp, DEFAULT_SOLVER)
        got = solve(nlp, fatrop)
    assert ref.status is Status.OPTIMAL
    assert got.status is Status.OPTIMAL, got.return_status
    assert got.cost == pytest.approx(ref.cost, rel=1e-5)
    g = np.asarray(ca.Function("g", [nlp.w, nlp.c], [nlp.g])(got.w, nlp.c_value)).ravel()
    assert np.max(np.maximum(nlp.lbg - g, g - nlp.ubg)) <= 1e-6


def test_fatrop_reports_a_violated_fixed_row_as_infeasible(robot) -> None:
    """Both durations fixed at values whose sum is not the total duration: the constant row
    cannot hold, and the solve says so without running."""
    nlp = build_gait(robot, "walk", "rigid", 0.4, 0.01, SMALL).nlp
    values = {b: 1.2 * nlp.guess[b.indices] for b in switch_blocks(nlp)}
    with nlp.fixed(values):
        got = solve(nlp, dataclasses.replace(DEFAULT_SOLVER, nlp_solver="fatrop"))
    assert got.status is Status.INFEASIBLE
    assert got.iterations == 0


@pytest.mark.parametrize(
    ("wall", "silence", "message"),
    [(5.0, 30.0, "killed after 5 s"), (None, 3.0, "killed after 3 s without an iteration")],
)
def test_a_fatrop_call_that_does_not_return_is_killed(
    robot, monkeypatch, wall, silence, message
) -> None:
    """On the rigid walk with (8, 4) intervals fatrop does not return from its first iteration;
    the call is killed at its time limit, or when its log falls silent, as ``max_time``."""
    import biped_opt.ocp.fatrop_solve as fsolve

    monkeypatch.setattr(fsolve, "SILENCE_S", silence)
    nlp = build_gait(robot, "walk", "rigid", 0.4, 0.01, GaitOptions(intervals=(8, 4))).nlp
    values = {b: nlp.guess[b.indices] for b in switch_blocks(nlp)}
    opts = dataclasses.replace(DEFAULT_SOLVER, nlp_solver="fatrop", max_wall_time=wall)
    with nlp.fixed(values):
        got = solve(nlp, opts)
    assert got.status in (Status.MAX_TIME, Status.OPTIMAL)  # killed, or a fatrop that returns
    if got.status is Status.MAX_TIME:
        assert message in got.return_status


def test_log_lines_read_an_iteration_table_in_chunks() -> None:
    log = (
        "This program contains Fatrop\niter    objective   inf_pr   inf_du lg(mu)\n"
        "   0  0.00000000e+00 3.18e+00 1.00e+00   -1.0\n   1  8.7685e-04 3.06e+00 4.9e+00"
        "   -1.0\n  12  6.0879e-02 2.24e-09 2.6e+02   -1.0\nTotal time 1.0 s\n"
    )
    stream = io.StringIO()
    with reporting(ProgressPrinter(stream, interval=0.0)) as printer:
        printer.start("fatrop")
        reader = LogLines()
        for i in range(0, len(log), 7):  # chunks that cut lines anywhere
            reader.feed(log[i : i + 7])
    lines = stream.getvalue().splitlines()
    assert [line.split("iteration")[1].split()[0] for line in lines] == ["0", "1", "12"]
    assert "objective 6.087900e-02  constraint violation 2.24e-09" in lines[-1]
    LogLines().feed(log)  # no printer: nothing happens


def test_unknown_nlp_solver_is_refused() -> None:
    with pytest.raises(SolverError, match="nlp_solver must be one of"):
        SolverOptions(nlp_solver="knitro")
    with pytest.raises(SolverError, match=r"first_solver must be one of \['ipopt', 'fatrop'\]"):
        SolverOptions(first_solver="knitro")


def test_gait_solves_start_running_with_fatrop_unless_told_otherwise() -> None:
    from biped_opt.gaits import solve as gait_solve
    from biped_opt.vocabulary import Gait

    assert gait_solve._settings(6, Gait.RUN).first_solver == "fatrop"
    assert gait_solve._settings(6, Gait.WALK).first_solver == "ipopt"
    assert gait_solve._settings(6, "hop").first_solver == "ipopt"  # a user's own schedule
    assert gait_solve._settings(6, Gait.RUN, "ipopt").first_solver == "ipopt"
    assert gait_solve._settings(6, Gait.WALK, "fatrop").first_solver == "fatrop"
    # warm-started attempts of gait solves stop after a shorter stall window than cold ones
    warm = gait_solve._settings(6, Gait.WALK).warm_stall
    assert warm == gait_solve.WARM_STALL and warm.window < gait_solve.DEFAULT_SOLVER.stall.window


def test_the_time_limit_follows_the_pace_of_the_log() -> None:
    """A fatrop call may run TIMEOUT_BASE_S + max_iter x 1 s, or, once its log shows slower
    iterations, max_iter x twice their pace; max_wall_time overrides both."""
    import biped_opt.ocp.fatrop_solve as fsolve

    opts = SolverOptions(max_iter=300)
    assert fsolve.time_limit(opts) == pytest.approx(fsolve.TIMEOUT_BASE_S + 300.0)
    assert fsolve.time_limit(opts, 0.2) == pytest.approx(fsolve.TIMEOUT_BASE_S + 300.0)
    assert fsolve.time_limit(opts, 3.0) == pytest.approx(fsolve.TIMEOUT_BASE_S + 1800.0)
    assert fsolve.time_limit(dataclasses.replace(opts, max_wall_time=7.0), 3.0) == 7.0
    ticks = iter([0.0, 3.0, 6.0, 9.0])
    log = LogLines(clock=lambda: next(ticks))
    assert log.pace() is None
    log.feed("   0  1.0e+00 1.0e+00\n   1  9.0e-01 5.0e-01\n")
    assert log.count == 2 and log.pace() == pytest.approx(3.0)
    log.feed("   2  8.0e-01 2.0e-01\nnot a line\n   3  7.0e-01 1.0e-01\n")
    assert log.count == 4 and log.pace() == pytest.approx(3.0)
