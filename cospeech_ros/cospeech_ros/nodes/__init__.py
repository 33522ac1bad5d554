"""The ROS 2 nodes: prosody_node, gesture_node, sim_arm_node (and the in-process bringup)."""
