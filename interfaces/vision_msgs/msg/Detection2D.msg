# One detected object in an image: class hypotheses and a box in pixels.
std_msgs/Header header
ObjectHypothesisWithPose[] results
BoundingBox2D bbox
# a tracking id of the object across images; empty when not tracked
string id
