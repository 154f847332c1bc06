<?xml version="1.0"?>
<!-- A small test biped for planner.robot.urdf: primitive collision shapes only, hip yaw/roll and
     ankle roll joints, rotated inertias, arms, and a right knee turning about -y. -->
<robot name="biped">
  <link name="pelvis">
    <inertial>
      <origin xyz="0.01 0 0.04" rpy="0 0.1 0"/>
      <mass value="8.0"/>
      <inertia ixx="0.08" ixy="0.001" ixz="0.002" iyy="0.05" iyz="0" izz="0.09"/>
    </inertial>
    <collision><geometry><box size="0.2 0.3 0.15"/></geometry></collision>
  </link>
  <link name="torso">
    <inertial>
      <origin xyz="-0.02 0 0.2" rpy="0.05 0 0"/>
      <mass value="15.0"/>
      <inertia ixx="0.4" ixy="0" ixz="0.01" iyy="0.35" iyz="0" izz="0.2"/>
    </inertial>
  </link>
  <joint name="waist" type="fixed">
    <parent link="pelvis"/><child link="torso"/>
    <origin xyz="0 0 0.1"/>
  </joint>
  <link name="left_arm">
    <inertial>
      <origin xyz="0 0 -0.2"/>
      <mass value="2.0"/>
      <inertia ixx="0.03" ixy="0" ixz="0" iyy="0.03" iyz="0" izz="0.002"/>
    </inertial>
  </link>
  <joint name="left_shoulder_pitch" type="revolute">
    <parent link="torso"/><child link="left_arm"/>
    <origin xyz="0 0.2 0.35"/><axis xyz="0 1 0"/>
    <limit lower="-3.0" upper="1.0" velocity="5" effort="50"/>
  </joint>
  <link name="right_arm">
    <inertial>
      <origin xyz="0 0 -0.2"/>
      <mass value="2.0"/>
      <inertia ixx="0.03" ixy="0" ixz="0" iyy="0.03" iyz="0" izz="0.002"/>
    </inertial>
  </link>
  <joint name="right_shoulder_pitch" type="revolute">
    <parent link="torso"/><child link="right_arm"/>
    <origin xyz="0 -0.2 0.35"/><axis xyz="0 1 0"/>
    <limit lower="-3.0" upper="1.0" velocity="5" effort="50"/>
  </joint>
  <!-- left leg: yaw, roll, pitch at the hip; knee; ankle pitch then roll -->
  <link name="left_hip_yaw_link">
    <inertial><origin xyz="0 0 -0.02"/><mass value="0.5"/>
      <inertia ixx="0.001" ixy="0" ixz="0" iyy="0.001" iyz="0" izz="0.001"/></inertial>
  </link>
  <joint name="left_hip_yaw" type="revolute">
    <parent link="pelvis"/><child link="left_hip_yaw_link"/>
    <origin xyz="0 0.1 -0.1"/><axis xyz="0 0 1"/>
    <limit lower="-0.5" upper="0.5" velocity="4" effort="60"/>
  </joint>
  <link name="left_hip_roll_link">
    <inertial><origin xyz="0.01 0 0"/><mass value="0.7"/>
      <inertia ixx="0.001" ixy="0" ixz="0" iyy="0.002" iyz="0" izz="0.001"/></inertial>
  </link>
  <joint name="left_hip_roll" type="revolute">
    <parent link="left_hip_yaw_link"/><child link="left_hip_roll_link"/>
    <origin xyz="0 0 -0.05"/><axis xyz="1 0 0"/>
    <limit lower="-0.4" upper="0.4" velocity="4" effort="100"/>
  </joint>
  <link name="left_thigh">
    <inertial>
      <origin xyz="0.01 0.005 -0.14" rpy="0.02 0.03 0"/><mass value="4.0"/>
      <inertia ixx="0.03" ixy="0.0005" ixz="0.001" iyy="0.032" iyz="0" izz="0.004"/>
    </inertial>
    <collision><origin xyz="0 0 -0.15"/><geometry><box size="0.1 0.1 0.34"/></geometry></collision>
  </link>
  <joint name="left_hip_pitch" type="revolute">
    <parent link="left_hip_roll_link"/><child link="left_thigh"/>
    <origin xyz="0 0 0"/><axis xyz="0 1 0"/>
    <limit lower="-2.0" upper="0.6" velocity="6" effort="120"/>
  </joint>
  <link name="left_shank">
    <inertial>
      <origin xyz="0.005 0 -0.12"/><mass value="3.0"/>
      <inertia ixx="0.02" ixy="0" ixz="0.0003" iyy="0.021" iyz="0" izz="0.002"/>
    </inertial>
    <collision><origin xyz="0 0 -0.14"/><geometry><cylinder radius="0.04" length="0.28"/></geometry></collision>
    <collision><origin xyz="0 0 0"/><geometry><sphere radius="0.045"/></geometry></collision>
  </link>
  <joint name="left_knee" type="revolute">
    <parent link="left_thigh"/><child link="left_shank"/>
    <origin xyz="0 0 -0.3"/><axis xyz="0 1 0"/>
    <limit lower="-0.05" upper="2.5" velocity="7" effort="150"/>
  </joint>
  <link name="left_ankle_link">
    <inertial><origin xyz="0 0 0"/><mass value="0.3"/>
      <inertia ixx="0.0002" ixy="0" ixz="0" iyy="0.0002" iyz="0" izz="0.0002"/></inertial>
  </link>
  <joint name="left_ankle_pitch" type="revolute">
    <parent link="left_shank"/><child link="left_ankle_link"/>
    <origin xyz="0 0 -0.28"/><axis xyz="0 1 0"/>
    <limit lower="-1.2" upper="0.7" velocity="6" effort="90"/>
  </joint>
  <link name="left_foot">
    <inertial>
      <origin xyz="0.03 0 -0.05"/><mass value="1.2"/>
      <inertia ixx="0.002" ixy="0" ixz="0.0001" iyy="0.005" iyz="0" izz="0.006"/>
    </inertial>
    <collision><origin xyz="0.03 0 -0.055"/><geometry><box size="0.22 0.12 0.05"/></geometry></collision>
  </link>
  <joint name="left_ankle_roll" type="revolute">
    <parent link="left_ankle_link"/><child link="left_foot"/>
    <origin xyz="0 0 0"/><axis xyz="1 0 0"/>
    <limit lower="-0.4" upper="0.4" velocity="6" effort="60"/>
  </joint>
  <!-- right leg: the mirror image, its knee turning about -y -->
  <link name="right_hip_yaw_link">
    <inertial><origin xyz="0 0 -0.02"/><mass value="0.5"/>
      <inertia ixx="0.001" ixy="0" ixz="0" iyy="0.001" iyz="0" izz="0.001"/></inertial>
  </link>
  <joint name="right_hip_yaw" type="revolute">
    <parent link="pelvis"/><child link="right_hip_yaw_link"/>
    <origin xyz="0 -0.1 -0.1"/><axis xyz="0 0 1"/>
    <limit lower="-0.5" upper="0.5" velocity="4" effort="60"/>
  </joint>
  <link name="right_hip_roll_link">
    <inertial><origin xyz="0.01 0 0"/><mass value="0.7"/>
      <inertia ixx="0.001" ixy="0" ixz="0" iyy="0.002" iyz="0" izz="0.001"/></inertial>
  </link>
  <joint name="right_hip_roll" type="revolute">
    <parent link="right_hip_yaw_link"/><child link="right_hip_roll_link"/>
    <origin xyz="0 0 -0.05"/><axis xyz="1 0 0"/>
    <limit lower="-0.4" upper="0.4" velocity="4" effort="100"/>
  </joint>
  <link name="right_thigh">
    <inertial>
      <origin xyz="0.01 -0.005 -0.14" rpy="-0.02 0.03 0"/><mass value="4.0"/>
      <inertia ixx="0.03" ixy="-0.0005" ixz="0.001" iyy="0.032" iyz="0" izz="0.004"/>
    </inertial>
    <collision><origin xyz="0 0 -0.15"/><geometry><box size="0.1 0.1 0.34"/></geometry></collision>
  </link>
  <joint name="right_hip_pitch" type="revolute">
    <parent link="right_hip_roll_link"/><child link="right_thigh"/>
    <origin xyz="0 0 0"/><axis xyz="0 1 0"/>
    <limit lower="-2.0" upper="0.6" velocity="6" effort="120"/>
  </joint>
  <link name="right_shank">
    <inertial>
      <origin xyz="0.005 0 -0.12"/><mass value="3.0"/>
      <inertia ixx="0.02" ixy="0" ixz="0.0003" iyy="0.021" iyz="0" izz="0.002"/>
    </inertial>
    <collision><origin xyz="0 0 -0.14"/><geometry><cylinder radius="0.04" length="0.28"/></geometry></collision>
    <collision><origin xyz="0 0 0"/><geometry><sphere radius="0.045"/></geometry></collision>
  </link>
  <joint name="right_knee" type="revolute">
    <parent link="right_thigh"/><child link="right_shank"/>
    <origin xyz="0 0 -0.3"/><axis xyz="0 -1 0"/>
    <limit lower="-2.5" upper="0.05" velocity="7" effort="150"/>
  </joint>
  <link name="right_ankle_link">
    <inertial><origin xyz="0 0 0"/><mass value="0.3"/>
      <inertia ixx="0.0002" ixy="0" ixz="0" iyy="0.0002" iyz="0" izz="0.0002"/></inertial>
  </link>
  <joint name="right_ankle_pitch" type="revolute">
    <parent link="right_shank"/><child link="right_ankle_link"/>
    <origin xyz="0 0 -0.28"/><axis xyz="0 1 0"/>
    <limit lower="-1.2" upper="0.7" velocity="6" effort="90"/>
  </joint>
  <link name="right_foot">
    <inertial>
      <origin xyz="0.03 0 -0.05"/><mass value="1.2"/>
      <inertia ixx="0.002" ixy="0" ixz="0.0001" iyy="0.005" iyz="0" izz="0.006"/>
    </inertial>
    <collision><origin xyz="0.03 0 -0.055"/><geometry><box size="0.22 0.12 0.05"/></geometry></collision>
  </link>
  <joint name="right_ankle_roll" type="revolute">
    <parent link="right_ankle_link"/><child link="right_foot"/>
    <origin xyz="0 0 0"/><axis xyz="1 0 0"/>
    <limit lower="-0.4" upper="0.4" velocity="6" effort="60"/>
  </joint>
</robot>
