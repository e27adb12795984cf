# Several 2D boxes in one image.
std_msgs/Header header
BoundingBox2D[] boxes
