# BEAT (Liu et al. 2022) 75-joint skeleton; ZeroEGGS (Ghorbani et al. 2023) uses the same naming
# family (Spine..Spine3, Neck, Neck1, Head, HeadEnd, Left/Right Arm, ForeArm, Hand).
# cm, y up, the character faces +z with its left at +x: turned 180 degrees about y.
name: beat
aliases: [zeroeggs]
description: BEAT and ZeroEGGS skeletons
units_to_cm: 1.0
axes: [[-1, 0, 0], [0, 1, 0], [0, 0, -1]]
frame_rate_rule: resample
joints:
  Spine: Spine
  Spine1: Spine3
  Neck: Neck
  Head: Head
  HeadEnd: HeadEnd
  LeftArm: LeftArm
  LeftForeArm: LeftForeArm
  LeftHand: LeftHand
  RightArm: RightArm
  RightForeArm: RightForeArm
  RightHand: RightHand
