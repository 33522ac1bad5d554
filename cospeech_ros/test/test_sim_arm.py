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
from diagnostic_msgs.msg import DiagnosticArray  # noqa: E402
from rclpy.executors import SingleThreadedExecutor  # noqa: E402
from ros_env import isolated_ros_env  # noqa: E402
from sensor_msgs.msg import JointState  # noqa: E402
from trajectory_msgs.msg import JointTrajectory  # noqa: E402
from waiting import wait_until  # noqa: E402

from cospeech_ros.launch_description import default_params_file, node_specs  # noqa: E402
from cospeech_ros.nodes.bringup import ros_arguments  # noqa: E402
from cospeech_ros.nodes.sim_arm_node import SimArmNode  # noqa: E402
from cospeech_ros.retarget.robot import RobotConfig  # noqa: E402
from cospeech_ros.ros.stamps import time_msg, to_ns  # noqa: E402
from cospeech_ros.ros.trajectory import make_trajectory  # noqa: E402


@pytest.fixture
def arm(tmp_path):
    saved = dict(os.environ)
    os.environ.update(isolated_ros_env(tmp_path))
    rclpy.init()
    node = SimArmNode()
    test = rclpy.create_node('arm_test')
    got = {'status': [], 'states': []}
    test.create_subscription(DiagnosticArray, '/sim_arm_node/status', got['status'].append, 10)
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
    return {kv.key: kv.value for kv in got['status'][-1].status[0].values}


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
    # a future stamp is honoured: nothing moves before it
    future = test.get_clock().now().nanoseconds + 1_000_000_000
    back = make_trajectory(robot.joint_names, np.tile(robot.rest, (3, 1)), 0.1)
    back.header.stamp = time_msg(future)
    pub.publish(back)
    # judged on the joint states' own stamps: every state before the stamp still at 0.8
    wait_until(lambda: to_ns(got['states'][-1].header.stamp) > future + 1_000_000_000, 10,
               'joint states a second past the stamp')
    before = [s.position[2] for s in got['states'] if to_ns(s.header.stamp) < future - 50_000_000]
    np.testing.assert_allclose(before[-5:], 0.8, atol=0.05)
    wait_until(lambda: np.abs(np.array(got['states'][-1].position) - robot.rest).max() < 1e-3, 10,
               'the arm back at rest after the stamped trajectory')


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
    specs = node_specs(use_sim_arm=True)
    assert [s.executable for s in specs] == ['prosody_node', 'gesture_node', 'sim_arm_node']
    assert set(config) == {s.executable for s in specs}
    for spec in specs:
        for key in spec.parameters:
            assert key in config[spec.executable]['ros__parameters'], (spec.executable, key)
    args = ros_arguments(node_specs(robot='nao', model='m.safetensors')[1], 'p.yaml')
    assert args[:3] == ['--ros-args', '--params-file', 'p.yaml']
    assert 'robot:=nao' in args and 'model:=m.safetensors' in args
