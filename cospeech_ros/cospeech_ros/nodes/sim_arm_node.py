"""sim_arm_node: a simulated upper body that behaves like joint_trajectory_controller.

It takes trajectory_msgs/JointTrajectory on /<controller>/joint_trajectory, accepts or rejects
it by the controller's rules (ros/trajectory.rejection_reason, and says why), honours
header.stamp (zero = now; before a future stamp it holds), interpolates linearly between
points (from the state at the start to the first one), replaces the running trajectory with a
new one, and moves its joints toward the trajectory under the robot config's velocity and
acceleration limits. It publishes
/joint_states and, on ~/status, what the tests and the demo read: trajectories accepted and
rejected, the last rejection reason, limit violations in what it was asked to do, and the
tracking error.
"""

from __future__ import annotations

import numpy as np
from diagnostic_msgs.msg import DiagnosticArray, DiagnosticStatus, KeyValue
from rclpy.node import Node
from sensor_msgs.msg import JointState
from trajectory_msgs.msg import JointTrajectory

from cospeech_ros.retarget.limits import RateLimiter
from cospeech_ros.retarget.robot import RobotConfig
from cospeech_ros.ros.node_tools import OncePerCause, float_param, plain_param, spin_node
from cospeech_ros.ros.stamps import to_seconds
from cospeech_ros.ros.trajectory import rejection_reason

VELOCITY_TOLERANCE = 1.02      # a requested segment may be 2 % over the limit (float noise)


class SimArmNode(Node):
    def __init__(self, **kwargs) -> None:
        super().__init__('sim_arm_node', **kwargs)
        self.declare_parameter('robot', 'sim', plain_param('robot config: sim, nao, pepper or a YAML file',
                                                          read_only=True))
        self.declare_parameter('controller', '', plain_param('controller name (empty = the robot '
                                                            "config's)", read_only=True))
        self.declare_parameter('rate', 100.0, float_param('control rate (Hz)', 10.0, 1000.0))
        self.declare_parameter('active', True, plain_param('accept trajectories (false: reject all, '
                                                          'like an inactive controller)'))
        self.robot = RobotConfig.load(self.get_parameter('robot').value)
        controller = self.get_parameter('controller').value or self.robot.controller
        self.dt = 1.0 / self.get_parameter('rate').value
        self.limiter = RateLimiter(self.robot.limits, self.dt, self.robot.rest)
        self.index = {name: i for i, name in enumerate(self.robot.joint_names)}
        self.once = OncePerCause(self.get_logger())
        self.trajectory = None          # (absolute times (P,), positions (P, n), start state)
        self.counts = {'accepted': 0, 'rejected': 0, 'limit_violations': 0}
        self.last_rejection = ''
        self.tracking_error_max = 0.0
        self.tracking_error = 0.0
        self._last_tick = self.now()
        self.create_subscription(JointTrajectory, f'/{controller}/joint_trajectory', self.on_trajectory, 10)
        self.state_pub = self.create_publisher(JointState, '/joint_states', 10)
        self.status_pub = self.create_publisher(DiagnosticArray, '~/status', 10)
        self.create_timer(self.dt, self.on_tick)
        self.create_timer(0.1, self.publish_status)

    def now(self) -> float:
        return self.get_clock().now().nanoseconds / 1e9

    def on_trajectory(self, msg: JointTrajectory) -> None:
        now = self.now()
        reason = 'the controller is not active' if not self.get_parameter('active').value else \
            rejection_reason(msg, self.robot.joint_names, now)
        if reason is not None:
            self.counts['rejected'] += 1
            self.last_rejection = reason
            self.once.warn(reason, f'rejected a trajectory: {reason}')
            return
        order = [self.index[name] for name in msg.joint_names]
        positions = np.zeros((len(msg.points), len(order)))
        positions[:, order] = np.array([p.positions for p in msg.points])
        stamp = to_seconds(msg.header.stamp)
        start = stamp if stamp else now
        times = start + np.array([to_seconds(p.time_from_start) for p in msg.points])
        self.counts['limit_violations'] += self._violations(times, positions, now)
        # Until its start time the controller holds; then it goes from where it is to point 0.
        self.trajectory = (times, positions, max(now, start), self.limiter.position.copy())
        self.counts['accepted'] += 1

    def _violations(self, times: np.ndarray, positions: np.ndarray, now: float) -> int:
        lim = self.robot.limits
        outside = int(np.sum((positions < lim.lower - 1e-9) | (positions > lim.upper + 1e-9)))
        path = np.vstack([self.limiter.position, positions])
        span = np.diff(np.concatenate([[now], times]))
        fast = np.abs(np.diff(path, axis=0)) / np.maximum(span, 1e-9)[:, None]
        # the first segment starts from wherever the arm is now: only later segments count
        return outside + int(np.sum(fast[1:] > lim.velocity * VELOCITY_TOLERANCE))

    def desired(self, times: np.ndarray) -> np.ndarray:
        """(k, n) positions the trajectory asks for at `times` (linear, held at both ends)."""
        if self.trajectory is None:
            return np.tile(self.limiter.position, (len(times), 1))
        knot_times, positions, start, start_state = self.trajectory
        knots_t = np.concatenate([[start], knot_times])
        knots_q = np.vstack([start_state, positions])
        t = np.clip(times, knots_t[0], knots_t[-1])
        i = np.clip(np.searchsorted(knots_t, t, side='right') - 1, 0, len(knots_t) - 2) \
            if len(knots_t) > 1 else np.zeros(len(t), dtype=int)
        if len(knots_t) == 1:
            return np.tile(knots_q[0], (len(t), 1))
        w = ((t - knots_t[i]) / np.maximum(knots_t[i + 1] - knots_t[i], 1e-12))[:, None]
        return knots_q[i] + w * (knots_q[i + 1] - knots_q[i])

    def on_tick(self) -> None:
        # Integrate in steps of dt up to now, so a late timer (a busy machine) does not slow
        # the simulated arm down in wall time: a real arm keeps moving while its driver process
        # waits for a CPU. (At most a second of steps: a process stopped longer jumps.)
        now = self.now()
        steps = int(np.clip(round((now - self._last_tick) / self.dt), 1, round(1.0 / self.dt)))
        targets = self.desired(now - self.dt * np.arange(steps - 1, -1, -1))
        for target in targets:
            actual = self.limiter.step(target)
        self._last_tick = now
        self.tracking_error = float(np.max(np.abs(targets[-1] - actual)))
        if self.trajectory is not None:
            self.tracking_error_max = max(self.tracking_error_max, self.tracking_error)
        state = JointState(name=self.robot.joint_names, position=actual.tolist(),
                           velocity=self.limiter.velocity.tolist())
        state.header.stamp = self.get_clock().now().to_msg()
        self.state_pub.publish(state)

    def publish_status(self) -> None:
        values = dict(self.counts, last_rejection=self.last_rejection,
                      tracking_error=round(self.tracking_error, 5),
                      tracking_error_max=round(self.tracking_error_max, 5))
        status = DiagnosticStatus(name='sim_arm_node', hardware_id=self.robot.name,
                                  level=DiagnosticStatus.OK if not self.counts['limit_violations']
                                  else DiagnosticStatus.WARN, message='ok',
                                  values=[KeyValue(key=k, value=str(v)) for k, v in values.items()])
        self.status_pub.publish(DiagnosticArray(status=[status]))


def main(args=None) -> None:
    spin_node(SimArmNode, args, 'sim_arm_node')


if __name__ == '__main__':
    main()
