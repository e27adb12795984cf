# A 2D box in pixels: its centre (and rotation about it) and its full size.
vision_msgs/Pose2D center
float64 size_x
float64 size_y
