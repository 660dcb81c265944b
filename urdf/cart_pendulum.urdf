<?xml version="1.0"?>
<!-- A pendulum on a cart. The pendulum joint is `continuous` (nq = 2, nv = 1). -->
<robot name="cart_pendulum">
  <link name="rail"/>
  <joint name="cart" type="prismatic">
    <parent link="rail"/><child link="cart_link"/>
    <origin xyz="0 0 1.0"/><axis xyz="1 0 0"/>
    <limit lower="-3" upper="3" effort="100" velocity="2"/>
  </joint>
  <link name="cart_link">
    <inertial><origin xyz="0 0 0"/><mass value="2"/>
      <inertia ixx="0.01" ixy="0" ixz="0" iyy="0.01" iyz="0" izz="0.01"/></inertial>
    <visual><geometry><box size="0.2 0.1 0.06"/></geometry></visual>
  </link>
  <joint name="pendulum" type="continuous">
    <parent link="cart_link"/><child link="pole"/>
    <axis xyz="0 1 0"/><limit effort="0" velocity="20"/>
  </joint>
  <link name="pole">
    <inertial><origin xyz="0 0 -0.3"/><mass value="0.5"/>
      <inertia ixx="0.015" ixy="0" ixz="0" iyy="0.015" iyz="0" izz="1e-4"/></inertial>
    <visual><origin xyz="0 0 -0.3"/><geometry><cylinder radius="0.01" length="0.6"/></geometry></visual>
  </link>
</robot>
