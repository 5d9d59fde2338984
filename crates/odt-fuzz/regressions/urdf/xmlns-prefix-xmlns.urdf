<robot name="r" xmlns:xmlns="http://www.ros.org/wiki/xacro">
  <link name="a"/>
</robot>
