"""``gaits.solve.solve`` solves the problem object it is given: bounds the user changed on the
built problem are honoured, and they are as the user left them after the solve."""

from __future__ import annotations

import numpy as np
import pytest

from biped_opt import load_robot
from biped_opt.gaits.builder import GaitOptions, build_gait
from biped_opt.gaits.solve import solve
from biped_opt.ocp.solver import solver_setup

SMALL = GaitOptions(intervals=(10, 4), backend="builtin")


def test_solve_honours_the_bounds_of_the_given_problem():
    robot = load_robot("softlegs")
    gp = build_gait(robot, "walk", "rigid", 0.4, 0.01, SMALL)
    nlp = gp.nlp
    T = gp.stride.half_period
    t_s = 0.7 * T  # the default guess is 0.8 T_h
    # the user pins the switching time: both durations
    nlp.fix(nlp.duration_block(gp.phases[0]), t_s)
    nlp.fix(nlp.duration_block(gp.phases[1]), T - t_s)
    lbx, ubx = nlp.lbx.copy(), nlp.ubx.copy()
    result = solve(gp, verify=False)
    assert result.success
    assert solver_setup(nlp)  # this very NLP object was solved
    assert result.meta["switch_time"] == pytest.approx(t_s, abs=1e-9)
    assert result.solution.durations[gp.phases[0].name] == pytest.approx(t_s, abs=1e-9)
    assert np.array_equal(nlp.lbx, lbx) and np.array_equal(nlp.ubx, ubx)
    assert result.meta["build_time_s"] >= 0 and result.meta["wall_time_s"] > 0
