# Two cameras in one vlaskills_node: a head camera with depth registered to colour, and a
# wrist camera whose depth comes at its own resolution from its own sensor.
#   vlaskills ros --params-file config/ros_two_cameras.yaml
# ROS parameters cannot nest a list of dicts: `cameras` lists the names (the first is the
# default camera: goals with an empty `camera`, continuous mode), and each name has its
# own cameras.<name>.* parameters (unset ones default to /<name>/color/image_raw,
# /<name>/aligned_depth_to_color/image_raw, /<name>/color/camera_info).
# A goal picks one with its `camera` field; the result's `camera` and header.frame_id
# say which served it. Sync, QoS and depth_scale are shared by all cameras.
# Unregistered depth (depth_camera_info_topic set): registered to the colour pixels with
# its own CameraInfo and the depth -> colour transform from TF (/tf_static or /tf).
vlaskills_node:
  ros__parameters:
    cameras: [head, wrist]
    cameras.head.color_topic: /head/color/image_raw
    cameras.head.depth_topic: /head/aligned_depth_to_color/image_raw
    cameras.head.camera_info_topic: /head/color/camera_info
    cameras.head.depth_camera_info_topic: ''  # registered depth: on the colour pixels
    cameras.head.optical_frame: ''  # empty: CameraInfo's frame_id
    cameras.wrist.color_topic: /wrist/color/image_raw
    cameras.wrist.depth_topic: /wrist/depth/image_rect_raw  # e.g. 320x240 16UC1 mm
    cameras.wrist.camera_info_topic: /wrist/color/camera_info
    cameras.wrist.depth_camera_info_topic: /wrist/depth/camera_info  # its own size and frame
    cameras.wrist.optical_frame: wrist_color_optical_frame
