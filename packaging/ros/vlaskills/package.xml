<?xml version="1.0"?>
<package format="3">
  <name>vlaskills</name>
  <version>0.1.0</version>
  <description>
    The vlaskills perception skill server as a ROS 2 package: the Python package, the
    node (lib/vlaskills/vlaskills_node, as `vlaskills ros`), the `vlaskills` command and
    the config (share/vlaskills/config). vision_msgs and tf2_msgs come from the workspace
    or an underlay where either has them; the definitions bundled in interfaces/ are built
    into this package's prefix only where neither does. The Python dependencies (numpy,
    onnxruntime, opencv, ...) are those of the repository's pyproject.toml, installed with
    pip into the Python that builds and runs the workspace.
  </description>
  <maintainer email="vlaskills@example.invalid">vlaskills</maintainer>
  <license>Apache-2.0</license>

  <buildtool_depend>ament_cmake</buildtool_depend>
  <buildtool_depend>ament_cmake_python</buildtool_depend>
  <!-- for the bundled vision_msgs / tf2_msgs, when they are built -->
  <build_depend>rosidl_default_generators</build_depend>
  <build_depend>std_msgs</build_depend>
  <build_depend>geometry_msgs</build_depend>

  <!-- a workspace copy of these is built before this package and then used -->
  <depend>vision_msgs</depend>
  <depend>tf2_msgs</depend>

  <exec_depend>vlaskills_interfaces</exec_depend>
  <exec_depend>rclpy</exec_depend>
  <exec_depend>std_msgs</exec_depend>
  <exec_depend>geometry_msgs</exec_depend>
  <exec_depend>sensor_msgs</exec_depend>
  <exec_depend>diagnostic_msgs</exec_depend>
  <exec_depend>visualization_msgs</exec_depend>
  <exec_depend>rcl_interfaces</exec_depend>
  <exec_depend>lifecycle_msgs</exec_depend>
  <exec_depend>rosidl_default_runtime</exec_depend>

  <export>
    <build_type>ament_cmake</build_type>
  </export>
</package>
