"""ros/watch.PipelineWatch judges a trajectory by when it reached the process, not by when the
process's executor got round to it; stamps.received_ns falls back to now where rmw cannot say."""

from __future__ import annotations

import os
import time

import numpy as np
import pytest

rclpy = pytest.importorskip('rclpy', reason='rclpy is not importable: run the tests through make test')

from builtin_interfaces.msg import Time  # noqa: E402
from ros_env import isolated_ros_env  # noqa: E402
from trajectory_msgs.msg import JointTrajectory  # noqa: E402
from waiting import wait_until  # noqa: E402

from cospeech_ros.retarget.robot import RobotConfig  # noqa: E402
from cospeech_ros.ros.stamps import NS_PER_S, received_ns, time_msg  # noqa: E402
from cospeech_ros.ros.trajectory import make_trajectory  # noqa: E402
from cospeech_ros.ros.watch import PipelineWatch, verdict  # noqa: E402

NOW = 1_800_000_000 * NS_PER_S


@pytest.mark.parametrize('received, expected', [
    (NOW - 3 * NS_PER_S, NOW - 3 * NS_PER_S),     # a callback that ran 3 s late
    (0, NOW),                                     # rmw gave no receive time
    (12 * NS_PER_S, NOW),                         # a receive time on another clock
    (NOW + NS_PER_S, NOW),                        # after now: not the system clock
])
def test_received_ns_trusts_the_middleware_only_on_the_system_clock(received, expected):
    assert received_ns({'received_timestamp': received}, NOW) == expected
    assert received_ns(None, NOW) == NOW


@pytest.fixture
def watch_node(tmp_path):
    saved = dict(os.environ)
    os.environ.update(isolated_ros_env(tmp_path))
    rclpy.init()
    node = rclpy.create_node('watch_test')
    yield node
    node.destroy_node()
    rclpy.try_shutdown()
    os.environ.clear()
    os.environ.update(saved)


def test_a_trajectory_the_watcher_takes_late_is_not_counted_expired(watch_node):
    robot = RobotConfig.load('sim')
    watch = PipelineWatch(watch_node, robot)
    pub = watch_node.create_publisher(JointTrajectory, f'/{robot.controller}/joint_trajectory', 10)
    wait_until(pub.get_subscription_count, 20, 'the watcher subscribed to the trajectory topic')
    now = watch_node.get_clock().now().nanoseconds
    on_time = make_trajectory(robot.joint_names, np.tile(robot.rest, (5, 1)), 0.1)   # 0.5 s
    on_time.header.stamp = time_msg(now)
    expired = make_trajectory(robot.joint_names, np.tile(robot.rest, (2, 1)), 0.1)
    expired.header.stamp = Time(sec=1)                                               # long past
    pub.publish(on_time)
    pub.publish(expired)
    time.sleep(1.5)     # the executor is busy elsewhere until the first has ended on its own clock
    deadline = time.monotonic() + 20
    while watch.summary()['trajectories_seen'] < 2 and time.monotonic() < deadline:
        rclpy.spin_once(watch_node, timeout_sec=0.1)
    summary = watch.summary()
    assert summary['trajectories_seen'] == 2
    assert summary['expired_trajectories'] == 1 and summary['limit_violations'] == 0
    ok, line = verdict(summary)
    assert not ok and '1 trajectories refused by the controller' in line
