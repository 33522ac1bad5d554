# Written by scripts/rosdistro_keys.py; do not edit. The keys of our package.xml
# files that ros/rosdistro defines (rosdep/base.yaml, rosdep/python.yaml, <distro>/distribution.yaml).
source: ros/rosdistro 8468e88ccd523427f9131e39d2af0938f1c298b2 2026-08-22
refreshed: '2026-12-24'
system_keys:
  ffmpeg: [arch, debian, fedora, freebsd, gentoo, macports, nixos, openembedded, opensuse, rhel, slackware,
    ubuntu]
  libxml2-utils: [alpine, arch, debian, fedora, freebsd, gentoo, nixos, openembedded, rhel, ubuntu]
  python3-catkin-pkg: [alpine, arch, debian, fedora, gentoo, nixos, openembedded, rhel, ubuntu]
  python3-hypothesis: [debian, fedora, gentoo, ubuntu]
  python3-matplotlib: [alpine, arch, debian, fedora, freebsd, gentoo, nixos, openembedded, opensuse, osx,
    rhel, slackware, ubuntu]
  python3-numpy: [alpine, arch, debian, fedora, freebsd, gentoo, nixos, openembedded, opensuse, rhel,
    ubuntu]
  python3-packaging: [alpine, arch, debian, fedora, freebsd, gentoo, nixos, openembedded, rhel, ubuntu]
  python3-protobuf: [alpine, debian, fedora, gentoo, nixos, openembedded, rhel, ubuntu]
  python3-pytest: [alpine, arch, debian, fedora, freebsd, gentoo, nixos, openembedded, opensuse, osx,
    rhel, ubuntu]
  python3-pytest-timeout: [arch, debian, fedora, freebsd, gentoo, nixos, openembedded, opensuse, rhel,
    ubuntu]
  python3-rosbags-pip: [debian, osx, ubuntu]
  python3-rosdep: [alpine, debian, fedora, gentoo, rhel, ubuntu]
  python3-ruff-pip: [debian, ubuntu]
  python3-scipy: [arch, debian, fedora, freebsd, gentoo, macports, nixos, openembedded, opensuse, osx,
    rhel, ubuntu]
  python3-sklearn: [debian, fedora, gentoo, nixos, osx, ubuntu]
  python3-torch: [arch, debian, gentoo, nixos, opensuse, osx, ubuntu]
  python3-tqdm: [alpine, debian, fedora, nixos, openembedded, osx, rhel, ubuntu]
  python3-websockets: [arch, debian, fedora, gentoo, nixos, openembedded, rhel, ubuntu]
  python3-yaml: [alpine, arch, debian, fedora, freebsd, gentoo, nixos, openembedded, opensuse, osx, rhel,
    ubuntu]
  python3-yourdfpy-pip: ['*']
ros_packages:
  jazzy: [action_msgs, ament_cmake, ament_cmake_test, ament_index_python, builtin_interfaces, control_msgs,
    diagnostic_msgs, geometry_msgs, launch, launch_ros, launch_testing, launch_testing_ros, lifecycle_msgs,
    naoqi_bridge_msgs, rcl_interfaces, rclpy, robot_state_publisher, ros2launch, ros2lifecycle, rosidl_default_generators,
    rosidl_default_runtime, rviz2, sensor_msgs, std_msgs, trajectory_msgs, visualization_msgs]
  kilted: [action_msgs, ament_cmake, ament_cmake_test, ament_index_python, builtin_interfaces, control_msgs,
    diagnostic_msgs, geometry_msgs, launch, launch_ros, launch_testing, launch_testing_ros, lifecycle_msgs,
    naoqi_bridge_msgs, rcl_interfaces, rclpy, robot_state_publisher, ros2launch, ros2lifecycle, rosidl_default_generators,
    rosidl_default_runtime, rviz2, sensor_msgs, std_msgs, trajectory_msgs, visualization_msgs]
