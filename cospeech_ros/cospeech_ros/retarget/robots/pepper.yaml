# SoftBank Pepper 1.0: head and arm joints. Position limits and hardware velocity maxima from
# ros-naoqi/pepper_robot (pepper_description, pepper1.0 URDF); enforced velocity = half the
# hardware maximum, acceleration a conservative 10 rad/s^2 (Pepper's arms are heavier).
name: pepper
description: Pepper 1.0 head and arms
controller: joint_trajectory_controller
base_frame: torso
joints:
  HeadYaw:        {angle: head_yaw,             sign: 1,  lower: -2.08567, upper: 2.08567,  velocity: 3.67, acceleration: 10, rest: 0.0}   # hw 7.34 rad/s
  HeadPitch:      {angle: head_pitch,           sign: 1,  lower: -0.706858, upper: 0.637045, velocity: 4.61, acceleration: 10, rest: 0.0}  # hw 9.23
  LShoulderPitch: {angle: left_shoulder_pitch,  sign: 1,  lower: -2.08567, upper: 2.08567,  velocity: 3.67, acceleration: 10, rest: 1.55}
  LShoulderRoll:  {angle: left_shoulder_roll,   sign: 1,  lower: 0.00872665, upper: 1.56207, velocity: 4.61, acceleration: 10, rest: 0.12}
  LElbowYaw:      {angle: left_elbow_yaw,       sign: 1,  lower: -2.08567, upper: 2.08567,  velocity: 3.67, acceleration: 10, rest: -1.2}
  LElbowRoll:     {angle: left_elbow_bend,      sign: -1, lower: -1.56207, upper: -0.00872665, velocity: 4.61, acceleration: 10, rest: -0.5}
  RShoulderPitch: {angle: right_shoulder_pitch, sign: 1,  lower: -2.08567, upper: 2.08567,  velocity: 3.67, acceleration: 10, rest: 1.55}
  RShoulderRoll:  {angle: right_shoulder_roll,  sign: 1,  lower: -1.56207, upper: -0.00872665, velocity: 4.61, acceleration: 10, rest: -0.12}
  RElbowYaw:      {angle: right_elbow_yaw,      sign: 1,  lower: -2.08567, upper: 2.08567,  velocity: 3.67, acceleration: 10, rest: 1.2}
  RElbowRoll:     {angle: right_elbow_bend,     sign: 1,  lower: 0.00872665, upper: 1.56207, velocity: 4.61, acceleration: 10, rest: 0.5}
