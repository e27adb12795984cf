# Parameters of vlaskills_node for examples/launch/vlaskills.launch.py.
# "/**" matches the node whatever its namespace and name (a key "vlaskills_node" would
# not match /robot1/vlaskills_node). Every parameter and its default: config/ros_params.yaml.
/**:
  ros__parameters:
    detection.score_threshold: 0.15
    continuous.max_rate: 5.0
    frames.base_frame: base_link
