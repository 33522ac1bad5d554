"""The ROS tests' own limit checker finds what it must: each case one violation the package's
controller rules forbid, built by hand from the robot's limits."""

from __future__ import annotations

import numpy as np
import pytest

pytest.importorskip('rclpy', reason='rclpy is not importable: run the tests through make test')

from builtin_interfaces.msg import Duration, Time
from limit_oracle import audit
from sensor_msgs.msg import JointState
from trajectory_msgs.msg import JointTrajectory, JointTrajectoryPoint

from cospeech_ros.retarget.robot import RobotConfig

ROBOT = RobotConfig.load('sim')
T0 = 1_800_000_000.0        # a time on the system clock, s


def message(times, positions, stamp: float = 0.0) -> JointTrajectory:
    msg = JointTrajectory(joint_names=list(ROBOT.joint_names))
    msg.header.stamp = Time(sec=int(stamp), nanosec=round((stamp % 1) * 1e9))
    for t, q in zip(times, positions):
        msg.points.append(JointTrajectoryPoint(positions=[float(v) for v in q], time_from_start=Duration(
            sec=int(t), nanosec=round((t % 1) * 1e9))))
    return msg


def at_rest(t: float) -> tuple[float, JointState]:
    return t, JointState(name=list(ROBOT.joint_names), position=ROBOT.rest.tolist())


def profile(peak_fraction: float, joint: int = 2, steps: int = 12, dt: float = 0.05):
    """A trapezoid on one joint (down from rest) up to `peak_fraction` of its velocity limit,
    accelerating at 80 % of its acceleration limit: points `dt` apart from rest."""
    v_max = ROBOT.limits.velocity[joint] * peak_fraction
    a = ROBOT.limits.acceleration[joint] * 0.8
    v, q, points = 0.0, ROBOT.rest.copy(), []
    for k in range(steps):
        v = min(v + a * dt, v_max) if k < steps // 2 else max(v - a * dt, 0.0)
        q = q.copy()
        q[joint] -= v * dt
        points.append(q)
    return [dt * (k + 1) for k in range(steps)], points


def test_a_smooth_trajectory_within_the_limits_passes():
    times, points = profile(0.9)
    oracle, error = audit(ROBOT, [(T0, message(times, points))], [at_rest(T0 - 0.1)])
    assert oracle.found == [] and oracle.refused == 0 and error == 0.0


def test_each_broken_rule_is_found():
    times, points = profile(0.9)
    fast = [q.copy() for q in points]
    fast[5][2] += 0.2                                   # 4 rad/s for 50 ms
    cases = {
        'segment': [(T0, message(times, fast))],
        'join': [(T0, message([0.05], [ROBOT.rest + np.eye(len(ROBOT.rest))[2] * 0.5]))],
        'refused': [(T0, message(times, points, stamp=T0 - 5.0))],
        'jump': [(T0, message(times, points)),              # its points due on arrival elsewhere
                 (T0 + 0.2, message(times, [q + np.eye(len(q))[3] * 0.3 for q in points], stamp=T0))],
        'acceleration': [(T0, message(times, points)),       # reversed at once mid-motion
                         (T0 + 0.3, message([0.05, 0.1], [points[4], points[3]]))],
        'outside': [(T0, message([0.5], [ROBOT.limits.upper + 0.01]))],
    }
    expected = {'segment': 'segment', 'join': 'the join', 'refused': 'refused', 'jump': 'jump',
                'acceleration': 'rad/s^2', 'outside': 'outside the position limits'}
    for case, trajectories in cases.items():
        oracle, _ = audit(ROBOT, trajectories, [at_rest(T0 - 0.1)])
        assert any(expected[case] in line for line in oracle.found), (case, oracle.found)


def test_the_measured_arm_off_its_command_is_measured():
    times, points = profile(0.9)
    lagging = JointState(name=list(ROBOT.joint_names), position=ROBOT.rest.tolist())
    _, error = audit(ROBOT, [(T0, message(times, points))], [at_rest(T0 - 0.1), (T0 + times[-1], lagging)])
    assert error == pytest.approx(ROBOT.rest[2] - points[-1][2])
