<?xml version="1.0"?>
<package format="3">
  <name>vision_msgs</name>
  <version>4.1.1</version>
  <description>
    vision_msgs 4.x messages (Detection2DArray and the rest of the package), authored from
    the public field definitions so that they interoperate on the wire with a real
    vision_msgs: tests/ros/test_interfaces.py checks every type hash against a real build.
    Built by vlaskills only where no vision_msgs is importable.
  </description>
  <maintainer email="vlaskills@example.invalid">vlaskills</maintainer>
  <license>Apache-2.0</license>
  <buildtool_depend>ament_cmake</buildtool_depend>
  <buildtool_depend>rosidl_default_generators</buildtool_depend>
  <depend>std_msgs</depend>
  <depend>geometry_msgs</depend>
  <exec_depend>rosidl_default_runtime</exec_depend>
  <member_of_group>rosidl_interface_packages</member_of_group>
  <export>
    <build_type>ament_cmake</build_type>
  </export>
</package>
