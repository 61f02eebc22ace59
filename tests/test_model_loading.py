"""Loading robots other than SoftLegs: user URDFs, example-robot-data, and bad input."""

from __future__ import annotations

import re
from pathlib import Path

import numpy as np
import pinocchio as pin
import pytest
import yourdfpy

from biped_opt import FootSpec, load_robot
from biped_opt.errors import (
    ActuationError,
    RobotDescriptionError,
    RobotNotFoundError,
    SymmetryError,
    UnknownNameError,
)
from biped_opt.model import frame_planar_pose
from biped_opt.model.resources import builtin_urdf, example_robot_data_dir
from biped_opt.model.robot_spec import parse_foot, parse_pair, robot_arguments

DATA = Path(__file__).parent / "data"
POINTFOOT = DATA / "pointfoot_biped.urdf"
POINTFOOT_ARGS = {
    "feet": [FootSpec("left", "foot_a"), FootSpec("right", "foot_b")],
    "joint_pairs": [("hip_a", "hip_b"), ("knee_a", "knee_b")],
}


def _write(tmp_path: Path, text: str, name: str = "robot.urdf") -> Path:
    path = tmp_path / name
    path.write_text(text)
    return path


def _y_axes(robot) -> list[np.ndarray]:
    m, d = robot.model, robot.model.createData()
    pin.computeJointJacobians(m, d, robot.q_reference())
    out = []
    for j in range(1, m.njoints):
        if m.joints[j].shortname().startswith("JointModelP"):
            continue
        col = pin.getJointJacobian(m, d, j, pin.LOCAL_WORLD_ALIGNED)[3:, m.joints[j].idx_v]
        out.append(col)
    return out


# ------------------------------------------------------------------------ the point-foot biped


def test_pointfoot_biped_with_explicit_feet_and_pairs():
    robot = load_robot(POINTFOOT, **POINTFOOT_ARGS)
    assert robot.model.nq == robot.model.nv == 7
    assert robot.actuated_joints == ("hip_a", "knee_a", "hip_b", "knee_b")
    assert [(f.name, f.kind, f.frame, f.heel, f.toe) for f in robot.feet] == [
        ("left", "point", "foot_a", None, None),
        ("right", "point", "foot_b", None, None),
    ]
    assert robot.feet[0].contact_frames == ("foot_a",)
    assert 5.0 <= robot.mass <= 10.0
    assert 0.3 <= robot.leg_length <= 0.5
    for a in robot.actuators:  # defaults: torque limit = URDF effort, no motor model
        assert (a.torque_limit, a.motor_inertia, a.motor_damping) == (10.0, 0.0, 0.0)
    P = robot.symmetry.permutation_q()
    np.testing.assert_array_equal(P @ P, np.eye(7))
    assert P[robot.joint_v_index("hip_b"), robot.joint_v_index("hip_a")] == 1.0
    Pa = robot.symmetry.permutation_actuated()
    np.testing.assert_array_equal(
        Pa, np.array([[0, 0, 1, 0], [0, 0, 0, 1], [1, 0, 0, 0], [0, 1, 0, 0]])
    )
    q = robot.q_reference()
    d = robot.model.createData()
    for foot in robot.feet:
        assert abs(frame_planar_pose(robot.model, d, q, foot.frame)[1]) < 1e-12
    assert q[1] == pytest.approx(0.4)


def test_pointfoot_defaults_and_motor_arguments():
    robot = load_robot(POINTFOOT, motor_inertia=0.01, motor_damping=0.2)
    assert robot.feet == ()  # no sole frames, none given
    assert robot.symmetry.joint_pairs == ()  # no left/right words: every joint maps to itself
    np.testing.assert_array_equal(robot.symmetry.permutation_q(), np.eye(7))
    assert all(a.motor_inertia == 0.01 and a.motor_damping == 0.2 for a in robot.actuators)


def test_pointfoot_kinematics_agree_with_yourdfpy():
    robot = load_robot(POINTFOOT, **POINTFOOT_ARGS)
    urdf = yourdfpy.URDF.load(str(POINTFOOT), load_meshes=False)
    m, d = robot.model, robot.model.createData()
    rng = np.random.default_rng(5)
    for _ in range(20):
        q = np.concatenate(
            [rng.uniform(-1, 1, 3), rng.uniform(m.lowerPositionLimit[3:], m.upperPositionLimit[3:])]
        )
        urdf.update_cfg({n: q[robot.joint_v_index(n)] for n in urdf.actuated_joint_names})
        pin.framesForwardKinematics(m, d, q)
        root = d.oMf[m.getFrameId("torso")]
        for f in ("foot_a", "foot_b"):
            T = (root.inverse() * d.oMf[m.getFrameId(f)]).homogeneous
            np.testing.assert_allclose(T, urdf.get_transform(f, "torso"), atol=1e-10)


def test_cli_option_helpers():
    assert parse_foot("left=foot_a") == FootSpec("left", "foot_a")
    assert parse_foot("right=s,heel=h,toe=t") == FootSpec("right", "s", "h", "t")
    assert parse_pair("hip_a:hip_b") == ("hip_a", "hip_b")
    kwargs = robot_arguments(["left=foot_a", "right=foot_b"], ["hip_a:hip_b", "knee_a:knee_b"])
    robot = load_robot(POINTFOOT, **kwargs)
    assert robot.symmetry.joint_pairs == (("hip_a", "hip_b"), ("knee_a", "knee_b"))
    for bad in ("middle=foot", "left", "left=", "left=f,heel=h,ankle=a", "left=f,heel=h,heel=g"):
        with pytest.raises(RobotDescriptionError, match="SIDE=FRAME"):
            parse_foot(bad)
    for bad in ("hip_a", "hip_a:", ":b", "a:b:c"):
        with pytest.raises(SymmetryError, match="JOINT_A:JOINT_B"):
            parse_pair(bad)


def test_floating_root_and_continuous_joint_are_replaced(tmp_path):
    text = POINTFOOT.read_text()
    text = text.replace(
        '<robot name="pointfoot_biped">',
        '<robot name="pointfoot_biped">\n  <link name="world"/>\n'
        '  <joint name="root" type="floating"><parent link="world"/><child link="torso"/></joint>',
    )
    for hip in ("hip_a", "hip_b"):  # both: paired joints must have mirrored limits
        text = text.replace(
            f'<joint name="{hip}" type="revolute">', f'<joint name="{hip}" type="continuous">'
        )
    robot = load_robot(_write(tmp_path, text), **POINTFOOT_ARGS)
    m = robot.model
    assert m.nq == m.nv == 7
    assert m.frames[m.getFrameId("torso")].parentJoint == m.getJointId("base_pitch")
    j = m.joints[m.getJointId("hip_a")]
    assert np.isinf(m.lowerPositionLimit[j.idx_q]) and np.isinf(m.upperPositionLimit[j.idx_q])


# ------------------------------------------------------------------------ example-robot-data

requires_erd = pytest.mark.skipif(example_robot_data_dir() is None, reason="no example-robot-data")


@requires_erd
def test_example_robot_data_planar_double_pendulum(tmp_path):
    """Joint axes along x: the whole robot is turned so that they are along world y.

    The URDF as shipped has no actuator (every effort limit is 0) and is refused; with efforts
    it loads.
    """
    with pytest.raises(ActuationError, match="no joint is actuated"):
        load_robot("double_pendulum")
    path = example_robot_data_dir() / "double_pendulum_description" / "urdf"
    text = (path / "double_pendulum.urdf").read_text()
    text = re.sub(r'effort="0"', 'effort="5"', text)
    robot = load_robot(_write(tmp_path, text))
    assert robot.model.nq == robot.model.nv == 5
    assert robot.locked_joints == ()
    for axis in _y_axes(robot):
        np.testing.assert_allclose(np.abs(axis), [0, 1, 0], atol=1e-12)


@requires_erd
def test_example_robot_data_sagittal_reduction_romeo():
    robot = load_robot("romeo")
    full = pin.buildModelFromUrdf(
        str(example_robot_data_dir() / "romeo_description" / "urdf" / "romeo.urdf")
    )
    m = robot.model
    assert m.nq == m.nv and m.nq < full.nq + 3
    # locked bodies keep their mass (the fixed-base probe puts the root link on the universe)
    assert robot.mass == pytest.approx(sum(robot.link_masses.values()))
    assert robot.mass == pytest.approx(pin.computeTotalMass(robot.model))
    assert robot.mass > pin.computeTotalMass(full)
    for axis in _y_axes(robot):  # romeo's URDF axes are rounded to ~1e-7
        np.testing.assert_allclose(np.abs(axis), [0, 1, 0], atol=1e-6)
    assert "LHipRoll" in robot.locked_joints and "LHipPitch" in robot.actuated_joints
    assert ("LKneePitch", "RKneePitch") in robot.symmetry.joint_pairs
    assert [f.frame for f in robot.feet] == ["l_sole", "r_sole"]
    q = robot.q_reference()
    d = m.createData()
    for foot in robot.feet:
        assert abs(frame_planar_pose(m, d, q, foot.frame)[1]) < 1e-10
    P = robot.symmetry.permutation_q()
    np.testing.assert_array_equal(P @ P, np.eye(m.nq))


@requires_erd
def test_example_robot_data_3d_file_without_reduction_is_rejected():
    path = example_robot_data_dir() / "romeo_description" / "urdf" / "romeo.urdf"
    with pytest.raises(RobotDescriptionError, match="sagittal_reduction=True"):
        load_robot(path)


# ------------------------------------------------------------------------ bad input


def test_missing_file():
    with pytest.raises(RobotNotFoundError, match=r"does not exist.*\.urdf path"):
        load_robot("/nonexistent/robot.urdf")


def test_unknown_robot_name_lists_the_known_ones():
    with pytest.raises(RobotNotFoundError, match="softlegs"):
        load_robot("no_such_robot")


def test_malformed_xml(tmp_path):
    path = _write(tmp_path, POINTFOOT.read_text().replace("</robot>", "</robt>"))
    with pytest.raises(RobotDescriptionError, match="not well-formed XML"):
        load_robot(path)
    path = _write(tmp_path, "<?xml version='1.0'?><model name='x'/>", "other.urdf")
    with pytest.raises(RobotDescriptionError, match="expected <robot>"):
        load_robot(path)


def test_unknown_foot_frame_lists_the_frames():
    with pytest.raises(UnknownNameError, match="unknown frame 'foot_c'.*foot_a, foot_a_joint"):
        load_robot(POINTFOOT, feet=[("left", "foot_a"), ("right", "foot_c")])


def test_bad_feet_sides():
    with pytest.raises(RobotDescriptionError, match="one 'left' and one 'right'"):
        load_robot(POINTFOOT, feet=[("left", "foot_a"), ("left", "foot_b")])
    with pytest.raises(RobotDescriptionError, match="both heel and toe"):
        load_robot(POINTFOOT, feet=[FootSpec("left", "foot_a", heel="foot_a"), ("right", "foot_b")])


def test_unknown_link_in_a_joint(tmp_path):
    text = POINTFOOT.read_text().replace('<child link="shank_a"/>', '<child link="shnak_a"/>')
    with pytest.raises(UnknownNameError, match="unknown link 'shnak_a'.*shank_a"):
        load_robot(_write(tmp_path, text))


def test_joint_axis_not_perpendicular_to_the_plane(tmp_path):
    text = POINTFOOT.read_text()
    start = text.index('<joint name="knee_a"')
    end = text.index("</joint>", start)
    text = text[:start] + text[start:end].replace('xyz="0 1 0"', 'xyz="1 0 0"') + text[end:]
    with pytest.raises(RobotDescriptionError, match=r"'knee_a'.*\[1\.0, 0\.0, 0\.0\].*x–z"):
        load_robot(_write(tmp_path, text))


def test_loop_closure_naming_a_missing_link(tmp_path):
    text = builtin_urdf("softlegs").read_text()
    text = text.replace(
        '<child link="left_foot"/>\n    <child_origin',
        '<child link="left_fut"/>\n    <child_origin',
    )
    with pytest.raises(
        UnknownNameError, match="left_ankle_loop.*unknown link 'left_fut'.*left_foot"
    ):
        load_robot(_write(tmp_path, text))


def test_actuator_element_on_a_missing_joint(tmp_path):
    text = (
        builtin_urdf("softlegs")
        .read_text()
        .replace('actuator joint="left_knee"', 'actuator joint="left_kne"')
    )
    with pytest.raises(UnknownNameError, match="unknown joint 'left_kne'"):
        load_robot(_write(tmp_path, text))


@pytest.mark.parametrize(
    ("pairs", "message"),
    [
        ([("hip_a", "hip_c"), ("knee_a", "knee_b")], "unknown joint 'hip_c'"),
        ([("hip_a", "hip_b"), ("hip_a", "knee_b"), ("knee_a", "knee_b")], "two symmetry pairs"),
        ([("hip_a", "hip_b")], r"\['knee_a', 'knee_b'\] are in no symmetry pair"),
        ([("hip_a", "knee_b"), ("knee_a", "hip_b"), ("base_x", "base_z")], "base joint"),
        ([("hip_a", "hip_b", "knee_a")], "two joint names"),
    ],
)
def test_bad_symmetry_maps(pairs, message):
    with pytest.raises(SymmetryError, match=message):
        load_robot(POINTFOOT, joint_pairs=pairs)


def test_symmetry_pair_of_different_types(tmp_path):
    text = POINTFOOT.read_text()
    start = text.index('<joint name="knee_b"')
    end = text.index("</joint>", start)
    block = (
        text[start:end]
        .replace('type="revolute"', 'type="prismatic"')
        .replace('xyz="0 1 0"', 'xyz="0 0 1"')
    )
    text = text[:start] + block + text[end:]
    with pytest.raises(SymmetryError, match="different types"):
        load_robot(_write(tmp_path, text), **POINTFOOT_ARGS)


def test_symmetry_pair_of_actuated_and_passive(tmp_path):
    text = POINTFOOT.read_text()
    start = text.index('<joint name="knee_b"')
    end = text.index("</joint>", start)
    text = text[:start] + text[start:end].replace('effort="10"', 'effort="0"') + text[end:]
    with pytest.raises(SymmetryError, match="actuated and a passive"):
        load_robot(_write(tmp_path, text), **POINTFOOT_ARGS)


def test_side_word_without_mirror(tmp_path):
    text = builtin_urdf("softlegs").read_text()
    text = re.sub(r"\bright_hip\b", "other_hip", text)
    with pytest.raises(SymmetryError, match="'left_hip' names a side.*'right_hip' does not exist"):
        load_robot(_write(tmp_path, text))


def test_feet_found_on_one_side_only(tmp_path):
    text = builtin_urdf("softlegs").read_text()
    text = re.sub(r"\bright_sole\b", "right_plate", text)
    with pytest.raises(RobotDescriptionError, match="no 'right_sole' frame.*--foot"):
        load_robot(_write(tmp_path, text))


def test_robot_files_are_package_data():
    """The built-in robots live under biped_opt/robots, the package-data path of pyproject.toml."""
    import biped_opt
    from biped_opt.model.resources import builtin_robot_names, builtin_robots_dir

    package_dir = Path(biped_opt.__file__).parent / "robots"
    assert (package_dir / "softlegs_description" / "urdf" / "softlegs.urdf").is_file()
    assert builtin_robots_dir() is not None and "softlegs" in builtin_robot_names()
