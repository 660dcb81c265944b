<?xml version="1.0"?>
<!--
  The bundled tower crane (tower_crane.urdf: Sun et al., as simulated in the power-valve
  paper) with an actuated hoist: a prismatic joint along the rope, between the swing joints
  and the payload, so that the rope length l = 0.5 m + hoist is a joint of the model.

  Chain: tower -> slew -> jib -> trolley -> swing_radial -> gimbal -> swing_tangential
         -> hook_block -> hoist (prismatic, -z of the rope frame: positive lowers the payload)
         -> payload (point mass 1 kg at the hoist's origin).

  The hook block is a dummy link of mass 1e-6 kg at the swing joints, like the gimbal (the
  trolley carries 7 - 2e-6 kg, so the translating mass stays exactly M_t = 7 kg). The
  potential now couples q_a (the hoist) and q_u (the swing): the default valve's braking
  lookahead is on for this crane. Every other link is that of tower_crane.urdf.
-->
<robot name="hoisting_tower_crane">
  <material name="steel"><color rgba="0.85 0.65 0.10 1"/></material>
  <material name="dark"><color rgba="0.25 0.25 0.28 1"/></material>
  <material name="rope"><color rgba="0.10 0.10 0.10 1"/></material>
  <material name="payload"><color rgba="0.20 0.45 0.85 1"/></material>

  <link name="tower">
    <inertial>
      <origin xyz="0 0 0.75"/>
      <mass value="50"/>
      <inertia ixx="9.5" ixy="0" ixz="0" iyy="9.5" iyz="0" izz="0.5"/>
    </inertial>
    <visual>
      <origin xyz="0 0 0.02"/>
      <geometry><box size="0.5 0.5 0.04"/></geometry>
      <material name="dark"/>
    </visual>
    <visual>
      <origin xyz="0 0 0.76"/>
      <geometry><box size="0.12 0.12 1.48"/></geometry>
      <material name="steel"/>
    </visual>
  </link>

  <joint name="slew" type="revolute">
    <parent link="tower"/>
    <child link="jib"/>
    <origin xyz="0 0 1.5" rpy="0 0 0"/>
    <axis xyz="0 0 1"/>
    <limit lower="-3.14159" upper="3.14159" effort="200" velocity="1.0"/>
  </joint>

  <link name="jib">
    <inertial>
      <origin xyz="0 0 0"/>
      <mass value="10"/>
      <inertia ixx="3.4" ixy="0" ixz="0" iyy="3.4" iyz="0" izz="6.799999"/>
    </inertial>
    <visual>
      <origin xyz="0.3 0 0.04"/>
      <geometry><box size="1.8 0.08 0.08"/></geometry>
      <material name="steel"/>
    </visual>
    <visual>
      <origin xyz="-0.45 0 0.12"/>
      <geometry><box size="0.2 0.2 0.12"/></geometry>
      <material name="dark"/>
    </visual>
    <visual>
      <origin xyz="0 0 0.2"/>
      <geometry><box size="0.06 0.06 0.3"/></geometry>
      <material name="steel"/>
    </visual>
  </link>

  <joint name="trolley" type="prismatic">
    <parent link="jib"/>
    <child link="trolley_link"/>
    <origin xyz="0 0 0" rpy="0 0 0"/>
    <axis xyz="1 0 0"/>
    <limit lower="-0.2" upper="1.15" effort="100" velocity="1.0"/>
  </joint>

  <link name="trolley_link">
    <inertial>
      <origin xyz="0 0 0"/>
      <mass value="6.999998"/>
      <inertia ixx="1e-6" ixy="0" ixz="0" iyy="1e-6" iyz="0" izz="1e-6"/>
    </inertial>
    <visual>
      <origin xyz="0 0 -0.02"/>
      <geometry><box size="0.1 0.12 0.04"/></geometry>
      <material name="dark"/>
    </visual>
  </link>

  <joint name="swing_radial" type="revolute">
    <parent link="trolley_link"/>
    <child link="gimbal"/>
    <origin xyz="0 0 0" rpy="0 0 0"/>
    <axis xyz="0 -1 0"/>
    <limit lower="-1.5" upper="1.5" effort="0" velocity="10"/>
  </joint>

  <link name="gimbal">
    <inertial>
      <origin xyz="0 0 0"/>
      <mass value="1e-6"/>
      <inertia ixx="1e-12" ixy="0" ixz="0" iyy="1e-12" iyz="0" izz="1e-12"/>
    </inertial>
  </link>

  <joint name="swing_tangential" type="revolute">
    <parent link="gimbal"/>
    <child link="hook_block"/>
    <origin xyz="0 0 0" rpy="0 0 0"/>
    <axis xyz="1 0 0"/>
    <limit lower="-1.5" upper="1.5" effort="0" velocity="10"/>
  </joint>

  <link name="hook_block">
    <inertial>
      <origin xyz="0 0 0"/>
      <mass value="1e-6"/>
      <inertia ixx="1e-12" ixy="0" ixz="0" iyy="1e-12" iyz="0" izz="1e-12"/>
    </inertial>
    <visual> <!-- the rope at its nominal 0.5 m (a visual does not follow the hoist) -->
      <origin xyz="0 0 -0.25"/>
      <geometry><cylinder radius="0.006" length="0.5"/></geometry>
      <material name="rope"/>
    </visual>
  </link>

  <joint name="hoist" type="prismatic">
    <parent link="hook_block"/>
    <child link="payload"/>
    <origin xyz="0 0 -0.5" rpy="0 0 0"/>
    <axis xyz="0 0 -1"/>
    <limit lower="-0.35" upper="0.6" effort="50" velocity="0.5"/>
  </joint>

  <link name="payload">
    <inertial>
      <origin xyz="0 0 0"/>
      <mass value="1"/>
      <inertia ixx="1e-12" ixy="0" ixz="0" iyy="1e-12" iyz="0" izz="1e-12"/>
    </inertial>
    <visual>
      <origin xyz="0 0 0"/>
      <geometry><sphere radius="0.05"/></geometry>
      <material name="payload"/>
    </visual>
  </link>
</robot>
