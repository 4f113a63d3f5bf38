<?xml version="1.0"?>
<!--
  A four-finger, 16-joint research hand (Allegro-like, right hand), written as URDF for kdh_kb.

  Source of the dimensions: the joint origins, axes and joint limits are those of the Allegro Hand
  (Wonik Robotics / SimLab) right-hand description published with the vendor's ROS package
  allegro_hand_ros (allegro_hand_description/allegro_hand_description_right.urdf): finger bases
  43.5 mm apart, phalanx lengths 16.4 / 54.0 / 38.4 / 26.7 mm (fingers) and 17.7 / 51.4 / 42.3 mm
  (thumb, after its 39.9 mm offset link), fingertip spheres of radius 12 mm.  The published file
  gives no effort limits (effort="0"); the 0.7 N m written here on every joint is the maximum joint
  torque of the manufacturer's data sheet (an assumption to check against your hand).  Geometry is
  boxes and spheres (the vendor's meshes are not needed for kinematics).  SI units (m, rad, N m).

  Frames: palm = the vendor's base_link; fingers point along +z, flex towards +x (the palm side).
-->
<robot name="allegro_like">
  <link name="palm">
    <inertial><mass value="0.4"/><inertia ixx="1e-04" ixy="0" ixz="0" iyy="1e-04" iyz="0" izz="1e-04"/></inertial>
    <visual><origin xyz="-0.0093 0 -0.0475"/><geometry><box size="0.0408 0.1130 0.095"/></geometry></visual>
    <collision><origin xyz="-0.0093 0 -0.0475"/><geometry><box size="0.0408 0.1130 0.095"/></geometry></collision>
  </link>
  <!-- index finger: joints 0..3 -->
  <link name="link_0.0">
    <inertial><mass value="0.01"/><inertia ixx="1e-06" ixy="0" ixz="0" iyy="1e-06" iyz="0" izz="1e-06"/></inertial>
    <visual><origin xyz="0 0 0.0082"/><geometry><box size="0.0196 0.0275 0.0164"/></geometry></visual>
    <collision><origin xyz="0 0 0.0082"/><geometry><box size="0.0196 0.0275 0.0164"/></geometry></collision>
  </link>
  <joint name="joint_0.0" type="revolute">
    <parent link="palm"/>
    <child link="link_0.0"/>
    <origin xyz="0 0.0435 -0.001542" rpy="-0.08726646255 0 0"/>
    <axis xyz="0 0 1"/>
    <limit lower="-0.47" upper="0.47" effort="0.7" velocity="7.0"/>
  </joint>
  <link name="link_1.0">
    <inertial><mass value="0.01"/><inertia ixx="1e-06" ixy="0" ixz="0" iyy="1e-06" iyz="0" izz="1e-06"/></inertial>
    <visual><origin xyz="0 0 0.027"/><geometry><box size="0.0196 0.0275 0.054"/></geometry></visual>
    <collision><origin xyz="0 0 0.027"/><geometry><box size="0.0196 0.0275 0.054"/></geometry></collision>
  </link>
  <joint name="joint_1.0" type="revolute">
    <parent link="link_0.0"/>
    <child link="link_1.0"/>
    <origin xyz="0 0 0.0164" rpy="0 0 0"/>
    <axis xyz="0 1 0"/>
    <limit lower="-0.196" upper="1.61" effort="0.7" velocity="7.0"/>
  </joint>
  <link name="link_2.0">
    <inertial><mass value="0.01"/><inertia ixx="1e-06" ixy="0" ixz="0" iyy="1e-06" iyz="0" izz="1e-06"/></inertial>
    <visual><origin xyz="0 0 0.0192"/><geometry><box size="0.0196 0.0275 0.0384"/></geometry></visual>
    <collision><origin xyz="0 0 0.0192"/><geometry><box size="0.0196 0.0275 0.0384"/></geometry></collision>
  </link>
  <joint name="joint_2.0" type="revolute">
    <parent link="link_1.0"/>
    <child link="link_2.0"/>
    <origin xyz="0 0 0.054" rpy="0 0 0"/>
    <axis xyz="0 1 0"/>
    <limit lower="-0.174" upper="1.709" effort="0.7" velocity="7.0"/>
  </joint>
  <link name="link_3.0">
    <inertial><mass value="0.01"/><inertia ixx="1e-06" ixy="0" ixz="0" iyy="1e-06" iyz="0" izz="1e-06"/></inertial>
    <visual><origin xyz="0 0 0.01335"/><geometry><box size="0.0196 0.0275 0.0267"/></geometry></visual>
    <collision><origin xyz="0 0 0.01335"/><geometry><box size="0.0196 0.0275 0.0267"/></geometry></collision>
  </link>
  <joint name="joint_3.0" type="revolute">
    <parent link="link_2.0"/>
    <child link="link_3.0"/>
    <origin xyz="0 0 0.0384" rpy="0 0 0"/>
    <axis xyz="0 1 0"/>
    <limit lower="-0.227" upper="1.618" effort="0.7" velocity="7.0"/>
  </joint>
  <link name="link_3.0_tip">
    <inertial><mass value="0.01"/><inertia ixx="1e-06" ixy="0" ixz="0" iyy="1e-06" iyz="0" izz="1e-06"/></inertial>
    <collision><geometry><sphere radius="0.012"/></geometry></collision>
  </link>
  <joint name="joint_3.0_tip" type="fixed">
    <parent link="link_3.0"/>
    <child link="link_3.0_tip"/>
    <origin xyz="0 0 0.0267" rpy="0 0 0"/>
  </joint>
  <!-- middle finger: joints 4..7 -->
  <link name="link_4.0">
    <inertial><mass value="0.01"/><inertia ixx="1e-06" ixy="0" ixz="0" iyy="1e-06" iyz="0" izz="1e-06"/></inertial>
    <visual><origin xyz="0 0 0.0082"/><geometry><box size="0.0196 0.0275 0.0164"/></geometry></visual>
    <collision><origin xyz="0 0 0.0082"/><geometry><box size="0.0196 0.0275 0.0164"/></geometry></collision>
  </link>
  <joint name="joint_4.0" type="revolute">
    <parent link="palm"/>
    <child link="link_4.0"/>
    <origin xyz="0 0 0.0007" rpy="0 0 0"/>
    <axis xyz="0 0 1"/>
    <limit lower="-0.47" upper="0.47" effort="0.7" velocity="7.0"/>
  </joint>
  <link name="link_5.0">
    <inertial><mass value="0.01"/><inertia ixx="1e-06" ixy="0" ixz="0" iyy="1e-06" iyz="0" izz="1e-06"/></inertial>
    <visual><origin xyz="0 0 0.027"/><geometry><box size="0.0196 0.0275 0.054"/></geometry></visual>
    <collision><origin xyz="0 0 0.027"/><geometry><box size="0.0196 0.0275 0.054"/></geometry></collision>
  </link>
  <joint name="joint_5.0" type="revolute">
    <parent link="link_4.0"/>
    <child link="link_5.0"/>
    <origin xyz="0 0 0.0164" rpy="0 0 0"/>
    <axis xyz="0 1 0"/>
    <limit lower="-0.196" upper="1.61" effort="0.7" velocity="7.0"/>
  </joint>
  <link name="link_6.0">
    <inertial><mass value="0.01"/><inertia ixx="1e-06" ixy="0" ixz="0" iyy="1e-06" iyz="0" izz="1e-06"/></inertial>
    <visual><origin xyz="0 0 0.0192"/><geometry><box size="0.0196 0.0275 0.0384"/></geometry></visual>
    <collision><origin xyz="0 0 0.0192"/><geometry><box size="0.0196 0.0275 0.0384"/></geometry></collision>
  </link>
  <joint name="joint_6.0" type="revolute">
    <parent link="link_5.0"/>
    <child link="link_6.0"/>
    <origin xyz="0 0 0.054" rpy="0 0 0"/>
    <axis xyz="0 1 0"/>
    <limit lower="-0.174" upper="1.709" effort="0.7" velocity="7.0"/>
  </joint>
  <link name="link_7.0">
    <inertial><mass value="0.01"/><inertia ixx="1e-06" ixy="0" ixz="0" iyy="1e-06" iyz="0" izz="1e-06"/></inertial>
    <visual><origin xyz="0 0 0.01335"/><geometry><box size="0.0196 0.0275 0.0267"/></geometry></visual>
    <collision><origin xyz="0 0 0.01335"/><geometry><box size="0.0196 0.0275 0.0267"/></geometry></collision>
  </link>
  <joint name="joint_7.0" type="revolute">
    <parent link="link_6.0"/>
    <child link="link_7.0"/>
    <origin xyz="0 0 0.0384" rpy="0 0 0"/>
    <axis xyz="0 1 0"/>
    <limit lower="-0.227" upper="1.618" effort="0.7" velocity="7.0"/>
  </joint>
  <link name="link_7.0_tip">
    <inertial><mass value="0.01"/><inertia ixx="1e-06" ixy="0" ixz="0" iyy="1e-06" iyz="0" izz="1e-06"/></inertial>
    <collision><geometry><sphere radius="0.012"/></geometry></collision>
  </link>
  <joint name="joint_7.0_tip" type="fixed">
    <parent link="link_7.0"/>
    <child link="link_7.0_tip"/>
    <origin xyz="0 0 0.0267" rpy="0 0 0"/>
  </joint>
  <!-- ring finger: joints 8..11 -->
  <link name="link_8.0">
    <inertial><mass value="0.01"/><inertia ixx="1e-06" ixy="0" ixz="0" iyy="1e-06" iyz="0" izz="1e-06"/></inertial>
    <visual><origin xyz="0 0 0.0082"/><geometry><box size="0.0196 0.0275 0.0164"/></geometry></visual>
    <collision><origin xyz="0 0 0.0082"/><geometry><box size="0.0196 0.0275 0.0164"/></geometry></collision>
  </link>
  <joint name="joint_8.0" type="revolute">
    <parent link="palm"/>
    <child link="link_8.0"/>
    <origin xyz="0 -0.0435 -0.001542" rpy="0.08726646255 0 0"/>
    <axis xyz="0 0 1"/>
    <limit lower="-0.47" upper="0.47" effort="0.7" velocity="7.0"/>
  </joint>
  <link name="link_9.0">
    <inertial><mass value="0.01"/><inertia ixx="1e-06" ixy="0" ixz="0" iyy="1e-06" iyz="0" izz="1e-06"/></inertial>
    <visual><origin xyz="0 0 0.027"/><geometry><box size="0.0196 0.0275 0.054"/></geometry></visual>
    <collision><origin xyz="0 0 0.027"/><geometry><box size="0.0196 0.0275 0.054"/></geometry></collision>
  </link>
  <joint name="joint_9.0" type="revolute">
    <parent link="link_8.0"/>
    <child link="link_9.0"/>
    <origin xyz="0 0 0.0164" rpy="0 0 0"/>
    <axis xyz="0 1 0"/>
    <limit lower="-0.196" upper="1.61" effort="0.7" velocity="7.0"/>
  </joint>
  <link name="link_10.0">
    <inertial><mass value="0.01"/><inertia ixx="1e-06" ixy="0" ixz="0" iyy="1e-06" iyz="0" izz="1e-06"/></inertial>
    <visual><origin xyz="0 0 0.0192"/><geometry><box size="0.0196 0.0275 0.0384"/></geometry></visual>
    <collision><origin xyz="0 0 0.0192"/><geometry><box size="0.0196 0.0275 0.0384"/></geometry></collision>
  </link>
  <joint name="joint_10.0" type="revolute">
    <parent link="link_9.0"/>
    <child link="link_10.0"/>
    <origin xyz="0 0 0.054" rpy="0 0 0"/>
    <axis xyz="0 1 0"/>
    <limit lower="-0.174" upper="1.709" effort="0.7" velocity="7.0"/>
  </joint>
  <link name="link_11.0">
    <inertial><mass value="0.01"/><inertia ixx="1e-06" ixy="0" ixz="0" iyy="1e-06" iyz="0" izz="1e-06"/></inertial>
    <visual><origin xyz="0 0 0.01335"/><geometry><box size="0.0196 0.0275 0.0267"/></geometry></visual>
    <collision><origin xyz="0 0 0.01335"/><geometry><box size="0.0196 0.0275 0.0267"/></geometry></collision>
  </link>
  <joint name="joint_11.0" type="revolute">
    <parent link="link_10.0"/>
    <child link="link_11.0"/>
    <origin xyz="0 0 0.0384" rpy="0 0 0"/>
    <axis xyz="0 1 0"/>
    <limit lower="-0.227" upper="1.618" effort="0.7" velocity="7.0"/>
  </joint>
  <link name="link_11.0_tip">
    <inertial><mass value="0.01"/><inertia ixx="1e-06" ixy="0" ixz="0" iyy="1e-06" iyz="0" izz="1e-06"/></inertial>
    <collision><geometry><sphere radius="0.012"/></geometry></collision>
  </link>
  <joint name="joint_11.0_tip" type="fixed">
    <parent link="link_11.0"/>
    <child link="link_11.0_tip"/>
    <origin xyz="0 0 0.0267" rpy="0 0 0"/>
  </joint>
  <!-- thumb: joints 12..15 -->
  <link name="link_12.0">
    <inertial><mass value="0.01"/><inertia ixx="1e-06" ixy="0" ixz="0" iyy="1e-06" iyz="0" izz="1e-06"/></inertial>
    <visual><origin xyz="0.0091 -0.009 0.0145"/><geometry><box size="0.0358 0.034 0.0455"/></geometry></visual>
    <collision><origin xyz="0.0091 -0.009 0.0145"/><geometry><box size="0.0358 0.034 0.0455"/></geometry></collision>
  </link>
  <joint name="joint_12.0" type="revolute">
    <parent link="palm"/>
    <child link="link_12.0"/>
    <origin xyz="-0.0182 0.019333 -0.045987" rpy="0 -1.65806278845 -1.5707963259"/>
    <axis xyz="-1 0 0"/>
    <limit lower="0.263" upper="1.396" effort="0.7" velocity="7.0"/>
  </joint>
  <link name="link_13.0">
    <inertial><mass value="0.01"/><inertia ixx="1e-06" ixy="0" ixz="0" iyy="1e-06" iyz="0" izz="1e-06"/></inertial>
    <visual><origin xyz="0 0 0.00885"/><geometry><box size="0.0196 0.0275 0.0177"/></geometry></visual>
    <collision><origin xyz="0 0 0.00885"/><geometry><box size="0.0196 0.0275 0.0177"/></geometry></collision>
  </link>
  <joint name="joint_13.0" type="revolute">
    <parent link="link_12.0"/>
    <child link="link_13.0"/>
    <origin xyz="-0.027 0.005 0.0399" rpy="0 0 0"/>
    <axis xyz="0 0 1"/>
    <limit lower="-0.105" upper="1.163" effort="0.7" velocity="7.0"/>
  </joint>
  <link name="link_14.0">
    <inertial><mass value="0.01"/><inertia ixx="1e-06" ixy="0" ixz="0" iyy="1e-06" iyz="0" izz="1e-06"/></inertial>
    <visual><origin xyz="0 0 0.0257"/><geometry><box size="0.0196 0.0275 0.0514"/></geometry></visual>
    <collision><origin xyz="0 0 0.0257"/><geometry><box size="0.0196 0.0275 0.0514"/></geometry></collision>
  </link>
  <joint name="joint_14.0" type="revolute">
    <parent link="link_13.0"/>
    <child link="link_14.0"/>
    <origin xyz="0 0 0.0177" rpy="0 0 0"/>
    <axis xyz="0 1 0"/>
    <limit lower="-0.189" upper="1.644" effort="0.7" velocity="7.0"/>
  </joint>
  <link name="link_15.0">
    <inertial><mass value="0.01"/><inertia ixx="1e-06" ixy="0" ixz="0" iyy="1e-06" iyz="0" izz="1e-06"/></inertial>
    <visual><origin xyz="0 0 0.02115"/><geometry><box size="0.0196 0.0275 0.0423"/></geometry></visual>
    <collision><origin xyz="0 0 0.02115"/><geometry><box size="0.0196 0.0275 0.0423"/></geometry></collision>
  </link>
  <joint name="joint_15.0" type="revolute">
    <parent link="link_14.0"/>
    <child link="link_15.0"/>
    <origin xyz="0 0 0.0514" rpy="0 0 0"/>
    <axis xyz="0 1 0"/>
    <limit lower="-0.162" upper="1.719" effort="0.7" velocity="7.0"/>
  </joint>
  <link name="link_15.0_tip">
    <inertial><mass value="0.01"/><inertia ixx="1e-06" ixy="0" ixz="0" iyy="1e-06" iyz="0" izz="1e-06"/></inertial>
    <collision><geometry><sphere radius="0.012"/></geometry></collision>
  </link>
  <joint name="joint_15.0_tip" type="fixed">
    <parent link="link_15.0"/>
    <child link="link_15.0_tip"/>
    <origin xyz="0 0 0.0423" rpy="0 0 0"/>
  </joint>
</robot>
