<robot name="random">
<link name="l0"/>
<link name="l1">
<inertial>
<origin xyz="0 0 -0.346"/>
<mass value="1.1454148166320284"/>
<inertia ixx="0.03991189124858815" ixy="0" ixz="0" iyy="0.047894269498305775" iyz="0" izz="0.03192951299887052"/>
</inertial>
</link>
<link name="l2">
<inertial>
<origin xyz="0 0 -0.545"/>
<mass value="2.849380209887274"/>
<inertia ixx="0.04499892580310204" ixy="0" ixz="0" iyy="0.05399871096372245" iyz="0" izz="0.03599914064248163"/>
</inertial>
</link>
<link name="l3">
<inertial>
<origin xyz="0 0 -0.543"/>
<mass value="0.511612538062167"/>
<inertia ixx="0.0331992208544519" ixy="0" ixz="0" iyy="0.03983906502534228" iyz="0" izz="0.026559376683561522"/>
</inertial>
</link>
<link name="l4">
<inertial>
<origin xyz="0 0 -0.133"/>
<mass value="1.6089286526945101"/>
<inertia ixx="0.018869582961886816" ixy="0" ixz="0" iyy="0.022643499554264177" iyz="0" izz="0.015095666369509453"/>
</inertial>
</link>
<joint name="j0" type="revolute">
<parent link="l0"/>
<child link="l1"/>
<origin xyz="0.080 0 0.000"/>
<axis xyz="0 1 0"/>
<limit lower="-10" upper="10" effort="10.0" velocity="10"/>
</joint>
<joint name="j1" type="prismatic">
<parent link="l1"/>
<child link="l2"/>
<origin xyz="0.256 0 -0.545"/>
<axis xyz="1 0 0"/>
<limit lower="-10" upper="10" effort="10.0" velocity="10"/>
</joint>
<joint name="j2" type="prismatic">
<parent link="l2"/>
<child link="l3"/>
<origin xyz="-0.036 0 -0.543"/>
<axis xyz="0 1 0"/>
<limit lower="-10" upper="10" effort="10.0" velocity="10"/>
</joint>
<joint name="j3" type="revolute">
<parent link="l3"/>
<child link="l4"/>
<origin xyz="0.126 0 -0.133"/>
<axis xyz="0 0 1"/>
<limit lower="-10" upper="10" effort="10.0" velocity="10"/>
</joint>
</robot>
