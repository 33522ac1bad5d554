"""Retargeting: the generated 11-joint skeleton -> robot joint angles within the robot's limits."""
