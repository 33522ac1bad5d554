"""The ROS 2 nodes a robot runs: prosody, gesture, speech, the NAOqi bridge (and the bringup)."""
