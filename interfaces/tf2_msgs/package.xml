<?xml version="1.0"?>
<package format="3">
  <name>tf2_msgs</name>
  <version>0.36.0</version>
  <description>
    The tf2_msgs messages that vlaskills reads (TFMessage on /tf_static, TF2Error), with
    the field definitions of ROS 2 Jazzy's tf2_msgs. Built by vlaskills only where no
    tf2_msgs is importable (tf2 is not on PyPI); a real ROS install provides the full package.
  </description>
  <maintainer email="vlaskills@example.invalid">vlaskills</maintainer>
  <license>Apache-2.0</license>
  <buildtool_depend>ament_cmake</buildtool_depend>
  <buildtool_depend>rosidl_default_generators</buildtool_depend>
  <depend>geometry_msgs</depend>
  <exec_depend>rosidl_default_runtime</exec_depend>
  <member_of_group>rosidl_interface_packages</member_of_group>
  <export>
    <build_type>ament_cmake</build_type>
  </export>
</package>
