# One pose of the generated upper-body skeleton.

# stamp: when this pose plays on the robot (ROS clock: the time of the trajectory point it was
# retargeted to). frame_id: the frame the positions are expressed in (a torso-fixed frame,
# x forward, y left, z up, as REP 103; see docs/skeleton.md).
std_msgs/Header header

# The centre of the 50 ms audio frame this pose was generated from (the audio clock); zero for
# the pose held while the arm glides to rest. With gesture_node's `latency` > 0, header.stamp is
# audio_stamp + latency unless the pipeline ran late.
builtin_interfaces/Time audio_stamp

# Joint names, in the order of `positions` (the model's 11 joints: Spine, Spine1, Neck, Head,
# HeadEnd, LeftArm, LeftForeArm, LeftHand, RightArm, RightForeArm, RightHand).
string[] joint_names

# Joint positions in metres, in header.frame_id, one per entry of joint_names.
geometry_msgs/Point[] positions
