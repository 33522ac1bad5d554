"""The pipeline with the simulated upper body, robot_state_publisher and RViz.

    ros2 launch cospeech_ros sim.launch.py            # then stream audio to /audio
    ros2 launch cospeech_ros sim.launch.py rviz:=false
"""

from launch import LaunchDescription
from launch.actions import DeclareLaunchArgument, IncludeLaunchDescription
from launch.conditions import IfCondition
from launch.launch_description_sources import PythonLaunchDescriptionSource
from launch.substitutions import LaunchConfiguration, PathJoinSubstitution
from launch_ros.actions import Node
from launch_ros.substitutions import FindPackageShare

from cospeech_ros.launch_description import PACKAGE
from cospeech_ros.retarget.robot import RobotConfig
from cospeech_ros.retarget.urdf import urdf_for


def generate_launch_description():
    share = FindPackageShare(PACKAGE)
    return LaunchDescription([
        DeclareLaunchArgument('rviz', default_value='true', description='start RViz'),
        DeclareLaunchArgument('model', default_value='', description='model bundle'),
        IncludeLaunchDescription(
            PythonLaunchDescriptionSource(PathJoinSubstitution([share, 'launch', 'gesture.launch.py'])),
            launch_arguments={'use_sim_arm': 'true', 'robot': 'sim',
                              'model': LaunchConfiguration('model')}.items()),
        Node(package='robot_state_publisher', executable='robot_state_publisher',
             parameters=[{'robot_description': urdf_for(RobotConfig.load('sim'))}]),
        Node(package='rviz2', executable='rviz2', condition=IfCondition(LaunchConfiguration('rviz')),
             arguments=['-d', PathJoinSubstitution([share, 'config', 'cospeech.rviz'])]),
    ])
