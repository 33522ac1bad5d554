# Parameters of the cospeech_ros nodes (ros2 launch cospeech_ros gesture.launch.py, or
# cospeech-bringup on machines without ros2 launch). Every parameter is described by
# `ros2 param describe <node> <name>`; defaults shown. Those of prosody_node, gesture_node,
# speech_node and lifecycle_manager are declared in cospeech_ros/nodes/parameters.py (docs/ros.md
# has their tables); test_parameters.py checks these values against it.
lifecycle_manager:          # managed:=true (the default): brings the lifecycle nodes to active
  ros__parameters:
    node_names: [prosody_node, gesture_node]   # set by the launch: the lifecycle nodes it starts
    transition_timeout: 30.0  # s to wait for a node's lifecycle services and each transition
prosody_node:
  ros__parameters:
    autostart: false        # lifecycle: lifecycle_manager activates it (managed:=false sets true)
    lookahead: 0.1          # s of audio beyond a frame before it is published
    context: 0.3            # s of past audio per analysis window
    hop_frames: 2           # 20 fps frames per analysis
    max_stamp_jump: 0.05    # s; a larger gap or jump in audio stamps starts a new stream
    frame_id: ''            # frame_id of Prosody; empty: the audio's
    audio_message: AudioChunk   # on robot_speech: AudioChunk, AudioDataStamped (ros-drivers
                            # audio_common, AudioInfo on robot_speech_info) or AudioStamped (mgonzs13)
gesture_node:
  ros__parameters:
    autostart: false        # lifecycle: lifecycle_manager activates it (managed:=false sets true)
    model: ''               # a bundle, or a shipped one: default (empty; the stochastic CGAN) or baseline
    robot: sim              # sim, nao, pepper or a robot YAML file
    controller: ''          # empty = the robot config's controller name
    head: true              # false: leave the head joints to a gaze or attention system
    frame_id: torso
    context_frames: 40      # 2 s of past prosody per generator window
    lookahead_frames: 6     # 0.3 s of future prosody before a frame is final
    hop_frames: 2           # a trajectory every 100 ms
    blend_frames: 4
    chunk_frames: -1        # Algorithm 1's F: -1 = the model's own (chosen on dev), 0 = one noise vector
    pause_frames: -1        # noise chunks also start at phrase onsets after this many unvoiced frames: -1 = the model's own, 0 = off
    silence_gate_db: 0.0    # unvoiced frames this many dB under the voiced median read as silence (a microphone's or a recording's pauses): 10.0 for speech that is not espeak-ng's (docs/ros.md); 0 = off
    seed: 0
    rest_after: 1.0         # s without voice before gliding to rest
    transition: 0.6         # s to glide to or from rest
    lead_time: 0.15         # s from planning a trajectory to its first new point: it may reach the
                            # controller up to lead_time - 50 ms late and still join seamlessly
    latency: 0.0            # s from audio stamp to motion (speech_node plays its sound as late;
                            # speech:=true sets 0.8); 0 = as soon as possible (a microphone)
    joint_states_topic: joint_states
    resync_threshold: 0.1   # rad beyond velocity x lead_time between a trajectory's first point
                            # and the measured joints (a rejected trajectory): replan from them
    acceleration_scale: 0.7 # the motion is planned with this fraction of each joint's
                            # acceleration limit, so an arm that lags its commands follows reversals
    utterance_output: topic # a GenerateGesture utterance: topic, or action (follow_joint_trajectory)
naoqi_bridge_node:          # with output:=naoqi (NAO and Pepper through naoqi_driver2)
  ros__parameters:
    robot: nao
    controller: ''
    head: true
    rate: 20.0              # joint_angles messages per second
speech_node:                # with speech:=true (text -> speech and gestures in sync)
  ros__parameters:
    autostart: false        # lifecycle: lifecycle_manager activates it (managed:=false sets true)
    voice: en-us            # espeak-ng --voices
    words_per_minute: 150
    playback: wav           # wav, null, AudioStamped (mgonzs13 player), AudioData (audio_play) on speaker
    wav_folder: ~/.ros/cospeech_ros/speech
    latency: -1.0           # negative: follow gesture_node/latency
    output_latency: 0.0     # s the audio output adds (device buffer, player node)
    gesture_node: gesture_node
    gestures: utterance     # utterance: each one's gestures made whole before its sound starts;
                            # stream: streamed to prosody_node as it plays, gesture_node's latency later
sim_arm_node:
  ros__parameters:
    robot: sim
    controller: ''
    rate: 100.0
    active: true
    semantics: jazzy        # jazzy and kilted behave alike; master: allow_trajectory_replacement
    interpolate_from_desired_state: true   # as config/controllers.yaml sets for streaming
    allow_partial_joints_goal: false
live_view_node:             # live_view:=true (cospeech-bringup --live-view): the robot in Foxglove
  ros__parameters:
    robot: sim
    robot_description_file: ''   # a URDF of your own robot instead of the robot config's
    host: 127.0.0.1         # 0.0.0.0 to be seen from other machines
    port: 8765
    rate: 30.0              # most /tf updates per second sent to viewers
