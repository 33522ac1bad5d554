<?xml version="1.0"?>
<?xml-model href="http://download.ros.org/schema/package_format3.xsd" schematypens="http://www.w3.org/2001/XMLSchema"?>
<package format="3">
  <name>cospeech_ros_sim</name>
  <version>0.1.0</version>
  <description>cospeech_ros without a robot: a simulated upper body that plays the trajectories as joint_trajectory_controller does, robot_state_publisher and RViz (sim.launch.py), a live view in Foxglove (live_view_node), the robot transforms of the demo bag, 3-D videos of the skeleton and the robot, figures, and the demos (cospeech-demo, cospeech-say). Also the tests that run the whole pipeline against the simulated arm.</description>
  <maintainer email="cospeech-ros@users.noreply.github.com">cospeech_ros maintainers</maintainer>
  <license>Apache-2.0</license>

  <exec_depend>cospeech_ros</exec_depend>
  <exec_depend>cospeech_ros_msgs</exec_depend>
  <exec_depend>rclpy</exec_depend>
  <exec_depend>std_msgs</exec_depend>
  <exec_depend>sensor_msgs</exec_depend>
  <exec_depend>trajectory_msgs</exec_depend>
  <exec_depend>diagnostic_msgs</exec_depend>
  <exec_depend>visualization_msgs</exec_depend>
  <exec_depend>ament_index_python</exec_depend>
  <exec_depend>launch</exec_depend>
  <exec_depend>launch_ros</exec_depend>
  <exec_depend>robot_state_publisher</exec_depend>
  <exec_depend>rviz2</exec_depend>
  <!-- sim_arm_node serves FollowJointTrajectory when control_msgs is installed, and says so when not -->
  <exec_depend>control_msgs</exec_depend>

  <exec_depend>python3-numpy</exec_depend>
  <exec_depend>python3-scipy</exec_depend>
  <exec_depend>python3-matplotlib</exec_depend>
  <exec_depend>python3-yaml</exec_depend>
  <exec_depend>python3-tqdm</exec_depend>
  <exec_depend>ffmpeg</exec_depend>
  <!-- live_view_node only (off by default); it says what to install when it is missing -->
  <exec_depend>python3-foxglove-sdk-pip</exec_depend>

  <test_depend>python3-pytest</test_depend>
  <test_depend>python3-pytest-timeout</test_depend>
  <test_depend>python3-hypothesis</test_depend>
  <test_depend>launch_testing</test_depend>
  <test_depend>ros2launch</test_depend>
  <test_depend>ros2lifecycle</test_depend>
  <test_depend>lifecycle_msgs</test_depend>
  <test_depend>builtin_interfaces</test_depend>
  <test_depend>rcl_interfaces</test_depend>
  <test_depend>python3-rosbags-pip</test_depend>
  <!-- an independent MCAP and ROS 2 decoder for the demo bag, a URDF library for its transforms -->
  <test_depend>python3-mcap-ros2-support-pip</test_depend>
  <test_depend>python3-yourdfpy-pip</test_depend>
  <!-- a Foxglove WebSocket client for the live view's test, and its protobuf messages -->
  <test_depend>python3-websockets</test_depend>
  <test_depend>python3-protobuf</test_depend>
  <test_depend>launch_testing_ros</test_depend>

  <export>
    <build_type>ament_python</build_type>
  </export>
</package>
