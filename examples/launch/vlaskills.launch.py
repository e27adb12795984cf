"""Launch vlaskills_node on a robot: a namespace, the camera's topics, a params file, a log level.

    ros2 launch examples/launch/vlaskills.launch.py namespace:=robot1 log_level:=debug \\
        color_topic:=/head/rgb depth_topic:=/head/depth camera_info_topic:=/head/camera_info

UNTESTED HERE: launch and launch_ros are not on PyPI, so no test in this repository runs
this file (tests/ros/test_ros_args.py only checks that it parses and uses no other Node
argument than those below). What it relies on is tested on a real node started with the
ROS arguments launch_ros turns these into (tests/ros/test_ros_args.py):

- ``namespace``    -> ``-r __ns:=/robot1``: the outputs (``vision/detections``, ...) and the
  actions (``vlaskills/find_object``, ...) under /robot1; ``/diagnostics`` stays absolute;
- ``name``         -> ``-r __node:=vlaskills_node``;
- ``remappings``   -> ``-r /camera/color/image_raw:=/head/rgb``, ...: the node's camera
  inputs default to absolute driver names, remapped here to the robot's camera;
- ``parameters``   -> ``--params-file`` (a file whose key is ``/**``, as
  vlaskills_params.yaml beside this one; launch_ros writes a dict as such a file too);
- ``ros_arguments`` -> ``--log-level debug``.

``vlaskills_node`` is what the colcon package installs (packaging/ros/vlaskills; the same as
``vlaskills ros``). Discovery settings (ROS_DOMAIN_ID, ROS_AUTOMATIC_DISCOVERY_RANGE, a Fast
DDS profile) are the deployment's: set them in the environment, the node never does.
"""

from pathlib import Path

from launch import LaunchDescription
from launch.actions import DeclareLaunchArgument
from launch.substitutions import LaunchConfiguration
from launch_ros.actions import Node

HERE = Path(__file__).resolve().parent

# the node's default input topic -> the launch argument that names the robot's topic
INPUTS = {
    "/camera/color/image_raw": ("color_topic", "/head/rgb"),
    "/camera/aligned_depth_to_color/image_raw": ("depth_topic", "/head/depth"),
    "/camera/color/camera_info": ("camera_info_topic", "/head/camera_info"),
}


def generate_launch_description() -> LaunchDescription:
    arguments = [
        DeclareLaunchArgument("namespace", default_value="robot1", description="node namespace"),
        DeclareLaunchArgument(
            "params_file",
            default_value=str(HERE / "vlaskills_params.yaml"),
            description="ROS parameters of vlaskills_node (a /** key)",
        ),
        DeclareLaunchArgument("log_level", default_value="info", description="debug, info, ..."),
        DeclareLaunchArgument(
            "target_query", default_value="", description="continuous mode: find this"
        ),
    ]
    arguments += [
        DeclareLaunchArgument(name, default_value=default, description=f"remaps {topic}")
        for topic, (name, default) in INPUTS.items()
    ]
    node = Node(
        package="vlaskills",
        executable="vlaskills_node",
        name="vlaskills_node",
        namespace=LaunchConfiguration("namespace"),
        remappings=[(topic, LaunchConfiguration(name)) for topic, (name, _) in INPUTS.items()],
        parameters=[
            LaunchConfiguration("params_file"),
            {"target_query": LaunchConfiguration("target_query")},
        ],
        ros_arguments=["--log-level", LaunchConfiguration("log_level")],
        output="screen",
    )
    return LaunchDescription([*arguments, node])
