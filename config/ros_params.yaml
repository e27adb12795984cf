# ROS 2 parameters of vlaskills_node (the skill server), with their defaults.
#   vlaskills ros --params-file config/ros_params.yaml
# Change a live one at run time:  ros2 param set /vlaskills_node target_query mug
# live: applied at once; the others on the next configure (deactivate, cleanup, configure).
# Every vlaskills config key (config/default.yaml) is a parameter of the same dotted name;
# a backend's own parameters go through `overrides` ("detector.mobilenet_ssd.threads=2").
# Write doubles with a decimal point (10.0): ROS types a parameter by its value.
vlaskills_node:
  ros__parameters:
    config_file: ''  # vlaskills config YAML; empty: config/default.yaml
    overrides: []  # extra config overrides 'key=value' (e.g. 'detector.mobilenet_ssd.threads=2')
    color_topic: /camera/color/image_raw  # colour Image (rgb8, bgr8 or mono8)
    depth_topic: /camera/aligned_depth_to_color/image_raw  # 16UC1 mm or 32FC1 m; empty: none
    camera_info_topic: /camera/color/camera_info  # CameraInfo of the colour image
    depth_camera_info_topic: ''  # CameraInfo of depth not on the colour pixels: registered with TF; empty: registered
    optical_frame: ''  # the colour optical frame; empty: CameraInfo's frame_id
    cameras: []  # camera names (default first), each with cameras.<name>.*: config/ros_two_cameras.yaml
    depth_scale: 0.001  # metres per 16UC1 depth unit (0.001: millimetres)
    sync:
      slop: 0.02  # s: largest colour/depth header stamp difference to pair
      queue_size: 5  # messages per stream held for pairing
    qos:
      depth: 2  # history depth of the sensor-data (best effort) subscriptions
    frame_timeout: 2.0  # live; s: how long a goal waits for a frame by default
    max_frame_age: 1.0  # live; s since arrival: older, a goal waits for a new frame
    target_query: ''  # live; continuous mode: find this on every frame; empty: all
    continuous:
      enabled: true  # live; detect on incoming frames and publish
      max_rate: 10.0  # live; Hz: at most this many continuous detections
    detections_topic: vision/detections  # vision_msgs/Detection2DArray out
    object_pose_topic: vision/object_pose  # geometry_msgs/PoseStamped out
    debug_image_topic: vision/debug_image  # annotated rgb8 Image out
    markers_topic: vision/markers  # visualization_msgs/MarkerArray out
    detections_3d_topic: vision/detections_3d  # vision_msgs/Detection3DArray out: boxes from mask + depth, camera optical frame
    instance_mask_topic: vision/instance_mask  # mono16 Image out: each mask's pixels hold its track id (Detection2D.id), 0 background
    publish_instance_mask: true  # live; publish the instance-mask image (when subscribed)
    tracking:
      min_iou: 0.1  # live; overlap with a track's predicted box that pairs
      max_distance: 1.0  # live; or: centre within this many box sizes of the track's predicted centre
      max_depth_gap: 0.15  # live; m: larger depth gaps never pair (with 3D boxes)
      min_hits: 2  # live; observations before a track is confirmed
      max_misses: 15  # live; frames a confirmed track survives unseen
      label_change_cost: 0.5  # live; added to pairing a detection with a track of another label (label flicker)
    publish_debug_image: true  # live; draw and publish the debug image (when subscribed)
    action_namespace: vlaskills  # actions are <namespace>/<skill>
    max_active_goals: 4  # goals accepted at once (all skills); more are rejected
    target_frame: ''  # poses and grasps also in this frame (e.g. base_link), through /tf and /tf_static at each image's stamp
    frames:
      tf_static: false  # frames.base_frame through TF too (as target_frame:=<frames.base_frame>)
      base_frame: ''  # live; frame poses are also given in (e.g. base_link); empty: camera only
      camera_translation: [0.0, 0.0, 0.0]  # live; m: camera optical frame origin in the base frame
      camera_rotation: [0.0, 0.0, 0.0, 1.0]  # live; camera optical frame orientation in the base frame (xyzw)
      tf_history: 10.0  # live; s: transforms kept per /tf edge
      tf_tolerance: 0.0  # live; s: an image stamp this far outside the transforms held takes the nearest; farther: TF_UNAVAILABLE
      tf_wait: 0.1  # live; s: how long a lookup waits for a transform at least as new as the image
    record:
      path: ''  # record inputs and outputs to this bag; empty: off
      storage: mcap  # bag storage: mcap or sqlite3
      max_queue: 64  # messages buffered for the bag writer; more are dropped
    diagnostics_period: 1.0  # s between /diagnostics messages
    # --- the vlaskills config (defaults: config/default.yaml) ---
    detector:
      backend: fusion  # detector backend
    segmenter:
      backend: u2netp  # segmenter backend
    text_matcher:
      backend: minilm  # text_matcher backend
    verifier:
      backend: color  # verifier backend
    detection:
      score_threshold: 0.3  # live; found only at or above this (calibrated) detector score [0, 1]
      evidence_threshold: 0.15  # live; weaker detections still reported as seen [0, 1]
      nms_iou: 0.45  # live; class-aware NMS overlap [0, 1]
      max_detections: 20  # live; see config/default.yaml
    zoom:
      enabled: true  # live; see config/default.yaml
      grid: 2  # live; see config/default.yaml
      overlap: 0.2  # live; see config/default.yaml
      budget_ms: 300.0  # live; see config/default.yaml
    frame_cache:
      size: 8  # live; see config/default.yaml
    segmentation:
      min_mask_fraction: 0.05  # live; see config/default.yaml
      fallback: box  # live; see config/default.yaml
      candidates: target  # live; see config/default.yaml
    pose:
      min_depth: 0.1  # live; see config/default.yaml
      max_depth: 10.0  # live; m: farther objects are OUT_OF_RANGE
      outlier_mad_k: 3.0  # live; see config/default.yaml
      min_points: 30  # live; see config/default.yaml
      min_valid_fraction: 0.05  # live; see config/default.yaml
      max_points: 20000  # live; see config/default.yaml
    verification:
      min_margin: 0.1  # live; see config/default.yaml
    grounding:
      ambiguity_margin: 0.1  # live; see config/default.yaml
    grasp:
      max_opening: 0.085  # live; see config/default.yaml
      min_opening: 0.0  # live; see config/default.yaml
      clearance: 0.01  # live; see config/default.yaml
      finger_depth: 0.03  # live; see config/default.yaml
      pre_grasp_distance: 0.1  # live; see config/default.yaml
      max_reach: 0.0  # live; see config/default.yaml
      upright_tolerance_deg: 30.0  # live; see config/default.yaml
      check_scene: true  # live; see config/default.yaml
      finger_width: 0.02  # live; see config/default.yaml
      finger_thickness: 0.01  # live; see config/default.yaml
      finger_length: 0.05  # live; see config/default.yaml
      support_margin: 0.005  # live; see config/default.yaml
      min_grip: 0.01  # live; see config/default.yaml
      min_obstacle_points: 10  # live; see config/default.yaml
    serving:
      queue_length: 8  # live; see config/default.yaml
    model_cache: ''  # model cache dir; empty: default
