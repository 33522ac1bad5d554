cmake_minimum_required(VERSION 3.8)
project(cospeech_ros_msgs)

find_package(ament_cmake REQUIRED)
find_package(rosidl_default_generators REQUIRED)
find_package(builtin_interfaces REQUIRED)
find_package(geometry_msgs REQUIRED)
find_package(std_msgs REQUIRED)
find_package(trajectory_msgs REQUIRED)

rosidl_generate_interfaces(${PROJECT_NAME}
  "msg/AudioChunk.msg"
  "msg/Prosody.msg"
  "msg/SkeletonFrame.msg"
  "srv/GenerateGesture.srv"
  "action/Say.action"
  DEPENDENCIES builtin_interfaces geometry_msgs std_msgs trajectory_msgs
)

if(BUILD_TESTING)
  # An interface package has no C++ or Python of its own, so of ament_lint_common's linters only
  # the package.xml check applies; it runs as two plain tests here because ament_lint_auto and
  # ament_cmake_xmllint are not among the PyPI ROS wheels (docs/ros-on-pip.md) and the schema
  # check of ament_xmllint needs the network.
  find_package(ament_cmake_test REQUIRED)
  find_package(Python3 REQUIRED COMPONENTS Interpreter)
  find_program(XMLLINT_EXECUTABLE xmllint REQUIRED)
  ament_add_test(xmllint
    COMMAND "${XMLLINT_EXECUTABLE}" --noout "${CMAKE_CURRENT_SOURCE_DIR}/package.xml"
    GENERATE_RESULT_FOR_RETURN_CODE_ZERO)
  ament_add_test(package_xml
    COMMAND "${Python3_EXECUTABLE}" -c
      "__import__('catkin_pkg.package').package.parse_package('${CMAKE_CURRENT_SOURCE_DIR}')"
    GENERATE_RESULT_FOR_RETURN_CODE_ZERO)
endif()

ament_export_dependencies(rosidl_default_runtime)
ament_package()
