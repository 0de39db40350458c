<?xml version="1.0"?>
<!-- 2-link planar arm in the x-y plane (joints about z), uniform rods of length 1.0 and 0.8 m:
     mass 2.0 and 1.5 kg, inertia m l^2 / 12 about the rod centre. Gravity is set by the tests. -->
<robot name="planar2">
  <link name="base_link"/>
  <joint name="shoulder" type="revolute">
    <parent link="base_link"/><child link="upper"/>
    <axis xyz="0 0 1"/><limit lower="-3.14" upper="3.14" velocity="5" effort="50"/>
  </joint>
  <link name="upper">
    <inertial><origin xyz="0.5 0 0"/><mass value="2.0"/>
      <inertia ixx="0" ixy="0" ixz="0" iyy="0.16666666666666666" iyz="0" izz="0.16666666666666666"/></inertial>
  </link>
  <joint name="elbow" type="revolute">
    <parent link="upper"/><child link="fore"/>
    <origin xyz="1.0 0 0"/><axis xyz="0 0 1"/><limit lower="-3.14" upper="3.14" velocity="5" effort="30"/>
  </joint>
  <link name="fore">
    <inertial><origin xyz="0.4 0 0"/><mass value="1.5"/>
      <inertia ixx="0" ixy="0" ixz="0" iyy="0.08" iyz="0" izz="0.08"/></inertial>
  </link>
  <joint name="tip_mount" type="fixed">
    <parent link="fore"/><child link="tip"/><origin xyz="0.8 0 0"/>
  </joint>
  <link name="tip"/>
</robot>
