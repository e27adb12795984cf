# A 2D position in pixels and an orientation in radians.
vision_msgs/Point2D position
float64 theta
