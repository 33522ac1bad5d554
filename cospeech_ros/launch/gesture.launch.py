"""prosody_node + gesture_node (+ the simulated arm) with config/gesture.yaml.

    ros2 launch cospeech_ros gesture.launch.py robot:=nao controller:=joint_trajectory_controller
    ros2 launch cospeech_ros gesture.launch.py use_sim_arm:=true
"""

from launch import LaunchDescription
from launch.actions import DeclareLaunchArgument, OpaqueFunction
from launch.substitutions import LaunchConfiguration, PathJoinSubstitution
from launch_ros.actions import Node
from launch_ros.substitutions import FindPackageShare

from cospeech_ros.launch_description import PACKAGE, node_specs

ARGUMENTS = {
    'robot': ('sim', 'robot config: sim, nao, pepper or a YAML file'),
    'controller': ('', 'controller name (empty = the robot config\'s)'),
    'model': ('', 'model bundle (empty = the shipped default)'),
    'use_sim_arm': ('false', 'also start the simulated arm'),
    'audio_topic': ('audio', 'AudioChunk topic'),
    'params': ('', 'parameters YAML (empty = the package\'s config/gesture.yaml)'),
}


def nodes(context):
    value = lambda name: LaunchConfiguration(name).perform(context)  # noqa: E731
    params = value('params') or PathJoinSubstitution(
        [FindPackageShare(PACKAGE), 'config', 'gesture.yaml'])
    specs = node_specs(value('robot'), value('controller'), value('model'),
                       value('use_sim_arm').lower() == 'true', value('audio_topic'))
    return [Node(package=PACKAGE, executable=spec.executable, name=spec.executable,
                 parameters=[params, {k: v for k, v in spec.parameters.items() if v != ''}],
                 remappings=list(spec.remappings), output='screen') for spec in specs]


def generate_launch_description():
    return LaunchDescription([DeclareLaunchArgument(name, default_value=default, description=text)
                              for name, (default, text) in ARGUMENTS.items()]
                             + [OpaqueFunction(function=nodes)])
