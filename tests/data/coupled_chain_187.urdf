<robot name="random">
<link name="l0"/>
<link name="l1">
<inertial>
<origin xyz="0 0 -0.252"/>
<mass value="2.5871329656585784"/>
<inertia ixx="0.03449587409481237" ixy="0" ixz="0" iyy="0.041395048913774844" iyz="0" izz="0.027596699275849897"/>
</inertial>
</link>
<link name="l2">
<inertial>
<origin xyz="0 0 -0.176"/>
<mass value="1.5848911644139894"/>
<inertia ixx="0.03439999181517925" ixy="0" ixz="0" iyy="0.0412799901782151" iyz="0" izz="0.0275199934521434"/>
</inertial>
</link>
<link name="l3">
<inertial>
<origin xyz="0 0 -0.567"/>
<mass value="2.6498187602378946"/>
<inertia ixx="0.035963050345061476" ixy="0" ixz="0" iyy="0.04315566041407377" iyz="0" izz="0.02877044027604918"/>
</inertial>
</link>
<joint name="j0" type="revolute">
<parent link="l0"/>
<child link="l1"/>
<origin xyz="0.046 0 0.000"/>
<axis xyz="0 1 0"/>
<limit lower="-10" upper="10" effort="10.0" velocity="10"/>
</joint>
<joint name="j1" type="prismatic">
<parent link="l1"/>
<child link="l2"/>
<origin xyz="-0.273 0 -0.176"/>
<axis xyz="0.6 0.8 0"/>
<limit lower="-10" upper="10" effort="10.0" velocity="10"/>
</joint>
<joint name="j2" type="revolute">
<parent link="l2"/>
<child link="l3"/>
<origin xyz="-0.195 0 -0.567"/>
<axis xyz="0.6 0.8 0"/>
<limit lower="-10" upper="10" effort="10.0" velocity="10"/>
</joint>
</robot>
