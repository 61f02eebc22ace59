"""A solve that IPOPT ends before its first iteration reports 0 iterations and IPOPT's status."""

from __future__ import annotations

import casadi as ca

from biped_opt.ocp import (
    BoundaryConstraint,
    DirectCollocation,
    PathConstraint,
    Phase,
    Problem,
    SolverOptions,
    Status,
    solve,
    transcribe,
)


def test_too_few_degrees_of_freedom_reports_zero_iterations():
    """A double integrator whose state and control are all pinned to 0 by equality path
    constraints: more equality constraints than variables, which IPOPT refuses before
    iterating (it leaves its iteration counter unset then)."""
    x, xd, z, u, p = (
        ca.SX.sym(n, k) for n, k in (("x", 2), ("xd", 2), ("z", 0), ("u", 1), ("p", 0))
    )
    F = ca.Function("F", [x, xd, z, u, p], [xd - ca.vertcat(x[1], u)])
    xs, ps = ca.SX.sym("x", 2), ca.SX.sym("p", 0)
    fix = ca.Function("b", [xs, ps], [xs])
    us, zs = ca.SX.sym("u", 1), ca.SX.sym("z", 0)
    pin = ca.Function("h", [xs, us, zs, ps], [ca.vertcat(xs, us)])
    phase = Phase(
        "move",
        F,
        intervals=4,
        duration=1.0,
        path_constraints=[PathConstraint("pin", pin, 0.0, 0.0)],
        start_constraints=[BoundaryConstraint("start", fix, [0, 0], [0, 0])],
        end_constraints=[BoundaryConstraint("end", fix, [1, 0], [1, 0])],
    )
    sol = solve(transcribe(Problem([phase]), DirectCollocation(2)), SolverOptions())
    assert sol.return_status == "Not_Enough_Degrees_Of_Freedom"
    assert sol.status is Status.FAILED and not sol.success
    assert sol.iterations == 0


def test_cli_degree_is_limited_to_the_tested_degrees(capsys):
    import pytest

    from biped_opt.cli import main

    with pytest.raises(SystemExit) as exit_info:
        main(["solve", "--degree", "9"])
    assert exit_info.value.code == 2
    assert "invalid choice: 9" in capsys.readouterr().err
