<?xml version="1.0"?>
<!-- Twelve joints, one of each type of the kernel's arm joint collection: revolute,
     continuous and prismatic, about x, y, z and an unaligned axis (seeded geometry and
     inertias). Pinocchio makes them RX..PZ and the unaligned types. -->
<robot name="every_arm_joint">
<link name="base"/>
<link name="link0">
<inertial>
<origin xyz="0.028263 0.009673 0.052463" rpy="0 0 0"/>
<mass value="2.650297"/>
<inertia ixx="0.076245" ixy="0.001" ixz="0" iyy="0.045888" iyz="0.002" izz="0.055646"/>
</inertial>
</link>
<link name="link1">
<inertial>
<origin xyz="0.030039 0.094257 -0.040257" rpy="0 0 0"/>
<mass value="1.071802"/>
<inertia ixx="0.023842" ixy="0.001" ixz="0" iyy="0.088419" iyz="0.002" izz="0.024242"/>
</inertial>
</link>
<link name="link2">
<inertial>
<origin xyz="0.085279 0.050557 0.095486" rpy="0 0 0"/>
<mass value="0.573667"/>
<inertia ixx="0.075908" ixy="0.001" ixz="0" iyy="0.027220" iyz="0.002" izz="0.026557"/>
</inertial>
</link>
<link name="link3">
<inertial>
<origin xyz="0.063775 0.032865 -0.043836" rpy="0 0 0"/>
<mass value="0.921760"/>
<inertia ixx="0.014236" ixy="0.001" ixz="0" iyy="0.030574" iyz="0.002" izz="0.016733"/>
</inertial>
</link>
<link name="link4">
<inertial>
<origin xyz="0.058666 -0.057147 0.089694" rpy="0 0 0"/>
<mass value="2.461127"/>
<inertia ixx="0.090414" ixy="0.001" ixz="0" iyy="0.028287" iyz="0.002" izz="0.082270"/>
</inertial>
</link>
<link name="link5">
<inertial>
<origin xyz="-0.069681 -0.089287 0.085886" rpy="0 0 0"/>
<mass value="2.178679"/>
<inertia ixx="0.061503" ixy="0.001" ixz="0" iyy="0.051648" iyz="0.002" izz="0.015948"/>
</inertial>
</link>
<link name="link6">
<inertial>
<origin xyz="-0.037215 -0.000761 -0.021301" rpy="0 0 0"/>
<mass value="1.076140"/>
<inertia ixx="0.041813" ixy="0.001" ixz="0" iyy="0.080835" iyz="0.002" izz="0.041448"/>
</inertial>
</link>
<link name="link7">
<inertial>
<origin xyz="-0.067407 0.026627 0.000148" rpy="0 0 0"/>
<mass value="1.214603"/>
<inertia ixx="0.099024" ixy="0.001" ixz="0" iyy="0.067038" iyz="0.002" izz="0.020607"/>
</inertial>
</link>
<link name="link8">
<inertial>
<origin xyz="-0.020640 -0.061260 -0.017407" rpy="0 0 0"/>
<mass value="1.814158"/>
<inertia ixx="0.095321" ixy="0.001" ixz="0" iyy="0.011466" iyz="0.002" izz="0.071361"/>
</inertial>
</link>
<link name="link9">
<inertial>
<origin xyz="-0.010882 -0.084822 0.051497" rpy="0 0 0"/>
<mass value="2.596805"/>
<inertia ixx="0.024299" ixy="0.001" ixz="0" iyy="0.016524" iyz="0.002" izz="0.018400"/>
</inertial>
</link>
<link name="link10">
<inertial>
<origin xyz="-0.025178 0.002611 0.082982" rpy="0 0 0"/>
<mass value="1.799007"/>
<inertia ixx="0.023642" ixy="0.001" ixz="0" iyy="0.049774" iyz="0.002" izz="0.042920"/>
</inertial>
</link>
<link name="link11">
<inertial>
<origin xyz="0.073139 0.013343 -0.032612" rpy="0 0 0"/>
<mass value="1.246704"/>
<inertia ixx="0.021840" ixy="0.001" ixz="0" iyy="0.040600" iyz="0.002" izz="0.099602"/>
</inertial>
</link>
<joint name="joint0" type="revolute">
<parent link="base"/>
<child link="link0"/>
<origin xyz="0.129789 -0.019699 0.043475" rpy="0.492645 -0.872872 0.293752"/>
<axis xyz="1 0 0"/>
<limit lower="-2" upper="2" effort="10" velocity="3"/>
</joint>
<joint name="joint1" type="revolute">
<parent link="link0"/>
<child link="link1"/>
<origin xyz="-0.022302 0.234968 0.030841" rpy="-0.157071 0.336581 -0.938360"/>
<axis xyz="0 1 0"/>
<limit lower="-2" upper="2" effort="10" velocity="3"/>
</joint>
<joint name="joint2" type="revolute">
<parent link="link1"/>
<child link="link2"/>
<origin xyz="0.155831 0.253685 -0.093352" rpy="0.509265 -0.671183 0.647780"/>
<axis xyz="0 0 1"/>
<limit lower="-2" upper="2" effort="10" velocity="3"/>
</joint>
<joint name="joint3" type="revolute">
<parent link="link2"/>
<child link="link3"/>
<origin xyz="0.092654 0.111613 0.113329" rpy="0.991934 0.689927 -0.140029"/>
<axis xyz="0.351336 -0.494773 -0.794835"/>
<limit lower="-2" upper="2" effort="10" velocity="3"/>
</joint>
<joint name="joint4" type="continuous">
<parent link="link3"/>
<child link="link4"/>
<origin xyz="-0.106145 -0.020450 0.048570" rpy="0.995948 0.793755 -0.711369"/>
<axis xyz="1 0 0"/>
</joint>
<joint name="joint5" type="continuous">
<parent link="link4"/>
<child link="link5"/>
<origin xyz="-0.297064 -0.211405 0.284694" rpy="0.393960 0.128353 -0.092692"/>
<axis xyz="0 1 0"/>
</joint>
<joint name="joint6" type="continuous">
<parent link="link5"/>
<child link="link6"/>
<origin xyz="0.132990 0.181978 0.161090" rpy="-0.078240 -0.215155 -0.953599"/>
<axis xyz="0 0 1"/>
</joint>
<joint name="joint7" type="continuous">
<parent link="link6"/>
<child link="link7"/>
<origin xyz="-0.272355 -0.154908 -0.253982" rpy="-0.692968 -0.484807 -0.849609"/>
<axis xyz="0.351336 -0.494773 -0.794835"/>
</joint>
<joint name="joint8" type="prismatic">
<parent link="link7"/>
<child link="link8"/>
<origin xyz="0.039992 -0.240451 0.272823" rpy="-0.007508 -0.845599 0.371022"/>
<axis xyz="1 0 0"/>
<limit lower="-2" upper="2" effort="10" velocity="3"/>
</joint>
<joint name="joint9" type="prismatic">
<parent link="link8"/>
<child link="link9"/>
<origin xyz="-0.100137 -0.118273 0.161963" rpy="-0.990250 -0.507130 0.813464"/>
<axis xyz="0 1 0"/>
<limit lower="-2" upper="2" effort="10" velocity="3"/>
</joint>
<joint name="joint10" type="prismatic">
<parent link="link9"/>
<child link="link10"/>
<origin xyz="-0.155366 0.161166 0.048434" rpy="0.253274 -0.944602 -0.904619"/>
<axis xyz="0 0 1"/>
<limit lower="-2" upper="2" effort="10" velocity="3"/>
</joint>
<joint name="joint11" type="prismatic">
<parent link="link10"/>
<child link="link11"/>
<origin xyz="0.065224 0.222083 -0.183599" rpy="-0.200544 -0.576092 0.024417"/>
<axis xyz="0.351336 -0.494773 -0.794835"/>
<limit lower="-2" upper="2" effort="10" velocity="3"/>
</joint>
</robot>
