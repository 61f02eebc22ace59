"""The wall-time budget of solver calls: IPOPT stops at its end, a call after it does not
start, budgets nest, bad values are refused, and a study case that spends its budget is
recorded ``max_time`` and solved again with ``--retry-failed``."""

from __future__ import annotations

import contextlib
import dataclasses
import io
import json
import math
import time

import pytest

from biped_opt.cli import main
from biped_opt.errors import SolverError
from biped_opt.ocp import SolverOptions, solve
from biped_opt.ocp.time_budget import deadline, remaining, time_budget
from biped_opt.study import Case
from biped_opt.study.gait_case import CaseSolver
from biped_opt.study.sweep import case_path
from biped_opt.vocabulary import Status
from tests.test_solver_cache import _rest_to_rest, optimum

OPTS = SolverOptions(tol=1e-10, constr_viol_tol=1e-10)
CASE = Case("walk", "rigid", 0.3, 0.01)


def test_without_a_budget_the_solve_is_unchanged():
    assert deadline() is None and remaining() is None
    sol = solve(_rest_to_rest(1.0, 1.0, 1.0, guess=0.7), OPTS)
    assert sol.status is Status.OPTIMAL
    assert sol.cost == pytest.approx(optimum(1.0, 1.0, 1.0), rel=1e-8)


def test_ipopt_stops_at_the_end_of_the_budget():
    nlp = _rest_to_rest(1.0, 1.0, 1.0, guess=0.7)
    solve(nlp, OPTS)  # the solver exists: the budget below times the iterations only
    with time_budget(1e-9):
        sol = solve(nlp, OPTS)
    # stopped by the iteration callback at the first iterate
    assert sol.status is Status.MAX_TIME and sol.iterations <= 1
    assert "time budget spent" in sol.return_status
    assert deadline() is None  # the budget ended with the block


@pytest.mark.parametrize("nlp_solver", ["ipopt", "fatrop"])
def test_a_call_after_the_end_of_the_budget_does_not_start(nlp_solver):
    nlp = _rest_to_rest(1.0, 1.0, 1.0, guess=0.7)
    with time_budget(1e-3):
        time.sleep(0.01)
        assert remaining() == 0.0
        t0 = time.perf_counter()
        sol = solve(nlp, dataclasses.replace(OPTS, nlp_solver=nlp_solver))
        assert time.perf_counter() - t0 < 0.5
    assert sol.status is Status.MAX_TIME and sol.iterations == 0


def test_budgets_nest_and_the_earlier_end_holds():
    with time_budget(100.0):
        outer = deadline()
        with time_budget(1000.0):
            assert deadline() == outer
        with time_budget(1.0):
            inner = deadline()
            assert inner < outer and 0 < remaining() <= 1.0
        with time_budget(None):
            assert deadline() == outer
        assert deadline() == outer
    assert deadline() is None


@pytest.mark.parametrize("bad", [0, -1.0, math.nan, math.inf, True, "10"])
def test_a_bad_budget_is_refused(bad):
    with pytest.raises(SolverError, match="positive number of seconds"), time_budget(bad):
        pass
    with pytest.raises(SolverError, match="positive number of seconds"):
        CaseSolver(time_limit=bad)


def _study(out, extra):
    args = ["study", "--out", str(out), "--gaits", "walk", "--actuations", "rigid"]
    args += ["--speeds", "0.3", "--clearances", "0.01", "--intervals", "10", "4"]
    args += ["--workers", "1", "--no-progress", "--no-refine", *extra]
    stdout, stderr = io.StringIO(), io.StringIO()
    with contextlib.redirect_stdout(stdout), contextlib.redirect_stderr(stderr):
        code = main(args)
    return code, stdout.getvalue() + stderr.getvalue()


def test_a_case_that_spends_its_budget_is_recorded_and_solved_again(tmp_path):
    code, text = _study(tmp_path, ["--case-time-limit", "1e-6"])
    assert code in (0, 1), text
    record = json.loads(case_path(tmp_path, CASE).read_text())
    assert record["status"] == Status.MAX_TIME.value
    assert record["solve_time_s"] < 60  # every attempt after the first returned at once
    code, text = _study(tmp_path, ["--retry-failed"])
    assert code == 0, text
    record = json.loads(case_path(tmp_path, CASE).read_text())
    assert record["status"] == Status.OPTIMAL.value


def test_the_cli_refuses_a_bad_limit(tmp_path, capsys):
    with pytest.raises(SystemExit) as exc:
        main(["study", "--out", str(tmp_path), "--case-time-limit", "0"])
    assert exc.value.code == 2
    assert "--case-time-limit: expected a positive number of seconds" in capsys.readouterr().err


def test_solve_with_a_spent_time_limit_writes_a_max_time_result(tmp_path):
    out = tmp_path / "gait"
    args = ["solve", "--gait", "walk", "--actuation", "rigid", "--intervals", "10", "4"]
    args += ["--time-limit", "0.001", "--out", str(out), "--quiet"]
    with contextlib.redirect_stdout(io.StringIO()):
        code = main(args)
    assert code == 1  # failed: not converged
    assert json.loads((out / "result.json").read_text())["status"] == Status.MAX_TIME.value
