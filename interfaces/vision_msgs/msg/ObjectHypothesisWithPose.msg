# A class hypothesis with the object's pose (frame given by the parent message).
ObjectHypothesis hypothesis
geometry_msgs/PoseWithCovariance pose
