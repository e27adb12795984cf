# A 6D object pose and how far to trust it (vlaskills Pose6D).
geometry_msgs/PoseStamped pose    # metres, quaternion xyzw; header.frame_id is the pose's frame
geometry_msgs/Vector3 extents     # metres: full sizes along the pose's x, y, z (major, middle, minor)
float64 valid_depth_fraction      # of the mask's pixels with a depth reading, in [0, 1]
uint32 points_used                # 3D points in the fit
float64 residual                  # metres
