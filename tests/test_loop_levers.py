"""The loop lever scale (load_robot(loop_lever_scale=...)): geometry, transmission, records."""

from __future__ import annotations

import math

import numpy as np
import pytest

from biped_opt import load_robot
from biped_opt.commands._options import load_robot_from_options
from biped_opt.errors import RobotDescriptionError
from biped_opt.model.loops import close_loops, loop_residual
from biped_opt.results.robot import load_result_robot, robot_record
from biped_opt.study.settings import StudySettings, load_study_robot

SIDES = ("left", "right")


def _frame_translation(robot, name):
    return robot.model.frames[robot.model.getFrameId(name)].placement.translation.copy()


def _foot_rate(robot, side: str, crank: float, h: float = 1e-6) -> float:
    """d(foot hinge angle) / d(crank angle) at a crank angle, by central differences."""
    i_crank = robot.joint_v_index(f"{side}_ankle")
    i_foot = robot.joint_v_index(f"{side}_foot_hinge")
    out = []
    for c in (crank - h, crank + h):
        q = np.zeros(robot.nq)
        q[i_crank] = c
        out.append(close_loops(robot, q)[i_foot])
    return (out[1] - out[0]) / (2 * h)


def test_scale_one_is_the_urdf_linkage():
    a, b = load_robot("softlegs"), load_robot("softlegs", loop_lever_scale=1.0)
    for loop_a, loop_b in zip(a.loops, b.loops, strict=True):
        for f in ("frame_a", "frame_b"):
            assert np.array_equal(
                _frame_translation(a, getattr(loop_a, f)), _frame_translation(b, getattr(loop_b, f))
            )
    assert np.array_equal(a.q_reference(), b.q_reference())
    assert a.loop_lever_scale == b.loop_lever_scale == 1.0


@pytest.mark.parametrize("scale", [0.8, 1.25])
def test_scaled_lever_closes_and_sets_the_transmission(scale):
    base, robot = load_robot("softlegs"), load_robot("softlegs", loop_lever_scale=scale)
    assert robot.loop_lever_scale == scale
    # closed at the zero configuration and at the (re-solved) reference posture
    assert np.abs(loop_residual(robot, np.zeros(robot.nq))).max() < 1e-12
    assert np.abs(loop_residual(robot, robot.q_reference())).max() < 1e-10
    for side in SIDES:
        loop = next(lp for lp in robot.loops if lp.name == f"{side}_ankle_loop")
        ref = next(lp for lp in base.loops if lp.name == loop.name)
        lever = _frame_translation(robot, loop.frame_b)
        lever0 = _frame_translation(base, ref.frame_b)
        assert np.allclose(lever[[0, 2]], scale * lever0[[0, 2]])
        # near the zero posture the foot turns 1/scale times as fast as the crank
        assert _foot_rate(robot, side, 0.0) == pytest.approx(1.0 / scale, rel=1e-6)
        assert _foot_rate(base, side, 0.0) == pytest.approx(1.0, rel=1e-6)
        # the crank's whole range stays assemblable
        for crank in (-0.7, 0.7):
            assert math.isfinite(_foot_rate(robot, side, crank))
    # the robot's masses are those of the URDF
    assert robot.mass == pytest.approx(base.mass, abs=1e-12)


@pytest.mark.parametrize("bad", [0.0, -1.0, math.nan, math.inf, "long"])
def test_invalid_scale_is_refused(bad):
    with pytest.raises(RobotDescriptionError, match="loop lever scale must be a finite number > 0"):
        load_robot("softlegs", loop_lever_scale=bad)
    with pytest.raises(RobotDescriptionError, match="loop lever scale"):
        StudySettings(loop_lever_scale=bad)


def test_a_loop_open_at_zero_cannot_be_scaled(tmp_path):
    from biped_opt.model.resources import resolve_robot

    path, _ = resolve_robot("softlegs")
    text = path.read_text(encoding="utf-8")
    # the coupler 2 mm longer: still closable by the passive joints, but open at zero
    marker = '<parent_origin xyz="0 0 -0.1"'
    assert text.count(marker) == 2
    urdf = tmp_path / "softlegs_open.urdf"
    urdf.write_text(text.replace(marker, '<parent_origin xyz="0 0 -0.102"'), encoding="utf-8")
    load_robot(urdf)  # loads with the URDF's linkage
    with pytest.raises(RobotDescriptionError, match="open by 0.002 m in the zero configuration"):
        load_robot(urdf, loop_lever_scale=1.25)


def test_the_scale_is_recorded_and_reloaded(tmp_path):
    robot = load_robot("softlegs", loop_lever_scale=1.25)
    record = robot_record(robot)
    assert record["loop_lever_scale"] == 1.25
    again = load_result_robot({"robot_record": record}, tmp_path)
    assert again.loop_lever_scale == 1.25
    assert np.allclose(again.q_reference(), robot.q_reference())
    old = dict(record)
    del old["loop_lever_scale"]  # a record written before the option: the URDF's linkage
    assert load_result_robot({"robot_record": old}, tmp_path).loop_lever_scale == 1.0
    cli = load_robot_from_options({"robot": "softlegs", "loop_lever_scale": 0.8})
    assert cli.loop_lever_scale == 0.8


def test_study_settings_load_the_scaled_robot():
    settings = StudySettings(loop_lever_scale=0.8)
    assert StudySettings.from_dict(settings.to_dict()) == settings
    assert StudySettings.from_dict({}).loop_lever_scale == 1.0
    robot = load_study_robot("softlegs", settings)
    assert robot.loop_lever_scale == 0.8
    assert load_study_robot("softlegs", StudySettings()).loop_lever_scale == 1.0
