<?xml version="1.0"?>
<!-- Cylinders of the shipped 7-axis arm (arm7.urdf), chosen by hand: one cylinder per link segment between two axes,
     each 1-2 cm wider than the URDF's collision cylinder of that link so that cable guides and bolt heads stay
     inside; the two gripper fingers share one cylinder on link_7 along the tool axis that encloses both fingers
     over their whole 0-0.04 m stroke (a finger reaches |y| = 0.01 + 0.04 + 0.01 = 0.06 m, |x| = 0.01 m: radius 0.065 m). -->
<robot brand="generic" model="7-axis lightweight arm" root_frame="link_0">
  <cylinder id="0" name="base" half_height="0.085" radius="0.12">
    <frame id="0" name="link_0"/>
    <translation x="0" y="0" z="0.08"/>
  </cylinder>
  <cylinder id="1" name="shoulder" half_height="0.13" radius="0.10">
    <frame id="1" name="link_1"/>
    <translation x="0" y="0" z="0.1"/>
  </cylinder>
  <cylinder id="2" name="upper_arm" half_height="0.14" radius="0.10">
    <frame id="2" name="link_2"/>
    <translation x="0" y="0" z="0.1"/>
  </cylinder>
  <cylinder id="3" name="elbow" half_height="0.13" radius="0.09">
    <frame id="3" name="link_3"/>
    <translation x="0" y="0" z="0.1"/>
  </cylinder>
  <cylinder id="4" name="forearm" half_height="0.14" radius="0.09">
    <frame id="4" name="link_4"/>
    <translation x="0" y="0" z="0.1"/>
  </cylinder>
  <cylinder id="5" name="wrist_1" half_height="0.12" radius="0.08">
    <frame id="5" name="link_5"/>
    <translation x="0" y="0" z="0.1"/>
  </cylinder>
  <cylinder id="6" name="wrist_2" half_height="0.07" radius="0.08">
    <frame id="6" name="link_6"/>
    <translation x="0" y="0" z="0.02"/>
  </cylinder>
  <cylinder id="7" name="flange_and_gripper" half_height="0.09" radius="0.065">
    <frame id="7" name="link_7"/>
    <translation x="0" y="0" z="0.11"/>
    <rotation roll="0" pitch="0" yaw="0"/>
  </cylinder>
</robot>
