<?xml version="1.0"?>
<?xml-model href="http://download.ros.org/schema/package_format3.xsd" schematypens="http://www.w3.org/2001/XMLSchema"?>
<package format="3">
  <name>odt</name>
  <version>0.1.0</version>
  <description>ODT, the online distance tracker: per-cylinder minimum distances between a robot and an occupancy octree, as a ROS 2 node (pure Rust: needs no ROS libraries to build or run).</description>
  <maintainer email="odt@example.org">ODT developers</maintainer>
  <license>Apache-2.0</license>

  <!-- Its clients use the interface package of this repository's msg/. -->
  <exec_depend>odt_msgs</exec_depend>

  <export>
    <build_type>ament_cargo</build_type>
  </export>
</package>
