<?xml version="1.0"?>
<!-- A 7-axis lightweight arm with alternating axes (z y z -y z y z) and LBR-like proportions (0.36 m to A2,
     0.42 m to A4, 0.40 m to A6, 0.126 m to the flange); dimensions are rounded, not a vendor model. Used to
     measure forward kinematics on a 7-DOF chain. -->
<robot name="arm7">
  <link name="link_0">
    <collision><origin xyz="0 0 0.08" rpy="0 0 0"/><geometry><cylinder radius="0.11" length="0.16"/></geometry></collision>
  </link>
  <link name="link_1">
    <collision><origin xyz="0 0 0.1" rpy="0 0 0"/><geometry><cylinder radius="0.09" length="0.24"/></geometry></collision>
  </link>
  <link name="link_2">
    <collision><origin xyz="0 0 0.1" rpy="0 0 0"/><geometry><cylinder radius="0.09" length="0.26"/></geometry></collision>
  </link>
  <link name="link_3">
    <collision><origin xyz="0 0 0.1" rpy="0 0 0"/><geometry><cylinder radius="0.08" length="0.24"/></geometry></collision>
  </link>
  <link name="link_4">
    <collision><origin xyz="0 0 0.1" rpy="0 0 0"/><geometry><cylinder radius="0.08" length="0.26"/></geometry></collision>
  </link>
  <link name="link_5">
    <collision><origin xyz="0 0 0.1" rpy="0 0 0"/><geometry><cylinder radius="0.07" length="0.22"/></geometry></collision>
  </link>
  <link name="link_6">
    <collision><origin xyz="0 0 0.02" rpy="0 0 0"/><geometry><cylinder radius="0.07" length="0.12"/></geometry></collision>
  </link>
  <link name="link_7">
    <collision><origin xyz="0 0 0.06" rpy="0 0 0"/><geometry><cylinder radius="0.05" length="0.08"/></geometry></collision>
  </link>
  <link name="gripper_finger">
    <collision><origin xyz="0 0 0.03" rpy="0 0 0"/><geometry><box size="0.02 0.02 0.06"/></geometry></collision>
  </link>
  <link name="gripper_finger_mirror">
    <collision><origin xyz="0 0 0.03" rpy="0 0 0"/><geometry><box size="0.02 0.02 0.06"/></geometry></collision>
  </link>
  <joint name="a1" type="revolute">
    <parent link="link_0"/><child link="link_1"/><origin xyz="0 0 0.16" rpy="0 0 0"/><axis xyz="0 0 1"/>
    <limit lower="-2.967" upper="2.967" effort="0" velocity="1.7"/>
  </joint>
  <joint name="a2" type="revolute">
    <parent link="link_1"/><child link="link_2"/><origin xyz="0 0 0.2" rpy="0 0 0"/><axis xyz="0 1 0"/>
    <limit lower="-2.094" upper="2.094" effort="0" velocity="1.7"/>
  </joint>
  <joint name="a3" type="revolute">
    <parent link="link_2"/><child link="link_3"/><origin xyz="0 0 0.2" rpy="0 0 0"/><axis xyz="0 0 1"/>
    <limit lower="-2.967" upper="2.967" effort="0" velocity="1.7"/>
  </joint>
  <joint name="a4" type="revolute">
    <parent link="link_3"/><child link="link_4"/><origin xyz="0 0 0.22" rpy="0 0 0"/><axis xyz="0 -1 0"/>
    <limit lower="-2.094" upper="2.094" effort="0" velocity="2.2"/>
  </joint>
  <joint name="a5" type="revolute">
    <parent link="link_4"/><child link="link_5"/><origin xyz="0 0 0.2" rpy="0 0 0"/><axis xyz="0 0 1"/>
    <limit lower="-2.967" upper="2.967" effort="0" velocity="2.2"/>
  </joint>
  <joint name="a6" type="revolute">
    <parent link="link_5"/><child link="link_6"/><origin xyz="0 0 0.2" rpy="0 0 0"/><axis xyz="0 1 0"/>
    <limit lower="-2.094" upper="2.094" effort="0" velocity="3.1"/>
  </joint>
  <joint name="a7" type="revolute">
    <parent link="link_6"/><child link="link_7"/><origin xyz="0 0 0.046" rpy="0 0 0"/><axis xyz="0 0 1"/>
    <limit lower="-3.054" upper="3.054" effort="0" velocity="3.1"/>
  </joint>
  <joint name="finger" type="prismatic">
    <parent link="link_7"/><child link="gripper_finger"/><origin xyz="0 0.01 0.08" rpy="0 0 0"/><axis xyz="0 1 0"/>
    <limit lower="0" upper="0.04" effort="0" velocity="0.2"/>
  </joint>
  <joint name="finger_mirror" type="prismatic">
    <parent link="link_7"/><child link="gripper_finger_mirror"/><origin xyz="0 -0.01 0.08" rpy="0 0 0"/><axis xyz="0 -1 0"/>
    <limit lower="0" upper="0.04" effort="0" velocity="0.2"/>
    <mimic joint="finger" multiplier="1" offset="0"/>
  </joint>
</robot>
