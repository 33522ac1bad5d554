"""Motion: the model's 11-joint skeleton, BVH reading, forward kinematics and joint maps."""
