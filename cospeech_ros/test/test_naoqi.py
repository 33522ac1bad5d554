"""naoqi_bridge_node against the real naoqi_bridge_msgs/JointAnglesWithSpeed (built at test time
from its definition): a gesture reaches /joint_angles as naoqi_driver2 consumes it, within the
NAO's limits, arm joints only with head:=false, SIGINT mid-gesture glides the arm to rest, and
its status on /diagnostics counts what it took, refused and sent."""

from __future__ import annotations

import json
import os

import numpy as np
import pytest

pytest.importorskip('rclpy', reason='rclpy is not importable')

from diagnostic_msgs.msg import DiagnosticStatus
from interface_packages import build_interfaces
from ros_env import NodeProcess, isolated_ros_env, start_python, stop

from cospeech_ros.retarget.robot import RobotConfig

NAO_ARMS = RobotConfig.load('nao').without_head()

# Publishes a 2 s gesture (at the enforced velocity limit on one joint) as gesture_node would,
# after a trajectory the bridge must refuse, records /joint_angles and the bridge's statuses on
# /diagnostics, stops the bridge with SIGINT and prints what came, as JSON.
CLIENT = r'''
import json, os, signal, sys, time
import numpy as np, rclpy
from diagnostic_msgs.msg import DiagnosticArray
from naoqi_bridge_msgs.msg import JointAnglesWithSpeed
from trajectory_msgs.msg import JointTrajectory
from cospeech_ros.ros.diagnostics import status_values
from cospeech_ros.retarget.robot import RobotConfig
from cospeech_ros.ros.trajectory import make_trajectory
rclpy.init()
node = rclpy.create_node('naoqi_test')
got = []
node.create_subscription(JointAnglesWithSpeed, '/joint_angles', lambda m: got.append(
    (node.get_clock().now().nanoseconds / 1e9, list(m.joint_names), list(m.joint_angles), m.speed,
     m.relative)), 100)
statuses = []
def on_status(msg):
    for status in msg.status:
        if status.name == 'naoqi_bridge_node':
            statuses.append((ord(status.level), status.message, status_values(msg, status.name)))
node.create_subscription(DiagnosticArray, '/diagnostics', on_status, 50)
pub = node.create_publisher(JointTrajectory, '/joint_trajectory_controller/joint_trajectory', 10)
robot = RobotConfig.load('nao')
deadline = time.monotonic() + 30
while not pub.get_subscription_count() or not node.count_publishers('/joint_angles'):
    rclpy.spin_once(node, timeout_sec=0.1)
    assert time.monotonic() < deadline, 'no bridge'
time.sleep(0.5)
pub.publish(make_trajectory(['NoSuchJoint'], np.zeros((2, 1)), 0.05))          # refused
while not any(s[2]['trajectories rejected'] == '1' for s in statuses):
    rclpy.spin_once(node, timeout_sec=0.1)
    assert time.monotonic() < deadline, 'no status counting the refused trajectory'
t = np.arange(1, 41) * 0.05
positions = np.tile(robot.rest, (len(t), 1))
i = robot.joint_names.index('LShoulderPitch')
amplitude = 0.5
positions[:, i] = robot.rest[i] - amplitude * np.sin(np.pi * t / 2.0)      # up and back, 2 s
head = robot.joint_names.index('HeadYaw')
positions[:, head] = 0.3                                                   # must not reach NAOqi
pub.publish(make_trajectory(robot.joint_names, positions, 0.05))
end = time.monotonic() + 1.0          # stop it mid-gesture, the shoulder near its peak
while time.monotonic() < end or not any(s[2]['trajectories accepted'] == '1' for s in statuses):
    rclpy.spin_once(node, timeout_sec=0.05)
    assert time.monotonic() < deadline, 'no status counting the gesture'
os.kill(int(sys.argv[1]), signal.SIGINT)
end = time.monotonic() + 3.0
while time.monotonic() < end:
    rclpy.spin_once(node, timeout_sec=0.05)
print(json.dumps({'got': got, 'statuses': statuses}))
'''


@pytest.fixture(scope='module')
def naoqi_env(tmp_path_factory):
    workspace = tmp_path_factory.mktemp('naoqi_ws')
    return build_interfaces(workspace, 'naoqi_bridge_msgs', ('std_msgs',))


def test_the_bridge_streams_joint_angles_within_the_limits_and_rests_on_sigint(naoqi_env, tmp_path):
    env = {**os.environ, **isolated_ros_env(tmp_path), **naoqi_env}
    bridge = NodeProcess('naoqi_bridge_node', env, tmp_path, ('-p', 'robot:=nao', '-p', 'head:=false'))
    client = start_python(CLIENT.replace('sys.argv[1]', str(bridge.proc.pid)), env)
    try:
        out, err = client.communicate(timeout=90)
    finally:
        stop(client)
    assert client.returncode == 0, err[-3000:]
    bridge.proc.wait(10)
    assert bridge.proc.returncode == 0, bridge.output()[-3000:]
    assert 'Traceback' not in bridge.output()
    result = json.loads(out.strip().splitlines()[-1])
    got = result['got']
    assert len(got) > 20
    lim = NAO_ARMS.limits
    hardware = np.array([j.max_velocity for j in NAO_ARMS.joints])
    cap = float(np.min(lim.velocity / hardware))
    angles = np.array([g[2] for g in got])
    for _, names, _, speed, relative in got:
        assert names == NAO_ARMS.joint_names            # head:=false: no Head* joint, ever
        assert relative == 0 and 0 < speed <= cap + 1e-6
    assert np.all(angles >= lim.lower - 1e-6) and np.all(angles <= lim.upper + 1e-6)
    # successive commands are at most the velocity limit apart (at 20 Hz)
    assert np.all(np.abs(np.diff(angles, axis=0)) <= lim.velocity * 0.05 + 1e-5)
    shoulder = NAO_ARMS.joint_names.index('LShoulderPitch')
    assert angles[:, shoulder].min() < NAO_ARMS.rest[shoulder] - 0.3               # it followed
    # each message's speed reaches its angles from the previous ones within one period
    for (_, _, _, speed, _), step in zip(got[1:-1], np.diff(angles[:-1], axis=0)):
        assert np.all(np.abs(step) <= speed * hardware * 0.05 + 1e-5)
    # SIGINT mid-gesture: it glides to rest under the same bounds (checked above for every
    # message) and its last message is the rest pose
    assert np.abs(angles[:, shoulder] - NAO_ARMS.rest[shoulder]).max() > 0.2
    np.testing.assert_allclose(got[-1][2], NAO_ARMS.rest, atol=1e-6)
    # /diagnostics: WARN while the refused trajectory's cause is fresh, with its reason; then the
    # gesture counted, the messages sent counted
    levels = {level for level, _, _ in result['statuses']}
    refused = next(s for s in result['statuses'] if s[2]['trajectories rejected'] == '1')
    assert refused[0] == ord(DiagnosticStatus.WARN)
    assert 'NoSuchJoint' in refused[1] and 'NoSuchJoint' in refused[2]['last rejection']
    last = result['statuses'][-1][2]
    assert last['trajectories accepted'] == '1' and last['trajectories rejected'] == '1'
    assert int(last['joint_angles sent']) > 0 and last['non-finite targets held'] == '0'
    assert levels <= {ord(DiagnosticStatus.OK), ord(DiagnosticStatus.WARN)}


def test_the_bridge_says_how_to_install_naoqi_bridge_msgs_when_it_is_missing(tmp_path):
    env = dict(os.environ, **isolated_ros_env(tmp_path))
    bridge = NodeProcess('naoqi_bridge_node', env, tmp_path, ('-p', 'robot:=nao'))
    bridge.proc.wait(60)
    assert bridge.proc.returncode == 1
    assert 'naoqi_bridge_msgs is not installed' in bridge.output()
