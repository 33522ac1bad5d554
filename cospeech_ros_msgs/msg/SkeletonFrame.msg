# One pose of the generated upper-body skeleton.

# stamp: the time this pose is meant for (audio clock). frame_id: the frame the positions are
# expressed in (a torso-fixed frame, x forward, y left, z up, as REP 103; see docs/skeleton.md).
std_msgs/Header header

# Joint names, in the order of `positions` (the model's 11 joints: Spine, Spine1, Neck, Head,
# HeadEnd, LeftArm, LeftForeArm, LeftHand, RightArm, RightForeArm, RightHand).
string[] joint_names

# Joint positions in metres, in header.frame_id, one per entry of joint_names.
geometry_msgs/Point[] positions
