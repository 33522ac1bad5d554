# diagnostic_aggregator's analyzers for the cospeech_ros nodes:
#   ros2 run diagnostic_aggregator aggregator_node --ros-args \
#     --params-file $(ros2 pkg prefix cospeech_ros)/share/cospeech_ros/config/diagnostics.yaml
# Every node reports once a second, its status named by its full name (robot1/gesture_node in a
# namespace), so `contains` groups it wherever it runs. Levels: OK, WARN while an input problem
# persists or motion runs late, ERROR while the robot does not move or speak as it should or a
# lifecycle transition failed (docs/ros.md).
analyzers:
  ros__parameters:
    path: CoSpeech
    speech:
      type: diagnostic_aggregator/GenericAnalyzer
      path: Speech
      contains: [prosody_node, speech_node]
    gestures:
      type: diagnostic_aggregator/GenericAnalyzer
      path: Gestures
      contains: [gesture_node]
    arm:
      type: diagnostic_aggregator/GenericAnalyzer
      path: Arm
      contains: [sim_arm_node, naoqi_bridge_node]
