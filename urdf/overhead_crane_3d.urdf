<?xml version="1.0"?>
<!-- 3-D overhead (gantry) crane: bridge along x, trolley along y, payload on a rope of
     l = 0.8 m with two swing angles. Point payload 1 kg; dummy links carry 1e-6 kg. -->
<robot name="overhead_crane_3d">
  <link name="rails"/>
  <joint name="bridge" type="prismatic">
    <parent link="rails"/><child link="bridge_link"/>
    <origin xyz="0 0 2.0"/><axis xyz="1 0 0"/>
    <limit lower="-3" upper="3" effort="500" velocity="2"/>
  </joint>
  <link name="bridge_link">
    <inertial><origin xyz="0 0 0"/><mass value="12"/>
      <inertia ixx="0.5" ixy="0" ixz="0" iyy="0.1" iyz="0" izz="0.5"/></inertial>
    <visual><geometry><box size="0.1 3.0 0.1"/></geometry></visual>
  </link>
  <joint name="trolley" type="prismatic">
    <parent link="bridge_link"/><child link="trolley_link"/>
    <origin xyz="0 0 -0.08"/><axis xyz="0 1 0"/>
    <limit lower="-1.4" upper="1.4" effort="200" velocity="2"/>
  </joint>
  <link name="trolley_link">
    <inertial><origin xyz="0 0 0"/><mass value="3"/>
      <inertia ixx="0.01" ixy="0" ixz="0" iyy="0.01" iyz="0" izz="0.01"/></inertial>
    <visual><geometry><box size="0.15 0.15 0.06"/></geometry></visual>
  </link>
  <joint name="swing_x" type="revolute">
    <parent link="trolley_link"/><child link="gimbal"/>
    <axis xyz="1 0 0"/><limit lower="-1.5" upper="1.5" effort="0" velocity="10"/>
  </joint>
  <link name="gimbal">
    <inertial><origin xyz="0 0 0"/><mass value="1e-6"/>
      <inertia ixx="1e-12" ixy="0" ixz="0" iyy="1e-12" iyz="0" izz="1e-12"/></inertial>
  </link>
  <joint name="swing_y" type="revolute">
    <parent link="gimbal"/><child link="payload"/>
    <axis xyz="0 1 0"/><limit lower="-1.5" upper="1.5" effort="0" velocity="10"/>
  </joint>
  <link name="payload">
    <inertial><origin xyz="0 0 -0.8"/><mass value="1"/>
      <inertia ixx="1e-6" ixy="0" ixz="0" iyy="1e-6" iyz="0" izz="1e-6"/></inertial>
    <visual><origin xyz="0 0 -0.4"/><geometry><cylinder radius="0.005" length="0.8"/></geometry></visual>
    <visual><origin xyz="0 0 -0.8"/><geometry><sphere radius="0.06"/></geometry></visual>
  </link>
</robot>
