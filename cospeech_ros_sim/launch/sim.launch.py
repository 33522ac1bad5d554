"""The pipeline with the simulated upper body, robot_state_publisher and RViz.

    ros2 launch cospeech_ros_sim sim.launch.py            # then stream the robot's speech to /robot_speech
    ros2 launch cospeech_ros_sim sim.launch.py rviz:=false
    ros2 launch cospeech_ros_sim sim.launch.py robot_state_publisher:=false rviz:=false

robot_state_publisher and rviz2 are checked before anything starts: when one is not installed
the launch says so and starts nothing (turn it off with its argument to run the rest).
"""

from launch import LaunchDescription
from launch.actions import DeclareLaunchArgument, IncludeLaunchDescription, OpaqueFunction
from launch.launch_description_sources import PythonLaunchDescriptionSource
from launch.substitutions import LaunchConfiguration
from launch_ros.actions import Node

from cospeech_ros.launch_description import (
    SIM_PACKAGE,
    installed,
    parse_bool,
    share_file,
    stop_the_launch,
)
from cospeech_ros.retarget.robot import RobotConfig
from cospeech_ros.retarget.urdf import urdf_for


def actions(context):
    value = lambda name: LaunchConfiguration(name).perform(context)  # noqa: E731
    # package -> the launch argument that turns it off
    optional = {'robot_state_publisher': 'robot_state_publisher', 'rviz2': 'rviz'}
    wanted = {package: parse_bool(arg, value(arg)) for package, arg in optional.items()}
    missing = [package for package, on in wanted.items() if on and not installed(package)]
    if missing:
        apt = ' '.join('ros-$ROS_DISTRO-' + m.replace('_', '-') for m in missing)
        off = ' '.join(f'{optional[m]}:=false' for m in missing)
        raise RuntimeError(f'{", ".join(missing)} not installed: install it (sudo apt install '
                           f'{apt}) or run without it ({off})')
    use_sim_time = parse_bool('use_sim_time', value('use_sim_time'))
    out = [IncludeLaunchDescription(
        PythonLaunchDescriptionSource(share_file('launch', 'gesture.launch.py')),
        launch_arguments={'use_sim_arm': 'true', 'robot': 'sim', 'model': value('model'),
                          'namespace': value('namespace'), 'live_view': value('live_view'),
                          'use_sim_time': str(use_sim_time).lower(),
                          'managed': value('managed')}.items())]
    if wanted['robot_state_publisher']:
        out.append(Node(package='robot_state_publisher', executable='robot_state_publisher',
                        namespace=value('namespace'),
                        parameters=[{'robot_description': urdf_for(RobotConfig.load('sim')),
                                     'use_sim_time': use_sim_time}],
                        on_exit=stop_the_launch))
    if wanted['rviz2']:
        # (closing RViz's window ends the launch too, as any node's exit does)
        out.append(Node(package='rviz2', executable='rviz2', namespace=value('namespace'),
                        arguments=['-d', share_file('config', 'cospeech.rviz', package=SIM_PACKAGE)],
                        on_exit=stop_the_launch))
    return out


def generate_launch_description():
    return LaunchDescription([
        DeclareLaunchArgument('rviz', default_value='true', description='start RViz'),
        DeclareLaunchArgument('robot_state_publisher', default_value='true',
                              description='start robot_state_publisher (the TF of the sim body)'),
        DeclareLaunchArgument('live_view', default_value='false',
                              description='also the robot in Foxglove (ws://127.0.0.1:8765)'),
        DeclareLaunchArgument('model', default_value='', description='model bundle'),
        DeclareLaunchArgument('namespace', default_value='', description='namespace of everything'),
        DeclareLaunchArgument('use_sim_time', default_value='false', description='run on /clock'),
        DeclareLaunchArgument('managed', default_value='true',
                              description='lifecycle_manager brings the lifecycle nodes to active '
                                          '(false: each activates itself at start)'),
        OpaqueFunction(function=actions),
    ])
