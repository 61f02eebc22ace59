"""Grid, results table and analysis of a study (no solving)."""

from __future__ import annotations

import math

import numpy as np
import pandas as pd
import pytest

from biped_opt.errors import ProblemDefinitionError
from biped_opt.study import Case, Table, build_grid, default_grid, summarize
from biped_opt.study.analysis import (
    best_cot,
    converged_speeds,
    max_walk_saving,
    rigid_to_soft_speed,
    walk_saving,
    walk_to_run_speed,
)
from biped_opt.study.crossing import transition_speed
from biped_opt.study.grid import chains, speed_range

# ---------------------------------------------------------------------------------- grid


def test_case_id_is_exact_and_stable():
    assert Case("walk", "soft", 0.4, 0.01).id == "walk-soft-v0.400-f0.010"
    assert Case("run", "rigid", 0.1 + 0.2, 0.0).id == "run-rigid-v0.300-f0.000"
    assert Case("run", "rigid", 0.4125, 0.03).id == "run-rigid-v0.4125-f0.030"
    assert Case("walk", "rigid", 0.5, 0.0, robot="my/robot.urdf").id.endswith("@my_robot.urdf")
    # Equal after quantisation -> equal cases, same id, same hash.
    assert Case("walk", "soft", 0.1 + 0.2, 0.0) == Case("walk", "soft", 0.3, 0.0)
    c = Case("walk", "soft", 0.35, 0.02)
    assert Case.from_dict(c.to_dict()) == c


@pytest.mark.parametrize(
    "args",
    [
        ("hop", "soft", 0.4, 0.0),
        ("walk", "stiff", 0.4, 0.0),
        ("walk", "soft", 0.0, 0.0),
        ("walk", "soft", 0.4, -0.01),
        ("walk", "soft", float("nan"), 0.0),
    ],
)
def test_case_rejects_invalid_values(args):
    with pytest.raises(ProblemDefinitionError):
        Case(*args)


def test_speed_range_has_no_drift():
    speeds = speed_range(0.1, 1.0, 0.05)
    assert len(speeds) == 19
    assert speeds[0] == 0.1 and speeds[-1] == 1.0
    assert speeds[6] == 0.4 and speeds[9] == 0.55
    np.testing.assert_allclose(np.diff(speeds), 0.05, atol=1e-12)


def test_paper_grid_and_quick_grid():
    grid = default_grid()
    assert len(grid) == (11 + 19) * 4 * 2
    assert len({c.id for c in grid}) == len(grid)
    walk = sorted({c.speed for c in grid if c.gait == "walk"})
    run = sorted({c.speed for c in grid if c.gait == "run"})
    assert walk == speed_range(0.1, 0.6, 0.05) and run == speed_range(0.1, 1.0, 0.05)
    assert sorted({c.clearance for c in grid}) == [0.0, 0.01, 0.02, 0.03]
    assert len(chains(grid)) == 16
    quick = default_grid(quick=True)
    assert 0 < len(quick) < 20
    assert {c.gait for c in quick} == {"walk", "run"} and {c.actuation for c in quick} == {
        "rigid",
        "soft",
    }
    subset = default_grid(gaits=["run"], actuations=["soft"], speeds=[0.5, 0.9], clearances=[0])
    assert [c.id for c in subset] == ["run-soft-v0.500-f0.000", "run-soft-v0.900-f0.000"]


def test_build_grid_and_chains():
    grid = build_grid(["run", "walk"], ["soft"], {"walk": [0.3, 0.1], "run": [0.2]}, [0.01, 0.0])
    assert len(grid) == 6
    cs = chains(reversed(grid))
    assert [[c.id for c in chain] for chain in cs] == [
        ["walk-soft-v0.100-f0.000", "walk-soft-v0.300-f0.000"],
        ["walk-soft-v0.100-f0.010", "walk-soft-v0.300-f0.010"],
        ["run-soft-v0.200-f0.000"],
        ["run-soft-v0.200-f0.010"],
    ]
    with pytest.raises(ProblemDefinitionError, match="same case"):
        build_grid(["walk"], ["soft"], [0.3, 0.3000000001], [0.0])
    with pytest.raises(ProblemDefinitionError, match="no speeds"):
        build_grid(["walk", "run"], ["soft"], {"walk": [0.3]}, [0.0])
    with pytest.raises(ProblemDefinitionError, match="empty"):
        build_grid(["walk"], ["soft"], [], [0.0])


# ---------------------------------------------------------------------------------- table


def _record(case: Case, status="optimal", cot=0.5, **extra):
    rec = case.to_dict() | {"case_id": case.id, "status": status, "cot": cot} | extra
    return rec


def test_table_csv_round_trip_and_pandas(tmp_path):
    rng = np.random.default_rng(3)
    records = []
    for case in build_grid(["walk", "run"], ["rigid", "soft"], [0.2, 0.45], [0.0, 0.02]):
        soft = case.actuation == "soft"
        k = rng.uniform(5, 50, 2).tolist() if soft else None
        kzz = {"mean": rng.uniform(1e3, 5e3), "min": 100.0, "max": 9e3} if soft else None
        records.append(
            _record(
                case,
                cot=float(rng.uniform(0.1, 2.0)),
                stiffness=k,
                joint_names=["hip", "knee"],
                kzz=kzz,
                iterations=int(rng.integers(5, 90)),
                solve_time_s=float(rng.uniform(0, 3)),
            )
        )
    records[3]["status"] = "infeasible"
    records[3]["cot"] = float("nan")
    table = Table.from_records(reversed(records))
    assert len(table) == 16
    assert table.columns[:8] == [
        "case_id",
        "robot",
        "gait",
        "actuation",
        "speed",
        "clearance",
        "status",
        "cot",
    ]
    assert "k_hip" in table.columns and "k_knee" in table.columns
    # Sorted: robot, gait, actuation, clearance, speed.
    assert [r["case_id"] for r in table][:2] == [
        "walk-rigid-v0.200-f0.000",
        "walk-rigid-v0.450-f0.000",
    ]
    path = table.to_csv(tmp_path / "summary.csv")
    back = Table.from_csv(path)
    assert back == table
    df = pd.read_csv(path)
    assert len(df) == 16
    by_id = {r["case_id"]: r for r in records}
    for _, row in df.iterrows():
        rec = by_id[row["case_id"]]
        assert row["status"] == rec["status"]
        if rec["status"] == "optimal":
            assert row["cot"] == rec["cot"]
        else:
            assert math.isnan(row["cot"])
        if rec["stiffness"] is None:
            assert math.isnan(row["k_hip"]) and math.isnan(row["kzz_mean"])
        else:
            assert row["k_hip"] == rec["stiffness"][0] and row["k_knee"] == rec["stiffness"][1]
            assert row["kzz_mean"] == rec["kzz"]["mean"] and row["kzz_max"] == 9e3
        assert row["iterations"] == rec["iterations"]
    assert len(table.converged()) == 15
    assert len(table.select(gait="run", actuation="soft")) == 4


# ---------------------------------------------------------------------------------- transitions


def test_transition_of_linear_curves_is_exact():
    v = speed_range(0.1, 0.6, 0.05)
    walk = [0.2 + s for s in v]
    run = [0.45 + 0.25 * s for s in v]  # equal at v = 1/3, between grid speeds
    assert transition_speed(v, walk, v, run) == pytest.approx(1 / 3, abs=1e-12)
    # Different sample speeds for the two curves: still exact for linear curves.
    v_run = speed_range(0.125, 1.0, 0.1)
    run2 = [0.45 + 0.25 * s for s in v_run]
    assert transition_speed(v, walk, v_run, run2) == pytest.approx(1 / 3, abs=1e-12)


def test_transition_exactly_at_a_grid_speed():
    v = [0.1, 0.2, 0.3, 0.4, 0.5]
    a = [1.0, 1.0, 1.0, 1.0, 1.0]
    b = [1.4, 1.2, 1.0, 0.8, 0.9]  # b - a = 0 at 0.3 exactly, negative after
    assert transition_speed(v, a, v, b) == 0.3
    v = speed_range(0.1, 0.6, 0.05)
    walk = [0.2 + s for s in v]
    run = [0.5 + 0.25 * s for s in v]  # crossing at 0.4, a grid speed
    assert transition_speed(v, walk, v, run) == pytest.approx(0.4, abs=1e-12)


def test_transition_of_nonlinear_curves_converges_quadratically():
    def walk(s):
        return 0.1 + s**2

    def run(s):
        return 0.22 + 0.2 * s

    exact = (0.2 + math.sqrt(0.04 + 4 * 0.12)) / 2  # root of s^2 - 0.2 s - 0.12
    errors = []
    for h in (0.05, 0.025, 0.0125):
        v = np.arange(0.1, 1.0 + 1e-9, h)
        vt = transition_speed(v, walk(v), v, run(v))
        # The zero of the chord on the bracketing interval, computed independently.
        i = int(np.searchsorted(v, exact)) - 1
        d0, d1 = run(v[i]) - walk(v[i]), run(v[i + 1]) - walk(v[i + 1])
        assert vt == pytest.approx(v[i] - d0 * h / (d1 - d0), abs=1e-12)
        # Chord-zero error: |d(v_t)| <= max|d''| h^2 / 8 = h^2 / 4 and |d'| >= 0.6 near the
        # root, so |v_t - exact| <= h^2 / 2.4.
        assert abs(vt - exact) <= h**2 / 2.4
        errors.append(abs(vt - exact))
    assert errors[-1] < errors[0] / 5


def test_no_crossing_gives_none():
    v = [0.1, 0.2, 0.3, 0.4]
    a = [1.0, 1.1, 1.2, 1.3]
    assert transition_speed(v, a, v, [x + 0.1 for x in a]) is None  # always above
    assert transition_speed(v, a, v, [x - 0.1 for x in a]) is None  # always below
    assert transition_speed(v, a, v, [1.2, 1.0, 1.3, 1.5]) is None  # dips, but above at the end
    assert transition_speed(v, a, [0.5, 0.6], [0.1, 0.1]) is None  # no common range
    assert transition_speed(v, a, [0.4, 0.6], [0.1, 0.1]) is None  # one common point
    assert transition_speed([], [], v, a) is None


def test_several_crossings_give_the_last_drop_and_nan_is_ignored():
    v = [0.1, 0.2, 0.3, 0.4, 0.5, 0.6]
    a = [1.0] * 6
    b = [0.9, 1.1, 1.1, 0.9, float("nan"), 0.8]  # below, above, below again from 0.35
    assert transition_speed(v, a, v, b) == pytest.approx(0.35, abs=1e-12)
    with pytest.raises(ProblemDefinitionError):
        transition_speed([0.1, 0.1], [1, 2], v, a)
    with pytest.raises(ProblemDefinitionError):
        transition_speed([0.1, 0.2], [1], v, a)


# ---------------------------------------------------------------------------------- analysis


def _paper_like_table():
    """A synthetic study whose transition speeds are known by construction.

    Rigid walk W(v) = 0.2 + v^2 + 4 f_h; rigid run 0.35 + 0.1 v + 4 f_h (v_wr rigid: root of
    v^2 - 0.1 v - 0.15 = 0); soft = rigid x (1.075 - 0.5 v) for walking (soft better from
    0.15 m/s) and x 0.8 for running.  Rigid running converges only for v >= 0.3.  Soft walk at
    0.6 fails.  A failed row with a tiny CoT must be ignored.
    """
    rows = []
    for case in default_grid(clearances=[0.0, 0.02]):
        v, f = case.speed, case.clearance
        if case.gait == "walk":
            cot = 0.2 + v**2 + 4 * f
            if case.actuation == "soft":
                cot *= 1.075 - 0.5 * v
        else:
            cot = 0.35 + 0.1 * v + 4 * f
            if case.actuation == "soft":
                cot *= 0.8
        status = "optimal" if f == 0.0 else "acceptable"
        if case.gait == "run" and case.actuation == "rigid" and v < 0.3 - 1e-9:
            status = "infeasible"
        if case.gait == "walk" and case.actuation == "soft" and v == 0.6:
            status = "error: RuntimeError: diverged"
        if case.gait == "walk" and case.actuation == "rigid" and v == 0.5 and f == 0.02:
            status, cot = "maximum_iterations_exceeded", 1e-3
        rows.append(_record(case, status=status, cot=cot))
    return Table.from_records(rows)


def test_analysis_of_a_synthetic_study():
    table = _paper_like_table()
    curves = best_cot(table)
    rigid_walk = curves[("walk", "rigid")]
    assert rigid_walk.speeds == speed_range(0.1, 0.6, 0.05)
    assert set(rigid_walk.clearances) == {0.0}  # the failed tiny-CoT row is not taken
    np.testing.assert_allclose(rigid_walk.cot, [0.2 + v**2 for v in rigid_walk.speeds])
    assert curves[("run", "rigid")].speeds == speed_range(0.3, 1.0, 0.05)

    v_wr_rigid_exact = (0.1 + math.sqrt(0.01 + 0.6)) / 2  # 0.4405
    assert walk_to_run_speed(table, "rigid") == pytest.approx(v_wr_rigid_exact, abs=3e-3)
    # Soft: root of (0.2 + v^2)(1.075 - 0.5 v) = 0.8 (0.35 + 0.1 v), found numerically.
    grid = np.linspace(0.1, 0.6, 200001)
    diff = 0.8 * (0.35 + 0.1 * grid) - (0.2 + grid**2) * (1.075 - 0.5 * grid)
    v_wr_soft_exact = grid[np.flatnonzero(diff < 0)[0]]
    assert walk_to_run_speed(table, "soft") == pytest.approx(v_wr_soft_exact, abs=3e-3)
    assert walk_to_run_speed(table, "soft") < walk_to_run_speed(table, "rigid")

    # Soft below rigid from 0.15 m/s (walking, where the factor 1.075 - 0.5 v drops below 1).
    assert rigid_to_soft_speed(table) == pytest.approx(0.15, abs=1e-9)

    savings = dict(walk_saving(table))
    assert sorted(savings) == speed_range(0.1, 0.55, 0.05)  # soft walk at 0.6 failed
    for v, s in savings.items():
        assert s == pytest.approx(0.5 * v - 0.075, abs=1e-12)
    saving, speed = max_walk_saving(table)
    assert speed == 0.55 and saving == pytest.approx(0.2, abs=1e-12)

    assert converged_speeds(table, "run", "rigid") == speed_range(0.3, 1.0, 0.05)
    assert converged_speeds(table, "run", "soft") == speed_range(0.1, 1.0, 0.05)
    summary = summarize(table)
    assert summary["v_rs"] == rigid_to_soft_speed(table)
    assert summary["v_rs_last"] == rigid_to_soft_speed(table, rule="last")
    assert summary["max_walk_saving_speed"] == 0.55
    assert summary["cases"] == len(table)
    assert summary["converged"] == len(table.converged())


def test_analysis_without_crossing_and_with_several_robots():
    rows = []
    for case in build_grid(["walk", "run"], ["rigid"], [0.2, 0.4], [0.0]):
        rows.append(_record(case, cot=1.0 if case.gait == "walk" else 2.0))
    assert walk_to_run_speed(rows, "rigid") is None
    assert walk_to_run_speed(rows, "soft") is None
    assert rigid_to_soft_speed(rows) is None
    assert max_walk_saving(rows) == (None, None)
    other = _record(Case("walk", "rigid", 0.2, 0.0, robot="talos"))
    with pytest.raises(ProblemDefinitionError, match="several robots"):
        best_cot([*rows, other])
    assert list(best_cot([*rows, other], robot="talos")) == [("walk", "rigid")]


def test_first_and_last_crossing_rules():
    """Soft (b) is dearer at 0.1, cheaper from 0.15 to 0.3, dearer at 0.4, cheaper from 0.5."""
    from biped_opt.study.analysis import first_crossing_speed

    speeds = [0.1, 0.2, 0.3, 0.4, 0.5, 0.6]
    rigid = [1.0, 1.0, 1.0, 1.0, 1.0, 1.0]
    soft = [1.1, 0.9, 0.9, 1.1, 0.9, 0.9]
    assert first_crossing_speed(speeds, rigid, speeds, soft) == pytest.approx(0.15, abs=1e-12)
    assert transition_speed(speeds, rigid, speeds, soft) == pytest.approx(0.45, abs=1e-12)
    # already cheaper at the low end: no crossing in range
    assert first_crossing_speed(speeds, rigid, speeds, [0.9] * 6) is None
    assert first_crossing_speed(speeds, rigid, speeds, [1.2] * 6) is None
    rows = []
    for case in build_grid(["walk"], ["rigid", "soft"], speeds, [0.0]):
        i = speeds.index(case.speed)
        rows.append(_record(case, cot=(soft if case.actuation == "soft" else rigid)[i]))
    assert rigid_to_soft_speed(rows) == pytest.approx(0.15, abs=1e-12)
    assert rigid_to_soft_speed(rows, rule="last") == pytest.approx(0.45, abs=1e-12)
    assert summarize(rows)["soft_cheaper_at_lowest_speed"] is False
    with pytest.raises(ProblemDefinitionError, match="first"):
        rigid_to_soft_speed(rows, rule="middle")


def test_rows_that_fail_the_resimulation_checks_are_left_out():
    """A converged case whose re-simulation drift or loop gap exceeds the verification limits
    is not a gait of the robot: no curve, saving or transition speed may use it."""
    from biped_opt.results.verification import DRIFT_LIMIT, LOOP_GAP_LIMIT
    from biped_opt.study.analysis import fails_verification, usable

    rows = []
    for case in build_grid(["walk"], ["rigid", "soft"], [0.2, 0.4], [0.0]):
        cot = 1.0 if case.actuation == "rigid" else 0.5
        rec = _record(case, cot=cot)
        rec["resim_drift_local"] = 0.1 * DRIFT_LIMIT
        rec["loop_gap"] = 0.1 * LOOP_GAP_LIMIT
        rows.append(rec)
    table = Table.from_records(rows)
    assert summarize(table)["verified"] == 4
    assert max_walk_saving(table) == (pytest.approx(0.5), 0.2)

    bad = [dict(r) for r in table.rows]
    soft_02 = next(r for r in bad if r["actuation"] == "soft" and r["speed"] == 0.2)
    soft_02["resim_drift_local"] = 2 * DRIFT_LIMIT
    soft_04 = next(r for r in bad if r["actuation"] == "soft" and r["speed"] == 0.4)
    soft_04["loop_gap"] = 2 * LOOP_GAP_LIMIT
    assert fails_verification(soft_02) and fails_verification(soft_04)
    assert not usable(soft_02) and not usable(soft_04)
    assert best_cot(bad)[("walk", "soft")].speeds == []
    assert max_walk_saving(bad) == (None, None)
    summary = summarize(bad)
    assert summary["converged"] == 4 and summary["verified"] == 2

    # a row without the checks (an older table) is not judged
    old = {k: v for k, v in soft_02.items() if k not in ("resim_drift_local", "loop_gap")}
    assert usable(old) and not fails_verification(old)


def test_table_keeps_the_resimulation_checks(tmp_path):
    case = Case("walk", "soft", 0.3, 0.01)
    rec = _record(case, cot=0.2)
    rec.update(resim_drift_local=3.5e-4, loop_gap=2.5e-11)
    table = Table.from_records([rec])
    path = tmp_path / "summary.csv"
    table.to_csv(path)
    row = Table.from_csv(path).rows[0]
    assert row["resim_drift_local"] == 3.5e-4 and row["loop_gap"] == 2.5e-11


def test_mesh_independence_reaches_the_table_and_the_report(tmp_path):
    """A mesh-checked record's verdict is a column, counted per gait and actuation."""
    from biped_opt.study.gait_case import case_record
    from biped_opt.study.report import _headline_section

    rounds = [{"intervals": [24, 8], "degree": 5}, {"intervals": [48, 16], "degree": 5}]
    meta = {"status": "optimal", "cot": 0.2, "mesh_refinement": rounds, "resolved": True}
    assert "mesh_independent" not in case_record(meta)  # refined, not mesh-checked
    assert case_record({**meta, "mesh_independent": True})["mesh_independent"] is True
    recs = []
    for v, independent in ((0.3, True), (0.35, False), (0.4, None)):
        rec = _record(Case("walk", "soft", v, 0.01), cot=0.2)
        rec["mesh_independent"] = independent
        recs.append(rec)
    recs.append(_record(Case("walk", "rigid", 0.3, 0.01), cot=0.3))
    Table.from_records(recs).to_csv(tmp_path / "summary.csv")
    table = Table.from_csv(tmp_path / "summary.csv")
    assert [r["mesh_independent"] for r in table.rows] == [None, True, False, None]
    text = "\n".join(_headline_section({"cases": 4, "converged": 4}, table))
    assert "| walk | soft | 3 | 3 | 0 | 3 | 1 of 2 (1 without a verdict) |" in text
    assert "| walk | rigid | 1 | 1 | 0 | 1 | — |" in text


def test_lowest_common_speed_skips_cases_that_fail_verification():
    from biped_opt.results.verification import DRIFT_LIMIT
    from biped_opt.study.analysis import lowest_common_speed

    rows = []
    for case in build_grid(["walk"], ["rigid", "soft"], [0.2, 0.4], [0.0]):
        rec = _record(case, cot=1.0 if case.actuation == "rigid" else 0.5)
        if case.actuation == "soft" and case.speed == 0.2:
            rec["resim_drift_local"] = 2 * DRIFT_LIMIT
        rows.append(rec)
    table = Table.from_records(rows)
    assert lowest_common_speed(table) == 0.4
    summary = summarize(table)
    assert summary["lowest_common_speed"] == 0.4 and summary["soft_cheaper_at_lowest_speed"]
