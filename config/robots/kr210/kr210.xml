<?xml version="1.0"?>
<!-- Cylinders of the shipped 210 kg-class arm (kr210.urdf), chosen by hand as in the seed paper: one cylinder per
     moving part, sized to enclose that part's housing: the base and the A1 turret as upright drums, the upper arm
     along link_2's z, the A3 elbow housing across the arm (axis along y), the forearm along link_4's x, the A5 wrist
     across it, the flange along the A6 axis. The URDF's collision geometry is these same cylinders, so
     `odt robot cylinders` on the URDF reproduces this file (a test checks it). -->
<robot brand="generic" model="6-axis 210 kg class" root_frame="base_link">
  <cylinder id="0" name="base" half_height="0.15" radius="0.45">
    <frame id="0" name="base_link"/>
    <translation x="0" y="0" z="0.15"/>
  </cylinder>
  <cylinder id="1" name="turret" half_height="0.25" radius="0.40">
    <frame id="1" name="link_1"/>
    <translation x="0.1" y="0" z="0.2"/>
  </cylinder>
  <cylinder id="2" name="upper_arm" half_height="0.70" radius="0.21">
    <frame id="2" name="link_2"/>
    <translation x="0.0" y="0.0" z="0.575"/>
  </cylinder>
  <cylinder id="3" name="elbow" half_height="0.275" radius="0.26">
    <frame id="3" name="link_3"/>
    <translation x="0.05" y="0" z="0"/>
    <rotation roll="1.5707963267948966" pitch="0" yaw="0"/>
  </cylinder>
  <cylinder id="4" name="forearm" half_height="0.45" radius="0.17">
    <frame id="4" name="link_4"/>
    <translation x="0.45" y="0" z="0"/>
    <rotation roll="0" pitch="1.5707963267948966" yaw="0"/>
  </cylinder>
  <cylinder id="5" name="wrist" half_height="0.16" radius="0.13">
    <frame id="5" name="link_5"/>
    <quaternion x="0.7071067811865476" y="0" z="0" w="0.7071067811865476"/>
  </cylinder>
  <cylinder id="6" name="flange" half_height="0.04" radius="0.10">
    <frame id="6" name="link_6"/>
    <translation x="0.04" y="0" z="0"/>
    <rotation roll="0" pitch="1.5707963267948966" yaw="0"/>
  </cylinder>
</robot>
