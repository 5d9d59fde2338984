"""Writes the interface package tf2_msgs with the ROS 2 Jazzy definition of tf2_msgs/msg/TFMessage, taken from
rosbags' Jazzy type store, so that rclpy can publish /tf and /tf_static (no tf2_msgs wheel exists).

Usage: python tests/tf2_msgs_package.py OUT_DIR
"""

import pathlib
import sys

from rosbags.typesys import Stores, get_typestore
from rosbags.typesys.base import Nodetype

TYPE = "tf2_msgs/msg/TFMessage"


def field_type(node):
    """The .msg spelling of one field's type in rosbags' field definitions."""
    kind, detail = node
    if kind == Nodetype.BASE:
        name, bound = detail
        return name if bound == 0 else f"{name}<={bound}"
    if kind == Nodetype.NAME:
        package, _, name = detail.split("/")
        return f"{package}/{name}"
    if kind == Nodetype.SEQUENCE:
        element, bound = detail
        return f"{field_type(element)}[{'' if bound == 0 else f'<={bound}'}]"
    if kind == Nodetype.ARRAY:
        element, length = detail
        return f"{field_type(element)}[{length}]"
    raise ValueError(f"{TYPE}: field type {node!r} not handled")


def msg_text(typestore, name):
    constants, fields = typestore.fielddefs[name]
    lines = [f"{kind} {const} = {value}" for const, kind, value in constants]
    lines += [f"{field_type(node)} {field}" for field, node in fields]
    return "\n".join(lines) + "\n"


def main(out):
    typestore = get_typestore(Stores.ROS2_JAZZY)
    text = msg_text(typestore, TYPE)
    dependencies = sorted({line.split("/")[0] for line in text.splitlines() if "/" in line.split(" ")[0]})
    out = pathlib.Path(out)
    (out / "msg").mkdir(parents=True, exist_ok=True)
    (out / "msg" / "TFMessage.msg").write_text(text)
    depends = "".join(f"  <depend>{d}</depend>\n" for d in dependencies)
    (out / "package.xml").write_text(f"""<?xml version="1.0"?>
<package format="3">
  <name>tf2_msgs</name>
  <version>0.36.0</version>
  <description>tf2_msgs/msg/TFMessage as ROS 2 Jazzy defines it, for ODT's tests.</description>
  <maintainer email="odt@example.org">ODT developers</maintainer>
  <license>BSD-3-Clause</license>
  <buildtool_depend>ament_cmake</buildtool_depend>
  <buildtool_depend>rosidl_default_generators</buildtool_depend>
{depends}  <exec_depend>rosidl_default_runtime</exec_depend>
  <member_of_group>rosidl_interface_packages</member_of_group>
  <export><build_type>ament_cmake</build_type></export>
</package>
""")
    finds = "".join(f"find_package({d} REQUIRED)\n" for d in dependencies)
    (out / "CMakeLists.txt").write_text(f"""cmake_minimum_required(VERSION 3.8)
project(tf2_msgs)
find_package(ament_cmake REQUIRED)
find_package(rosidl_default_generators REQUIRED)
{finds}rosidl_generate_interfaces(${{PROJECT_NAME}} "msg/TFMessage.msg" DEPENDENCIES {' '.join(dependencies)})
ament_export_dependencies(rosidl_default_runtime)
ament_package()
""")


if __name__ == "__main__":
    if len(sys.argv) != 2:
        sys.exit(__doc__)
    main(sys.argv[1])
