"""Motion capture: BVH reading and forward kinematics, joint maps to the model's skeleton."""
