# Several 3D boxes in one frame.
std_msgs/Header header
BoundingBox3D[] boxes
