<robot name="random">
<link name="l0"/>
<link name="l1">
<inertial>
<origin xyz="0 0 -0.304"/>
<mass value="2.3093090603153468"/>
<inertia ixx="0.001464704842278201" ixy="0" ixz="0" iyy="0.0017576458107338411" iyz="0" izz="0.001171763873822561"/>
</inertial>
</link>
<link name="l2">
<inertial>
<origin xyz="0 0 -0.458"/>
<mass value="0.2012643044284845"/>
<inertia ixx="0.03826473655359816" ixy="0" ixz="0" iyy="0.04591768386431779" iyz="0" izz="0.03061178924287853"/>
</inertial>
</link>
<link name="l3">
<inertial>
<origin xyz="0 0 -0.449"/>
<mass value="0.6883875681405474"/>
<inertia ixx="0.02450646888177398" ixy="0" ixz="0" iyy="0.029407762658128774" iyz="0" izz="0.019605175105419186"/>
</inertial>
</link>
<link name="l4">
<inertial>
<origin xyz="0 0 -0.270"/>
<mass value="2.3952985581134607"/>
<inertia ixx="0.0031302771890909216" ixy="0" ixz="0" iyy="0.0037563326269091056" iyz="0" izz="0.0025042217512727376"/>
</inertial>
</link>
<joint name="j0" type="revolute">
<parent link="l0"/>
<child link="l1"/>
<origin xyz="-0.026 0 0.000"/>
<axis xyz="0 1 0"/>
<limit lower="-10" upper="10" effort="10.0" velocity="10"/>
</joint>
<joint name="j1" type="revolute">
<parent link="l1"/>
<child link="l2"/>
<origin xyz="-0.050 0 -0.458"/>
<axis xyz="0.8 0 -0.6"/>
<limit lower="-10" upper="10" effort="10.0" velocity="10"/>
</joint>
<joint name="j2" type="revolute">
<parent link="l2"/>
<child link="l3"/>
<origin xyz="0.274 0 -0.449"/>
<axis xyz="0.6 0.8 0"/>
<limit lower="-10" upper="10" effort="10.0" velocity="10"/>
</joint>
<joint name="j3" type="prismatic">
<parent link="l3"/>
<child link="l4"/>
<origin xyz="0.179 0 -0.270"/>
<axis xyz="0.6 0.8 0"/>
<limit lower="-10" upper="10" effort="10.0" velocity="10"/>
</joint>
</robot>
