<?xml version="1.0"?>
<robot name="legged_arm">
  <material name="yellow"><color rgba="0.95 0.75 0.1 1"/></material>
  <material name="black"><color rgba="0.12 0.12 0.12 1"/></material>
  <material name="grey"><color rgba="0.45 0.45 0.48 1"/></material>
  <material name="lens"><color rgba="0.05 0.05 0.3 1"/></material>
  <link name="base_link">
    <inertial><mass value="30"/><inertia ixx="0.01" ixy="0" ixz="0" iyy="0.01" iyz="0" izz="0.01"/></inertial>
    <visual><origin xyz="0 0 0" rpy="0 0 0"/><geometry><box size="1.1 0.5 0.18"/></geometry><material name="yellow"/></visual>
    <collision><origin xyz="0 0 0" rpy="0 0 0"/><geometry><box size="1.1 0.5 0.18"/></geometry></collision>
  </link>
  <link name="body_stripe">
    <inertial><mass value="0.1"/><inertia ixx="0.01" ixy="0" ixz="0" iyy="0.01" iyz="0" izz="0.01"/></inertial>
    <visual><origin xyz="0 0 0" rpy="0 0 0"/><geometry><box size="0.66 0.51 0.04"/></geometry><material name="black"/></visual>
    <collision><origin xyz="0 0 0" rpy="0 0 0"/><geometry><box size="0.66 0.51 0.04"/></geometry></collision>
  </link>
  <joint name="body_stripe_fixed" type="fixed"><parent link="base_link"/><child link="body_stripe"/><origin xyz="-0.1 0 0.02" rpy="0 0 0"/></joint>
  <link name="fl_hip">
    <inertial><mass value="1.0"/><inertia ixx="0.01" ixy="0" ixz="0" iyy="0.01" iyz="0" izz="0.01"/></inertial>
    <visual><origin xyz="0 0 0" rpy="0 1.5708 0"/><geometry><cylinder radius="0.05" length="0.1"/></geometry><material name="black"/></visual>
    <collision><origin xyz="0 0 0" rpy="0 1.5708 0"/><geometry><cylinder radius="0.05" length="0.1"/></geometry></collision>
  </link>
  <joint name="fl_hip_x" type="revolute"><parent link="base_link"/><child link="fl_hip"/><origin xyz="0.4 0.17 -0.04" rpy="0 0 0"/><axis xyz="1 0 0"/><limit lower="-0.6" upper="0.6" effort="100" velocity="3"/></joint>
  <link name="fl_thigh">
    <inertial><mass value="1.0"/><inertia ixx="0.01" ixy="0" ixz="0" iyy="0.01" iyz="0" izz="0.01"/></inertial>
    <visual><origin xyz="0 0 -0.17" rpy="0 0 0"/><geometry><box size="0.07 0.06 0.34"/></geometry><material name="yellow"/></visual>
    <collision><origin xyz="0 0 -0.17" rpy="0 0 0"/><geometry><box size="0.07 0.06 0.34"/></geometry></collision>
  </link>
  <joint name="fl_hip_y" type="revolute"><parent link="fl_hip"/><child link="fl_thigh"/><origin xyz="0 0.05 0" rpy="0 0 0"/><axis xyz="0 1 0"/><limit lower="-1.6" upper="2.6" effort="100" velocity="3"/></joint>
  <link name="fl_shin">
    <inertial><mass value="1.0"/><inertia ixx="0.01" ixy="0" ixz="0" iyy="0.01" iyz="0" izz="0.01"/></inertial>
    <visual><origin xyz="0 0 -0.17" rpy="0 0 0"/><geometry><box size="0.045 0.045 0.34"/></geometry><material name="black"/></visual>
    <collision><origin xyz="0 0 -0.17" rpy="0 0 0"/><geometry><box size="0.045 0.045 0.34"/></geometry></collision>
  </link>
  <joint name="fl_knee" type="revolute"><parent link="fl_thigh"/><child link="fl_shin"/><origin xyz="0 0 -0.34" rpy="0 0 0"/><axis xyz="0 1 0"/><limit lower="-2.8" upper="0.1" effort="100" velocity="3"/></joint>
  <link name="fl_foot">
    <inertial><mass value="0.1"/><inertia ixx="0.01" ixy="0" ixz="0" iyy="0.01" iyz="0" izz="0.01"/></inertial>
    <visual><origin xyz="0 0 0" rpy="0 0 0"/><geometry><sphere radius="0.035"/></geometry><material name="grey"/></visual>
    <collision><origin xyz="0 0 0" rpy="0 0 0"/><geometry><sphere radius="0.035"/></geometry></collision>
  </link>
  <joint name="fl_foot_fixed" type="fixed"><parent link="fl_shin"/><child link="fl_foot"/><origin xyz="0 0 -0.34" rpy="0 0 0"/></joint>
  <link name="fr_hip">
    <inertial><mass value="1.0"/><inertia ixx="0.01" ixy="0" ixz="0" iyy="0.01" iyz="0" izz="0.01"/></inertial>
    <visual><origin xyz="0 0 0" rpy="0 1.5708 0"/><geometry><cylinder radius="0.05" length="0.1"/></geometry><material name="black"/></visual>
    <collision><origin xyz="0 0 0" rpy="0 1.5708 0"/><geometry><cylinder radius="0.05" length="0.1"/></geometry></collision>
  </link>
  <joint name="fr_hip_x" type="revolute"><parent link="base_link"/><child link="fr_hip"/><origin xyz="0.4 -0.17 -0.04" rpy="0 0 0"/><axis xyz="1 0 0"/><limit lower="-0.6" upper="0.6" effort="100" velocity="3"/></joint>
  <link name="fr_thigh">
    <inertial><mass value="1.0"/><inertia ixx="0.01" ixy="0" ixz="0" iyy="0.01" iyz="0" izz="0.01"/></inertial>
    <visual><origin xyz="0 0 -0.17" rpy="0 0 0"/><geometry><box size="0.07 0.06 0.34"/></geometry><material name="yellow"/></visual>
    <collision><origin xyz="0 0 -0.17" rpy="0 0 0"/><geometry><box size="0.07 0.06 0.34"/></geometry></collision>
  </link>
  <joint name="fr_hip_y" type="revolute"><parent link="fr_hip"/><child link="fr_thigh"/><origin xyz="0 -0.05 0" rpy="0 0 0"/><axis xyz="0 1 0"/><limit lower="-1.6" upper="2.6" effort="100" velocity="3"/></joint>
  <link name="fr_shin">
    <inertial><mass value="1.0"/><inertia ixx="0.01" ixy="0" ixz="0" iyy="0.01" iyz="0" izz="0.01"/></inertial>
    <visual><origin xyz="0 0 -0.17" rpy="0 0 0"/><geometry><box size="0.045 0.045 0.34"/></geometry><material name="black"/></visual>
    <collision><origin xyz="0 0 -0.17" rpy="0 0 0"/><geometry><box size="0.045 0.045 0.34"/></geometry></collision>
  </link>
  <joint name="fr_knee" type="revolute"><parent link="fr_thigh"/><child link="fr_shin"/><origin xyz="0 0 -0.34" rpy="0 0 0"/><axis xyz="0 1 0"/><limit lower="-2.8" upper="0.1" effort="100" velocity="3"/></joint>
  <link name="fr_foot">
    <inertial><mass value="0.1"/><inertia ixx="0.01" ixy="0" ixz="0" iyy="0.01" iyz="0" izz="0.01"/></inertial>
    <visual><origin xyz="0 0 0" rpy="0 0 0"/><geometry><sphere radius="0.035"/></geometry><material name="grey"/></visual>
    <collision><origin xyz="0 0 0" rpy="0 0 0"/><geometry><sphere radius="0.035"/></geometry></collision>
  </link>
  <joint name="fr_foot_fixed" type="fixed"><parent link="fr_shin"/><child link="fr_foot"/><origin xyz="0 0 -0.34" rpy="0 0 0"/></joint>
  <link name="hl_hip">
    <inertial><mass value="1.0"/><inertia ixx="0.01" ixy="0" ixz="0" iyy="0.01" iyz="0" izz="0.01"/></inertial>
    <visual><origin xyz="0 0 0" rpy="0 1.5708 0"/><geometry><cylinder radius="0.05" length="0.1"/></geometry><material name="black"/></visual>
    <collision><origin xyz="0 0 0" rpy="0 1.5708 0"/><geometry><cylinder radius="0.05" length="0.1"/></geometry></collision>
  </link>
  <joint name="hl_hip_x" type="revolute"><parent link="base_link"/><child link="hl_hip"/><origin xyz="-0.4 0.17 -0.04" rpy="0 0 0"/><axis xyz="1 0 0"/><limit lower="-0.6" upper="0.6" effort="100" velocity="3"/></joint>
  <link name="hl_thigh">
    <inertial><mass value="1.0"/><inertia ixx="0.01" ixy="0" ixz="0" iyy="0.01" iyz="0" izz="0.01"/></inertial>
    <visual><origin xyz="0 0 -0.17" rpy="0 0 0"/><geometry><box size="0.07 0.06 0.34"/></geometry><material name="yellow"/></visual>
    <collision><origin xyz="0 0 -0.17" rpy="0 0 0"/><geometry><box size="0.07 0.06 0.34"/></geometry></collision>
  </link>
  <joint name="hl_hip_y" type="revolute"><parent link="hl_hip"/><child link="hl_thigh"/><origin xyz="0 0.05 0" rpy="0 0 0"/><axis xyz="0 1 0"/><limit lower="-1.6" upper="2.6" effort="100" velocity="3"/></joint>
  <link name="hl_shin">
    <inertial><mass value="1.0"/><inertia ixx="0.01" ixy="0" ixz="0" iyy="0.01" iyz="0" izz="0.01"/></inertial>
    <visual><origin xyz="0 0 -0.17" rpy="0 0 0"/><geometry><box size="0.045 0.045 0.34"/></geometry><material name="black"/></visual>
    <collision><origin xyz="0 0 -0.17" rpy="0 0 0"/><geometry><box size="0.045 0.045 0.34"/></geometry></collision>
  </link>
  <joint name="hl_knee" type="revolute"><parent link="hl_thigh"/><child link="hl_shin"/><origin xyz="0 0 -0.34" rpy="0 0 0"/><axis xyz="0 1 0"/><limit lower="-2.8" upper="0.1" effort="100" velocity="3"/></joint>
  <link name="hl_foot">
    <inertial><mass value="0.1"/><inertia ixx="0.01" ixy="0" ixz="0" iyy="0.01" iyz="0" izz="0.01"/></inertial>
    <visual><origin xyz="0 0 0" rpy="0 0 0"/><geometry><sphere radius="0.035"/></geometry><material name="grey"/></visual>
    <collision><origin xyz="0 0 0" rpy="0 0 0"/><geometry><sphere radius="0.035"/></geometry></collision>
  </link>
  <joint name="hl_foot_fixed" type="fixed"><parent link="hl_shin"/><child link="hl_foot"/><origin xyz="0 0 -0.34" rpy="0 0 0"/></joint>
  <link name="hr_hip">
    <inertial><mass value="1.0"/><inertia ixx="0.01" ixy="0" ixz="0" iyy="0.01" iyz="0" izz="0.01"/></inertial>
    <visual><origin xyz="0 0 0" rpy="0 1.5708 0"/><geometry><cylinder radius="0.05" length="0.1"/></geometry><material name="black"/></visual>
    <collision><origin xyz="0 0 0" rpy="0 1.5708 0"/><geometry><cylinder radius="0.05" length="0.1"/></geometry></collision>
  </link>
  <joint name="hr_hip_x" type="revolute"><parent link="base_link"/><child link="hr_hip"/><origin xyz="-0.4 -0.17 -0.04" rpy="0 0 0"/><axis xyz="1 0 0"/><limit lower="-0.6" upper="0.6" effort="100" velocity="3"/></joint>
  <link name="hr_thigh">
    <inertial><mass value="1.0"/><inertia ixx="0.01" ixy="0" ixz="0" iyy="0.01" iyz="0" izz="0.01"/></inertial>
    <visual><origin xyz="0 0 -0.17" rpy="0 0 0"/><geometry><box size="0.07 0.06 0.34"/></geometry><material name="yellow"/></visual>
    <collision><origin xyz="0 0 -0.17" rpy="0 0 0"/><geometry><box size="0.07 0.06 0.34"/></geometry></collision>
  </link>
  <joint name="hr_hip_y" type="revolute"><parent link="hr_hip"/><child link="hr_thigh"/><origin xyz="0 -0.05 0" rpy="0 0 0"/><axis xyz="0 1 0"/><limit lower="-1.6" upper="2.6" effort="100" velocity="3"/></joint>
  <link name="hr_shin">
    <inertial><mass value="1.0"/><inertia ixx="0.01" ixy="0" ixz="0" iyy="0.01" iyz="0" izz="0.01"/></inertial>
    <visual><origin xyz="0 0 -0.17" rpy="0 0 0"/><geometry><box size="0.045 0.045 0.34"/></geometry><material name="black"/></visual>
    <collision><origin xyz="0 0 -0.17" rpy="0 0 0"/><geometry><box size="0.045 0.045 0.34"/></geometry></collision>
  </link>
  <joint name="hr_knee" type="revolute"><parent link="hr_thigh"/><child link="hr_shin"/><origin xyz="0 0 -0.34" rpy="0 0 0"/><axis xyz="0 1 0"/><limit lower="-2.8" upper="0.1" effort="100" velocity="3"/></joint>
  <link name="hr_foot">
    <inertial><mass value="0.1"/><inertia ixx="0.01" ixy="0" ixz="0" iyy="0.01" iyz="0" izz="0.01"/></inertial>
    <visual><origin xyz="0 0 0" rpy="0 0 0"/><geometry><sphere radius="0.035"/></geometry><material name="grey"/></visual>
    <collision><origin xyz="0 0 0" rpy="0 0 0"/><geometry><sphere radius="0.035"/></geometry></collision>
  </link>
  <joint name="hr_foot_fixed" type="fixed"><parent link="hr_shin"/><child link="hr_foot"/><origin xyz="0 0 -0.34" rpy="0 0 0"/></joint>
  <link name="arm_turret">
    <inertial><mass value="1.0"/><inertia ixx="0.01" ixy="0" ixz="0" iyy="0.01" iyz="0" izz="0.01"/></inertial>
    <visual><origin xyz="0 0 0.045" rpy="0 0 0"/><geometry><cylinder radius="0.055" length="0.09"/></geometry><material name="black"/></visual>
    <collision><origin xyz="0 0 0.045" rpy="0 0 0"/><geometry><cylinder radius="0.055" length="0.09"/></geometry></collision>
  </link>
  <joint name="arm_sh0" type="revolute"><parent link="base_link"/><child link="arm_turret"/><origin xyz="0.3 0 0.09" rpy="0 0 0"/><axis xyz="0 0 1"/><limit lower="-2.6" upper="2.6" effort="100" velocity="3"/></joint>
  <link name="arm_upper">
    <inertial><mass value="1.0"/><inertia ixx="0.01" ixy="0" ixz="0" iyy="0.01" iyz="0" izz="0.01"/></inertial>
    <visual><origin xyz="0.25 0 0" rpy="0 0 0"/><geometry><box size="0.42 0.08 0.08"/></geometry><material name="yellow"/></visual>
    <collision><origin xyz="0.25 0 0" rpy="0 0 0"/><geometry><box size="0.42 0.08 0.08"/></geometry></collision>
  </link>
  <joint name="arm_sh1" type="revolute"><parent link="arm_turret"/><child link="arm_upper"/><origin xyz="0 0 0.09" rpy="0 0 0"/><axis xyz="0 1 0"/><limit lower="-3.1" upper="0.45" effort="100" velocity="3"/></joint>
  <link name="arm_elbow">
    <inertial><mass value="1.0"/><inertia ixx="0.01" ixy="0" ixz="0" iyy="0.01" iyz="0" izz="0.01"/></inertial>
    <visual><origin xyz="0 0 0" rpy="0 0 0"/><geometry><sphere radius="0.045"/></geometry><material name="black"/></visual>
    <collision><origin xyz="0 0 0" rpy="0 0 0"/><geometry><sphere radius="0.045"/></geometry></collision>
  </link>
  <joint name="arm_el0" type="revolute"><parent link="arm_upper"/><child link="arm_elbow"/><origin xyz="0.5 0 0" rpy="0 0 0"/><axis xyz="0 1 0"/><limit lower="-0.05" upper="3.1" effort="100" velocity="3"/></joint>
  <link name="arm_lower">
    <inertial><mass value="1.0"/><inertia ixx="0.01" ixy="0" ixz="0" iyy="0.01" iyz="0" izz="0.01"/></inertial>
    <visual><origin xyz="0.25 0 0" rpy="0 0 0"/><geometry><box size="0.41000000000000003 0.06 0.06"/></geometry><material name="yellow"/></visual>
    <collision><origin xyz="0.25 0 0" rpy="0 0 0"/><geometry><box size="0.41000000000000003 0.06 0.06"/></geometry></collision>
  </link>
  <joint name="arm_el1" type="revolute"><parent link="arm_elbow"/><child link="arm_lower"/><origin xyz="0 0 0" rpy="0 0 0"/><axis xyz="1 0 0"/><limit lower="-3.14159" upper="3.14159" effort="100" velocity="3"/></joint>
  <link name="arm_wrist">
    <inertial><mass value="1.0"/><inertia ixx="0.01" ixy="0" ixz="0" iyy="0.01" iyz="0" izz="0.01"/></inertial>
    <visual><origin xyz="0 0 0" rpy="0 0 0"/><geometry><sphere radius="0.04"/></geometry><material name="black"/></visual>
    <collision><origin xyz="0 0 0" rpy="0 0 0"/><geometry><sphere radius="0.04"/></geometry></collision>
  </link>
  <joint name="arm_wr0" type="revolute"><parent link="arm_lower"/><child link="arm_wrist"/><origin xyz="0.5 0 0" rpy="0 0 0"/><axis xyz="0 1 0"/><limit lower="-1.9" upper="1.9" effort="100" velocity="3"/></joint>
  <link name="arm_hand">
    <inertial><mass value="1.0"/><inertia ixx="0.01" ixy="0" ixz="0" iyy="0.01" iyz="0" izz="0.01"/></inertial>
    <visual><origin xyz="0.075 0 0" rpy="0 0 0"/><geometry><box size="0.13 0.07 0.07"/></geometry><material name="black"/></visual>
    <collision><origin xyz="0.075 0 0" rpy="0 0 0"/><geometry><box size="0.13 0.07 0.07"/></geometry></collision>
  </link>
  <joint name="arm_wr1" type="revolute"><parent link="arm_wrist"/><child link="arm_hand"/><origin xyz="0 0 0" rpy="0 0 0"/><axis xyz="1 0 0"/><limit lower="-3.14159" upper="3.14159" effort="100" velocity="3"/></joint>
  <link name="hand_camera">
    <inertial><mass value="0.01"/><inertia ixx="0.01" ixy="0" ixz="0" iyy="0.01" iyz="0" izz="0.01"/></inertial>
    <visual><origin xyz="0 0 0" rpy="0 0 0"/><geometry><cylinder radius="0.018" length="0.01"/></geometry><material name="lens"/></visual>
    <collision><origin xyz="0 0 0" rpy="0 0 0"/><geometry><cylinder radius="0.018" length="0.01"/></geometry></collision>
  </link>
  <joint name="hand_camera_fixed" type="fixed"><parent link="arm_hand"/><child link="hand_camera"/><origin xyz="0.16 0 0" rpy="-1.5708 -0 -1.5708"/></joint>
</robot>
