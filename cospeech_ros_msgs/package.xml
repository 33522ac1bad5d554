<?xml version="1.0"?>
<?xml-model href="http://download.ros.org/schema/package_format3.xsd" schematypens="http://www.w3.org/2001/XMLSchema"?>
<package format="3">
  <name>cospeech_ros_msgs</name>
  <version>0.1.0</version>
  <description>Messages and services of cospeech_ros: audio chunks, 20 fps prosody, skeleton frames, whole-utterance gesture generation and the Say action (speech with gestures).</description>
  <maintainer email="cospeech-ros@users.noreply.github.com">cospeech_ros maintainers</maintainer>
  <license>Apache-2.0</license>

  <buildtool_depend>ament_cmake</buildtool_depend>
  <buildtool_depend>rosidl_default_generators</buildtool_depend>

  <depend>action_msgs</depend>
  <depend>builtin_interfaces</depend>
  <depend>geometry_msgs</depend>
  <depend>std_msgs</depend>
  <depend>trajectory_msgs</depend>

  <exec_depend>rosidl_default_runtime</exec_depend>

  <test_depend>ament_cmake_test</test_depend>
  <test_depend>libxml2-utils</test_depend>
  <test_depend>python3-catkin-pkg</test_depend>

  <member_of_group>rosidl_interface_packages</member_of_group>

  <export>
    <build_type>ament_cmake</build_type>
  </export>
</package>
