"""sim_arm_node: a simulated upper body that behaves like the released joint_trajectory_controller.

It takes trajectory_msgs/JointTrajectory on <controller>/joint_trajectory, accepts or rejects it
by the controller's rules (ros/trajectory.rejection_reason, and says why), and plays it as the
jazzy and kilted controllers do (retarget/playback.py): a new message replaces the running one
on arrival, the controller moves from its state at arrival to the first point at header.stamp +
time_from_start (zero stamp = arrival), linearly between points; `semantics: master` keeps
master's allow_trajectory_replacement instead. Its joints follow the commanded path under the
robot config's velocity and acceleration limits. It publishes joint_states and its status on
/diagnostics (name sim_arm_node): trajectories accepted and rejected, the last rejection reason,
limit violations in what it was asked to do (every segment, the join from the state it was in
to a new trajectory's first point included) and the tracking error. With control_msgs installed
it also serves control_msgs/FollowJointTrajectory on <controller>/follow_joint_trajectory, with
the controller's result codes (SUCCESSFUL when played, a rejected goal when it would refuse the
trajectory, INVALID_GOAL when preempted).
"""

from __future__ import annotations

import numpy as np
from diagnostic_msgs.msg import DiagnosticArray, DiagnosticStatus, KeyValue
from rclpy.node import Node
from rclpy.task import Future
from sensor_msgs.msg import JointState
from trajectory_msgs.msg import JointTrajectory

from cospeech_ros.nodes import parameters
from cospeech_ros.retarget.limits import RateLimiter
from cospeech_ros.retarget.playback import TrajectoryPlayback
from cospeech_ros.retarget.robot import RobotConfig
from cospeech_ros.ros.diagnostics import PERIOD_S, status_name
from cospeech_ros.ros.node_tools import OncePerCause, spin_node
from cospeech_ros.ros.stamps import NS_PER_S, received_ns, to_seconds
from cospeech_ros.ros.trajectory import rejection_reason

VELOCITY_TOLERANCE = 1.02      # a requested segment may be 2 % over the limit (float noise)


class SimArmNode(Node):
    def __init__(self, **kwargs) -> None:
        super().__init__('sim_arm_node', **kwargs)
        parameters.declare(self, 'sim_arm_node')
        p = lambda name: self.get_parameter(name).value  # noqa: E731
        self.robot = RobotConfig.load(p('robot'))
        controller = p('controller') or self.robot.controller
        self.dt = 1.0 / p('rate')
        self.limiter = RateLimiter(self.robot.limits, self.dt, self.robot.rest)
        try:
            self.playback = TrajectoryPlayback(self.robot.rest, p('semantics'))
        except ValueError as err:
            raise ValueError(f'parameter semantics: {err}') from err
        self.from_desired = p('interpolate_from_desired_state')
        self.allow_partial = p('allow_partial_joints_goal')
        self.index = {name: i for i, name in enumerate(self.robot.joint_names)}
        self.once = OncePerCause(self.get_logger())
        self.active_trajectory = False
        self.counts = {'accepted': 0, 'rejected': 0, 'limit_violations': 0}
        self.last_rejection = ''
        self.tracking_error_max = 0.0
        self.tracking_error = 0.0
        self._last_tick = self.now()
        self.create_subscription(JointTrajectory, f'{controller}/joint_trajectory', self.on_trajectory, 10)
        self.state_pub = self.create_publisher(JointState, 'joint_states', 10)
        self.status_pub = self.create_publisher(DiagnosticArray, '/diagnostics', 10)
        self.goal = None                # (goal handle, future of (error_code, error_string))
        self._action_server(controller)
        self.create_timer(self.dt, self.on_tick)
        self.create_timer(PERIOD_S, self.publish_status)

    def _action_server(self, controller: str) -> None:
        """control_msgs/FollowJointTrajectory on <controller>/follow_joint_trajectory.

        As the controller offers it, when control_msgs is installed (it is not among the wheels).
        """
        try:
            from control_msgs.action import FollowJointTrajectory
            from rclpy.action import ActionServer, CancelResponse, GoalResponse
        except ImportError:
            self.get_logger().info('control_msgs is not installed, so no follow_joint_trajectory '
                                   'action (the topic works): `sudo apt install '
                                   'ros-$ROS_DISTRO-control-msgs` to serve it too')
            return
        self.result_type = FollowJointTrajectory.Result

        def on_goal(request):
            reason = self.refusal(request.trajectory)
            if reason is not None:
                self.reject(reason)
                return GoalResponse.REJECT
            return GoalResponse.ACCEPT

        ActionServer(self, FollowJointTrajectory, f'{controller}/follow_joint_trajectory',
                     execute_callback=self.execute_goal, goal_callback=on_goal,
                     cancel_callback=lambda _: CancelResponse.ACCEPT)

    async def execute_goal(self, goal_handle):
        self.end_goal(-1, 'preempted by a new goal')          # INVALID_GOAL, as the controller does
        future = Future()
        self.goal = (goal_handle, future)
        self.accept(goal_handle.request.trajectory)
        code, text = await future
        result = self.result_type(error_code=code, error_string=text)
        if goal_handle.is_cancel_requested:
            goal_handle.canceled()
        elif code == 0:
            goal_handle.succeed()
        else:
            goal_handle.abort()
        return result

    def end_goal(self, code: int, text: str) -> None:
        if self.goal is not None:
            _, future = self.goal
            self.goal = None
            if not future.done():
                future.set_result((code, text))

    def now(self) -> float:
        return self.get_clock().now().nanoseconds / 1e9

    def refusal(self, msg: JointTrajectory) -> str | None:
        if not self.get_parameter('active').value:
            return 'the controller is not active'
        return rejection_reason(msg, self.robot.joint_names, self.now(), self.allow_partial)

    def reject(self, reason: str) -> None:
        self.counts['rejected'] += 1
        self.last_rejection = reason
        self.once.warn(reason, f'rejected a trajectory: {reason}')

    def on_trajectory(self, msg: JointTrajectory, info) -> None:    # (two parameters: rclpy
        # then passes the MessageInfo with the receive time)
        reason = self.refusal(msg)
        if reason is not None:
            self.reject(reason)
            return
        self.end_goal(-1, 'preempted by a trajectory on the topic')
        self.accept(msg, self.arrival(info))

    def arrival(self, info) -> float:
        """When the message reached this process: the middleware's receive time.

        Not when this node's executor got round to the callback: a real controller takes a
        message at its next update (10 ms at 100 Hz), while on a loaded machine a simulator's own
        callback can come much later, and the join would be judged from a state the controller
        would have left.
        """
        if self.get_parameter('use_sim_time').value:
            info = None
        return received_ns(info, self.get_clock().now().nanoseconds) / NS_PER_S

    def accept(self, msg: JointTrajectory, now: float | None = None) -> None:
        now = self.now() if now is None else now
        # joints the message leaves out hold where they are commanded now (fill_partial_goal)
        positions = np.tile(self.playback.sample(now), (len(msg.points), 1))
        order = [self.index[name] for name in msg.joint_names]
        positions[:, order] = np.array([p.positions for p in msg.points])
        stamp = to_seconds(msg.header.stamp)
        times = np.array([to_seconds(p.time_from_start) for p in msg.points])
        join = self.playback.replace(now, stamp if stamp else now, times, positions,
                                     None if self.from_desired else self.limiter.position.copy())
        self.counts['limit_violations'] += self._violations(join, positions, np.diff(times))
        self.active_trajectory = True
        self.counts['accepted'] += 1

    def _violations(self, join, positions: np.ndarray, spans: np.ndarray) -> int:
        lim = self.robot.limits
        outside = int(np.sum((positions < lim.lower - 1e-9) | (positions > lim.upper + 1e-9)))
        bound = lim.velocity * VELOCITY_TOLERANCE
        fast_join = int(np.sum(join.speed() > bound))
        fast = np.abs(np.diff(positions, axis=0)) / np.maximum(spans, 1e-9)[:, None]
        if fast_join:
            self.once.warn('join', f'a trajectory\'s first point asks for up to '
                                   f'{join.speed().max():.2f} rad/s from the state the controller '
                                   f'was in (limit {lim.velocity.min():.2f} rad/s)')
        fast_segments = int(np.sum(fast > bound))
        if fast_segments:
            self.once.warn('segment', f'a trajectory asks for up to {(fast / lim.velocity).max():.2f} x '
                                      f'the velocity limit between its points')
        if outside:
            self.once.warn('outside', 'a trajectory has points outside the position limits')
        return outside + fast_join + fast_segments

    def on_tick(self) -> None:
        # Integrate in steps of dt up to now, so a late timer (a busy machine) does not slow
        # the simulated arm down in wall time: a real arm keeps moving while its driver process
        # waits for a CPU. (At most a second of steps: a process stopped longer jumps.)
        now = self.now()
        steps = int(np.clip(round((now - self._last_tick) / self.dt), 1, round(1.0 / self.dt)))
        targets = self.playback.sample(now - self.dt * np.arange(steps - 1, -1, -1))
        for target in targets:
            actual = self.limiter.step(target)
        self._last_tick = now
        if self.goal is not None:
            handle, _ = self.goal
            if handle.is_cancel_requested:
                # hold where it is commanded now, as the controller does on a cancel
                self.playback.replace(now, now, np.array([self.dt]), self.playback.sample(now)[None])
                self.end_goal(0, 'canceled')
            elif now >= self.playback.end_time:
                self.end_goal(0, '')
        self.tracking_error = float(np.max(np.abs(targets[-1] - actual)))
        if self.active_trajectory:
            self.tracking_error_max = max(self.tracking_error_max, self.tracking_error)
        state = JointState(name=self.robot.joint_names, position=actual.tolist(),
                           velocity=self.limiter.velocity.tolist())
        state.header.stamp = self.get_clock().now().to_msg()
        self.state_pub.publish(state)

    def publish_status(self) -> None:
        values = dict(self.counts, last_rejection=self.last_rejection,
                      tracking_error=round(self.tracking_error, 5),
                      tracking_error_max=round(self.tracking_error_max, 5))
        status = DiagnosticStatus(name=status_name(self), hardware_id=self.robot.name,
                                  level=DiagnosticStatus.OK if not self.counts['limit_violations']
                                  else DiagnosticStatus.WARN,
                                  message='ok' if not self.counts['limit_violations'] else
                                  'asked for motion beyond the limits',
                                  values=[KeyValue(key=k, value=str(v)) for k, v in values.items()])
        array = DiagnosticArray(status=[status])
        array.header.stamp = self.get_clock().now().to_msg()
        self.status_pub.publish(array)


def main(args=None) -> None:
    spin_node(SimArmNode, args, 'sim_arm_node')


if __name__ == '__main__':
    main()
