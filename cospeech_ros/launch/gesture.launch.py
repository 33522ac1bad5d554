"""prosody_node + gesture_node (+ the NAOqi bridge, + the simulated arm) with config/gesture.yaml.

    ros2 launch cospeech_ros gesture.launch.py robot:=nao controller:=joint_trajectory_controller
    ros2 launch cospeech_ros gesture.launch.py robot:=pepper output:=naoqi head:=false
    ros2 launch cospeech_ros gesture.launch.py use_sim_arm:=true namespace:=robot1
    ros2 launch cospeech_ros gesture.launch.py managed:=false     # no lifecycle_manager

The arguments are checked before any node starts (an unknown robot, a missing model or
parameters file, a boolean that is not one); a node that exits ends the whole launch.
prosody_node, gesture_node and speech_node are lifecycle nodes: lifecycle_manager configures and
activates them, and a transition that fails ends the launch with status 1 and the node's reason
(`ros2 lifecycle set /gesture_node deactivate` and the like work as on any managed node).
"""

from launch import LaunchDescription
from launch.actions import DeclareLaunchArgument, OpaqueFunction
from launch.substitutions import LaunchConfiguration
from launch_ros.actions import Node

from cospeech_ros.launch_description import (
    check_arguments,
    default_params_file,
    node_specs,
    parse_bool,
    stop_the_launch,
)

ARGUMENTS = {
    'robot': ('sim', 'robot config: sim, nao, pepper or a YAML file'),
    'controller': ('', 'controller name (empty = the robot config\'s)'),
    'model': ('', 'model bundle, or a shipped one: default, baseline (empty = default)'),
    'output': ('trajectory', 'trajectory (joint_trajectory_controller) or naoqi (naoqi_driver2\'s '
                             'joint_angles, through naoqi_bridge_node)'),
    'head': ('true', 'move the head joints too (false: a gaze system owns them)'),
    'use_sim_arm': ('false', 'also start the simulated arm (cospeech_ros_sim)'),
    'speech': ('false', 'also start speech_node: text on /say or the /skill/say action -> speech and '
                        'gestures in sync'),
    'live_view': ('false', 'also start live_view_node (cospeech_ros_sim): the robot in Foxglove '
                           'on ws://127.0.0.1:8765, for installs without RViz'),
    'audio_topic': ('robot_speech', 'the robot\'s own speech (prosody_node\'s audio_message type)'),
    'params': ('', 'parameters YAML (empty = the package\'s config/gesture.yaml)'),
    'namespace': ('', 'namespace of every node and topic (except /diagnostics)'),
    'use_sim_time': ('false', 'run on /clock (a replayed bag)'),
    'managed': ('true', 'lifecycle_manager brings the lifecycle nodes to active (false: each '
                        'activates itself at start)'),
}


def nodes(context):
    value = lambda name: LaunchConfiguration(name).perform(context)  # noqa: E731
    check_arguments(value('robot'), value('model'), value('params'),
                    parse_bool('use_sim_arm', value('use_sim_arm')),
                    parse_bool('live_view', value('live_view')))
    use_sim_time = parse_bool('use_sim_time', value('use_sim_time'))
    specs = node_specs(value('robot'), value('controller'), value('model'),
                       parse_bool('use_sim_arm', value('use_sim_arm')), value('audio_topic'),
                       value('output'), parse_bool('head', value('head')),
                       parse_bool('speech', value('speech')), parse_bool('live_view', value('live_view')),
                       parse_bool('managed', value('managed')))
    params = value('params') or str(default_params_file())
    return [Node(package=spec.package, executable=spec.executable, name=spec.executable,
                 namespace=value('namespace'),
                 parameters=[params, {k: v for k, v in spec.parameters.items() if v != ''},
                             {'use_sim_time': use_sim_time}],
                 remappings=list(spec.remappings), output='screen',
                 on_exit=stop_the_launch) for spec in specs]


def generate_launch_description():
    return LaunchDescription([DeclareLaunchArgument(name, default_value=default, description=text)
                              for name, (default, text) in ARGUMENTS.items()]
                             + [OpaqueFunction(function=nodes)])
