# One detected object in 3D: class hypotheses and a 3D box.
std_msgs/Header header
ObjectHypothesisWithPose[] results
BoundingBox3D bbox
# a tracking id of the object; empty when not tracked
string id
