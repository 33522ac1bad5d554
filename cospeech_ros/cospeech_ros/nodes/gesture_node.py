"""gesture_node: Prosody in, joint trajectories, skeleton and markers out.

The node converts messages; what it decides lives in streaming/session.py (GestureSession):
the generator on a sliding window every hop, retargeting under the robot's position, velocity
and acceleration limits, the glide to and from rest (without voice for `rest_after` seconds, or
muted on ~/enable), and whole utterances from the ~/generate_gesture service. Each hop goes out
as a short trajectory that joint_trajectory_controller accepts (checked with
ros/trajectory.rejection_reason before it leaves). With `latency` > 0 the motion of audio stamped t
plays at t + latency, published on ~/latency for a speech node to delay its sound by as much;
~/stop ends an utterance at once (barge-in). Every clock is the node's ROS clock, so
`use_sim_time` replays work. Topics are relative: a namespace moves all of them, except
/diagnostics, which the diagnostic aggregator reads at the root.

A managed node (ros/lifecycle.py): configure loads the model and the robot config and creates
the publishers (a missing or broken model fails it, with the reason); activate subscribes and
offers the service; deactivate glides the arm to rest within the limits, in one trajectory, and
stops; reactivating plans from where the controller is. ~/enable mutes the gestures while active
(the arm goes to rest and stays there) without a transition.
"""

from __future__ import annotations

import time
from collections import deque

import numpy as np
from rclpy.callback_groups import ReentrantCallbackGroup
from rclpy.qos import QoSProfile, ReliabilityPolicy
from sensor_msgs.msg import JointState
from std_msgs.msg import Bool, Float64, Header
from threadpoolctl import threadpool_limits
from trajectory_msgs.msg import JointTrajectory
from visualization_msgs.msg import MarkerArray

from cospeech_ros.features.audio import Audio, AudioFormatError
from cospeech_ros.features.prosody import ProsodyError, extract_prosody
from cospeech_ros.model.generate import chunk_frames_for, generate_poses, load_model, pause_frames_for
from cospeech_ros.motion.skeleton import to_rep103_metres
from cospeech_ros.retarget.robot import RobotConfig
from cospeech_ros.ros.audio import decode_chunk
from cospeech_ros.ros.lifecycle import ManagedNode
from cospeech_ros.ros.markers import skeleton_frame, skeleton_markers
from cospeech_ros.ros.node_tools import LATENCY_QOS, spin_node
from cospeech_ros.ros.stamps import time_msg, to_ns
from cospeech_ros.ros.trajectory import make_trajectory, rejection_reason
from cospeech_ros.streaming.arm import Hop
from cospeech_ros.streaming.gesture_stream import StreamSettings
from cospeech_ros.streaming.session import TICK_FRAMES, UNTIL_RELEASED, GestureSession, SessionSettings
from cospeech_ros.timebase import FRAME_NS, FRAME_PERIOD
from cospeech_ros_msgs.msg import Prosody, SkeletonFrame
from cospeech_ros_msgs.srv import GenerateGesture

# (Prosody: 10 s of frames queue while the node is held up, as prosody_node's publisher keeps)
RELIABLE = QoSProfile(depth=200, reliability=ReliabilityPolicy.RELIABLE)
# causes that mean the robot does not move as it should (ERROR); the others (bad input; 'late',
# motion some ms behind its sound) are WARN
ERRORS = frozenset({'slow', 'desync', 'invalid', 'nonfinite'})
# control_msgs/action/FollowJointTrajectory's result codes
ERROR_CODES = {0: 'SUCCESSFUL', -1: 'INVALID_GOAL', -2: 'INVALID_JOINTS', -3: 'OLD_HEADER_TIMESTAMP',
               -4: 'PATH_TOLERANCE_VIOLATED', -5: 'GOAL_TOLERANCE_VIOLATED'}


class GestureNode(ManagedNode):
    def __init__(self, **kwargs) -> None:
        super().__init__('gesture_node', **kwargs)
        self.session: GestureSession | None = None
        self.action_client = None
        # A callback group of its own: with utterance_output:=action the service waits (awaits)
        # for the controller's result, and in the node's default (mutually exclusive) group that
        # wait would hold back the stream, the timers and the action client's own responses.
        self.utterances = ReentrantCallbackGroup()
        self.add_post_set_parameters_callback(self._on_parameters)

    # -- lifecycle -----------------------------------------------------------------------------
    def configure(self) -> None:
        p = lambda name: self.get_parameter(name).value  # noqa: E731
        # One BLAS thread: the generator's matrices are tiny (about 1 ms a window), and BLAS
        # worker threads spinning beside the executor starve the other callbacks on a small machine.
        threadpool_limits(1)
        self.bundle = load_model(p('model') or None)          # BundleError (a ValueError): why
        robot = RobotConfig.load(p('robot'))
        self.robot = robot if p('head') else robot.without_head()
        self.controller = p('controller') or self.robot.controller
        self.action_client = self._action_client(p('utterance_output'))
        if self.action_client is not None:
            self.made(self.action_client)
        self.session = GestureSession(self.bundle, self.robot, self._settings(), self.once)
        self.hop_latency = 0.0
        self.published = 0
        self.counts = {'replanned': 0, 'not_sent': 0}   # hops planned again, or dropped, at sending
        self.lateness_ms: deque[float] = deque(maxlen=200)   # the last hops' lateness
        self.utterance_frames: deque = deque()   # a published utterance's skeleton frames to come
        self.utterance_hop: Hop | None = None
        self.latency_published: float | None = None
        def publisher(*args):
            return self.made(self.create_lifecycle_publisher(*args))
        self.trajectory_pub = publisher(JointTrajectory, f'{self.controller}/joint_trajectory', RELIABLE)
        self.skeleton_pub = publisher(SkeletonFrame, 'skeleton', 10)
        self.marker_pub = publisher(MarkerArray, 'visualization_marker_array', 10)
        self.latency_pub = publisher(Float64, '~/latency', LATENCY_QOS)
        self.get_logger().info(f'model {self.bundle.path} ({self.bundle.description}), robot '
                               f'{self.robot.name}, trajectories on '
                               f'{self.trajectory_pub.topic_name}')
        if self.bundle.bone_lengths is None:
            self.get_logger().info('the bundle stores no bone lengths: /skeleton shows the poses as '
                                   'generated (bundles from cospeech-train store them)')

    def activate(self) -> None:
        live = self.live
        live(self.create_subscription(Prosody, 'prosody', self.on_prosody, RELIABLE))
        live(self.create_subscription(Bool, '~/enable', self.on_enable, 10))
        live(self.create_subscription(Header, '~/stop', self.on_stop, 10))
        live(self.create_subscription(JointState, self.get_parameter('joint_states_topic').value,
                                      self.on_joint_states, 10))
        live(self.create_service(GenerateGesture, '~/generate_gesture', self.on_generate,
                                 callback_group=self.utterances))
        live(self.create_timer(TICK_FRAMES * FRAME_PERIOD, self.on_tick))
        self.latency_published = None
        self._publish_latency()

    def deactivate(self) -> None:
        """Glide to rest from where the controller is, in one trajectory, and drop the stream."""
        now = self.now_ns()
        self.utterance_frames.clear()
        self.session.stop(now, now)          # the stream and the Prosody on its way: dropped
        hop = self.session.to_rest(now)
        if hop is not None and self.publish(hop) is not None:
            self.get_logger().info('deactivated: sent the arm to rest')

    def cleanup(self) -> None:
        self.action_client = None
        self.session = None

    def _action_client(self, output: str):
        if output == 'topic':
            return None
        try:
            from control_msgs.action import FollowJointTrajectory
            from rclpy.action import ActionClient
        except ImportError as err:
            raise ValueError('utterance_output is action but control_msgs is not installed: `sudo apt '
                             'install ros-$ROS_DISTRO-control-msgs`') from err
        self.follow_joint_trajectory = FollowJointTrajectory
        self.action_name = f'{self.controller}/follow_joint_trajectory'
        return ActionClient(self, FollowJointTrajectory, self.action_name, callback_group=self.utterances)

    def _on_parameters(self, _) -> None:
        if self.session is not None:
            self.session.configure(self._settings())
            self._publish_latency()

    def _settings(self) -> SessionSettings:
        p = lambda name: self.get_parameter(name).value  # noqa: E731
        lookahead = p('lookahead_frames')
        stream = StreamSettings(p('context_frames'), lookahead, p('hop_frames'),
                                min(p('blend_frames'), lookahead),
                                chunk_frames_for(self.bundle, p('chunk_frames')), p('seed'),
                                pause_frames_for(self.bundle, p('pause_frames')),
                                p('silence_gate_db') or None)
        return SessionSettings(stream, p('rest_after'), p('transition'), p('lead_time'),
                               p('resync_threshold'), latency=p('latency'),
                               acceleration_scale=p('acceleration_scale'))

    def now_ns(self) -> int:
        return self.get_clock().now().nanoseconds

    # -- input ---------------------------------------------------------------------------------
    def on_joint_states(self, msg: JointState) -> None:
        if len(msg.position) != len(msg.name):
            self.once.warn('joint_states', f'ignoring joint states with {len(msg.position)} positions '
                                           f'for {len(msg.name)} names')
            return
        position = dict(zip(msg.name, msg.position))
        if all(name in position for name in self.robot.joint_names):
            now, stamp = self.now_ns(), to_ns(msg.header.stamp)
            # judged by when they were measured (a message the executor took late is old), unless
            # the publisher does not stamp on this clock
            measured = stamp if 0 < stamp <= now else now
            self.session.joint_states([position[n] for n in self.robot.joint_names], measured)

    def on_enable(self, msg: Bool) -> None:
        if msg.data != self.session.enabled:
            self.get_logger().info('gestures enabled' if msg.data else 'gestures muted: going to rest')
        self.session.set_enabled(msg.data)

    def on_stop(self, msg: Header) -> None:
        """Stop now: glide to rest, and drop the Prosody stamped before msg.header.stamp."""
        self.utterance_frames.clear()
        for hop in self.session.stop(to_ns(msg.stamp), self.now_ns()):
            self.publish(hop)
        self.get_logger().info(f'stopped{" by " + msg.frame_id if msg.frame_id else ""}: gliding to rest')

    def on_prosody(self, msg: Prosody) -> None:
        received = time.perf_counter()
        hops = self.session.prosody(msg.features, msg.seq, to_ns(msg.header.stamp), msg.voiced,
                                    self.now_ns(), msg.end_of_stream)
        if not hops:
            return
        for hop in hops:
            self.publish(hop)
        self.hop_latency = time.perf_counter() - received
        self.lateness_ms.append(1e3 * self.session.behind_s)
        self._publish_latency()
        frames = len(hops[-1].positions)
        if self.hop_latency > self.session.settings.stream.hop_frames * FRAME_PERIOD:
            self.once.warn('slow', f'generation takes {1e3 * self.hop_latency:.0f} ms a hop of '
                                   f'{1e3 * self.session.settings.stream.hop_frames * FRAME_PERIOD:.0f} '
                                   f'ms of speech: cannot keep up with real time')
        else:
            self.once.clear('slow')
        self.get_logger().debug(f'hop of {frames} points in {1e3 * self.hop_latency:.1f} ms')

    def on_tick(self) -> None:
        now = self.now_ns()
        for hop in self.session.tick(now):
            self.publish(hop)
        self._publish_due_frames(now)

    # -- output --------------------------------------------------------------------------------
    def publish(self, hop: Hop) -> Hop | None:
        """Send `hop` as planned for the time it is really sent, or not at all; what was sent."""
        now = self.now_ns()
        ready = self.session.ready(hop, now)
        if ready is not hop:
            self.counts['replanned' if ready is not None else 'not_sent'] += 1
        if ready is None:      # nothing of it can still play on time: the arm stops on its path
            self.once.warn('unsent', f'a trajectory was planned too late to be sent '
                                     f'({1e3 * (now - hop.stamp_ns) / 1e9:.0f} ms after it was due to '
                                     f'leave): not sent, the arm goes on along its path and stops')
            return None
        self.once.clear('unsent')
        trajectory = self.trajectory(ready)
        reason = rejection_reason(trajectory, self.robot.joint_names, now / 1e9)
        if reason is not None:   # never publish what the controller would refuse
            self.once.warn('invalid', f'not publishing an invalid trajectory: {reason}')
            return None
        self.once.clear('invalid')
        self.trajectory_pub.publish(trajectory)
        self.session.sent(ready, now)
        self.published += 1
        if ready.kind == 'utterance':     # its frames come up one by one (on_tick)
            self.utterance_hop, self.utterance_frames = ready, deque(ready.frames)
        else:
            self._publish_skeleton(ready, ready.frames)
        return ready

    def trajectory(self, hop: Hop) -> JointTrajectory:
        msg = make_trajectory(self.robot.joint_names, hop.positions, FRAME_PERIOD, first=hop.first)
        msg.header.stamp = time_msg(hop.stamp_ns)
        return msg

    def _publish_skeleton(self, hop: Hop, frames: list) -> None:
        """A SkeletonFrame per final frame, stamped when it plays, and the markers of the last.

        A hop without audio frames (the glide to rest) holds its pose: one frame, audio stamp 0.
        """
        if hop.pose is None:
            return
        frame_id = self.get_parameter('frame_id').value
        frames = frames or [(0, hop.time_ns(hop.new_at), hop.pose)]
        shown = None
        for audio_ns, play_ns, pose in frames:
            joints_m = to_rep103_metres(self.bundle.rigid(pose))
            if np.all(np.isfinite(joints_m)):
                shown = (joints_m, Header(frame_id=frame_id, stamp=time_msg(play_ns)))
                self.skeleton_pub.publish(skeleton_frame(joints_m, shown[1], audio_ns))
        if shown is not None:          # the markers show the last, stamped as its frame
            self.marker_pub.publish(skeleton_markers(*shown))

    def _publish_due_frames(self, now: int) -> None:
        """An utterance's skeleton frames as they come up (within lead_time of playing)."""
        due = now + round(self.session.settings.lead_time * 1e9)
        frames = []
        while self.utterance_frames and self.utterance_frames[0][1] <= due:
            frames.append(self.utterance_frames.popleft())
        if frames and self.utterance_hop is not None:
            self._publish_skeleton(self.utterance_hop, frames)

    def _publish_latency(self) -> None:
        latency = float(self.session.latency_s)
        if latency != self.latency_published:
            self.latency_pub.publish(Float64(data=latency))
            self.latency_published = latency

    def status(self) -> tuple[str, frozenset, dict]:
        lateness = np.array(self.lateness_ms) if self.lateness_ms else np.zeros(1)
        values = {'speaking': self.session.activity > 0.5, 'enabled': self.session.enabled,
                  'model': self.bundle.path, 'robot': self.robot.name,
                  'hop_latency_ms': round(1e3 * self.hop_latency, 2),
                  'latency_s': round(self.session.latency_s, 3),
                  'behind_ms': round(1e3 * self.session.behind_s, 1),
                  'lateness_p50_ms': round(float(np.percentile(lateness, 50)), 1),
                  'lateness_max_ms': round(float(lateness.max()), 1),
                  'trajectories_published': self.published,
                  **self.session.counts, **self.counts,
                  'prosody_problems': sum(self.once.counts.values()),
                  **{f'count {cause}': n for cause, n in sorted(self.once.counts.items())}}
        return self.robot.name, ERRORS, values

    # -- whole utterances ----------------------------------------------------------------------
    async def on_generate(self, request: GenerateGesture.Request, response: GenerateGesture.Response):
        try:
            chunk = decode_chunk(request.audio)
            prosody = extract_prosody(Audio(chunk.samples, chunk.format.sample_rate))
        except (AudioFormatError, ProsodyError) as err:
            response.success, response.message = False, f'unusable audio: {err}'
            return response
        if not len(prosody):
            response.success, response.message = False, 'the audio is shorter than one 50 ms frame'
            return response
        seed = None if request.seed < 0 else int(request.seed)
        chunk_frames = int(request.chunk_frames) or \
            chunk_frames_for(self.bundle, self.get_parameter('chunk_frames').value)
        poses = generate_poses(self.bundle, prosody.features, seed, chunk_frames,
                               pause_frames_for(self.bundle, self.get_parameter('pause_frames').value),
                               self.get_parameter('silence_gate_db').value or None)
        start_ns = to_ns(request.start_stamp)
        summary = f'{len(poses)} frames ({len(poses) * FRAME_PERIOD:.2f} s)'
        if not request.publish:
            response.trajectory = make_trajectory(self.robot.joint_names,
                                                  self.session.plan_utterance(poses), FRAME_PERIOD,
                                                  first=FRAME_PERIOD / 2)
            response.trajectory.header.stamp = request.start_stamp
            response.frames = self._utterance_frames(poses, start_ns)
            response.success, response.message = True, summary
            return response
        now = self.now_ns()
        try:
            hop = self.session.utterance(poses, start_ns, now)
        except ValueError as err:
            response.success, response.message = False, str(err)
            return response
        start_ns = start_ns or hop.frames[0][1] - FRAME_NS // 2
        late = f'; its first {hop.skipped} frames skipped: start_stamp was too soon' if hop.skipped else ''
        if self.action_client is not None:
            response.frames = self._utterance_frames(poses, start_ns)
            response.success, response.message = await self._play_as_goal(hop, response)
            response.message = f'{summary}: {response.message}{late}'
            return response
        sent = self.publish(hop)          # (before the response's messages are built: it has a lead)
        response.frames = self._utterance_frames(poses, start_ns)
        if sent is None:
            response.success, response.message = False, f'{summary}: not published (see the log)'
            return response
        response.trajectory = self.trajectory(sent)
        response.success, response.message = True, f'{summary} published{late}'
        return response

    def _utterance_frames(self, poses: np.ndarray, start_ns: int) -> list:
        """The utterance's SkeletonFrames: frame i at start + (i + 0.5) frames (its audio's centre)."""
        frame_id = self.get_parameter('frame_id').value
        out = []
        for i, joints_m in enumerate(to_rep103_metres(self.bundle.rigid(poses))):
            at = start_ns + round((i + 0.5) * FRAME_NS)
            out.append(skeleton_frame(joints_m, Header(frame_id=frame_id, stamp=time_msg(at)), at))
        return out

    async def _play_as_goal(self, hop: Hop, response) -> tuple[bool, str]:
        """Send the utterance as a FollowJointTrajectory goal; (success, message) once it ends."""
        action = self.follow_joint_trajectory
        if not self.action_client.server_is_ready():
            return False, f'no FollowJointTrajectory server on {self.action_name}'
        hop = self.session.ready(hop, self.now_ns())
        if hop is None:
            return False, 'planned too late to be sent'
        response.trajectory = self.trajectory(hop)
        goal = await self.action_client.send_goal_async(action.Goal(trajectory=response.trajectory))
        if not goal.accepted:
            return False, 'the controller rejected the goal'
        # the goal plays from its acceptance, which a busy machine may delay past the utterance's
        # planned end: until its result, the stream must not publish on the topic (the controller
        # would abort the goal for it)
        self.session.utterance_holds_until(UNTIL_RELEASED)
        self.session.sent(hop, self.now_ns())
        self.utterance_hop, self.utterance_frames = hop, deque(hop.frames)
        self.published += 1
        try:
            result = (await goal.get_result_async()).result
        finally:
            self.session.utterance_holds_until(self.now_ns())
        text = f'controller error_code {result.error_code} ({ERROR_CODES.get(result.error_code, "?")})' + \
            (f': {result.error_string}' if result.error_string else '')
        return result.error_code == action.Result.SUCCESSFUL, f'played; {text}'


def main(args=None) -> None:
    spin_node(GestureNode, args, 'gesture_node')


if __name__ == '__main__':
    main()
