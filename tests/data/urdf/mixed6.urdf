<?xml version="1.0"?>
<!-- A 6-coordinate serial arm with every supported joint type (revolute, prismatic, continuous,
     fixed), aligned and unaligned axes, rotated origins and full inertia tensors with rotated
     <inertial> frames: the dynamics tests compare it with Pinocchio. -->
<robot name="mixed6">
  <link name="base_link">
    <inertial><mass value="5.0"/><inertia ixx="1" ixy="0" ixz="0" iyy="1" iyz="0" izz="1"/></inertial>
  </link>
  <joint name="j1" type="revolute">
    <parent link="base_link"/><child link="l1"/>
    <origin xyz="0 0 0.1" rpy="0 0 0.3"/><axis xyz="0 0 1"/>
    <limit lower="-2.9" upper="2.9" velocity="3.0" effort="80"/>
  </joint>
  <link name="l1">
    <inertial>
      <origin xyz="0.01 -0.02 0.15" rpy="0.1 0.2 0.3"/><mass value="3.2"/>
      <inertia ixx="0.031" ixy="0.002" ixz="-0.001" iyy="0.027" iyz="0.003" izz="0.012"/>
    </inertial>
  </link>
  <joint name="j2" type="revolute">
    <parent link="l1"/><child link="l2"/>
    <origin xyz="0.05 0 0.3" rpy="1.5707963267948966 0 0"/><axis xyz="0 1 0"/>
    <limit lower="-1.9" upper="1.9" velocity="3.0" effort="60"/>
  </joint>
  <link name="l2">
    <inertial>
      <origin xyz="0.2 0.01 -0.01" rpy="0 0.4 0"/><mass value="2.4"/>
      <inertia ixx="0.008" ixy="-0.001" ixz="0.0005" iyy="0.041" iyz="0.0002" izz="0.043"/>
    </inertial>
  </link>
  <joint name="j3" type="prismatic">
    <parent link="l2"/><child link="l3"/>
    <origin xyz="0.4 0 0" rpy="0 0 -0.2"/><axis xyz="0.6 0.8 0"/>
    <limit lower="-0.1" upper="0.25" velocity="0.5" effort="200"/>
  </joint>
  <link name="l3">
    <inertial>
      <origin xyz="0.05 0 0.02" rpy="0.3 0 0.1"/><mass value="1.1"/>
      <inertia ixx="0.004" ixy="0.0003" ixz="0" iyy="0.005" iyz="-0.0004" izz="0.003"/>
    </inertial>
  </link>
  <joint name="j4" type="continuous">
    <parent link="l3"/><child link="l4"/>
    <origin xyz="0.1 0.02 0" rpy="0 0.5 0"/><axis xyz="1 0 0"/>
    <limit velocity="6.0" effort="20"/>
  </joint>
  <link name="l4">
    <inertial>
      <origin xyz="0.03 0.01 0" rpy="0 0 0"/><mass value="0.8"/>
      <inertia ixx="0.0012" ixy="0.0001" ixz="0.0002" iyy="0.0018" iyz="0" izz="0.0015"/>
    </inertial>
  </link>
  <joint name="camera_mount" type="fixed">
    <parent link="l4"/><child link="camera"/>
    <origin xyz="0.05 -0.04 0.03" rpy="0.2 -0.1 0.7"/>
  </joint>
  <link name="camera">
    <inertial>
      <origin xyz="0.01 0 0.01" rpy="0.5 0 0"/><mass value="0.35"/>
      <inertia ixx="0.0004" ixy="0" ixz="0.00005" iyy="0.0003" iyz="0" izz="0.0005"/>
    </inertial>
  </link>
  <joint name="j5" type="revolute">
    <parent link="camera"/><child link="l5"/>
    <origin xyz="0.08 0 0.02" rpy="-0.4 0.2 0.1"/><axis xyz="0.3 0.5 0.8"/>
    <limit lower="-3" upper="3" velocity="4.0" effort="15"/>
  </joint>
  <link name="l5">
    <inertial>
      <origin xyz="0 0.02 0.04" rpy="0 0 0.6"/><mass value="0.6"/>
      <inertia ixx="0.0009" ixy="0.0001" ixz="0" iyy="0.0007" iyz="0.0001" izz="0.0006"/>
    </inertial>
  </link>
  <joint name="j6" type="revolute">
    <parent link="l5"/><child link="l6"/>
    <origin xyz="0 0.06 0.05" rpy="0 0 0"/><axis xyz="0 0 1"/>
    <limit lower="-6.28" upper="6.28" velocity="5.0" effort="10"/>
  </joint>
  <link name="l6">
    <inertial>
      <origin xyz="0 0 0.02"/><mass value="0.3"/>
      <inertia ixx="0.0002" ixy="0" ixz="0" iyy="0.0002" iyz="0" izz="0.0001"/>
    </inertial>
  </link>
  <joint name="tool_mount" type="fixed">
    <parent link="l6"/><child link="tool"/>
    <origin xyz="0 0 0.08" rpy="0 0 0.25"/>
  </joint>
  <link name="tool">
    <inertial>
      <origin xyz="0 0 0.03"/><mass value="0.2"/>
      <inertia ixx="0.0001" ixy="0" ixz="0" iyy="0.0001" iyz="0" izz="0.00005"/>
    </inertial>
    <visual><geometry><box size="0.02 0.02 0.06"/></geometry></visual>
  </link>
</robot>
