# The simulated upper body of cospeech_ros (sim_arm_node, RViz): the canonical chain with
# human-like ranges, used by the tests and the demo.
name: sim
description: simulated upper body (two 4-DoF arms and a head)
controller: upper_body_controller
base_frame: torso
joints:
  head_yaw:             {angle: head_yaw,             sign: 1, lower: -1.2, upper: 1.2, velocity: 3.0, acceleration: 20, rest: 0.0}
  head_pitch:           {angle: head_pitch,           sign: 1, lower: -0.6, upper: 0.6, velocity: 3.0, acceleration: 20, rest: 0.0}
  left_shoulder_pitch:  {angle: left_shoulder_pitch,  sign: 1, lower: -2.0, upper: 2.0, velocity: 4.0, acceleration: 25, rest: 1.45}
  left_shoulder_roll:   {angle: left_shoulder_roll,   sign: 1, lower: -0.5, upper: 1.6, velocity: 4.0, acceleration: 25, rest: 0.12}
  left_elbow_yaw:       {angle: left_elbow_yaw,       sign: 1, lower: -2.0, upper: 2.0, velocity: 4.0, acceleration: 25, rest: -1.2}
  left_elbow_bend:      {angle: left_elbow_bend,      sign: 1, lower: 0.0,  upper: 2.4, velocity: 4.0, acceleration: 25, rest: 0.5}
  right_shoulder_pitch: {angle: right_shoulder_pitch, sign: 1, lower: -2.0, upper: 2.0, velocity: 4.0, acceleration: 25, rest: 1.45}
  right_shoulder_roll:  {angle: right_shoulder_roll,  sign: 1, lower: -1.6, upper: 0.5, velocity: 4.0, acceleration: 25, rest: -0.12}
  right_elbow_yaw:      {angle: right_elbow_yaw,      sign: 1, lower: -2.0, upper: 2.0, velocity: 4.0, acceleration: 25, rest: 1.2}
  right_elbow_bend:     {angle: right_elbow_bend,     sign: 1, lower: 0.0,  upper: 2.4, velocity: 4.0, acceleration: 25, rest: 0.5}
