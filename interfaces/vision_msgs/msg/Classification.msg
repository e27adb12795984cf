# Class hypotheses for a whole input (no position).
std_msgs/Header header
ObjectHypothesis[] results
