# Every 3D detection of one frame.
std_msgs/Header header
Detection3D[] detections
