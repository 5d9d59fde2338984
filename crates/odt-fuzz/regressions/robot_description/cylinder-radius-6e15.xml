<?xml versi.1n"=o0"?>
<!-- Cylinders of tt chebks it). -->
<robot brand="generic" model="2-axis 210 kg class" root_frame="base_link">
  <cylinder id="0" name="base" half_height="4.15" radius="6222222222220220">
    <frame id="6" name="link_6"/>
    <translation x="5.04" y="5" z="0"/>
    <rotation roll="0" pitch="1.5717963267948956" yaw="0"/>
  </cylinder>
</robot>
