"""naoqi_bridge_node: gesture_node's trajectories to naoqi_driver2's joint_angles, for NAO and Pepper.

naoqi_driver2 moves joints only through `/joint_angles` (naoqi_bridge_msgs/JointAnglesWithSpeed),
which it hands to ALMotion.setAngles (non-blocking: each message retargets the joints at
`speed`, a fraction of each joint's maximum velocity); it consumes no JointTrajectory. This node
plays the trajectories it receives as joint_trajectory_controller would (retarget/playback.py,
the released jazzy/kilted rules, joined from the commanded state), samples them at `rate` Hz on
the ROS clock, passes the samples through the robot config's position, velocity and
acceleration limits (retarget/limits.py, as the trajectory path), and publishes each sample with
the speed fraction that reaches it in one period: the largest |step| / (period x hardware
maximum) over the joints, capped so that no joint is commanded beyond its enforced velocity.
Unchanged samples are not repeated. On shutdown (SIGINT, SIGTERM) it glides to rest itself,
under the same limits, one message per period, since no trajectory can reach it any more.
Its status is on /diagnostics once a second (name naoqi_bridge_node, hardware_id the robot):
trajectories accepted and rejected, the last rejection's reason, joint_angles messages sent and
non-finite targets held; WARN after a rejected trajectory until one is accepted and 5 s pass
without another rejection, else OK.

naoqi_bridge_msgs is not among the ROS 2 wheels: the node imports it when it starts and says
how to install it when it is missing.
"""

from __future__ import annotations

import time

import numpy as np
from diagnostic_msgs.msg import DiagnosticArray
from rclpy.node import Node
from rclpy.qos import QoSProfile, ReliabilityPolicy
from trajectory_msgs.msg import JointTrajectory

from cospeech_ros.nodes import parameters
from cospeech_ros.retarget.limits import RateLimiter
from cospeech_ros.retarget.playback import TrajectoryPlayback
from cospeech_ros.retarget.robot import RobotConfig
from cospeech_ros.ros.diagnostics import PERIOD_S, diagnostic_array, status_name
from cospeech_ros.ros.node_tools import OncePerCause, spin_node
from cospeech_ros.ros.stamps import to_seconds
from cospeech_ros.ros.trajectory import rejection_reason

RELIABLE = QoSProfile(depth=50, reliability=ReliabilityPolicy.RELIABLE)
MIN_SPEED = 0.01        # ALMotion ignores a zero fraction; a still joint asks for nothing anyway
GLIDE_LIMIT_S = 5.0     # the longest glide to rest on shutdown (launch escalates after 5 s)


def speed_fraction(step: np.ndarray, period: float, velocity: np.ndarray,
                   hardware_velocity: np.ndarray) -> float:
    """The setAngles speed that covers `step` (rad per joint) in `period` s.

    Capped at the enforced velocity limits, as fractions of the hardware maxima.
    """
    cap = float(np.min(velocity / hardware_velocity))
    need = float(np.max(np.abs(step) / (period * hardware_velocity))) if len(step) else 0.0
    return float(np.clip(need, MIN_SPEED, cap))


class NaoqiBridgeNode(Node):
    def __init__(self, **kwargs) -> None:
        super().__init__('naoqi_bridge_node', **kwargs)
        parameters.declare(self, 'naoqi_bridge_node')
        p = lambda name: self.get_parameter(name).value  # noqa: E731
        try:
            from naoqi_bridge_msgs.msg import JointAnglesWithSpeed
        except ImportError as err:
            raise ValueError('naoqi_bridge_msgs is not installed: `sudo apt install '
                             'ros-$ROS_DISTRO-naoqi-bridge-msgs` (or build ros-naoqi/'
                             'naoqi_bridge_msgs2 in your workspace)') from err
        self.message = JointAnglesWithSpeed
        self.full_robot = RobotConfig.load(p('robot'))
        self.robot = self.full_robot if p('head') else self.full_robot.without_head()
        controller = p('controller') or self.robot.controller
        self.period = 1.0 / p('rate')
        self.limits = self.robot.limits
        self.hardware_velocity = np.array([j.max_velocity for j in self.robot.joints])
        self.playback = TrajectoryPlayback(self.robot.rest)
        self.limiter = RateLimiter(self.limits, self.period, self.robot.rest)
        self.index = {name: i for i, name in enumerate(self.robot.joint_names)}
        self.once = OncePerCause(self.get_logger())
        self.sent_angles: np.ndarray | None = None
        self.messages = 0
        self.accepted = 0
        self.last_rejection = ''
        self.publisher = self.create_publisher(JointAnglesWithSpeed, 'joint_angles', RELIABLE)
        self.create_subscription(JointTrajectory, f'{controller}/joint_trajectory',
                                 self.on_trajectory, RELIABLE)
        self.create_timer(self.period, self.on_tick)
        self.diagnostics_pub = self.create_publisher(DiagnosticArray, '/diagnostics', 10)
        self.create_timer(PERIOD_S, self.publish_diagnostics)
        self.get_logger().info(f'{self.robot.name}: {self.robot.joint_names} from '
                               f'{controller}/joint_trajectory to {self.publisher.topic_name} '
                               f'at {p("rate"):g} Hz')

    def now(self) -> float:
        return self.get_clock().now().nanoseconds / 1e9

    def on_trajectory(self, msg: JointTrajectory) -> None:
        now = self.now()
        # any of the robot's joints; with head:=false the head's are dropped, not sent
        reason = rejection_reason(msg, self.full_robot.joint_names, now, allow_partial=True)
        if reason is not None:
            self.once.warn(reason, f'ignoring a trajectory: {reason}')
            self.last_rejection = reason
            return
        self.once.clear(*list(self.once.active))
        self.accepted += 1
        columns = [i for i, n in enumerate(msg.joint_names) if n in self.index]
        positions = np.tile(self.playback.sample(now), (len(msg.points), 1))
        positions[:, [self.index[msg.joint_names[i]] for i in columns]] = \
            np.array([p.positions for p in msg.points])[:, columns]
        stamp = to_seconds(msg.header.stamp)
        self.playback.replace(now, stamp if stamp else now,
                              np.array([to_seconds(p.time_from_start) for p in msg.points]), positions)

    def on_tick(self) -> None:
        before = self.limiter.position.copy()
        angles = self.limiter.step(self.playback.sample(self.now()))
        if self.sent_angles is not None and np.array_equal(angles, self.sent_angles):
            return
        self.send(angles, speed_fraction(angles - before, self.period, self.limits.velocity,
                                         self.hardware_velocity))

    def send(self, angles: np.ndarray, speed: float) -> None:
        msg = self.message(joint_names=self.robot.joint_names,
                           joint_angles=[float(a) for a in angles], speed=float(speed), relative=0)
        msg.header.stamp = self.get_clock().now().to_msg()
        self.publisher.publish(msg)
        self.sent_angles = angles.copy()
        self.messages += 1

    def publish_diagnostics(self) -> None:
        values = {'trajectories accepted': self.accepted,
                  'trajectories rejected': sum(self.once.counts.values()),
                  'last rejection': self.last_rejection or 'none',
                  'joint_angles sent': self.messages,
                  'non-finite targets held': self.limiter.nonfinite_targets}
        self.diagnostics_pub.publish(diagnostic_array(
            status_name(self), self.robot.name, self.once, frozenset(), values,
            self.get_clock().now().to_msg()))

    def shutdown(self) -> None:
        """Glide to rest under the same limits, a message per period, before the node goes.

        No trajectory can reach it any more. At most GLIDE_LIMIT_S, then the rest pose.
        """
        for _ in range(round(GLIDE_LIMIT_S / self.period)):
            if np.abs(self.limiter.position - self.robot.rest).max() <= 1e-4 and \
                    not np.any(self.limiter.velocity):
                break
            before = self.limiter.position.copy()
            angles = self.limiter.step(self.robot.rest)
            self.send(angles, speed_fraction(angles - before, self.period, self.limits.velocity,
                                             self.hardware_velocity))
            time.sleep(self.period)
        if self.sent_angles is None or not np.array_equal(self.sent_angles, self.robot.rest):
            self.send(self.robot.rest, float(np.min(self.limits.velocity / self.hardware_velocity)))


def main(args=None) -> None:
    spin_node(NaoqiBridgeNode, args, 'naoqi_bridge_node')


if __name__ == '__main__':
    main()
