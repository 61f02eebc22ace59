"""A gait is a schedule: data that build_gait turns into an OCP, without gait-specific code."""

from __future__ import annotations

from dataclasses import replace

import numpy as np
import pytest

from biped_opt.errors import ProblemDefinitionError
from biped_opt.gaits.builder import GaitOptions, build_gait
from biped_opt.gaits.schedule import (
    OTHER,
    REFERENCE,
    RUN_SCHEDULE,
    WALK_SCHEDULE,
    FootPose,
    GaitSchedule,
    Ground,
    Invariants,
    Liftoff,
    PeriodicitySchedule,
    PhaseSchedule,
    Touchdown,
    schedule_of,
)
from biped_opt.model import load_robot
from biped_opt.vocabulary import Gait

SMALL = GaitOptions(intervals=(6, 4), backend="builtin")


@pytest.fixture(scope="module")
def robot():
    return load_robot("softlegs")


def _arrays(gp):
    nlp = gp.nlp
    f, g = nlp.evaluate(nlp.guess)
    return {
        "guess": nlp.guess,
        "lbx": nlp.lbx,
        "ubx": nlp.ubx,
        "lbg": nlp.lbg,
        "ubg": nlp.ubg,
        "g": g,
        "f": np.array([f]),
    }


def test_lookup_finds_the_schedule_of_each_gait():
    assert schedule_of(Gait.WALK) is WALK_SCHEDULE
    assert schedule_of("run") is RUN_SCHEDULE
    assert schedule_of(WALK_SCHEDULE) is WALK_SCHEDULE
    with pytest.raises(ProblemDefinitionError, match="walk, run"):
        schedule_of("hop")


@pytest.mark.parametrize("gait, schedule", [("walk", WALK_SCHEDULE), ("run", RUN_SCHEDULE)])
def test_a_schedule_builds_the_problem_of_its_gait(robot, gait, schedule):
    by_name = build_gait(robot, gait, "rigid", 0.4, 0.01, SMALL)
    by_schedule = build_gait(robot, schedule, "rigid", 0.4, 0.01, SMALL)
    assert by_name.schedule is schedule and by_schedule.gait is Gait(gait)
    assert by_name.nlp.signature() == by_schedule.nlp.signature()
    for key, value in _arrays(by_name).items():
        np.testing.assert_array_equal(value, _arrays(by_schedule)[key], err_msg=key)


def test_a_changed_schedule_needs_no_builder_code(robot):
    """The walk with other phase names and a later clearance window."""
    single, double = WALK_SCHEDULE.phases
    swing = (
        Ground("swing_above_ground", (OTHER,)),
        Ground("late_clearance", (OTHER,), clearance=True, window=(0.5, None)),
    )
    schedule = replace(
        WALK_SCHEDULE,
        name="late_walk",
        phases=(replace(single, name="stance", ground=swing), replace(double, name="both")),
    )
    gp = build_gait(robot, schedule, "rigid", 0.4, 0.02, SMALL)
    assert [ph.name for ph in gp.phases] == ["stance", "both"]
    assert gp.gait == "late_walk" and gp.stance_foot == {"stance": "left", "both": "right"}
    (late,) = [c for c in gp.phases[0].path_constraints if c.name == "late_clearance"]
    assert late.window == (0.5, SMALL.clearance_window[1])
    assert gp.nlp.constraint("stance/path:late_clearance").size > 0


def _standing_postures(robot, stride, durations):
    q0 = robot.q_reference()
    q1 = robot.symmetry.permutation_q() @ q0
    q1[0] += stride.step_length
    return [0.0, stride.half_period], [q0, q1]


SKIP = GaitSchedule(
    name="skip",
    phases=(
        PhaseSchedule(
            "push_off",
            contacts=(REFERENCE,),
            stance=REFERENCE,
            intervals=4,
            ground=(Ground("swing_above_ground", (OTHER,)),),
            start=(Invariants("stance_invariants", (REFERENCE,)),),
        ),
        PhaseSchedule(
            "flight",
            contacts=(),
            stance=None,
            intervals=3,
            ground=(Ground("feet_above_ground", (REFERENCE, OTHER)),),
            end=(FootPose("touchdown", OTHER, 1.0),),
        ),
        PhaseSchedule("landing", contacts=(OTHER,), stance=OTHER, intervals=4),
    ),
    transitions=(Liftoff("liftoff"), Touchdown("touchdown", OTHER, 1.0)),
    periodicity=PeriodicitySchedule(),
    first_phase_fraction=0.4,
    stride_law=RUN_SCHEDULE.stride_law,
    key_postures=_standing_postures,
)
"""A third gait: single support, flight, single support on the other foot."""


def test_a_three_phase_gait_is_a_new_schedule(robot):
    gp = build_gait(robot, SKIP, "rigid", 0.4, 0.01, GaitOptions(backend="builtin"))
    assert [ph.name for ph in gp.phases] == ["push_off", "flight", "landing"]
    assert gp.contacts == {"push_off": ("left",), "flight": (), "landing": ("right",)}
    assert [t.name for t in gp.problem.transitions] == ["liftoff", "touchdown"]
    durations = gp.nlp.durations(gp.nlp.guess)
    assert sum(durations.values()) == pytest.approx(gp.stride.half_period)
    assert durations["push_off"] == pytest.approx(0.4 * gp.stride.half_period)
    f, g = gp.nlp.evaluate(gp.nlp.guess)
    assert np.isfinite(f) and np.all(np.isfinite(g))


def test_a_schedule_is_checked(robot):
    with pytest.raises(ProblemDefinitionError, match="transitions"):
        replace(WALK_SCHEDULE, transitions=())
    wrong = replace(RUN_SCHEDULE, transitions=(Touchdown("touchdown", REFERENCE, 1.0),))
    with pytest.raises(ProblemDefinitionError, match="not in contact"):
        build_gait(robot, wrong, "rigid", 0.4, 0.01, SMALL)
    with pytest.raises(ProblemDefinitionError, match="phases"):
        build_gait(robot, "walk", "rigid", 0.4, 0.01, GaitOptions(intervals=(4, 4, 4)))
