"""Robot validation at load: physically invalid robots are refused with a typed error."""

from __future__ import annotations

import re
from pathlib import Path

import pytest

from biped_opt import FootSpec, load_robot
from biped_opt.cli import main
from biped_opt.errors import (
    ActuationError,
    FootError,
    InertialError,
    InvalidNumberError,
    MirrorError,
    RobotDescriptionError,
    RobotNotFoundError,
)
from biped_opt.model.resources import example_robot_data_dir

POINTFOOT = Path(__file__).parent / "data" / "pointfoot_biped.urdf"
FEET = [FootSpec("left", "foot_a"), FootSpec("right", "foot_b")]
PAIRS = [("hip_a", "hip_b"), ("knee_a", "knee_b")]


def _edit(tmp_path: Path, old: str, new: str, count: int = 1) -> Path:
    text = POINTFOOT.read_text()
    assert text.count(old) >= count, old
    path = tmp_path / "robot.urdf"
    path.write_text(text.replace(old, new, count))
    return path


THIGH_A_MASS = '<mass value="0.9"/>'
THIGH_A_INERTIA = 'ixx="0.00312" ixy="0" ixz="0" iyy="0.00312" iyz="0" izz="0.00024"'


@pytest.mark.parametrize(
    ("old", "new", "error", "pattern"),
    [
        (THIGH_A_MASS, '<mass value="-0.9"/>', InertialError, r"'thigh_a' has mass -0.9 kg"),
        (THIGH_A_MASS, '<mass value="nan"/>', InvalidNumberError, r"'thigh_a'.*'nan'"),
        (THIGH_A_MASS, '<mass value="heavy"/>', InvalidNumberError, r"'thigh_a'.*'heavy'"),
        (
            THIGH_A_INERTIA,
            'ixx="0.00312" ixy="0" ixz="0" iyy="-0.5" iyz="0" izz="0.00024"',
            InertialError,
            r"'thigh_a'.*principal moments.*-0.5",
        ),
        (
            THIGH_A_INERTIA,
            'ixx="0.001" ixy="0" ixz="0" iyy="0.001" iyz="0" izz="0.005"',
            InertialError,
            r"'thigh_a'.*triangle inequality",
        ),
        (
            '<origin xyz="0 0.08 0" rpy="0 0 0"/>',
            '<origin xyz="0 inf 0" rpy="0 0 0"/>',
            InvalidNumberError,
            r"joint 'hip_a' <origin> has xyz='0 inf 0'",
        ),
        (
            '<limit lower="-1.5" upper="1.5" effort="10" velocity="12"/>',
            '<limit lower="1.5" upper="-1.5" effort="10" velocity="12"/>',
            RobotDescriptionError,
            r"joint 'hip_a'.*lower <= upper",
        ),
        (
            '<limit lower="-1.5" upper="1.5" effort="10" velocity="12"/>',
            '<limit lower="-1.5" upper="1.5" effort="-10" velocity="12"/>',
            RobotDescriptionError,
            r"joint 'hip_a'.*effort >= 0",
        ),
    ],
)
def test_invalid_numbers_and_inertias_are_named(tmp_path, old, new, error, pattern):
    path = _edit(tmp_path, old, new)
    with pytest.raises(error, match=pattern):
        load_robot(path, feet=FEET, joint_pairs=PAIRS)


def test_zero_axis_is_refused(tmp_path):
    text = POINTFOOT.read_text().replace('<axis xyz="0 1 0"/>', '<axis xyz="0 0 0"/>', 1)
    path = tmp_path / "robot.urdf"
    path.write_text(text)
    with pytest.raises(RobotDescriptionError, match=r"joint 'hip_a' has axis xyz='0 0 0'"):
        load_robot(path, feet=FEET, joint_pairs=PAIRS)


def test_all_links_massless(tmp_path):
    text = re.sub(r'<mass value="[0-9.]+"/>', '<mass value="0"/>', POINTFOOT.read_text())
    text = re.sub(r"<inertia [^>]*/>", "", text)
    path = tmp_path / "robot.urdf"
    path.write_text(text)
    with pytest.raises(InertialError, match="total mass is 0.0 kg"):
        load_robot(path, feet=FEET, joint_pairs=PAIRS)


def test_robot_without_actuators(tmp_path):
    path = _edit(tmp_path, 'effort="10"', 'effort="0"', count=4)
    path.write_text(POINTFOOT.read_text().replace('effort="10"', 'effort="0"'))
    with pytest.raises(ActuationError, match=r"no joint is actuated \(movable joints: hip_a"):
        load_robot(path, feet=FEET, joint_pairs=PAIRS)


def test_same_frame_for_both_feet():
    with pytest.raises(FootError, match=r"share the frame\(s\) \['foot_a'\]"):
        load_robot(
            POINTFOOT,
            feet=[FootSpec("left", "foot_a"), FootSpec("right", "foot_a")],
            joint_pairs=PAIRS,
        )


@pytest.mark.parametrize(
    "pairs",
    [
        [("hip_a", "hip_a"), ("hip_b", "hip_b"), ("knee_a", "knee_a"), ("knee_b", "knee_b")],
        [("hip_a", "knee_b"), ("knee_a", "hip_b")],
    ],
    ids=["self-paired", "crossed"],
)
def test_pairs_that_do_not_mirror(pairs):
    with pytest.raises(MirrorError, match="hip_a"):
        load_robot(POINTFOOT, feet=FEET, joint_pairs=pairs)


def test_crossed_pairs_with_equal_limits_fail_the_kinematic_check(tmp_path):
    knee = '<limit lower="0" upper="2.2" effort="10" velocity="12"/>'
    path = tmp_path / "robot.urdf"
    path.write_text(
        POINTFOOT.read_text().replace(
            knee, knee.replace('lower="0" upper="2.2"', 'lower="-1.5" upper="1.5"')
        )
    )
    with pytest.raises(MirrorError, match="does not mirror the robot.*hip_a:knee_b"):
        load_robot(path, feet=FEET, joint_pairs=[("hip_a", "knee_b"), ("knee_a", "hip_b")])


def test_paired_joints_with_different_limits(tmp_path):
    path = _edit(
        tmp_path,
        '<limit lower="0" upper="2.2" effort="10" velocity="12"/>',
        '<limit lower="0" upper="1.2" effort="10" velocity="12"/>',
    )
    with pytest.raises(MirrorError, match=r"\('knee_a', 'knee_b'\): position limits"):
        load_robot(path, feet=FEET, joint_pairs=PAIRS)


def test_asymmetric_masses_and_the_opt_out(tmp_path):
    path = _edit(tmp_path, '<mass value="0.6"/>', '<mass value="0.8"/>')
    with pytest.raises(MirrorError, match="mirrored masses and inertias"):
        load_robot(path, feet=FEET, joint_pairs=PAIRS)
    robot = load_robot(path, feet=FEET, joint_pairs=PAIRS, mirrored_inertia=False)
    assert robot.mass == pytest.approx(7.2)


def test_valid_robots_still_load():
    assert load_robot(POINTFOOT, feet=FEET, joint_pairs=PAIRS).mass == pytest.approx(7.0)
    assert load_robot("softlegs").na == 6


def test_cli_reports_an_invalid_robot_in_one_line(tmp_path, capsys):
    path = _edit(tmp_path, THIGH_A_MASS, '<mass value="-0.9"/>')
    code = main(
        ["describe", str(path), "--foot", "left=foot_a", "--foot", "right=foot_b"]
        + ["--pair", "hip_a:hip_b", "--pair", "knee_a:knee_b"]
    )
    err = capsys.readouterr().err.strip()
    assert code == 2
    assert len(err.splitlines()) == 1 and "thigh_a" in err and "-0.9" in err


requires_erd = pytest.mark.skipif(example_robot_data_dir() is None, reason="no example-robot-data")


@requires_erd
@pytest.mark.parametrize("name", ["talos", "solo12", "bolt"])
def test_example_robot_data_names_beyond_the_description_folders(name):
    """talos lives in talos_data/robots, solo12 and bolt in <folder>/robots: found by name, and
    reduced to their sagittal joints (example-robot-data robots are reduced by default)."""
    robot = load_robot(name)
    assert robot.source == "example-robot-data"
    assert robot.locked_joints  # 3D robots: the out-of-plane joints are locked
    assert robot.na > 0
    with pytest.raises(RobotDescriptionError, match="sagittal_reduction=True"):
        load_robot(name, sagittal_reduction=False)


@requires_erd
def test_example_robot_data_without_urdf():
    with pytest.raises(RobotNotFoundError, match="'cassie'.*has no URDF file.*cassie.sdf"):
        load_robot("cassie")


@requires_erd
def test_talos_feet_and_pairs_are_checked():
    robot = load_robot("talos")
    assert [f.frame for f in robot.feet] == ["left_sole_link", "right_sole_link"]
    assert ("leg_left_4_joint", "leg_right_4_joint") in robot.symmetry.joint_pairs


def test_extension_numbers_are_checked_too(tmp_path):
    from biped_opt.model.resources import builtin_urdf

    text = builtin_urdf("softlegs").read_text()
    old = '<biped_opt:actuator joint="left_hip" torque_limit="6" motor_inertia="0.0233"'
    assert old in text
    path = tmp_path / "softlegs.urdf"
    path.write_text(text.replace(old, old.replace('"0.0233"', '"nan"')))
    with pytest.raises(InvalidNumberError, match=r"actuator 'left_hip' has motor_inertia='nan'"):
        load_robot(path)
    path.write_text(text.replace(old, old.replace('torque_limit="6"', 'torque_limit="7"')))
    with pytest.raises(MirrorError, match=r"'left_hip', 'right_hip'.*torque_limit 7.0 and 6.0"):
        load_robot(path)


def test_pairs_with_opposite_axes_and_mirrored_limits_are_valid(tmp_path):
    """knee_b's frame turned by pi about x (its axis is -y in the world, the shank and foot
    placed accordingly) with limits [-2.2, 0] mirrors knee_a (+y, [0, 2.2]): sign -1."""
    text = POINTFOOT.read_text()
    cut = text.index('<link name="shank_b">')
    head, tail = text[:cut], text[cut:]
    tail = tail.replace('<origin xyz="0 0 -0.1" rpy="0 0 0"/>', '<origin xyz="0 0 0.1"/>')
    tail = tail.replace(
        '<origin xyz="0 0 -0.2" rpy="0 0 0"/>',
        '<origin xyz="0 0 -0.2" rpy="3.141592653589793 0 0"/>',
        1,
    )
    tail = tail.replace('<origin xyz="0 0 -0.2" rpy="0 0 0"/>', '<origin xyz="0 0 0.2"/>', 1)
    flipped = tail.replace('lower="0" upper="2.2"', 'lower="-2.2" upper="0"', 1)
    path = tmp_path / "robot.urdf"
    path.write_text(head + flipped)
    robot = load_robot(path, feet=FEET, joint_pairs=PAIRS)
    assert robot.symmetry.signs == (1, -1)
    path.write_text(head + tail)  # opposite axis, same (not mirrored) limits
    with pytest.raises(MirrorError, match="knee_a.*knee_b.*position limits"):
        load_robot(path, feet=FEET, joint_pairs=PAIRS)
