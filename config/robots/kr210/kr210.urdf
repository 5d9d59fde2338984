<?xml version="1.0"?>
<!-- A 6-axis industrial arm of the 210 kg class (KR 210-like proportions: A2 offset 0.35 m, upper arm 1.15 m,
     forearm 1.2 m, flange 0.215 m); dimensions are rounded, not a vendor model. Collision geometry is one
     cylinder per link, so the shipped cylinders (kr210.xml) can be checked against it. -->
<robot name="kr210_class">
  <link name="base_link">
    <collision>
      <origin xyz="0 0 0.15" rpy="0 0 0"/>
      <geometry><cylinder radius="0.45" length="0.3"/></geometry>
    </collision>
  </link>
  <link name="link_1">
    <collision>
      <origin xyz="0.1 0 0.2" rpy="0 0 0"/>
      <geometry><cylinder radius="0.4" length="0.5"/></geometry>
    </collision>
  </link>
  <link name="link_2">
    <collision>
      <origin xyz="0 0 0.575" rpy="0 0 0"/>
      <geometry><cylinder radius="0.21" length="1.4"/></geometry>
    </collision>
  </link>
  <link name="link_3">
    <collision>
      <origin xyz="0.05 0 0" rpy="1.5707963267948966 0 0"/>
      <geometry><cylinder radius="0.26" length="0.55"/></geometry>
    </collision>
  </link>
  <link name="link_4">
    <collision>
      <origin xyz="0.45 0 0" rpy="0 1.5707963267948966 0"/>
      <geometry><cylinder radius="0.17" length="0.9"/></geometry>
    </collision>
  </link>
  <link name="link_5">
    <collision>
      <origin xyz="0 0 0" rpy="1.5707963267948966 0 0"/>
      <geometry><cylinder radius="0.13" length="0.32"/></geometry>
    </collision>
  </link>
  <link name="link_6">
    <collision>
      <origin xyz="0.04 0 0" rpy="0 1.5707963267948966 0"/>
      <geometry><cylinder radius="0.1" length="0.08"/></geometry>
    </collision>
  </link>
  <link name="tool0"/>
  <joint name="joint_1" type="revolute">
    <parent link="base_link"/>
    <child link="link_1"/>
    <origin xyz="0 0 0.3" rpy="0 0 0"/>
    <axis xyz="0 0 1"/>
    <limit lower="-3.2289" upper="3.2289" effort="0" velocity="2.0"/>
  </joint>
  <joint name="joint_2" type="revolute">
    <parent link="link_1"/>
    <child link="link_2"/>
    <origin xyz="0.35 0 0.375" rpy="0 0 0"/>
    <axis xyz="0 1 0"/>
    <limit lower="-2.4435" upper="0.0873" effort="0" velocity="2.0"/>
  </joint>
  <joint name="joint_3" type="revolute">
    <parent link="link_2"/>
    <child link="link_3"/>
    <origin xyz="0 0 1.15" rpy="0 0 0"/>
    <axis xyz="0 1 0"/>
    <limit lower="-2.0944" upper="2.7053" effort="0" velocity="2.0"/>
  </joint>
  <joint name="joint_4" type="revolute">
    <parent link="link_3"/>
    <child link="link_4"/>
    <origin xyz="0.3 0 -0.041" rpy="0 0 0"/>
    <axis xyz="1 0 0"/>
    <limit lower="-6.1087" upper="6.1087" effort="0" velocity="2.0"/>
  </joint>
  <joint name="joint_5" type="revolute">
    <parent link="link_4"/>
    <child link="link_5"/>
    <origin xyz="0.9 0 0" rpy="0 0 0"/>
    <axis xyz="0 1 0"/>
    <limit lower="-2.1817" upper="2.1817" effort="0" velocity="2.0"/>
  </joint>
  <joint name="joint_6" type="revolute">
    <parent link="link_5"/>
    <child link="link_6"/>
    <origin xyz="0.215 0 0" rpy="0 0 0"/>
    <axis xyz="1 0 0"/>
    <limit lower="-6.1087" upper="6.1087" effort="0" velocity="2.0"/>
  </joint>
  <joint name="joint_tool0" type="fixed">
    <parent link="link_6"/>
    <child link="tool0"/>
    <origin xyz="0 0 0" rpy="0 0 0"/>
  </joint>
</robot>
