<?xml version="1.0"?>
<!--
  dexplan finger: a three-joint finger with the NYU finger's kinematics (SPEC §6).
  One source of truth: the planner's kinematics and every simulator backend read this file.

  Chain (base frame: z up, the finger hangs down along -z at q = 0):
    joint_1  about -x at the base
    joint_2  about +y, (0, -0.014, 0) from joint_1
    joint_3  about +y, (0, -0.03745, -0.16) from joint_2
    tip      fixed, (0, -0.008, -0.16) from joint_3, a sphere of radius 0.01 m
  At q = 0 the tip centre hangs 0.32 m below the base.
  Masses and inertias are chosen for light aluminium links: each link is a solid cylinder
  of radius 1 cm along its length (I = m L^2 / 12 about the transverse axes, m r^2 / 2 about
  its own axis), centred at the middle of the link.
-->
<robot name="dexplan_finger">
  <link name="base_link">
    <inertial>
      <origin xyz="0 0 0" rpy="0 0 0"/>
      <mass value="0.1"/>
      <inertia ixx="1e-4" ixy="0" ixz="0" iyy="1e-4" iyz="0" izz="1e-4"/>
    </inertial>
  </link>

  <link name="upper_link">
    <inertial>
      <origin xyz="0 -0.014 0" rpy="0 0 0"/>
      <mass value="0.05"/>
      <inertia ixx="1.1e-5" ixy="0" ixz="0" iyy="1.1e-5" iyz="0" izz="2.5e-6"/>
    </inertial>
  </link>

  <link name="middle_link">
    <inertial>
      <origin xyz="0 -0.019 -0.08" rpy="0 0 0"/>
      <mass value="0.08"/>
      <inertia ixx="1.727e-4" ixy="0" ixz="0" iyy="1.727e-4" iyz="0" izz="4e-6"/>
      <!-- cylinder r = 0.01, L = 0.16: I_t = m L^2 / 12 + m r^2 / 4 -->
    </inertial>
    <collision>
      <origin xyz="0 -0.019 -0.08" rpy="0 0 0"/>
      <geometry>
        <cylinder radius="0.008" length="0.16"/>
      </geometry>
    </collision>
  </link>

  <link name="lower_link">
    <inertial>
      <origin xyz="0 -0.004 -0.08" rpy="0 0 0"/>
      <mass value="0.04"/>
      <inertia ixx="8.63e-5" ixy="0" ixz="0" iyy="8.63e-5" iyz="0" izz="2e-6"/>
    </inertial>
    <collision>
      <origin xyz="0 -0.004 -0.08" rpy="0 0 0"/>
      <geometry>
        <cylinder radius="0.006" length="0.16"/>
      </geometry>
    </collision>
  </link>

  <link name="tip_link">
    <inertial>
      <origin xyz="0 0 0" rpy="0 0 0"/>
      <mass value="0.01"/>
      <inertia ixx="4e-7" ixy="0" ixz="0" iyy="4e-7" iyz="0" izz="4e-7"/>
    </inertial>
    <collision>
      <origin xyz="0 0 0" rpy="0 0 0"/>
      <geometry>
        <sphere radius="0.01"/>
      </geometry>
    </collision>
  </link>

  <joint name="joint_1" type="revolute">
    <parent link="base_link"/>
    <child link="upper_link"/>
    <origin xyz="0 0 0" rpy="0 0 0"/>
    <axis xyz="-1 0 0"/>
    <limit lower="-1.5708" upper="1.5708" effort="3.0" velocity="10.0"/>
  </joint>

  <joint name="joint_2" type="revolute">
    <parent link="upper_link"/>
    <child link="middle_link"/>
    <origin xyz="0 -0.014 0" rpy="0 0 0"/>
    <axis xyz="0 1 0"/>
    <limit lower="-1.5708" upper="1.5708" effort="3.0" velocity="10.0"/>
  </joint>

  <joint name="joint_3" type="revolute">
    <parent link="middle_link"/>
    <child link="lower_link"/>
    <origin xyz="0 -0.03745 -0.16" rpy="0 0 0"/>
    <axis xyz="0 1 0"/>
    <limit lower="-3.1416" upper="3.1416" effort="3.0" velocity="10.0"/>
  </joint>

  <joint name="tip_joint" type="fixed">
    <parent link="lower_link"/>
    <child link="tip_link"/>
    <origin xyz="0 -0.008 -0.16" rpy="0 0 0"/>
  </joint>
</robot>
