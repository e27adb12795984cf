# The label map of a vision pipeline and the score threshold it applies.
std_msgs/Header header
VisionClass[] class_map
float32 threshold
