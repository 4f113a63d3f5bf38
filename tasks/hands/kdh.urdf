<?xml version="1.0"?>
<!-- hand kdh, written by kdh-plan export; SI units (m, rad, N, N*m); the palm link is the hand frame -->
<robot name="kdh">
  <link name="palm"/>
  <link name="finger_1_base"/>
  <joint name="finger_1_base_fixed" type="fixed">
    <parent link="palm"/>
    <child link="finger_1_base"/>
    <origin xyz="0 0.05 -0.08" rpy="-1.5707963267948966 1.5707963267948966 0"/>
  </joint>
  <link name="finger_1_link1"><inertial><mass value="0.001"/><inertia ixx="1e-08" ixy="0" ixz="0" iyy="1e-08" iyz="0" izz="1e-08"/></inertial></link>
  <joint name="finger_1_joint1" type="revolute">
    <parent link="finger_1_base"/>
    <child link="finger_1_link1"/>
    <origin xyz="0 0 0" rpy="0 0 0"/>
    <axis xyz="0 0 1.0"/>
    <limit lower="-1.5707963267948966" upper="1.5707963267948966" effort="1.5" velocity="1.0"/>
  </joint>
  <link name="finger_1_link2"><inertial><mass value="0.001"/><inertia ixx="1e-08" ixy="0" ixz="0" iyy="1e-08" iyz="0" izz="1e-08"/></inertial></link>
  <joint name="finger_1_joint2" type="revolute">
    <parent link="finger_1_link1"/>
    <child link="finger_1_link2"/>
    <origin xyz="0.02 0 0" rpy="1.5707963267948966 0 0"/>
    <axis xyz="0 0 1.0"/>
    <limit lower="-2.0943951023931953" upper="2.0943951023931953" effort="1.5" velocity="1.0"/>
  </joint>
  <link name="finger_1_link3"><inertial><mass value="0.001"/><inertia ixx="1e-08" ixy="0" ixz="0" iyy="1e-08" iyz="0" izz="1e-08"/></inertial></link>
  <joint name="finger_1_joint3" type="revolute">
    <parent link="finger_1_link2"/>
    <child link="finger_1_link3"/>
    <origin xyz="0.055 0 0" rpy="0 0 0"/>
    <axis xyz="0 0 1.0"/>
    <limit lower="-2.6179938779914944" upper="2.6179938779914944" effort="1.5" velocity="1.0"/>
  </joint>
  <link name="finger_1_tip">
    <collision name="finger_1_tip_sphere">
      <origin xyz="0 0 0" rpy="0 0 0"/>
      <geometry><sphere radius="0.01"/></geometry>
    </collision>
  </link>
  <joint name="finger_1_tip_fixed" type="fixed">
    <parent link="finger_1_link3"/>
    <child link="finger_1_tip"/>
    <origin xyz="0.054 0 0" rpy="0 0 0"/>
  </joint>
  <link name="finger_2_base"/>
  <joint name="finger_2_base_fixed" type="fixed">
    <parent link="palm"/>
    <child link="finger_2_base"/>
    <origin xyz="-0.04330127018922194 -0.024999999999999998 -0.08" rpy="2.6179938779914944 1.5707963267948966 0"/>
  </joint>
  <link name="finger_2_link1"><inertial><mass value="0.001"/><inertia ixx="1e-08" ixy="0" ixz="0" iyy="1e-08" iyz="0" izz="1e-08"/></inertial></link>
  <joint name="finger_2_joint1" type="revolute">
    <parent link="finger_2_base"/>
    <child link="finger_2_link1"/>
    <origin xyz="0 0 0" rpy="0 0 0"/>
    <axis xyz="0 0 1.0"/>
    <limit lower="-1.5707963267948966" upper="1.5707963267948966" effort="1.5" velocity="1.0"/>
  </joint>
  <link name="finger_2_link2"><inertial><mass value="0.001"/><inertia ixx="1e-08" ixy="0" ixz="0" iyy="1e-08" iyz="0" izz="1e-08"/></inertial></link>
  <joint name="finger_2_joint2" type="revolute">
    <parent link="finger_2_link1"/>
    <child link="finger_2_link2"/>
    <origin xyz="0.02 0 0" rpy="1.5707963267948966 0 0"/>
    <axis xyz="0 0 1.0"/>
    <limit lower="-2.0943951023931953" upper="2.0943951023931953" effort="1.5" velocity="1.0"/>
  </joint>
  <link name="finger_2_link3"><inertial><mass value="0.001"/><inertia ixx="1e-08" ixy="0" ixz="0" iyy="1e-08" iyz="0" izz="1e-08"/></inertial></link>
  <joint name="finger_2_joint3" type="revolute">
    <parent link="finger_2_link2"/>
    <child link="finger_2_link3"/>
    <origin xyz="0.055 0 0" rpy="0 0 0"/>
    <axis xyz="0 0 1.0"/>
    <limit lower="-2.6179938779914944" upper="2.6179938779914944" effort="1.5" velocity="1.0"/>
  </joint>
  <link name="finger_2_tip">
    <collision name="finger_2_tip_sphere">
      <origin xyz="0 0 0" rpy="0 0 0"/>
      <geometry><sphere radius="0.01"/></geometry>
    </collision>
  </link>
  <joint name="finger_2_tip_fixed" type="fixed">
    <parent link="finger_2_link3"/>
    <child link="finger_2_tip"/>
    <origin xyz="0.054 0 0" rpy="0 0 0"/>
  </joint>
  <link name="finger_3_base"/>
  <joint name="finger_3_base_fixed" type="fixed">
    <parent link="palm"/>
    <child link="finger_3_base"/>
    <origin xyz="0.04330127018922194 -0.024999999999999998 -0.08" rpy="0.5235987755982988 1.5707963267948966 0"/>
  </joint>
  <link name="finger_3_link1"><inertial><mass value="0.001"/><inertia ixx="1e-08" ixy="0" ixz="0" iyy="1e-08" iyz="0" izz="1e-08"/></inertial></link>
  <joint name="finger_3_joint1" type="revolute">
    <parent link="finger_3_base"/>
    <child link="finger_3_link1"/>
    <origin xyz="0 0 0" rpy="0 0 0"/>
    <axis xyz="0 0 1.0"/>
    <limit lower="-1.5707963267948966" upper="1.5707963267948966" effort="1.5" velocity="1.0"/>
  </joint>
  <link name="finger_3_link2"><inertial><mass value="0.001"/><inertia ixx="1e-08" ixy="0" ixz="0" iyy="1e-08" iyz="0" izz="1e-08"/></inertial></link>
  <joint name="finger_3_joint2" type="revolute">
    <parent link="finger_3_link1"/>
    <child link="finger_3_link2"/>
    <origin xyz="0.02 0 0" rpy="1.5707963267948966 0 0"/>
    <axis xyz="0 0 1.0"/>
    <limit lower="-2.0943951023931953" upper="2.0943951023931953" effort="1.5" velocity="1.0"/>
  </joint>
  <link name="finger_3_link3"><inertial><mass value="0.001"/><inertia ixx="1e-08" ixy="0" ixz="0" iyy="1e-08" iyz="0" izz="1e-08"/></inertial></link>
  <joint name="finger_3_joint3" type="revolute">
    <parent link="finger_3_link2"/>
    <child link="finger_3_link3"/>
    <origin xyz="0.055 0 0" rpy="0 0 0"/>
    <axis xyz="0 0 1.0"/>
    <limit lower="-2.6179938779914944" upper="2.6179938779914944" effort="1.5" velocity="1.0"/>
  </joint>
  <link name="finger_3_tip">
    <collision name="finger_3_tip_sphere">
      <origin xyz="0 0 0" rpy="0 0 0"/>
      <geometry><sphere radius="0.01"/></geometry>
    </collision>
  </link>
  <joint name="finger_3_tip_fixed" type="fixed">
    <parent link="finger_3_link3"/>
    <child link="finger_3_tip"/>
    <origin xyz="0.054 0 0" rpy="0 0 0"/>
  </joint>
</robot>
