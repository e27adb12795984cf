# A parallel-jaw grasp (gripper frame: z approaches the object, y closes the fingers).
string strategy                   # "side" or "top_down"
geometry_msgs/PoseStamped pose    # the gripper at the grasp, metres
geometry_msgs/PoseStamped pre_grasp  # the same orientation, backed off along the approach
geometry_msgs/Vector3 approach    # unit vector in the pose's frame
float64 width                     # metres to open the fingers
float64 object_width              # metres, the extent the fingers close across
