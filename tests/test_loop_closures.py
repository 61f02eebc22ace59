"""The four-bar ankle loops stay closed through every phase of walking and running (eq. (4b) of
the loops), and the verification measures and flags an open loop."""

from __future__ import annotations

import copy

import numpy as np
import pytest

from biped_opt.gaits.builder import GaitOptions, build_gait
from biped_opt.gaits.solve import GaitRequest, solve_gait
from biped_opt.gaits.verify import LOOP_GAP_LIMIT, loop_closure_residual
from biped_opt.model import load_robot

RUN_MESH = GaitOptions(intervals=(4, 12), backend="builtin")
WALK_MESH = GaitOptions(intervals=(10, 4), backend="builtin")


@pytest.fixture(scope="module")
def robot():
    return load_robot("softlegs")


@pytest.fixture(scope="module")
def rigid_run(robot):
    gp = build_gait(robot, "run", "rigid", 0.6, 0.01, RUN_MESH)
    result = solve_gait(robot, GaitRequest("run", "rigid", 0.6, 0.01), RUN_MESH)
    return gp, result


def test_running_starts_with_the_loops_closed(robot):
    gp = build_gait(robot, "run", "rigid", 0.6, 0.01, RUN_MESH)
    names = [c.name for c in gp.nlp.constraints]
    assert any("loop_invariants" in n for n in names), names
    # two loops x (position 2 rows + velocity 2 rows)
    (block,) = [c for c in gp.nlp.constraints if "loop_invariants" in c.name]
    assert block.size == 4 * len(robot.loops) and block.equality


@pytest.mark.parametrize("gait", ["walk", "run"])
def test_solved_gait_keeps_every_loop_closed(robot, rigid_run, gait):
    if gait == "run":
        _, result = rigid_run
    else:
        result = solve_gait(robot, GaitRequest("walk", "rigid", 0.4, 0.01), WALK_MESH)
    assert result.success, result.meta["stages"]
    v = result.meta["verification"]
    assert v["loop_gap"] <= LOOP_GAP_LIMIT, v["phases"]
    assert v["loop_gap_rate"] <= 1e-6
    assert v["loops_closed"] is True
    for phase in v["phases"].values():
        assert phase["loop_gap"] <= LOOP_GAP_LIMIT


def test_an_open_loop_is_measured_and_flagged(robot, rigid_run):
    gp, result = rigid_run
    sol = copy.deepcopy(result.solution)
    tr = sol.phase("flight")
    # turn the left ankle crank alone at one collocation point: the linkage opens by about
    # crank length x angle (crank 0.03 m, 0.1 rad -> ~3 mm)
    j = gp.robot.model.getJointId("left_ankle")
    iq = gp.robot.model.joints[j].idx_q
    xc = np.array(tr.xc, dtype=float, copy=True)
    xc[2, 1, iq] += 0.1
    tr.xc = xc
    res = loop_closure_residual(gp, sol)
    assert res["loops_closed"] is False
    assert 1e-3 < res["phases"]["flight"]["loop_gap"] < 1e-2
    assert res["phases"]["single_support"]["loop_gap"] <= LOOP_GAP_LIMIT
