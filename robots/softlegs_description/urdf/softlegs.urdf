<?xml version="1.0"?>
<!--
  SoftLegs: 6-DoF planar biped (trunk, pelvis, two 3-DoF legs with a four-bar ankle drive).
  Masses and segment lengths: Table I of the seed paper. Every other value is listed, with its
  reason, in ../README.md.  Planar: all joint axes along y; the sagittal plane is x-z; the robot
  faces +x.  A planar floating base (base_x, base_z, base_pitch) is added by the biped_opt loader.

  Extensions, ignored by standard URDF parsers:
    <constraint>           loop closure of each four-bar (cut at the coupler-foot hinge), in the
                           form proposed for urdfdom (ros/urdfdom#264).
    <biped_opt:actuator>   actuator data of each actuated joint (torque limit [N m], motor inertia
                           [kg m^2], motor damping [N m s/rad]).
    <biped_opt:reference>  nominal joint positions [rad] of the standing reference posture; the
                           passive four-bar joints are solved from the loop closures.
-->
<robot name="softlegs" xmlns:biped_opt="urn:biped_opt:urdf-extensions:1">
  <material name="grey"><color rgba="0.6 0.6 0.6 1"/></material>
  <material name="blue"><color rgba="0.2 0.35 0.8 1"/></material>
  <material name="light_orange"><color rgba="1.0 0.6 0.2 1"/></material>
  <material name="dark_orange"><color rgba="0.75 0.4 0.1 1"/></material>
  <material name="light_green"><color rgba="0.3 0.8 0.3 1"/></material>
  <material name="dark_green"><color rgba="0.15 0.5 0.15 1"/></material>
  <material name="red"><color rgba="0.85 0.1 0.1 1"/></material>
  <material name="yellow"><color rgba="0.95 0.85 0.1 1"/></material>
  <material name="dark_grey"><color rgba="0.25 0.25 0.25 1"/></material>

  <link name="pelvis">
    <inertial>
      <origin xyz="0 0 0.055" rpy="0 0 0"/>
      <mass value="1.7"/>
      <inertia ixx="0.00534083" ixy="0" ixz="0" iyy="0.00262083" iyz="0" izz="0.00453333"/>
    </inertial>
    <visual>
      <origin xyz="0 0 0.055" rpy="0 0 0"/>
      <geometry><box size="0.08 0.16 0.11"/></geometry>
      <material name="grey"/>
    </visual>
  </link>
  <link name="trunk">
    <inertial>
      <origin xyz="0 0 0.075" rpy="0 0 0"/>
      <mass value="1"/>
      <inertia ixx="0.00350833" ixy="0" ixz="0" iyy="0.00240833" iyz="0" izz="0.00216667"/>
    </inertial>
    <visual>
      <origin xyz="0 0 0.075" rpy="0 0 0"/>
      <geometry><box size="0.08 0.14 0.15"/></geometry>
      <material name="blue"/>
    </visual>
  </link>
  <joint name="trunk_joint" type="fixed">
    <parent link="pelvis"/>
    <child link="trunk"/>
    <origin xyz="0 0 0.11" rpy="0 0 0"/>
  </joint>
  <!-- left leg -->
  <link name="left_femur">
    <inertial>
      <origin xyz="0 0 -0.06" rpy="0 0 0"/>
      <mass value="0.7"/>
      <inertia ixx="0.0008925" ixy="0" ixz="0" iyy="0.0008925" iyz="0" izz="0.000105"/>
    </inertial>
    <visual>
      <origin xyz="0 0 -0.06" rpy="0 0 0"/>
      <geometry><box size="0.03 0.03 0.12"/></geometry>
      <material name="light_orange"/>
    </visual>
  </link>
  <joint name="left_hip" type="revolute">
    <parent link="pelvis"/>
    <child link="left_femur"/>
    <origin xyz="0 0.06 0" rpy="0 0 0"/>
    <axis xyz="0 1 0"/>
    <limit lower="-1.5" upper="1.5" effort="6" velocity="10"/>
  </joint>
  <link name="left_tibia">
    <inertial>
      <origin xyz="0 0 -0.09" rpy="0 0 0"/>
      <mass value="0.96"/>
      <inertia ixx="0.002664" ixy="0" ixz="0" iyy="0.002664" iyz="0" izz="0.000144"/>
    </inertial>
    <visual>
      <origin xyz="0 0 -0.09" rpy="0 0 0"/>
      <geometry><box size="0.03 0.03 0.18"/></geometry>
      <material name="light_green"/>
    </visual>
  </link>
  <joint name="left_knee" type="revolute">
    <parent link="left_femur"/>
    <child link="left_tibia"/>
    <origin xyz="0 0 -0.12" rpy="0 0 0"/>
    <axis xyz="0 1 0"/>
    <limit lower="0" upper="2.2" effort="6" velocity="10"/>
  </joint>
  <link name="left_ankle_crank">
    <inertial>
      <origin xyz="0.015 0 0" rpy="0 0 0"/>
      <mass value="0.04"/>
      <inertia ixx="6.66667e-07" ixy="0" ixz="0" iyy="3.33333e-06" iyz="0" izz="3.33333e-06"/>
    </inertial>
    <visual>
      <origin xyz="0.015 0 0" rpy="0 0 0"/>
      <geometry><box size="0.03 0.01 0.01"/></geometry>
      <material name="red"/>
    </visual>
  </link>
  <joint name="left_ankle" type="revolute">
    <parent link="left_tibia"/>
    <child link="left_ankle_crank"/>
    <origin xyz="0 0.025 -0.08" rpy="0 0 0"/>
    <axis xyz="0 1 0"/>
    <limit lower="-0.7" upper="0.7" effort="6" velocity="10"/>
  </joint>
  <link name="left_ankle_coupler">
    <inertial>
      <origin xyz="0 0 -0.05" rpy="0 0 0"/>
      <mass value="0.05"/>
      <inertia ixx="4.19333e-05" ixy="0" ixz="0" iyy="4.19333e-05" iyz="0" izz="5.33333e-07"/>
    </inertial>
    <visual>
      <origin xyz="0 0 -0.05" rpy="0 0 0"/>
      <geometry><box size="0.008 0.008 0.1"/></geometry>
      <material name="yellow"/>
    </visual>
  </link>
  <joint name="left_ankle_coupler" type="revolute">
    <parent link="left_ankle_crank"/>
    <child link="left_ankle_coupler"/>
    <origin xyz="0.03 0 0" rpy="0 0 0"/>
    <axis xyz="0 1 0"/>
    <limit lower="-1.2" upper="1.2" effort="0" velocity="10"/>
  </joint>
  <link name="left_foot">
    <inertial>
      <origin xyz="0.02 0 -0.03" rpy="0 0 0"/>
      <mass value="0.5"/>
      <inertia ixx="0.000166667" ixy="0" ixz="0" iyy="0.000520833" iyz="0" izz="0.000654167"/>
    </inertial>
    <visual>
      <origin xyz="0.02 0 -0.03" rpy="0 0 0"/>
      <geometry><box size="0.11 0.06 0.02"/></geometry>
      <material name="dark_grey"/>
    </visual>
    <visual>
      <origin xyz="0 0 -0.01" rpy="0 0 0"/>
      <geometry><box size="0.02 0.03 0.02"/></geometry>
      <material name="dark_grey"/>
    </visual>
    <visual>
      <origin xyz="0.015 0.025 0" rpy="0 0 0"/>
      <geometry><box size="0.03 0.01 0.01"/></geometry>
      <material name="red"/>
    </visual>
  </link>
  <joint name="left_foot_hinge" type="revolute">
    <parent link="left_tibia"/>
    <child link="left_foot"/>
    <origin xyz="0 0 -0.18" rpy="0 0 0"/>
    <axis xyz="0 1 0"/>
    <limit lower="-1.2" upper="1.2" effort="0" velocity="10"/>
  </joint>
  <link name="left_sole"/>
  <joint name="left_sole_joint" type="fixed">
    <parent link="left_foot"/>
    <child link="left_sole"/>
    <origin xyz="0.02 0 -0.04" rpy="0 0 0"/>
  </joint>
  <link name="left_heel"/>
  <joint name="left_heel_joint" type="fixed">
    <parent link="left_foot"/>
    <child link="left_heel"/>
    <origin xyz="-0.035 0 -0.04" rpy="0 0 0"/>
  </joint>
  <link name="left_toe"/>
  <joint name="left_toe_joint" type="fixed">
    <parent link="left_foot"/>
    <child link="left_toe"/>
    <origin xyz="0.075 0 -0.04" rpy="0 0 0"/>
  </joint>
  <!-- right leg -->
  <link name="right_femur">
    <inertial>
      <origin xyz="0 0 -0.06" rpy="0 0 0"/>
      <mass value="0.7"/>
      <inertia ixx="0.0008925" ixy="0" ixz="0" iyy="0.0008925" iyz="0" izz="0.000105"/>
    </inertial>
    <visual>
      <origin xyz="0 0 -0.06" rpy="0 0 0"/>
      <geometry><box size="0.03 0.03 0.12"/></geometry>
      <material name="dark_orange"/>
    </visual>
  </link>
  <joint name="right_hip" type="revolute">
    <parent link="pelvis"/>
    <child link="right_femur"/>
    <origin xyz="0 -0.06 0" rpy="0 0 0"/>
    <axis xyz="0 1 0"/>
    <limit lower="-1.5" upper="1.5" effort="6" velocity="10"/>
  </joint>
  <link name="right_tibia">
    <inertial>
      <origin xyz="0 0 -0.09" rpy="0 0 0"/>
      <mass value="0.96"/>
      <inertia ixx="0.002664" ixy="0" ixz="0" iyy="0.002664" iyz="0" izz="0.000144"/>
    </inertial>
    <visual>
      <origin xyz="0 0 -0.09" rpy="0 0 0"/>
      <geometry><box size="0.03 0.03 0.18"/></geometry>
      <material name="dark_green"/>
    </visual>
  </link>
  <joint name="right_knee" type="revolute">
    <parent link="right_femur"/>
    <child link="right_tibia"/>
    <origin xyz="0 0 -0.12" rpy="0 0 0"/>
    <axis xyz="0 1 0"/>
    <limit lower="0" upper="2.2" effort="6" velocity="10"/>
  </joint>
  <link name="right_ankle_crank">
    <inertial>
      <origin xyz="0.015 0 0" rpy="0 0 0"/>
      <mass value="0.04"/>
      <inertia ixx="6.66667e-07" ixy="0" ixz="0" iyy="3.33333e-06" iyz="0" izz="3.33333e-06"/>
    </inertial>
    <visual>
      <origin xyz="0.015 0 0" rpy="0 0 0"/>
      <geometry><box size="0.03 0.01 0.01"/></geometry>
      <material name="red"/>
    </visual>
  </link>
  <joint name="right_ankle" type="revolute">
    <parent link="right_tibia"/>
    <child link="right_ankle_crank"/>
    <origin xyz="0 -0.025 -0.08" rpy="0 0 0"/>
    <axis xyz="0 1 0"/>
    <limit lower="-0.7" upper="0.7" effort="6" velocity="10"/>
  </joint>
  <link name="right_ankle_coupler">
    <inertial>
      <origin xyz="0 0 -0.05" rpy="0 0 0"/>
      <mass value="0.05"/>
      <inertia ixx="4.19333e-05" ixy="0" ixz="0" iyy="4.19333e-05" iyz="0" izz="5.33333e-07"/>
    </inertial>
    <visual>
      <origin xyz="0 0 -0.05" rpy="0 0 0"/>
      <geometry><box size="0.008 0.008 0.1"/></geometry>
      <material name="yellow"/>
    </visual>
  </link>
  <joint name="right_ankle_coupler" type="revolute">
    <parent link="right_ankle_crank"/>
    <child link="right_ankle_coupler"/>
    <origin xyz="0.03 0 0" rpy="0 0 0"/>
    <axis xyz="0 1 0"/>
    <limit lower="-1.2" upper="1.2" effort="0" velocity="10"/>
  </joint>
  <link name="right_foot">
    <inertial>
      <origin xyz="0.02 0 -0.03" rpy="0 0 0"/>
      <mass value="0.5"/>
      <inertia ixx="0.000166667" ixy="0" ixz="0" iyy="0.000520833" iyz="0" izz="0.000654167"/>
    </inertial>
    <visual>
      <origin xyz="0.02 0 -0.03" rpy="0 0 0"/>
      <geometry><box size="0.11 0.06 0.02"/></geometry>
      <material name="dark_grey"/>
    </visual>
    <visual>
      <origin xyz="0 0 -0.01" rpy="0 0 0"/>
      <geometry><box size="0.02 0.03 0.02"/></geometry>
      <material name="dark_grey"/>
    </visual>
    <visual>
      <origin xyz="0.015 -0.025 0" rpy="0 0 0"/>
      <geometry><box size="0.03 0.01 0.01"/></geometry>
      <material name="red"/>
    </visual>
  </link>
  <joint name="right_foot_hinge" type="revolute">
    <parent link="right_tibia"/>
    <child link="right_foot"/>
    <origin xyz="0 0 -0.18" rpy="0 0 0"/>
    <axis xyz="0 1 0"/>
    <limit lower="-1.2" upper="1.2" effort="0" velocity="10"/>
  </joint>
  <link name="right_sole"/>
  <joint name="right_sole_joint" type="fixed">
    <parent link="right_foot"/>
    <child link="right_sole"/>
    <origin xyz="0.02 0 -0.04" rpy="0 0 0"/>
  </joint>
  <link name="right_heel"/>
  <joint name="right_heel_joint" type="fixed">
    <parent link="right_foot"/>
    <child link="right_heel"/>
    <origin xyz="-0.035 0 -0.04" rpy="0 0 0"/>
  </joint>
  <link name="right_toe"/>
  <joint name="right_toe_joint" type="fixed">
    <parent link="right_foot"/>
    <child link="right_toe"/>
    <origin xyz="0.075 0 -0.04" rpy="0 0 0"/>
  </joint>

  <!-- four-bar loop closures -->
  <constraint name="left_ankle_loop" type="revolute">
    <parent link="left_ankle_coupler"/>
    <parent_origin xyz="0 0 -0.1" rpy="0 0 0"/>
    <parent_axis xyz="0 1 0"/>
    <child link="left_foot"/>
    <child_origin xyz="0.03 0.025 0" rpy="0 0 0"/>
    <child_axis xyz="0 1 0"/>
  </constraint>
  <constraint name="right_ankle_loop" type="revolute">
    <parent link="right_ankle_coupler"/>
    <parent_origin xyz="0 0 -0.1" rpy="0 0 0"/>
    <parent_axis xyz="0 1 0"/>
    <child link="right_foot"/>
    <child_origin xyz="0.03 -0.025 0" rpy="0 0 0"/>
    <child_axis xyz="0 1 0"/>
  </constraint>

  <!-- actuators (Table I) -->
  <biped_opt:actuator joint="left_hip" torque_limit="6" motor_inertia="0.0233" motor_damping="0.08"/>
  <biped_opt:actuator joint="left_knee" torque_limit="6" motor_inertia="0.0233" motor_damping="0.08"/>
  <biped_opt:actuator joint="left_ankle" torque_limit="6" motor_inertia="0.0233" motor_damping="0.08"/>
  <biped_opt:actuator joint="right_hip" torque_limit="6" motor_inertia="0.0233" motor_damping="0.08"/>
  <biped_opt:actuator joint="right_knee" torque_limit="6" motor_inertia="0.0233" motor_damping="0.08"/>
  <biped_opt:actuator joint="right_ankle" torque_limit="6" motor_inertia="0.0233" motor_damping="0.08"/>

  <!-- reference posture: slightly bent knees, soles flat -->
  <biped_opt:reference joint="left_hip" position="-0.15"/>
  <biped_opt:reference joint="left_knee" position="0.3"/>
  <biped_opt:reference joint="left_ankle" position="-0.15"/>
  <biped_opt:reference joint="right_hip" position="-0.15"/>
  <biped_opt:reference joint="right_knee" position="0.3"/>
  <biped_opt:reference joint="right_ankle" position="-0.15"/>
</robot>
