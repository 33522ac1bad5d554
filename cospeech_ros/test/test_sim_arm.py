"""sim_arm_node behaves like joint_trajectory_controller on its topic; the launch description
and the bringup agree with the shipped YAML."""

from __future__ import annotations

import os
import threading
import time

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

from cospeech_ros.launch_description import default_params_file, node_specs  # noqa: E402
from cospeech_ros.nodes.bringup import ros_arguments  # noqa: E402
from cospeech_ros.nodes.sim_arm_node import SimArmNode  # noqa: E402
from cospeech_ros.retarget.robot import RobotConfig  # noqa: E402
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
    deadline = time.monotonic() + 20
    while pub.get_subscription_count() == 0 and time.monotonic() < deadline:
        time.sleep(0.05)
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
    time.sleep(1.6)
    s = status(got)
    assert s['accepted'] == '1' and s['rejected'] == '2' and s['limit_violations'] == '0'
    assert 'in the past' in s['last_rejection']
    final = np.array(got['states'][-1].position)
    np.testing.assert_allclose(final, target, atol=1e-3)    # arrived and holds the last point
    assert float(s['tracking_error_max']) < 0.2
    # a future stamp is honoured: nothing moves before it
    future = test.get_clock().now().nanoseconds + 1_000_000_000
    back = make_trajectory(robot.joint_names, np.tile(robot.rest, (3, 1)), 0.1)
    back.header.stamp = Time(sec=future // 1_000_000_000, nanosec=future % 1_000_000_000)
    pub.publish(back)
    time.sleep(0.6)
    np.testing.assert_allclose(np.array(got['states'][-1].position)[2], 0.8, atol=0.05)
    time.sleep(1.5)
    np.testing.assert_allclose(np.array(got['states'][-1].position), robot.rest, atol=1e-3)


def test_a_request_beyond_the_limits_is_counted(arm):
    _, _, pub, got = arm
    robot = RobotConfig.load('sim')
    wild = np.tile(robot.rest, (3, 1))
    wild[1, 2] = 1.9
    wild[2, 2] = -1.9                                     # 3.8 rad in 50 ms
    pub.publish(make_trajectory(robot.joint_names, wild, 0.05))
    time.sleep(0.5)
    assert int(status(got)['limit_violations']) >= 1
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
