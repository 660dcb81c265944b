<?xml version="1.0"?>
<!-- Pendubot: a 2-link arm in the vertical x-z plane, hanging down at q = 0, with an
     actuated shoulder and a passive elbow. Gravity couples them: U depends on
     shoulder + elbow, so U does not separate into U_a(q_a) + U_u(q_u) and P_g != 0.
     E_u = 1/2 M_uu v_u^2 + U(q) - U(shoulder, elbow = 0). -->
<robot name="pendubot">
  <link name="base"/>
  <joint name="shoulder" type="revolute">
    <parent link="base"/><child link="upper_arm"/>
    <origin xyz="0 0 1.0"/><axis xyz="0 1 0"/>
    <limit lower="-3.1" upper="3.1" effort="50" velocity="5"/>
  </joint>
  <link name="upper_arm">
    <inertial><origin xyz="0 0 -0.2"/><mass value="1.0"/>
      <inertia ixx="0.0135" ixy="0" ixz="0" iyy="0.0135" iyz="0" izz="0.0005"/></inertial>
    <visual><origin xyz="0 0 -0.2"/><geometry><box size="0.04 0.04 0.4"/></geometry></visual>
  </link>
  <joint name="elbow" type="revolute">
    <parent link="upper_arm"/><child link="forearm"/>
    <origin xyz="0 0 -0.4"/><axis xyz="0 1 0"/>
    <limit lower="-3.1" upper="3.1" effort="0" velocity="20"/>
  </joint>
  <link name="forearm">
    <inertial><origin xyz="0 0 -0.2"/><mass value="0.5"/>
      <inertia ixx="0.0068" ixy="0" ixz="0" iyy="0.0068" iyz="0" izz="0.0003"/></inertial>
    <visual><origin xyz="0 0 -0.2"/><geometry><box size="0.03 0.03 0.4"/></geometry></visual>
    <visual><origin xyz="0 0 -0.4"/><geometry><sphere radius="0.04"/></geometry></visual>
  </link>
</robot>
