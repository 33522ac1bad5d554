<?xml version="1.0"?>
<?xml-model href="http://download.ros.org/schema/package_format3.xsd" schematypens="http://www.w3.org/2001/XMLSchema"?>
<package format="3">
  <name>cospeech_ros</name>
  <version>0.1.0</version>
  <description>Co-speech gestures for social robots, what the robot runs: streaming prosody (f0, intensity) from the robot's speech, a conditional GAN (Wu et al., Electronics 2021) that turns it into upper-body motion (NumPy inference, no PyTorch), retargeting to robot joint trajectories within their limits, and the robot's speech in sync with it.</description>
  <maintainer email="cospeech-ros@users.noreply.github.com">cospeech_ros maintainers</maintainer>
  <license>Apache-2.0</license>

  <exec_depend>rclpy</exec_depend>
  <exec_depend>builtin_interfaces</exec_depend>
  <exec_depend>std_msgs</exec_depend>
  <exec_depend>sensor_msgs</exec_depend>
  <exec_depend>geometry_msgs</exec_depend>
  <exec_depend>trajectory_msgs</exec_depend>
  <exec_depend>visualization_msgs</exec_depend>
  <exec_depend>diagnostic_msgs</exec_depend>
  <exec_depend>rcl_interfaces</exec_depend>
  <exec_depend>lifecycle_msgs</exec_depend>
  <exec_depend>ament_index_python</exec_depend>
  <exec_depend>launch</exec_depend>
  <exec_depend>launch_ros</exec_depend>
  <exec_depend>cospeech_ros_msgs</exec_depend>
  <!-- Used only where a parameter asks for them; a node that needs a missing one says at start
       what to install. control_msgs: gesture_node's utterance_output:=action
       (FollowJointTrajectory); naoqi_bridge_msgs: naoqi_bridge_node (output:=naoqi). -->
  <exec_depend>control_msgs</exec_depend>
  <exec_depend>naoqi_bridge_msgs</exec_depend>

  <exec_depend>python3-numpy</exec_depend>
  <exec_depend>python3-scipy</exec_depend>
  <exec_depend>python3-yaml</exec_depend>
  <exec_depend>python3-tqdm</exec_depend>
  <exec_depend>python3-rosbags-pip</exec_depend>
  <!-- Not in ros/rosdistro yet: defined in rosdep/cospeech.yaml (docs/rosdep.md says how to add it) -->
  <exec_depend>python3-threadpoolctl</exec_depend>
  <exec_depend>python3-praat-parselmouth-pip</exec_depend>
  <exec_depend>python3-safetensors-pip</exec_depend>
  <exec_depend>espeak-ng</exec_depend>

  <test_depend>python3-pytest</test_depend>
  <test_depend>python3-pytest-timeout</test_depend>
  <test_depend>python3-hypothesis</test_depend>
  <test_depend>python3-catkin-pkg</test_depend>
  <test_depend>python3-packaging</test_depend>
  <test_depend>python3-rosdep</test_depend>
  <test_depend>python3-yourdfpy-pip</test_depend>
  <test_depend>python3-ruff-pip</test_depend>
  <test_depend>libxml2-utils</test_depend>

  <export>
    <build_type>ament_python</build_type>
  </export>
</package>
