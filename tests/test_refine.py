"""Mesh refinement for resolved springs: what triggers it and what the next mesh is."""

from __future__ import annotations

import numpy as np
import pytest

from biped_opt.gaits.builder import GaitOptions, build_gait
from biped_opt.gaits.refine import (
    MAX_DEGREE,
    Refinement,
    _refine_reasons,
    capped_stiffness,
    refined_options,
)
from biped_opt.model import load_robot
from biped_opt.ocp import DirectCollocation
from biped_opt.ocp.solution import Status
from biped_opt.results import GaitResult


def _fake_result(
    k_bounds: dict, drift: float, status=Status.OPTIMAL, loop_gap: float | None = None
) -> GaitResult:
    verification = {"resim_drift_local": drift}
    if loop_gap is not None:
        verification["loop_gap"] = loop_gap
    meta = {
        "status": status.value,
        "gait": "walk",
        "active_bounds": {"stiffness": k_bounds},
        "verification": verification,
    }
    return GaitResult(meta=meta, solution=None)


def _soft_walk_by_mesh(cots: dict, seen: list, degree: bool = False):
    """A fake solve_gait: an optimal, verified soft walk whose CoT is ``cots[intervals]``; each
    call's intervals (with ``degree``: (intervals, degree)) go to ``seen``."""

    def fake_solve(robot, request, options, solver=None, warm_start=None, verify=True):
        iv = options.phase_intervals("walk")
        seen.append((iv, options.degree) if degree else iv)
        meta = {
            "status": "optimal",
            "gait": "walk",
            "cot": cots[iv],
            "stiffness": {"hip": 10.0},
            "active_bounds": {"stiffness": {}},
            "verification": {"resim_drift_local": 1e-6, "loop_gap": 1e-12},
        }
        return GaitResult(meta=meta, solution=None)

    return fake_solve


def test_refined_options_raise_the_degree_then_double_the_intervals():
    o = GaitOptions()
    o1 = refined_options(o, "walk")
    assert o1.degree == MAX_DEGREE and o1.intervals is None
    o2 = refined_options(o1, "walk")
    assert o2.degree == MAX_DEGREE and o2.intervals == (48, 16)
    assert refined_options(o2, "run").intervals == (96, 32)


def test_only_a_cap_below_the_physical_bound_triggers_refinement():
    top = GaitOptions().stiffness_bounds[1]
    on_cap = {"value": 8.6, "lower": 1.0, "upper": 8.6, "active": "upper", "multiplier": -0.1}
    on_top = {"value": top, "lower": 1.0, "upper": top, "active": "upper", "multiplier": -0.1}
    free = {"value": 5.0, "lower": 1.0, "upper": 8.6, "active": None, "multiplier": 0.0}
    r = _fake_result({"hip": on_cap, "knee": on_top, "ankle": free}, drift=1e-5)
    assert capped_stiffness(r, GaitOptions()) == ["hip"]
    reasons = _refine_reasons(r, GaitOptions(), Refinement())
    assert reasons == ["stiffness hip on the mesh cap"]
    drifting = _fake_result({"ankle": free}, drift=3e-3)
    assert "drift" in _refine_reasons(drifting, GaitOptions(), Refinement())[0]
    # a failure is refined only when a stiffness sits on its mesh cap (the cap may be why)
    failed = _fake_result({"hip": on_cap}, drift=1.0, status=Status.MAX_ITER)
    assert _refine_reasons(failed, GaitOptions(), Refinement()) == [
        "max_iter with stiffness hip on the mesh cap"
    ]
    failed_free = _fake_result({"ankle": free}, drift=1.0, status=Status.MAX_ITER)
    assert _refine_reasons(failed_free, GaitOptions(), Refinement()) == []


def test_an_open_loop_triggers_refinement():
    """A loop gap above the verification limit (a general four-bar at degree 3) asks for a
    finer mesh; within the limit, or not measured, it does not."""
    free = {"value": 5.0, "lower": 1.0, "upper": 8.6, "active": None, "multiplier": 0.0}
    opened = _fake_result({"ankle": free}, drift=1e-5, loop_gap=8e-8)
    assert _refine_reasons(opened, GaitOptions(), Refinement()) == ["loop gap 8e-08 m > 1e-08 m"]
    for gap in (1e-9, None):
        closed = _fake_result({"ankle": free}, drift=1e-5, loop_gap=gap)
        assert _refine_reasons(closed, GaitOptions(), Refinement()) == []


def test_the_finer_mesh_raises_the_stiffness_cap_as_the_stability_function_says():
    """Degree 5 resolves omega h up to 3.83 instead of 1.41: the cap (omega^2 ~ k) rises by the
    square of the ratio; twice the intervals raise it four times more."""
    robot = load_robot("softlegs")
    caps = []
    opts = GaitOptions(backend="builtin")
    for _ in range(3):
        gp = build_gait(robot, "walk", "soft", 0.4, 0.01, opts)
        (par,) = gp.problem.parameters
        caps.append(np.asarray(par.arrays()[1], dtype=float))
        opts = refined_options(opts, "walk")
    r3 = DirectCollocation(3).resolved_step(1e-3)
    r5 = DirectCollocation(5).resolved_step(1e-3)
    np.testing.assert_allclose(caps[1] / caps[0], (r5 / r3) ** 2, rtol=1e-9)
    np.testing.assert_allclose(caps[2] / caps[1], 4.0, rtol=1e-9)


def test_a_refined_warm_start_lends_its_final_mesh():
    from biped_opt.gaits.refine import _start_mesh

    seed = GaitResult(
        meta={"gait": "walk", "mesh_refinement": [{"intervals": [48, 16], "degree": 5}]},
        solution=None,
    )
    o = _start_mesh(GaitOptions(), seed, "walk")
    assert (o.intervals, o.degree) == ((48, 16), 5)
    # a coarser seed mesh, another gait or no refinement record keep the given mesh
    fine = GaitOptions(intervals=(96, 32), degree=5)
    assert _start_mesh(fine, seed, "walk") == fine
    assert _start_mesh(GaitOptions(), seed, "run") == GaitOptions()
    plain = GaitResult(meta={"gait": "walk"}, solution=None)
    assert _start_mesh(GaitOptions(), plain, "walk") == GaitOptions()


def test_a_mesh_checked_warm_start_suggests_half_the_mesh_it_was_checked_against():
    """A chain must not climb a level at every case: a seed checked on (96, 32) against
    (48, 16) starts the next case on (24, 8) at degree 5, never below the given mesh."""
    from biped_opt.gaits.refine import _start_mesh

    rounds = [
        {"intervals": [48, 16], "degree": 5},
        {"intervals": [96, 32], "degree": 5, "mesh_change": {"cot": 0.002, "stiffness": 0.01}},
    ]
    seed = GaitResult(meta={"gait": "walk", "mesh_refinement": rounds}, solution=None)
    o = _start_mesh(GaitOptions(), seed, "walk")
    assert (o.intervals, o.degree) == ((24, 8), 5)
    run_rounds = [
        {"intervals": [24, 120], "degree": 5},
        {"intervals": [48, 240], "degree": 5, "mesh_change": {"cot": 1e-4, "stiffness": 0.0}},
    ]
    seed = GaitResult(meta={"gait": "run", "mesh_refinement": run_rounds}, solution=None)
    o = _start_mesh(GaitOptions(), seed, "run")
    assert (o.intervals, o.degree) == ((12, 60), 5)
    # checked against the given mesh itself: the given intervals at the seed's degree
    rigid = [
        {"intervals": [24, 8], "degree": 3},
        {"intervals": [24, 8], "degree": 5},
        {"intervals": [48, 16], "degree": 5, "mesh_change": {"cot": 4e-4, "stiffness": 0.0}},
    ]
    seed = GaitResult(meta={"gait": "walk", "mesh_refinement": rigid}, solution=None)
    o = _start_mesh(GaitOptions(), seed, "walk")
    assert (o.phase_intervals("walk"), o.degree) == ((24, 8), 5)


def _round(intervals, degree, cot, k, status="optimal"):
    return {
        "intervals": list(intervals),
        "degree": degree,
        "status": status,
        "cot": cot,
        "stiffness": {"hip": k[0], "knee": k[1]},
    }


def test_mesh_independence_needs_the_same_degree_on_half_the_intervals():
    """The standard soft walk's rounds: (48, 16) -> (96, 32) changes the CoT by 1.7 % and the
    hip stiffness by 10 % (refine again); (96, 32) -> (192, 64) by 0.24 % and 0.7 % (done)."""
    from biped_opt.gaits.refine import _mesh_reason, mesh_changes

    r48 = _round((48, 16), 5, 0.19974, (252.6, 14.55))
    r96 = _round((96, 32), 5, 0.19632, (279.19, 14.55))
    r192 = _round((192, 64), 5, 0.19584, (281.09, 14.55))
    c, k = mesh_changes(r48, r96)
    assert c == pytest.approx(0.01712, rel=1e-3) and k == pytest.approx(0.1053, rel=1e-3)
    assert "1.71%" in _mesh_reason([r48, r96]) and r96["mesh_change"]["stiffness"] == k
    assert _mesh_reason([r48, r96, r192]) is None
    assert r192["mesh_change"]["cot"] == pytest.approx(0.00244, rel=1e-2)
    # a degree change, no earlier round, or an earlier round that failed: not checked yet
    d3 = _round((48, 16), 3, 0.19974, (252.6, 14.55))
    failed = _round((48, 16), 5, 0.3, (1.0, 1.0), status="max_iter")
    for history in ([d3, r96], [r96], [failed, r96]):
        assert "not checked yet" in _mesh_reason(list(history))
    assert (
        mesh_changes(
            _round((24, 8), 3, 0.2, (1, 1)) | {"stiffness": None}, _round((48, 16), 3, 0.21, (1, 1))
        )[1]
        == 0.0
    )


def test_mesh_checked_refinement_doubles_the_intervals_until_two_solves_agree(monkeypatch):
    """solve_resolved with mesh_check: once nothing else asks for refinement it doubles the
    intervals at the same degree until the CoT and stiffness agree with the round before."""
    import biped_opt.gaits.refine as refine

    cots = {(24, 8): 0.30, (48, 16): 0.20, (96, 32): 0.1985, (192, 64): 0.1983}
    seen = []

    monkeypatch.setattr(refine, "solve_gait", _soft_walk_by_mesh(cots, seen, degree=True))
    request = refine.GaitRequest("walk", "soft", 0.4, 0.01)
    options = GaitOptions(degree=5)
    checked = Refinement(max_rounds=4, mesh_check=True)
    r = refine.solve_resolved(None, request, options, refinement=checked)
    assert seen == [((24, 8), 5), ((48, 16), 5), ((96, 32), 5)]
    assert r.meta["mesh_independent"] and r.meta["resolved"]
    rounds = r.meta["mesh_refinement"]
    assert "not checked yet" in rounds[0]["refine_because"][0]
    assert "33.33%" in rounds[1]["refine_because"][0]
    assert rounds[2]["refine_because"] == [] and rounds[2]["mesh_change"]["cot"] < 0.01
    assert all(r_["wall_time_s"] >= 0 and "iterations" in r_ for r_ in rounds)
    # a spent time budget ends the refinement: no finer mesh is built
    import time

    from biped_opt.ocp.time_budget import time_budget

    seen.clear()
    with time_budget(1e-6):
        time.sleep(1e-3)
        r = refine.solve_resolved(None, request, options, refinement=checked)
    assert seen == [((24, 8), 5)] and not r.meta["resolved"] and r.meta["refinement_cut"]
    # the rounds budget spent before the meshes agree: not independent, not resolved
    seen.clear()
    short = Refinement(max_rounds=1, mesh_check=True)
    r = refine.solve_resolved(None, request, options, refinement=short)
    assert len(seen) == 2 and not r.meta["mesh_independent"] and not r.meta["resolved"]
    assert "refinement_cut" not in r.meta  # ended by its rounds, not by the clock
    # without mesh_check the first round stands
    seen.clear()
    r = refine.solve_resolved(None, request, options)
    assert len(seen) == 1 and r.meta["resolved"] and "mesh_independent" not in r.meta


def test_the_mesh_check_raises_the_degree_before_it_doubles_the_intervals(monkeypatch):
    """A rigid gait that asks for no refinement of its own is mesh-checked at degree 5: from
    degree 3 the next round is the same intervals at degree 5 (not yet a check), then twice
    the intervals at degree 5, which agree."""
    import biped_opt.gaits.refine as refine

    cots = {((24, 8), 3): 0.1314, ((24, 8), 5): 0.12811, ((48, 16), 5): 0.12816}
    seen = []

    def fake_solve(robot, request, options, solver=None, warm_start=None, verify=True):
        key = (options.phase_intervals("walk"), options.degree)
        seen.append(key)
        meta = {
            "status": "optimal",
            "gait": "walk",
            "cot": cots[key],
            "stiffness": None,
            "active_bounds": {"stiffness": {}},
            "verification": {"resim_drift_local": 1e-7, "loop_gap": 0.0},
        }
        return GaitResult(meta=meta, solution=None)

    monkeypatch.setattr(refine, "solve_gait", fake_solve)
    request = refine.GaitRequest("walk", "rigid", 0.2, 0.0)
    checked = Refinement(max_rounds=4, mesh_check=True)
    r = refine.solve_resolved(None, request, GaitOptions(), refinement=checked)
    assert seen == [((24, 8), 3), ((24, 8), 5), ((48, 16), 5)]
    rounds = r.meta["mesh_refinement"]
    assert [len(x["refine_because"]) for x in rounds] == [1, 1, 0]
    assert "mesh_change" not in rounds[1] and rounds[2]["mesh_change"]["cot"] < 1e-3
    assert r.meta["mesh_independent"] and r.meta["resolved"]


def test_a_failed_solve_with_its_stiffness_on_the_mesh_cap_is_solved_again_on_a_finer_mesh(
    monkeypatch,
):
    """Springs held soft by a coarse mesh's cap can make a gait infeasible (the soft run at
    0.1 m/s on (6, 30): k = 1.6 / 1.4 / 0.6 N m/rad, infeasible): such a failure is refined
    and solved again from the default start; a failure with no stiffness on a cap is not."""
    import biped_opt.gaits.refine as refine

    def meta(status, capped):
        upper = 1.6 if capped else 300.0
        bound = {"value": 1.6, "lower": 0.8, "upper": upper, "active": "upper" if capped else None}
        return {
            "status": status,
            "gait": "run",
            "cot": 10.9 if status != "optimal" else 0.6,
            "stiffness": {"hip": 1.6},
            "active_bounds": {"stiffness": {"hip": bound}},
            "verification": {"resim_drift_local": 1e-6, "loop_gap": 1e-12},
        }

    seen = []

    def fake_solve(robot, request, options, solver=None, warm_start=None, verify=True):
        seen.append((options.phase_intervals("run"), warm_start))
        first = len(seen) == 1
        return GaitResult(meta=meta("infeasible" if first else "optimal", first), solution=None)

    monkeypatch.setattr(refine, "solve_gait", fake_solve)
    request = refine.GaitRequest("run", "soft", 0.1, 0.01)
    r = refine.solve_resolved(None, request, GaitOptions())
    assert [iv for iv, _ in seen] == [(6, 30), (12, 60)] and seen[1][1] is None
    rounds = r.meta["mesh_refinement"]
    assert rounds[0]["refine_because"] == ["infeasible with stiffness hip on the mesh cap"]
    assert r.meta["resolved"] and r.status == "optimal"

    def failing(robot, request, options, solver=None, warm_start=None, verify=True):
        seen.append((options.degree, warm_start))
        return GaitResult(meta=meta("infeasible", False), solution=None)

    seen.clear()
    monkeypatch.setattr(refine, "solve_gait", failing)
    r = refine.solve_resolved(None, request, GaitOptions())
    assert len(seen) == 1 and not r.meta["resolved"]


def test_a_refined_round_that_fails_warm_is_solved_again_from_the_default_start(monkeypatch):
    """The soft run at 0.1 m/s: optimal on (6, 30) at degree 5 but drifting, then
    restoration_failed on (12, 60) warm-started from it; the round is solved again from the
    default start, recorded as such, and the mesh check still compares it with the round on
    half its intervals."""
    import biped_opt.gaits.refine as refine

    def meta(status, cot, drift):
        return {
            "status": status,
            "gait": "run",
            "cot": cot,
            "stiffness": {"hip": 11.0},
            "active_bounds": {"stiffness": {}},
            "verification": {"resim_drift_local": drift, "loop_gap": 1e-12},
        }

    seen = []

    def fake_solve(robot, request, options, solver=None, warm_start=None, verify=True):
        iv = options.phase_intervals("run")
        seen.append((iv, options.degree, warm_start is not None))
        if iv == (12, 60) and warm_start is not None:
            return GaitResult(meta=meta("restoration_failed", 1.1, None), solution=None)
        cot = {(6, 30): 0.846, (12, 60): 0.80, (24, 120): 0.801}[iv]
        drift = 1.2e-2 if iv == (6, 30) else 1e-6
        return GaitResult(meta=meta("optimal", cot, drift), solution=None)

    monkeypatch.setattr(refine, "solve_gait", fake_solve)
    request = refine.GaitRequest("run", "soft", 0.1, 0.01)
    checked = Refinement(max_rounds=4, mesh_check=True)
    r = refine.solve_resolved(None, request, GaitOptions(degree=5), refinement=checked)
    assert seen == [
        ((6, 30), 5, False),
        ((12, 60), 5, True),
        ((12, 60), 5, False),
        ((24, 120), 5, True),
    ]
    rounds = r.meta["mesh_refinement"]
    assert rounds[1]["warm_start_failed"] == "restoration_failed" and rounds[1]["cot"] == 0.80
    assert "warm_start_failed" not in rounds[2] and rounds[2]["mesh_change"]["cot"] < 0.01
    assert r.meta["mesh_independent"] and r.meta["resolved"]


def test_a_round_that_spends_the_time_budget_is_kept(monkeypatch):
    """A finer round that ends max_time is the result: the retry from the default start would
    not start with the budget spent, and its empty result would replace the round's."""
    import time

    import biped_opt.gaits.refine as refine
    from biped_opt.ocp.time_budget import time_budget

    seen = []

    def fake_solve(robot, request, options, solver=None, warm_start=None, verify=True):
        seen.append((sum(options.phase_intervals("run")), warm_start is not None))
        first = sum(options.phase_intervals("run")) == 36
        if not first:
            time.sleep(0.05)  # spends the budget
        meta = {
            "status": "optimal" if first else "max_time",
            "gait": "run",
            "cot": 0.3 if first else 0.25,
            "iterations": 40 if first else 900,
            "stiffness": {"hip": 5.0},
            "active_bounds": {"stiffness": {}},
            "verification": {"resim_drift_local": 5e-3, "loop_gap": 1e-12},
        }
        return GaitResult(meta=meta, solution=None)

    monkeypatch.setattr(refine, "solve_gait", fake_solve)
    request = refine.GaitRequest("run", "soft", 0.2, 0.01)
    with time_budget(0.02):
        r = refine.solve_resolved(None, request, GaitOptions())
    assert seen == [(36, False), (72, True)]  # no retry from the default start
    assert r.meta["status"] == "max_time" and r.meta["iterations"] == 900
    assert not r.meta["resolved"]
    # with time left, a failed warm-started round is solved again from the default start
    seen.clear()
    r = refine.solve_resolved(None, request, GaitOptions())
    assert seen == [(36, False), (72, True), (72, False)]


def test_a_refinement_resumed_from_its_checkpoint_goes_on_as_the_interrupted_one(monkeypatch):
    """Each converged round that another follows reaches on_round with the rounds so far; a
    call resumed from such a round solves only the rounds after it and ends with the same
    rounds as the uninterrupted call."""
    import copy

    import biped_opt.gaits.refine as refine

    cots = {(24, 8): 0.30, (48, 16): 0.20, (96, 32): 0.1985}
    seen = []

    monkeypatch.setattr(refine, "solve_gait", _soft_walk_by_mesh(cots, seen))
    request = refine.GaitRequest("walk", "soft", 0.4, 0.01)
    checked = Refinement(max_rounds=4, mesh_check=True)
    saved = []
    full = refine.solve_resolved(
        None,
        request,
        GaitOptions(degree=5),
        refinement=checked,
        on_round=lambda r: saved.append(copy.deepcopy(r)),
    )
    assert seen == [(24, 8), (48, 16), (96, 32)]
    assert [len(s.meta["mesh_refinement"]) for s in saved] == [1, 2]  # the last round: no
    seen.clear()
    resumed = refine.solve_resolved(
        None, request, GaitOptions(), refinement=checked, resume=saved[1]
    )
    assert seen == [(96, 32)]  # only the round after the checkpoint's
    strip = [
        {k: v for k, v in r.items() if k != "wall_time_s"} for r in full.meta["mesh_refinement"]
    ]
    again = [
        {k: v for k, v in r.items() if k != "wall_time_s"} for r in resumed.meta["mesh_refinement"]
    ]
    assert again == strip
    assert resumed.meta["mesh_independent"] and resumed.meta["resolved"]
    # the checkpoint's round keeps its wall time
    assert (
        resumed.meta["mesh_refinement"][1]["wall_time_s"]
        >= saved[1].meta["mesh_refinement"][1]["wall_time_s"]
    )


def test_the_refinement_order_doubles_a_soft_runs_intervals_and_raises_the_rest_degree():
    from biped_opt.errors import ProblemDefinitionError
    from biped_opt.gaits.refine import refine_order
    from biped_opt.gaits.solve import GaitRequest
    from biped_opt.vocabulary import RefineOrder

    o = GaitOptions()
    doubled = refined_options(o, "run", "intervals")
    assert doubled.degree == o.degree and doubled.intervals == (12, 60)
    assert refined_options(doubled, "run", RefineOrder.INTERVALS).intervals == (24, 120)
    assert refined_options(o, "run", "degree").degree == MAX_DEGREE
    with pytest.raises(ProblemDefinitionError, match="resolve 'auto'"):
        refined_options(o, "run", "auto")
    cases = {
        ("run", "soft"): RefineOrder.INTERVALS,
        ("run", "rigid"): RefineOrder.DEGREE,
        ("walk", "soft"): RefineOrder.DEGREE,
        ("walk", "rigid"): RefineOrder.DEGREE,
    }
    for (gait, actuation), expected in cases.items():
        assert refine_order("auto", GaitRequest(gait, actuation, 0.4, 0.01)) is expected
        for given in ("degree", "intervals"):  # an explicit order stays
            assert refine_order(given, GaitRequest(gait, actuation, 0.4, 0.01)).value == given
    with pytest.raises(ProblemDefinitionError, match=r"refinement order 'width'.*'intervals'"):
        Refinement(order="width")


def test_a_soft_run_is_refined_on_twice_the_intervals_at_its_degree(monkeypatch):
    """The default order on a soft run: its springs on the mesh cap on (6, 30) and (12, 60)
    intervals, free on (24, 120), which agrees with (12, 60): three solves, all at degree 3;
    with the order 'degree' the second solve is degree 5 on (6, 30)."""
    import biped_opt.gaits.refine as refine

    seen = []

    def fake_solve(robot, request, options, solver=None, warm_start=None, verify=True):
        iv = options.phase_intervals("run")
        seen.append((iv, options.degree))
        cap = 10.0 * sum(iv) * options.degree  # grows with the mesh
        on_cap = cap < 2000.0
        meta = {
            "status": "optimal",
            "gait": "run",
            "cot": {36: 0.238, 72: 0.1853}.get(sum(iv), 0.1850),
            "stiffness": {"hip": 10.4},
            "active_bounds": {
                "stiffness": {
                    "hip": {"active": "upper" if on_cap else None, "upper": cap, "lower": 1.0}
                }
            },
            "verification": {"resim_drift_local": 1e-4, "loop_gap": 1e-14},
        }
        return GaitResult(meta=meta, solution=None)

    monkeypatch.setattr(refine, "solve_gait", fake_solve)
    request = refine.GaitRequest("run", "soft", 0.25, 0.01)
    checked = Refinement(max_rounds=4, mesh_check=True)
    r = refine.solve_resolved(None, request, GaitOptions(), refinement=checked)
    assert seen == [((6, 30), 3), ((12, 60), 3), ((24, 120), 3)]
    assert r.meta["refine_order"] == "intervals" and r.meta["mesh_independent"]
    seen.clear()
    by_degree = Refinement(max_rounds=1, mesh_check=True, order="degree")
    r = refine.solve_resolved(None, request, GaitOptions(), refinement=by_degree)
    assert seen == [((6, 30), 3), ((6, 30), 5)] and r.meta["refine_order"] == "degree"


def test_the_study_settings_keep_the_refinement_order():
    from biped_opt.errors import ProblemDefinitionError
    from biped_opt.study.settings import StudySettings
    from biped_opt.vocabulary import RefineOrder

    s = StudySettings(refine_order="intervals")
    assert s.refine_order is RefineOrder.INTERVALS
    assert StudySettings.from_dict(s.to_dict()) == s
    older = s.to_dict()
    del older["refine_order"]  # a folder written before the option: refined degree first
    assert StudySettings.from_dict(older).refine_order is RefineOrder.DEGREE
    assert StudySettings.from_dict(StudySettings().to_dict()).refine_order is RefineOrder.AUTO
    with pytest.raises(ProblemDefinitionError, match="refine_order"):
        StudySettings(refine_order="mesh")
