<?xml version="1.0"?>
<!--
  arm6: safeplan's own small 6-DOF arm (see README.md beside this file).

  Zero configuration: the arm points straight up (+z). Every link frame sits
  on its joint; joint axes are z (pan / roll joints) or y (lift / pitch
  joints) of the parent frame. Collision geometry is primitives only
  (cylinders, spheres, boxes), so FCL distances are exact and cheap.
  Reach from the shoulder axis to the tool frame: 0.925 m.
-->
<robot name="arm6">
  <material name="grey"><color rgba="0.6 0.6 0.6 1"/></material>
  <material name="orange"><color rgba="1.0 0.55 0.1 1"/></material>

  <link name="base_link">
    <visual><origin xyz="0 0 0.05"/><geometry><cylinder radius="0.09" length="0.10"/></geometry><material name="grey"/></visual>
    <collision><origin xyz="0 0 0.05"/><geometry><cylinder radius="0.09" length="0.10"/></geometry></collision>
    <inertial><mass value="4.0"/><inertia ixx="0.01" ixy="0" ixz="0" iyy="0.01" iyz="0" izz="0.016"/></inertial>
  </link>

  <joint name="shoulder_pan" type="revolute">
    <parent link="base_link"/><child link="shoulder_link"/>
    <origin xyz="0 0 0.10"/><axis xyz="0 0 1"/>
    <limit lower="-2.9" upper="2.9" effort="150" velocity="2.0"/>
  </joint>
  <link name="shoulder_link">
    <visual><origin xyz="0 0 0.10"/><geometry><cylinder radius="0.07" length="0.20"/></geometry><material name="orange"/></visual>
    <collision><origin xyz="0 0 0.10"/><geometry><cylinder radius="0.07" length="0.20"/></geometry></collision>
    <inertial><origin xyz="0 0 0.1"/><mass value="3.0"/><inertia ixx="0.012" ixy="0" ixz="0" iyy="0.012" iyz="0" izz="0.007"/></inertial>
  </link>

  <joint name="shoulder_lift" type="revolute">
    <parent link="shoulder_link"/><child link="upper_arm_link"/>
    <origin xyz="0 0 0.20"/><axis xyz="0 1 0"/>
    <limit lower="-2.0" upper="2.0" effort="150" velocity="2.0"/>
  </joint>
  <link name="upper_arm_link">
    <visual><origin xyz="0 0 0.175"/><geometry><cylinder radius="0.055" length="0.35"/></geometry><material name="grey"/></visual>
    <collision><origin xyz="0 0 0.175"/><geometry><cylinder radius="0.055" length="0.35"/></geometry></collision>
    <inertial><origin xyz="0 0 0.175"/><mass value="2.5"/><inertia ixx="0.028" ixy="0" ixz="0" iyy="0.028" iyz="0" izz="0.004"/></inertial>
  </link>

  <joint name="elbow" type="revolute">
    <parent link="upper_arm_link"/><child link="forearm_link"/>
    <origin xyz="0 0 0.35"/><axis xyz="0 1 0"/>
    <limit lower="-2.6" upper="2.6" effort="100" velocity="2.5"/>
  </joint>
  <link name="forearm_link">
    <!-- elbow housing (sphere) + forearm tube (cylinder): a capsule-like link -->
    <visual><geometry><sphere radius="0.06"/></geometry><material name="orange"/></visual>
    <visual><origin xyz="0 0 0.175"/><geometry><cylinder radius="0.045" length="0.25"/></geometry><material name="orange"/></visual>
    <collision><geometry><sphere radius="0.06"/></geometry></collision>
    <collision><origin xyz="0 0 0.175"/><geometry><cylinder radius="0.045" length="0.25"/></geometry></collision>
    <inertial><origin xyz="0 0 0.15"/><mass value="1.5"/><inertia ixx="0.012" ixy="0" ixz="0" iyy="0.012" iyz="0" izz="0.002"/></inertial>
  </link>

  <joint name="wrist_1" type="revolute">
    <parent link="forearm_link"/><child link="wrist_1_link"/>
    <origin xyz="0 0 0.30"/><axis xyz="0 0 1"/>
    <limit lower="-2.9" upper="2.9" effort="30" velocity="3.0"/>
  </joint>
  <link name="wrist_1_link">
    <visual><origin xyz="0 0 0.04"/><geometry><cylinder radius="0.045" length="0.08"/></geometry><material name="grey"/></visual>
    <collision><origin xyz="0 0 0.04"/><geometry><cylinder radius="0.045" length="0.08"/></geometry></collision>
    <inertial><origin xyz="0 0 0.04"/><mass value="0.6"/><inertia ixx="0.0006" ixy="0" ixz="0" iyy="0.0006" iyz="0" izz="0.0006"/></inertial>
  </link>

  <joint name="wrist_2" type="revolute">
    <parent link="wrist_1_link"/><child link="wrist_2_link"/>
    <origin xyz="0 0 0.10"/><axis xyz="0 1 0"/>
    <limit lower="-2.1" upper="2.1" effort="30" velocity="3.0"/>
  </joint>
  <link name="wrist_2_link">
    <!-- a short cylinder along the pitch axis (y) -->
    <visual><origin rpy="1.5707963267948966 0 0"/><geometry><cylinder radius="0.045" length="0.10"/></geometry><material name="orange"/></visual>
    <collision><origin rpy="1.5707963267948966 0 0"/><geometry><cylinder radius="0.045" length="0.10"/></geometry></collision>
    <inertial><mass value="0.5"/><inertia ixx="0.0005" ixy="0" ixz="0" iyy="0.0005" iyz="0" izz="0.0005"/></inertial>
  </link>

  <joint name="wrist_3" type="revolute">
    <parent link="wrist_2_link"/><child link="wrist_3_link"/>
    <origin xyz="0 0 0.08"/><axis xyz="0 0 1"/>
    <limit lower="-2.9" upper="2.9" effort="30" velocity="3.0"/>
  </joint>
  <link name="wrist_3_link">
    <!-- the flange -->
    <visual><geometry><cylinder radius="0.04" length="0.05"/></geometry><material name="grey"/></visual>
    <collision><geometry><cylinder radius="0.04" length="0.05"/></geometry></collision>
    <inertial><mass value="0.2"/><inertia ixx="0.0001" ixy="0" ixz="0" iyy="0.0001" iyz="0" izz="0.0001"/></inertial>
  </link>

  <!-- two-finger gripper, fixed (a held object is clamped between the fingers) -->
  <joint name="gripper_mount" type="fixed">
    <parent link="wrist_3_link"/><child link="gripper_base"/>
    <origin xyz="0 0 0.025"/>
  </joint>
  <link name="gripper_base">
    <!-- the palm: 0.06 (x) by 0.14 (y) by 0.03 (z) -->
    <visual><origin xyz="0 0 0.015"/><geometry><box size="0.06 0.14 0.03"/></geometry><material name="grey"/></visual>
    <collision><origin xyz="0 0 0.015"/><geometry><box size="0.06 0.14 0.03"/></geometry></collision>
    <inertial><origin xyz="0 0 0.015"/><mass value="0.3"/><inertia ixx="0.0005" ixy="0" ixz="0" iyy="0.0001" iyz="0" izz="0.0006"/></inertial>
  </link>

  <!-- inner finger faces at y = +-0.04: they clamp an object 0.08 m wide -->
  <joint name="finger_left_joint" type="fixed">
    <parent link="gripper_base"/><child link="finger_left"/>
    <origin xyz="0 0.0475 0.03"/>
  </joint>
  <link name="finger_left">
    <visual><origin xyz="0 0 0.035"/><geometry><box size="0.02 0.015 0.07"/></geometry><material name="orange"/></visual>
    <collision><origin xyz="0 0 0.035"/><geometry><box size="0.02 0.015 0.07"/></geometry></collision>
    <inertial><origin xyz="0 0 0.035"/><mass value="0.05"/><inertia ixx="0.00002" ixy="0" ixz="0" iyy="0.00002" iyz="0" izz="0.000003"/></inertial>
  </link>

  <joint name="finger_right_joint" type="fixed">
    <parent link="gripper_base"/><child link="finger_right"/>
    <origin xyz="0 -0.0475 0.03"/>
  </joint>
  <link name="finger_right">
    <visual><origin xyz="0 0 0.035"/><geometry><box size="0.02 0.015 0.07"/></geometry><material name="orange"/></visual>
    <collision><origin xyz="0 0 0.035"/><geometry><box size="0.02 0.015 0.07"/></geometry></collision>
    <inertial><origin xyz="0 0 0.035"/><mass value="0.05"/><inertia ixx="0.00002" ixy="0" ixz="0" iyy="0.00002" iyz="0" izz="0.000003"/></inertial>
  </link>

  <!-- tool frame: between the fingers, 0.04 m above the palm, z pointing out of the hand -->
  <joint name="tool0_joint" type="fixed">
    <parent link="gripper_base"/><child link="tool0"/>
    <origin xyz="0 0 0.07"/>
  </joint>
  <link name="tool0"/>
</robot>
