"""The ROS 2 Jazzy face of vlaskills: a lifecycle skill-server node, actions, bags.

Importing this package imports neither rclpy nor rosbags; the modules that
need them do, when used. Modules, one concept each:

- :mod:`vlaskills.sources.conversions` Image/CameraInfo ↔ numpy (no rclpy to read);
- :mod:`~vlaskills.ros.sync` approximate time sync, the latest-frame slot;
- :mod:`~vlaskills.ros.tf` /tf and /tf_static into the TF buffer (target_frame);
- :mod:`~vlaskills.ros.params` the node's parameters ↔ the vlaskills config;
- :mod:`~vlaskills.ros.runner` running skills for the node (one at a time);
- :mod:`~vlaskills.ros.inputs` / :mod:`~vlaskills.ros.outputs` topics in and out;
- :mod:`~vlaskills.ros.instances` a frame's published objects: track ids, masks, 3D boxes;
- :mod:`~vlaskills.ros.continuous` continuous detection at a bounded rate;
- :mod:`~vlaskills.ros.actions` one action server per skill;
- :mod:`~vlaskills.ros.node` / :mod:`~vlaskills.ros.server` the LifecycleNode and its main;
- :mod:`~vlaskills.ros.rosargs` ``--ros-args`` on the command line (namespace, remaps, ...);
- :mod:`~vlaskills.ros.camera_thread` the camera callbacks' own thread on the node;
- :mod:`~vlaskills.ros.bags` record and replay (rosbags, mcap or sqlite3);
- :mod:`~vlaskills.ros.sample_camera` a camera replaying a real RGB-D frame;
- (its latency on loopback: :mod:`vlaskills.bench.ros`, part of ``vlaskills bench``);
- :mod:`~vlaskills.ros.env` keeping DDS on the loopback.

Set-up, topics, parameters and actions: docs/ros.md.
"""
