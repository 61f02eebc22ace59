"""Mechanical work and CoT, active bounds, verdict, progress lines."""

from __future__ import annotations

import io

import casadi as ca
import numpy as np
import pytest

from biped_opt.gaits.metrics import (
    DRIFT_LIMIT,
    EXIT_ACCEPTABLE,
    EXIT_UNVERIFIED,
    gait_verdict,
    phase_power,
    work,
)
from biped_opt.ocp import (
    BoundaryConstraint,
    DirectCollocation,
    Phase,
    Problem,
    Scheme,
    SolverOptions,
    solve,
    transcribe,
)
from biped_opt.ocp.progress import ProgressPrinter, reporting


def test_work_of_a_sine_power():
    """u = 2 N m, omega = sin t over one period: W+ = 2 * 2 = 4 J, |W| = 8 J."""
    n = 4000
    t = (np.arange(n) + 0.5) * (2 * np.pi / n)
    positive, absolute = work(np.full(n, 2 * np.pi / n), (2.0 * np.sin(t))[:, None])
    assert positive == pytest.approx(4.0, rel=1e-6)
    assert absolute == pytest.approx(8.0, rel=1e-6)
    # per actuator: one joint's negative work does not cancel another's positive work
    p2 = np.stack([np.ones(10), -np.ones(10)], axis=1)
    assert work(np.full(10, 0.1), p2) == (pytest.approx(1.0), pytest.approx(2.0))


def _double_integrator_solution(n: int = 40):
    """min int u^2, rest to rest over 1 m in 1 s (unit mass): u = 6 - 12 t, v = 6 t - 6 t^2."""
    x, xd, u = ca.SX.sym("x", 2), ca.SX.sym("xd", 2), ca.SX.sym("u")
    z, p = ca.SX.sym("z", 0), ca.SX.sym("p", 0)
    F = ca.Function("F", [x, xd, z, u, p], [xd - ca.vertcat(x[1], u)])
    L = ca.Function("L", [x, u, z, p], [ca.sumsqr(u)])
    fix = [
        BoundaryConstraint("fix", ca.Function("b", [x, p], [x]), v, v)
        for v in ([0.0, 0.0], [1.0, 0.0])
    ]
    ph = Phase(
        "move",
        F,
        intervals=n,
        duration=1.0,
        cost=L,
        start_constraints=[fix[0]],
        end_constraints=[fix[1]],
    )
    nlp = transcribe(Problem([ph]), DirectCollocation(3, Scheme.RADAU))
    return nlp, ph, solve(nlp, SolverOptions(tol=1e-10, constr_viol_tol=1e-10))


def test_positive_work_of_the_double_integrator_is_its_peak_kinetic_energy():
    """The force accelerates the unit mass to v(0.5) = 1.5 m/s and then brakes it: positive
    work = peak kinetic energy 1.125 J, absolute work twice that."""
    _, _, sol = _double_integrator_solution()
    dt, power = phase_power(sol.phase("move"), [1], samples_per_interval=16)
    assert dt.sum() == pytest.approx(1.0)
    positive, absolute = work(dt, power)
    assert positive == pytest.approx(1.125, rel=5e-3)  # piecewise-constant u: O(h^2)
    assert absolute == pytest.approx(2.25, rel=5e-3)


def test_progress_lines_follow_ipopt_iterations_at_the_set_rate(capsys):
    nlp, _, _ = _double_integrator_solution(10)
    stream = io.StringIO()
    printer = ProgressPrinter(stream, interval=0.0)
    with reporting(printer):
        sol = solve(nlp, SolverOptions(tol=1e-10, mu_strategy="monotone"))
    lines = stream.getvalue().splitlines()
    assert sol.success and len(lines) == sol.iterations + 1  # iterations 0..n
    assert lines[0].split("]")[1].startswith(" stage 1 (cold, monotone) iteration    0")
    last = lines[-1]
    assert f"iteration {sol.iterations:4d}" in last
    assert float(last.split("objective ")[1].split()[0]) == pytest.approx(sol.cost, rel=1e-6)
    assert float(last.split("violation ")[1]) < 1e-8
    # outside `reporting` nothing is printed; a slow clock limits the rate
    capsys.readouterr()
    solve(nlp, SolverOptions(tol=1e-10))
    assert capsys.readouterr() == ("", "")
    quiet = io.StringIO()
    ticks = iter(np.arange(0.0, 100.0, 0.3))
    slow = ProgressPrinter(quiet, interval=1.0, clock=lambda: float(next(ticks)))
    for k in range(10):
        slow.iteration(k, 1.0, 0.0)
    assert len(quiet.getvalue().splitlines()) == 3  # t = 0.3 (first), 1.5, 2.7 of 0.3..3.0


def _meta(status="optimal", drift=1e-4, link=1e-3, **bounds):
    empty = {"states": [], "torques": [], "durations": {}, "stiffness": {}}
    return {
        "status": status,
        "mass": 10.0,
        "leg_length": 0.5,
        "active_bounds": {**empty, **bounds},
        "verification": {
            "resim_drift_local": drift,
            "phases": {"a": {"fine_defect_blocks": {"kinematic": 5.0, "link_dynamics": link}}},
        },
    }


def test_verdict_lines_and_exit_statuses():
    line, code = gait_verdict(_meta())
    assert code == 0 and line.startswith("optimal; verified (drift 1.0e-04 <= 0.01")
    assert "defect 2.0e-05 <= 0.1 m g l" in line and line.endswith("active bounds: none")
    assert gait_verdict(_meta("acceptable"))[1] == EXIT_ACCEPTABLE
    staged = _meta("acceptable")
    staged["stages"] = [{"status": s} for s in ("max_iter", "acceptable", "max_iter")]
    staged["stages"].append({"stage": "switch time result"})
    assert gait_verdict(staged)[0].startswith(
        "acceptable (IPOPT calls: 2 max_iter, 1 acceptable); verified"
    )
    line, code = gait_verdict(_meta(drift=10 * DRIFT_LIMIT))
    assert code == EXIT_UNVERIFIED and "NOT verified (drift 1.0e-01 > 0.01" in line
    assert gait_verdict(_meta(link=0.11 * 10 * 9.81 * 0.5))[1] == EXIT_UNVERIFIED
    assert gait_verdict(_meta(link=0.09 * 10 * 9.81 * 0.5))[1] == 0
    assert gait_verdict(_meta("max_iter"))[1] == 1
    gap = _meta()
    gap["verification"]["loop_gap"] = 1e-6
    assert "loop gap 1.0e-06 > 1e-08 m" in gait_verdict(gap)[0] and gait_verdict(gap)[1] == 4
    gap["verification"]["loop_gap"] = 0.0  # no loops: not shown
    assert "loop gap" not in gait_verdict(gap)[0] and gait_verdict(gap)[1] == 0

    def node(variable, side="upper", phase="single_support"):
        return {"phase": phase, "variable": variable, "side": side, "bound": 1.0, "nodes": 2}

    line, _ = gait_verdict(
        _meta(
            durations={"single_support": {"active": "upper"}, "double_support": {"active": None}},
            stiffness={"hip_a|hip_b": {"active": "upper"}, "knee_a|knee_b": {"active": None}},
            states=[node("v[knee_a]", "lower"), node("q[knee_b]"), node("v[knee_a]", "lower", "x")],
            torques=[node("u[hip_a]")],
        )
    )
    assert line.endswith(
        "switch time at its upper bound; stiffness hip_a|hip_b upper; velocity limits "
        "v[knee_a]; position limits q[knee_b]; torque limits u[hip_a]"
    )
    unchecked = _meta()
    del unchecked["verification"]
    assert gait_verdict(unchecked) == (
        "optimal; not verified (check skipped); active bounds: none",
        0,
    )
