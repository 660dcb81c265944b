<?xml version="1.0"?>
<!-- A vertical 3-link arm hanging down at q = 0 in the x-z plane: links of 0.4 m and 1 kg
     (uniform rods), an actuated shoulder and wrist, a passive elbow. Gravity couples them:
     the elbow's equilibrium moves with the shoulder and the wrist, so E_u about the moving
     equilibrium (energy_reference = "equilibrium", the default here) is the swing's energy. -->
<robot name="vertical_arm_3link">
  <link name="base"/>
  <joint name="shoulder" type="revolute">
    <parent link="base"/><child link="link1"/>
    <origin xyz="0 0 1.5"/><axis xyz="0 1 0"/>
    <limit lower="-3.1" upper="3.1" effort="60" velocity="4"/>
  </joint>
  <link name="link1">
    <inertial><origin xyz="0 0 -0.2"/><mass value="1.0"/>
      <inertia ixx="0.01333" ixy="0" ixz="0" iyy="0.01333" iyz="0" izz="0.0002"/></inertial>
    <visual><origin xyz="0 0 -0.2"/><geometry><box size="0.04 0.04 0.4"/></geometry></visual>
  </link>
  <joint name="elbow" type="revolute">
    <parent link="link1"/><child link="link2"/>
    <origin xyz="0 0 -0.4"/><axis xyz="0 1 0"/>
    <limit lower="-3.1" upper="3.1" effort="0" velocity="20"/>
  </joint>
  <link name="link2">
    <inertial><origin xyz="0 0 -0.2"/><mass value="1.0"/>
      <inertia ixx="0.01333" ixy="0" ixz="0" iyy="0.01333" iyz="0" izz="0.0002"/></inertial>
    <visual><origin xyz="0 0 -0.2"/><geometry><box size="0.04 0.04 0.4"/></geometry></visual>
  </link>
  <joint name="wrist" type="revolute">
    <parent link="link2"/><child link="link3"/>
    <origin xyz="0 0 -0.4"/><axis xyz="0 1 0"/>
    <limit lower="-3.1" upper="3.1" effort="30" velocity="4"/>
  </joint>
  <link name="link3">
    <inertial><origin xyz="0 0 -0.2"/><mass value="1.0"/>
      <inertia ixx="0.01333" ixy="0" ixz="0" iyy="0.01333" iyz="0" izz="0.0002"/></inertial>
    <visual><origin xyz="0 0 -0.2"/><geometry><box size="0.04 0.04 0.4"/></geometry></visual>
  </link>
</robot>
