# The authors' corpus (Takeuchi et al. 2017, hierarchy.txt): 51 joints, 6 channels each
# (Xposition Yposition Zposition Zrotation Xrotation Yrotation), 24 or 100 fps.
name: takeuchi
description: the authors' Japanese corpus (Takeuchi et al. 2017)
units_to_cm: 1.0
# source axes -> canonical axes (the canonical frame is this corpus's own)
axes: [[1, 0, 0], [0, 1, 0], [0, 0, 1]]
# 24 fps: drop every 6th frame from the first; 100 fps: keep every 5th (their bvh_to_3d.py)
frame_rate_rule: authors
joints:
  Spine: Spine
  Spine1: Spine1
  Neck: Neck
  Head: Head
  HeadEnd: Head/End
  LeftArm: LeftArm
  LeftForeArm: LeftForeArm
  LeftHand: LeftHand
  RightArm: RightArm
  RightForeArm: RightForeArm
  RightHand: RightHand
