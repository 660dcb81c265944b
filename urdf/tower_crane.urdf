<?xml version="1.0"?>
<!--
  Tower crane of Sun, Fang, Chen, Lu and Fu (IEEE TIE 63(10), 2016), as simulated in the
  power-valve paper: trolley mass M_t = 7 kg, payload m = 1 kg (point mass), jib inertia
  I = 6.8 kg m^2 about the slew axis, rope length l = 0.5 m (massless).

  Chain: tower (fixed) -> slew (revolute, +z) -> jib -> trolley (prismatic, +x)
         -> swing_radial (revolute, -y) -> gimbal -> swing_tangential (revolute, +x) -> payload.

  Exactness of M(q) against the reference model:
  * The trolley link carries izz = 1e-6, so the jib carries izz = 6.8 - 1e-6: their sum
    about the slew axis is exactly I (both links rotate only about z).
  * The gimbal is a dummy link of mass 1e-6 kg at the trolley; the trolley carries
    7 - 1e-6 kg, so the translating mass is exactly M_t.
  * The gimbal and the payload carry principal moments of 1e-12 kg m^2 (valid, tiny):
    they perturb M by at most 1e-12 kg m^2, i.e. 4e-12 relative to m l^2.
  Visuals are primitives (no meshes); they do not affect the dynamics.
  Swing joints have effort="0": they are unactuated.
-->
<robot name="tower_crane">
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
      <mass value="6.999999"/>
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
    <child link="payload"/>
    <origin xyz="0 0 0" rpy="0 0 0"/>
    <axis xyz="1 0 0"/>
    <limit lower="-1.5" upper="1.5" effort="0" velocity="10"/>
  </joint>

  <link name="payload">
    <inertial>
      <origin xyz="0 0 -0.5"/>
      <mass value="1"/>
      <inertia ixx="1e-12" ixy="0" ixz="0" iyy="1e-12" iyz="0" izz="1e-12"/>
    </inertial>
    <visual>
      <origin xyz="0 0 -0.25"/>
      <geometry><cylinder radius="0.006" length="0.5"/></geometry>
      <material name="rope"/>
    </visual>
    <visual>
      <origin xyz="0 0 -0.5"/>
      <geometry><sphere radius="0.05"/></geometry>
      <material name="payload"/>
    </visual>
  </link>
</robot>
