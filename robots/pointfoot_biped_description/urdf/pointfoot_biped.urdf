<?xml version="1.0"?>
<!--
  Example robot of biped_opt (not SoftLegs): a planar point-foot biped, 7.0 kg, leg 0.40 m, a
  plain URDF without biped_opt extension elements (docs/custom_robot.md starts from it).
  Joint and frame names carry no left/right words on purpose: load it with explicit feet and
  pairs: feet left = frame foot_a, right = frame foot_b; pairs (hip_a, hip_b), (knee_a, knee_b)
  (CLI options: foot left=foot_a, foot right=foot_b, pair hip_a:hip_b, pair knee_a:knee_b).
  Uniform boxes; torque limit 10 N m (URDF effort).  Rotor data: ../srdf/pointfoot_biped.srdf.
-->
<robot name="pointfoot_biped">
  <material name="grey"><color rgba="0.6 0.6 0.6 1"/></material>
  <material name="orange"><color rgba="1.0 0.55 0.1 1"/></material>
  <material name="green"><color rgba="0.2 0.7 0.3 1"/></material>
  <link name="torso">
    <inertial>
      <origin xyz="0 0 0.12" rpy="0 0 0"/>
      <mass value="4"/>
      <inertia ixx="0.0433333" ixy="0" ixz="0" iyy="0.0333333" iyz="0" izz="0.0166667"/>
    </inertial>
    <visual>
      <origin xyz="0 0 0.12" rpy="0 0 0"/>
      <geometry><box size="0.1 0.2 0.3"/></geometry>
      <material name="grey"/>
    </visual>
  </link>
  <link name="thigh_a">
    <inertial>
      <origin xyz="0 0 -0.1" rpy="0 0 0"/>
      <mass value="0.9"/>
      <inertia ixx="0.00312" ixy="0" ixz="0" iyy="0.00312" iyz="0" izz="0.00024"/>
    </inertial>
    <visual>
      <origin xyz="0 0 -0.1" rpy="0 0 0"/>
      <geometry><box size="0.04 0.04 0.2"/></geometry>
      <material name="orange"/>
    </visual>
  </link>
  <joint name="hip_a" type="revolute">
    <parent link="torso"/>
    <child link="thigh_a"/>
    <origin xyz="0 0.08 0" rpy="0 0 0"/>
    <axis xyz="0 1 0"/>
    <limit lower="-1.5" upper="1.5" effort="10" velocity="12"/>
  </joint>
  <link name="shank_a">
    <inertial>
      <origin xyz="0 0 -0.1" rpy="0 0 0"/>
      <mass value="0.6"/>
      <inertia ixx="0.002045" ixy="0" ixz="0" iyy="0.002045" iyz="0" izz="9e-05"/>
    </inertial>
    <visual>
      <origin xyz="0 0 -0.1" rpy="0 0 0"/>
      <geometry><box size="0.03 0.03 0.2"/></geometry>
      <material name="green"/>
    </visual>
  </link>
  <joint name="knee_a" type="revolute">
    <parent link="thigh_a"/>
    <child link="shank_a"/>
    <origin xyz="0 0 -0.2" rpy="0 0 0"/>
    <axis xyz="0 1 0"/>
    <limit lower="0" upper="2.2" effort="10" velocity="12"/>
  </joint>
  <link name="foot_a"/>
  <joint name="foot_a_joint" type="fixed">
    <parent link="shank_a"/>
    <child link="foot_a"/>
    <origin xyz="0 0 -0.2" rpy="0 0 0"/>
  </joint>
  <link name="thigh_b">
    <inertial>
      <origin xyz="0 0 -0.1" rpy="0 0 0"/>
      <mass value="0.9"/>
      <inertia ixx="0.00312" ixy="0" ixz="0" iyy="0.00312" iyz="0" izz="0.00024"/>
    </inertial>
    <visual>
      <origin xyz="0 0 -0.1" rpy="0 0 0"/>
      <geometry><box size="0.04 0.04 0.2"/></geometry>
      <material name="orange"/>
    </visual>
  </link>
  <joint name="hip_b" type="revolute">
    <parent link="torso"/>
    <child link="thigh_b"/>
    <origin xyz="0 -0.08 0" rpy="0 0 0"/>
    <axis xyz="0 1 0"/>
    <limit lower="-1.5" upper="1.5" effort="10" velocity="12"/>
  </joint>
  <link name="shank_b">
    <inertial>
      <origin xyz="0 0 -0.1" rpy="0 0 0"/>
      <mass value="0.6"/>
      <inertia ixx="0.002045" ixy="0" ixz="0" iyy="0.002045" iyz="0" izz="9e-05"/>
    </inertial>
    <visual>
      <origin xyz="0 0 -0.1" rpy="0 0 0"/>
      <geometry><box size="0.03 0.03 0.2"/></geometry>
      <material name="green"/>
    </visual>
  </link>
  <joint name="knee_b" type="revolute">
    <parent link="thigh_b"/>
    <child link="shank_b"/>
    <origin xyz="0 0 -0.2" rpy="0 0 0"/>
    <axis xyz="0 1 0"/>
    <limit lower="0" upper="2.2" effort="10" velocity="12"/>
  </joint>
  <link name="foot_b"/>
  <joint name="foot_b_joint" type="fixed">
    <parent link="shank_b"/>
    <child link="foot_b"/>
    <origin xyz="0 0 -0.2" rpy="0 0 0"/>
  </joint>
</robot>
