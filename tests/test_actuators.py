"""Actuator parameters: SRDF rotor params (through Pinocchio), transmissions, options, sources."""

from __future__ import annotations

import re

import numpy as np
import pinocchio as pin
import pytest

from biped_opt import load_robot
from biped_opt.errors import RobotDescriptionError, RobotNotFoundError, UnknownNameError
from biped_opt.model.actuators import (
    COMMON,
    parse_joint_values,
    require_motor_inertia,
    zero_inertia_warning,
)
from biped_opt.model.resources import builtin_urdf, example_robot_data_dir

POINTFOOT = builtin_urdf("pointfoot_biped")
POINTFOOT_SRDF = POINTFOOT.parents[1] / "srdf" / "pointfoot_biped.srdf"
ARGS = {
    "feet": [("left", "foot_a"), ("right", "foot_b")],
    "joint_pairs": [("hip_a", "hip_b"), ("knee_a", "knee_b")],
}


def _talos():
    root = example_robot_data_dir()
    if root is None:
        pytest.fail("example-robot-data (a dependency of biped_opt) is not installed")
    return root / "talos_data" / "robots" / "talos_reduced.urdf", root / "talos_data" / "srdf" / (
        "talos.srdf"
    )


def test_srdf_rotor_params_give_reflected_inertia_as_pinocchio_reads_them():
    """talos' SRDF <rotor_params>: motor inertia = rotor inertia x gear ratio^2, compared with
    pinocchio.loadRotorParameters on the full 3D model (and with the armature it sets)."""
    urdf, srdf = _talos()
    robot = load_robot(urdf, sagittal_reduction=True, srdf=srdf)
    full = pin.buildModelFromUrdf(str(urdf))
    pin.loadRotorParameters(full, str(srdf), False)
    assert robot.na > 0
    checked = 0
    for a in robot.actuators:
        iv = full.joints[full.getJointId(a.joint)].idx_v
        expected = full.rotorInertia[iv] * full.rotorGearRatio[iv] ** 2
        assert a.motor_inertia == pytest.approx(expected, rel=1e-12)
        assert a.motor_inertia == pytest.approx(full.armature[iv], rel=1e-12)
        assert a.sources["motor_inertia"].startswith("SRDF talos.srdf")
        checked += expected > 0
    assert checked == robot.na  # every planar actuator of talos has rotor data (1e-5 x 100^2)
    # the robot's own model keeps a zero armature: the actuation models add the motor inertia
    assert np.all(robot.model.armature == 0.0)


def test_packaged_srdf_and_precedence_of_options():
    robot = load_robot(
        POINTFOOT,
        **ARGS,
        srdf=POINTFOOT_SRDF,
        motor_inertia={"hip_a": 0.03, "hip_b": 0.03},
        motor_damping=0.2,
        torque_limit={COMMON: 8.0, "knee_a": 9.0, "knee_b": 9.0},
    )
    spec = {a.joint: a for a in robot.actuators}
    assert spec["hip_a"].motor_inertia == 0.03  # option beats the SRDF
    assert spec["hip_a"].sources["motor_inertia"] == "option --motor-inertia"
    assert spec["knee_a"].motor_inertia == pytest.approx(4e-6 * 50**2)  # the SRDF
    assert "rotor 4e-06 x gear 50^2" in spec["knee_a"].sources["motor_inertia"]
    assert all(a.motor_damping == 0.2 for a in robot.actuators)
    assert [spec[j].torque_limit for j in ("hip_a", "knee_a", "hip_b", "knee_b")] == [8, 9, 8, 9]
    plain = load_robot(POINTFOOT, **ARGS)
    assert all(a.motor_inertia == 0.0 for a in plain.actuators)
    assert all(a.torque_limit == 10.0 for a in plain.actuators)  # <limit effort>
    assert plain.actuators[0].sources["torque_limit"] == "URDF <limit effort>"


def _pointfoot_with(elements: str) -> str:
    text = POINTFOOT.read_text()
    return text.replace("</robot>", elements + "\n</robot>")


def test_rotor_inertia_with_transmission_reduction(tmp_path):
    elements = """
  <transmission name="t_hip_a"><type>transmission_interface/SimpleTransmission</type>
    <joint name="hip_a"><hardwareInterface>EffortJointInterface</hardwareInterface></joint>
    <actuator name="m_hip_a"><mechanicalReduction>30</mechanicalReduction></actuator>
  </transmission>
  <transmission name="t_hip_b"><joint name="hip_b"/><mechanicalReduction>30</mechanicalReduction>
  </transmission>
  <biped_opt:actuator xmlns:biped_opt="urn:biped_opt:urdf-extensions:1" joint="hip_a"
      rotor_inertia="1e-5"/>
  <biped_opt:actuator xmlns:biped_opt="urn:biped_opt:urdf-extensions:1" joint="hip_b"
      rotor_inertia="1e-5"/>
  <biped_opt:actuator xmlns:biped_opt="urn:biped_opt:urdf-extensions:1" joint="knee_a"
      rotor_inertia="1e-5" gear_ratio="20" motor_damping="0.1" torque_limit="7"/>
  <biped_opt:actuator xmlns:biped_opt="urn:biped_opt:urdf-extensions:1" joint="knee_b"
      motor_inertia="0.004" motor_damping="0.1" torque_limit="7"/>"""
    path = tmp_path / "with_transmissions.urdf"
    path.write_text(_pointfoot_with(elements))
    spec = {a.joint: a for a in load_robot(path, **ARGS).actuators}
    assert spec["hip_a"].motor_inertia == pytest.approx(1e-5 * 30**2)  # new format
    assert spec["hip_b"].motor_inertia == pytest.approx(1e-5 * 30**2)  # old format
    assert "<transmission>" in spec["hip_a"].sources["motor_inertia"]
    assert spec["knee_a"].motor_inertia == pytest.approx(1e-5 * 20**2)  # element's gear_ratio
    assert spec["knee_b"].motor_inertia == 0.004 and spec["knee_b"].torque_limit == 7.0
    assert spec["knee_b"].sources["torque_limit"] == "URDF <biped_opt:actuator>"
    # an SRDF beats the URDF element
    srdf_spec = {a.joint: a for a in load_robot(path, **ARGS, srdf=POINTFOOT_SRDF).actuators}
    assert srdf_spec["knee_b"].motor_inertia == pytest.approx(0.01)


def test_softlegs_actuators_come_from_its_urdf_unchanged():
    robot = load_robot("softlegs")
    assert {(a.torque_limit, a.motor_inertia, a.motor_damping) for a in robot.actuators} == {
        (6.0, 0.0233, 0.08)
    }
    assert {a.sources["motor_inertia"] for a in robot.actuators} == {"URDF <biped_opt:actuator>"}
    assert zero_inertia_warning(robot) is None
    require_motor_inertia(robot)


def test_zero_inertia_warning_and_soft_error_name_the_fixes():
    robot = load_robot(POINTFOOT, **ARGS)
    warning = zero_inertia_warning(robot)
    assert "hip_a, knee_a, hip_b, knee_b" in warning
    with pytest.raises(RobotDescriptionError) as err:
        require_motor_inertia(robot)
    for fix in ("--motor-inertia", "--srdf", "<biped_opt:actuator", "motor_inertia="):
        assert fix in str(err.value)


def test_invalid_actuator_inputs(tmp_path):
    with pytest.raises(RobotNotFoundError, match="does not exist"):
        load_robot(POINTFOOT, **ARGS, srdf=tmp_path / "missing.srdf")
    empty = tmp_path / "empty.srdf"
    empty.write_text('<robot name="x"><group name="legs"/></robot>')
    with pytest.raises(RobotDescriptionError, match="no <rotor_params>"):
        load_robot(POINTFOOT, **ARGS, srdf=empty)
    broken = tmp_path / "broken.srdf"
    broken.write_text('<robot><rotor_params><joint name="hip_a" mass="2"/></rotor_params></robot>')
    with pytest.raises(RobotDescriptionError, match="gear_ratio"):
        load_robot(POINTFOOT, **ARGS, srdf=broken)
    with pytest.raises(UnknownNameError, match="hip_a, hip_b, knee_a, knee_b"):
        load_robot(POINTFOOT, **ARGS, motor_inertia={"ankle": 0.1})
    with pytest.raises(RobotDescriptionError, match="motor_inertia and motor_damping >= 0"):
        load_robot(POINTFOOT, **ARGS, motor_damping=-1.0)
    both = tmp_path / "both.urdf"
    both.write_text(
        _pointfoot_with('<actuator joint="hip_a" motor_inertia="0.1" rotor_inertia="1e-5"/>')
    )
    with pytest.raises(RobotDescriptionError, match="give one of them"):
        load_robot(both, **ARGS)


def test_parse_joint_values():
    assert parse_joint_values("--motor-inertia", None) is None
    assert parse_joint_values("--motor-inertia", ["0.02"]) == 0.02
    assert parse_joint_values("--motor-inertia", ["hip_a=0.02", "knee_a=1e-3"]) == {
        "hip_a": 0.02,
        "knee_a": 0.001,
    }
    assert parse_joint_values("--torque-limit", ["5", "hip_a=7"]) == {COMMON: 5.0, "hip_a": 7.0}
    for bad in (["abc"], ["hip_a="], ["=3"], ["1", "2"], ["hip_a=nan"]):
        with pytest.raises(RobotDescriptionError, match=re.escape("--torque-limit")):
            parse_joint_values("--torque-limit", bad)
