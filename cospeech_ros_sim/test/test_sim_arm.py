"""sim_arm_node behaves like joint_trajectory_controller on its topic; the launch description
and the bringup agree with the shipped YAML."""

from __future__ import annotations

import os
import threading

import numpy as np
import pytest
import yaml

rclpy = pytest.importorskip('rclpy', reason='rclpy is not importable: run the tests through make test')

from builtin_interfaces.msg import Time  # noqa: E402
from cospeech_ros_sim.sim_arm_node import SimArmNode  # noqa: E402
from diagnostic_msgs.msg import DiagnosticArray  # noqa: E402
from rclpy.executors import SingleThreadedExecutor  # noqa: E402
from ros_env import isolated_ros_env  # noqa: E402
from sensor_msgs.msg import JointState  # noqa: E402
from trajectory_msgs.msg import JointTrajectory  # noqa: E402
from waiting import wait_until  # noqa: E402

from cospeech_ros.launch_description import (  # noqa: E402
    check_arguments,
    default_params_file,
    node_specs,
    parse_bool,
)
from cospeech_ros.nodes.bringup import ros_arguments  # noqa: E402
from cospeech_ros.retarget.robot import RobotConfig  # noqa: E402
from cospeech_ros.ros.diagnostics import status_values  # noqa: E402
from cospeech_ros.ros.stamps import time_msg, to_ns  # noqa: E402
from cospeech_ros.ros.trajectory import make_trajectory  # noqa: E402
from cospeech_ros.speech.playout import SPEECH_LATENCY  # noqa: E402


@pytest.fixture
def arm(tmp_path):
    saved = dict(os.environ)
    os.environ.update(isolated_ros_env(tmp_path))
    rclpy.init()
    node = SimArmNode()
    test = rclpy.create_node('arm_test')
    got = {'status': [], 'states': []}
    test.create_subscription(DiagnosticArray, '/diagnostics', got['status'].append, 10)
    test.create_subscription(JointState, '/joint_states', got['states'].append, 100)
    pub = test.create_publisher(JointTrajectory, '/upper_body_controller/joint_trajectory', 10)
    executor = SingleThreadedExecutor()
    executor.add_node(node)
    executor.add_node(test)
    thread = threading.Thread(target=executor.spin, daemon=True)
    thread.start()
    wait_until(pub.get_subscription_count, 20, 'sim_arm_node subscribed to the trajectory topic')
    yield node, test, pub, got
    executor.shutdown()
    node.destroy_node()
    test.destroy_node()
    rclpy.try_shutdown()
    os.environ.clear()
    os.environ.update(saved)


def status(got):
    return status_values(got['status'][-1], 'sim_arm_node')


def test_accepts_follows_and_rejects_like_the_controller(arm):
    _, test, pub, got = arm
    robot = RobotConfig.load('sim')
    target = robot.rest.copy()
    target[2] = 0.8                                      # left shoulder pitch up
    pub.publish(make_trajectory(robot.joint_names, np.linspace(robot.rest, target, 10), 0.1))
    bad = make_trajectory(robot.joint_names[:3], np.zeros((2, 3)), 0.1)
    pub.publish(bad)
    late = make_trajectory(robot.joint_names, np.tile(robot.rest, (2, 1)), 0.1)
    late.header.stamp = Time(sec=1)                      # long past
    pub.publish(late)
    # the first trajectory lasts 1 s; a status after it counts all three messages
    wait_until(lambda: got['states'] and np.abs(np.array(got['states'][-1].position) - target).max() < 1e-3,
               10, 'the arm at the first trajectory\'s last point')
    arrived = len(got['status'])
    wait_until(lambda: len(got['status']) > arrived, 10, 'a status after the motion')
    s = status(got)
    assert s['accepted'] == '1' and s['rejected'] == '2' and s['limit_violations'] == '0'
    assert 'in the past' in s['last_rejection']
    assert float(s['tracking_error_max']) < 0.2
    # a future stamp, as the released (jazzy/kilted) controller plays it: moving from arrival,
    # reaching the first point at stamp + its time_from_start (no hold before the stamp)
    arrival = test.get_clock().now().nanoseconds
    future = arrival + 1_000_000_000
    back = make_trajectory(robot.joint_names, np.tile(robot.rest, (3, 1)), 0.1)
    back.header.stamp = time_msg(future)
    pub.publish(back)
    wait_until(lambda: to_ns(got['states'][-1].header.stamp) > future + 500_000_000, 10,
               'joint states past the stamp')
    # no hold: by the stamp the arm has gone most of the way from 0.8 toward rest (it reaches
    # rest at stamp + 0.1 s, on a straight segment from arrival: 90 % of 0.65 rad at the stamp)
    before = [st.position[2] for st in got['states'] if to_ns(st.header.stamp) < future]
    assert before and before[-1] - 0.8 > 0.3, before[-5:]
    wait_until(lambda: np.abs(np.array(got['states'][-1].position) - robot.rest).max() < 1e-3, 10,
               'the arm back at rest after the stamped trajectory')


def test_a_rushed_join_is_counted(arm):
    # the first point 1 rad away from the arm, due in 0.1 s: the segment the controller
    # plays from its state to that point is 10 rad/s (the counter skipped it before)
    _, _, pub, got = arm
    robot = RobotConfig.load('sim')
    wait_until(lambda: got['status'] and got['states'], 10, 'a status and joint states')
    before = int(status(got)['limit_violations'])
    far = np.tile(robot.rest, (2, 1))
    far[:, 2] = robot.rest[2] - 1.0                 # inside the position limits
    pub.publish(make_trajectory(robot.joint_names, far, 0.1))
    wait_until(lambda: int(status(got)['limit_violations']) > before, 10, 'the rushed join counted')
    assert int(status(got)['limit_violations']) == before + 1     # the join only: one joint
    # back to rest slowly
    slow = np.linspace(far[-1], robot.rest, 40)
    pub.publish(make_trajectory(robot.joint_names, slow, 0.1, first=1.0))


def test_a_request_beyond_the_limits_is_counted(arm):
    _, _, pub, got = arm
    robot = RobotConfig.load('sim')
    wild = np.tile(robot.rest, (3, 1))
    wild[1, 2] = 1.9
    wild[2, 2] = -1.9                                     # 3.8 rad in 50 ms
    pub.publish(make_trajectory(robot.joint_names, wild, 0.05))
    wait_until(lambda: got['status'] and int(status(got)['limit_violations']) >= 1, 10,
               'the violation counted')
    position = np.array(got['states'][-1].position)
    assert np.all(position >= robot.limits.lower - 1e-9) and np.all(position <= robot.limits.upper + 1e-9)


def test_launch_description_matches_the_yaml():
    config = yaml.safe_load(default_params_file().read_text())
    specs = node_specs(use_sim_arm=True, output='naoqi', speech=True, live_view=True)
    assert [s.executable for s in specs] == ['prosody_node', 'gesture_node', 'naoqi_bridge_node',
                                             'speech_node', 'sim_arm_node', 'live_view_node',
                                             'lifecycle_manager']
    assert specs[-1].parameters['node_names'] == ['prosody_node', 'gesture_node', 'speech_node']
    unmanaged = node_specs(speech=True, managed=False)
    assert [s.parameters.get('autostart') for s in unmanaged] == [True, True, True]
    assert specs[1].parameters['latency'] == SPEECH_LATENCY     # speech_node's sound waits as long
    assert set(config) == {s.executable for s in specs}
    for spec in specs + unmanaged:
        for key in spec.parameters:
            assert key in config[spec.executable]['ros__parameters'], (spec.executable, key)
    args = ros_arguments(node_specs(robot='nao', model='m.safetensors')[1], 'p.yaml')
    assert args[:3] == ['--ros-args', '--params-file', 'p.yaml']
    assert 'robot:=nao' in args and 'model:=m.safetensors' in args


@pytest.mark.parametrize(('text', 'value'), [('true', True), ('True', True), ('1', True), ('yes', True),
                                             ('on', True), ('false', False), ('0', False), ('No', False)])
def test_launch_booleans_accept_the_usual_spellings(text, value):
    assert parse_bool('use_sim_arm', text) is value


def test_launch_refuses_what_would_leave_it_half_up(tmp_path):
    with pytest.raises(ValueError, match='is not a boolean'):
        parse_bool('use_sim_arm', 'yse')
    with pytest.raises(ValueError, match="robot config 'nonexistent' not found"):
        check_arguments('nonexistent', '', '')
    with pytest.raises(ValueError, match=r'params:=.*no such file'):
        check_arguments('sim', '', str(tmp_path / 'nonexistent.yaml'))
    with pytest.raises(ValueError, match=r'model:=.*no such file'):
        check_arguments('sim', str(tmp_path / 'm.safetensors'), '')
    with pytest.raises(ValueError, match='output'):
        node_specs(output='joint_angles')


def test_the_controller_example_is_the_sim_body_with_the_streaming_settings():
    config = yaml.safe_load((default_params_file().parent / 'controllers.yaml').read_text())
    robot = RobotConfig.load('sim')
    controller = config[robot.controller]['ros__parameters']
    assert controller['type'] == 'joint_trajectory_controller/JointTrajectoryController'
    assert controller['joints'] == robot.joint_names
    assert controller['command_interfaces'] == ['position']
    assert controller['interpolate_from_desired_state'] is True
    assert controller['allow_nonzero_velocity_at_trajectory_end'] is False
    # sim_arm_node's defaults are what this file sets
    sim = yaml.safe_load(default_params_file().read_text())['sim_arm_node']['ros__parameters']
    assert sim['interpolate_from_desired_state'] == controller['interpolate_from_desired_state']
    assert sim['allow_partial_joints_goal'] == controller['allow_partial_joints_goal']


def test_sim_arm_node_and_live_view_node_declare_their_tables(tmp_path):
    from cospeech_ros_sim.live_view_node import LiveViewNode
    from declared_parameters import assert_declares_its_table, rclpy_in

    with rclpy_in(tmp_path):
        for node in (SimArmNode(), LiveViewNode(cli_args=['--ros-args', '-p', 'port:=0'])):
            assert_declares_its_table(node)
            node.destroy_node()
