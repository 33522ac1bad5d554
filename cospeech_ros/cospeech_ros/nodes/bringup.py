"""cospeech-bringup: prosody_node + gesture_node (+ sim_arm_node) in one process.

The same nodes, YAML and overrides as launch/gesture.launch.py, for machines without
`ros2 launch` (e.g. the ROS 2 wheels from PyPI) and for the demo.
"""

from __future__ import annotations

import functools

from cospeech_ros.cli.common import fail, input_file, parser
from cospeech_ros.launch_description import check_arguments, default_params_file, node_specs

EXAMPLES = '''\
  cospeech-bringup                                # the nodes on the sim robot, speech on /robot_speech
  cospeech-bringup --sim-arm                      # + the simulated arm that plays the trajectories
  cospeech-bringup --sim-arm --speech             # + speech_node: ros2 topic pub /say std_msgs/String ...
  cospeech-bringup --sim-arm --live-view          # + the robot in Foxglove: ws://127.0.0.1:8765
  cospeech-bringup --robot nao --controller joint_trajectory_controller
  cospeech-bringup --params my.yaml --ros-args -r robot_speech:=/tts/audio   # ROS arguments after --ros-args
'''


# executable -> module:class
NODE_CLASSES = {'lifecycle_manager': 'cospeech_ros.nodes.lifecycle_manager:LifecycleManager',
                'prosody_node': 'cospeech_ros.nodes.prosody_node:ProsodyNode',
                'gesture_node': 'cospeech_ros.nodes.gesture_node:GestureNode',
                'naoqi_bridge_node': 'cospeech_ros.nodes.naoqi_bridge_node:NaoqiBridgeNode',
                'speech_node': 'cospeech_ros.nodes.speech_node:SpeechNode',
                'sim_arm_node': 'cospeech_ros_sim.sim_arm_node:SimArmNode',
                'live_view_node': 'cospeech_ros_sim.live_view_node:LiveViewNode'}


def node_class(executable: str):
    if executable not in NODE_CLASSES:
        raise ValueError(f'unknown node {executable}')
    import importlib

    module, name = NODE_CLASSES[executable].split(':')
    return getattr(importlib.import_module(module), name)


def ros_arguments(spec, params_file) -> list[str]:
    args = ['--ros-args', '--params-file', str(params_file)]
    for key, value in spec.parameters.items():
        if isinstance(value, list):
            args += ['-p', f'{key}:=[{", ".join(value)}]']
        elif value != '':
            args += ['-p', f'{key}:={value}']
    for src, dst in spec.remappings:
        args += ['-r', f'{src}:={dst}']
    return args


def node_factories(params_file=None, **options) -> list:
    """A constructor per configured node (call them after rclpy.init)."""
    params_file = params_file or default_params_file()
    return [functools.partial(node_class(spec.executable), cli_args=ros_arguments(spec, params_file))
            for spec in node_specs(**options)]


def build_nodes(params_file=None, **options):
    """The configured nodes, unmanaged and active, for a caller that spins them itself.

    rclpy must be initialised; TransitionError when a node cannot be configured or activated.
    """
    from cospeech_ros.ros.lifecycle import ManagedNode

    nodes = [factory() for factory in node_factories(params_file, managed=False, **options)]
    for node in nodes:
        if isinstance(node, ManagedNode):
            node.start()
    return nodes


def build_parser():
    p = parser('cospeech-bringup', __doc__, EXAMPLES)
    p.add_argument('--params', type=input_file,
                   help="parameters YAML (default: the package's config/gesture.yaml)")
    p.add_argument('--robot', default='sim', help='robot config: sim, nao, pepper or a YAML file')
    p.add_argument('--controller', default='',
                   help="controller name (default: the robot config's)")
    p.add_argument('--model', default='',
                   help='model bundle (.safetensors), or a shipped one: default (the stochastic '
                        'CGAN) or baseline (deterministic)')
    p.add_argument('--sim-arm', action='store_true', help='also run the simulated arm')
    p.add_argument('--speech', action='store_true',
                   help='also run speech_node (text on /say or the /skill/say action)')
    p.add_argument('--live-view', action='store_true',
                   help='also run live_view_node: the robot and the skeleton in Foxglove '
                        '(WebSocket on 127.0.0.1:8765), for installs without RViz')
    p.add_argument('--audio-topic', default='robot_speech',
                   help='the speech audio topic (cospeech_ros_msgs/AudioChunk)')
    p.add_argument('--unmanaged', action='store_true',
                   help='no lifecycle_manager: the lifecycle nodes configure and activate '
                        'themselves (autostart)')
    return p


def main(argv=None) -> None:
    args, ros_args = build_parser().parse_known_args(argv)
    try:
        check_arguments(args.robot, args.model, args.params or '', args.sim_arm, args.live_view)
    except ValueError as err:
        fail(str(err))
    from cospeech_ros.ros.node_tools import spin_nodes

    spin_nodes(node_factories(args.params, robot=args.robot, controller=args.controller,
                              model=args.model, use_sim_arm=args.sim_arm,
                              audio_topic=args.audio_topic, speech=args.speech,
                              live_view=args.live_view, managed=not args.unmanaged),
               ros_args, 'cospeech_bringup')


if __name__ == '__main__':
    main()
