<?xml version="1.0"?>
<!-- Double-pendulum crane: cart along x; hook on a 0.6 m rope; payload on a 0.3 m rigging
     below the hook. Two unactuated joints, one actuated: M_ua is 2 x 1. -->
<robot name="double_pendulum_crane">
  <link name="rail"/>
  <joint name="cart" type="prismatic">
    <parent link="rail"/><child link="cart_link"/>
    <origin xyz="0 0 1.5"/><axis xyz="1 0 0"/>
    <limit lower="-3" upper="3" effort="300" velocity="2"/>
  </joint>
  <link name="cart_link">
    <inertial><origin xyz="0 0 0"/><mass value="5"/>
      <inertia ixx="0.02" ixy="0" ixz="0" iyy="0.02" iyz="0" izz="0.02"/></inertial>
    <visual><geometry><box size="0.2 0.12 0.08"/></geometry></visual>
  </link>
  <joint name="hook_swing" type="revolute">
    <parent link="cart_link"/><child link="hook"/>
    <axis xyz="0 1 0"/><limit lower="-1.5" upper="1.5" effort="0" velocity="10"/>
  </joint>
  <link name="hook">
    <inertial><origin xyz="0 0 -0.6"/><mass value="0.5"/>
      <inertia ixx="1e-4" ixy="0" ixz="0" iyy="1e-4" iyz="0" izz="1e-4"/></inertial>
    <visual><origin xyz="0 0 -0.3"/><geometry><cylinder radius="0.005" length="0.6"/></geometry></visual>
    <visual><origin xyz="0 0 -0.6"/><geometry><sphere radius="0.03"/></geometry></visual>
  </link>
  <joint name="payload_swing" type="revolute">
    <parent link="hook"/><child link="payload"/>
    <origin xyz="0 0 -0.6"/>
    <axis xyz="0 1 0"/><limit lower="-1.5" upper="1.5" effort="0" velocity="10"/>
  </joint>
  <link name="payload">
    <inertial><origin xyz="0 0 -0.3"/><mass value="1.5"/>
      <inertia ixx="0.004" ixy="0" ixz="0" iyy="0.004" iyz="0" izz="0.004"/></inertial>
    <visual><origin xyz="0 0 -0.15"/><geometry><cylinder radius="0.004" length="0.3"/></geometry></visual>
    <visual><origin xyz="0 0 -0.3"/><geometry><box size="0.12 0.12 0.08"/></geometry></visual>
  </link>
</robot>
