<?xml version="1.0"?>
<package format="3">
  <name>vlaskills_interfaces</name>
  <version>0.1.0</version>
  <description>
    Actions and messages of the vlaskills skill server: one action per skill (goal: query
    and options; feedback: stage; result: success, the typed result, the DESIGN.md JSON
    and the structured failure).
  </description>
  <maintainer email="vlaskills@example.invalid">vlaskills</maintainer>
  <license>Apache-2.0</license>
  <buildtool_depend>ament_cmake</buildtool_depend>
  <buildtool_depend>rosidl_default_generators</buildtool_depend>
  <depend>std_msgs</depend>
  <depend>geometry_msgs</depend>
  <depend>action_msgs</depend>
  <exec_depend>rosidl_default_runtime</exec_depend>
  <member_of_group>rosidl_interface_packages</member_of_group>
  <export>
    <build_type>ament_cmake</build_type>
  </export>
</package>
