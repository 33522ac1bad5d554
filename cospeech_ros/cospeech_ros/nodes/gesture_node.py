"""gesture_node: Prosody in, joint trajectories, skeleton and markers out.

The generator runs on a sliding window (streaming/gesture_stream.py) every hop; the skeleton is
retargeted to the robot (retarget/) under its position, velocity and acceleration limits, and
each hop is published as a short trajectory that joint_trajectory_controller accepts (checked
with ros/trajectory.rejection_reason before it leaves). Without voice for `rest_after` seconds,
or when muted on ~/enable, the robot glides to its rest pose; gestures resume with the voice.
The GenerateGesture service generates a whole utterance at once (e.g. a TTS sentence before it
is played) and can publish it to start at a given stamp.
When the measured joint states show that the arm is not where the trajectories sent should have
put it (the controller rejected them), the next one is planned from the measured position
instead of asking the controller to rush there.
"""

from __future__ import annotations

import time

import numpy as np
from diagnostic_msgs.msg import DiagnosticArray, DiagnosticStatus, KeyValue
from rclpy.node import Node
from rclpy.qos import QoSProfile, ReliabilityPolicy
from sensor_msgs.msg import JointState
from std_msgs.msg import Bool, Header
from threadpoolctl import threadpool_limits
from trajectory_msgs.msg import JointTrajectory
from visualization_msgs.msg import MarkerArray

from cospeech_ros.features.audio import Audio, AudioFormatError
from cospeech_ros.features.prosody import FEATURE_COUNT, extract_prosody
from cospeech_ros.model.generate import generate_poses, load_model
from cospeech_ros.motion.skeleton import to_rep103_metres
from cospeech_ros.retarget.planner import TrajectoryPlanner
from cospeech_ros.retarget.robot import Retargeter, RobotConfig
from cospeech_ros.ros.audio import decode_chunk
from cospeech_ros.ros.markers import skeleton_frame, skeleton_markers
from cospeech_ros.ros.node_tools import OncePerCause, float_param, int_param, plain_param, spin_node
from cospeech_ros.ros.stamps import time_msg, to_ns
from cospeech_ros.ros.trajectory import make_trajectory, rejection_reason
from cospeech_ros.streaming.gesture_stream import GestureStreamer, StreamSettings
from cospeech_ros.timebase import FRAME_PERIOD
from cospeech_ros_msgs.msg import Prosody, SkeletonFrame
from cospeech_ros_msgs.srv import GenerateGesture

RELIABLE = QoSProfile(depth=50, reliability=ReliabilityPolicy.RELIABLE)
# The idle work (flush, glide to rest) runs every 100 ms, two frames at a time: a timer wake
# costs rclpy's executor more than the callback does (bench/bench_latency.py measures the CPU).
TICK_FRAMES = 2


class GestureNode(Node):
    def __init__(self, **kwargs) -> None:
        super().__init__('gesture_node', **kwargs)
        declare = self.declare_parameter
        declare('model', '', plain_param('model bundle (.safetensors); empty = the shipped default',
                                        read_only=True))
        declare('robot', 'sim', plain_param('robot config: sim, nao, pepper or a YAML file',
                                           read_only=True))
        declare('controller', '', plain_param('controller name: trajectories go to '
                                             '/<controller>/joint_trajectory; empty = the robot '
                                             "config's", read_only=True))
        declare('frame_id', 'torso', plain_param('frame of the skeleton and markers'))
        defaults = StreamSettings()
        declare('context_frames', defaults.context_frames, int_param('past 20 fps frames per window', 0, 400))
        declare('lookahead_frames', defaults.lookahead_frames, int_param(
            'future frames a frame waits for before it is emitted', 0, 60))
        declare('hop_frames', defaults.hop_frames, int_param('frames per generator run', 1, 20))
        declare('blend_frames', defaults.blend_frames, int_param('cross-fade length at a seam', 0, 60))
        declare('chunk_frames', 40, int_param("Algorithm 1's F; 0 = replicated noise", 0, 1000))
        declare('seed', 0, int_param('noise seed', 0, 2**31 - 1))
        declare('rest_after', 1.0, float_param('seconds without voice before returning to rest', 0.1, 30.0))
        declare('transition', 0.6, float_param('seconds to glide to or from rest', 0.05, 5.0))
        declare('lead_time', 0.1, float_param('time_from_start of the first point of a hop (s)', 0.0, 2.0))
        declare('joint_states_topic', '/joint_states', plain_param(
            'measured joint states, to notice trajectories the arm did not execute', read_only=True))
        declare('resync_threshold', 0.1, float_param(
            'rad beyond velocity x lead_time that a trajectory\'s first point may lie from the '
            'measured joints before it is planned again from them; 0 = never', 0.0, 3.2))
        p = lambda name: self.get_parameter(name).value  # noqa: E731
        # One BLAS thread: the generator's matrices are tiny (about 1 ms a window), and BLAS
        # worker threads spinning beside the executor starve the other callbacks on a small machine.
        threadpool_limits(1)
        self.bundle = load_model(p('model') or None)
        self.robot = RobotConfig.load(p('robot'))
        self.controller = p('controller') or self.robot.controller
        self.once = OncePerCause(self.get_logger())
        self.planner = TrajectoryPlanner(self.robot, FRAME_PERIOD, p('resync_threshold'))
        self.streamer = GestureStreamer(self.bundle, self._stream_settings())
        self.enabled = True
        self.activity = 0.0                 # 0 = rest, 1 = gesturing; ramps over `transition`
        self.expected_seq = None
        self.stream_start_ns = 0
        self.last_voiced_ns = None
        self.last_prosody_wall = 0.0
        self.last_pose = None
        self.hop_latency = 0.0
        self.published = 0
        self.suppressed_until = 0.0         # wall time: a service utterance is playing
        self.measured = None                # (monotonic time, joint positions) from joint states
        self.trajectory_pub = self.create_publisher(
            JointTrajectory, f'/{self.controller}/joint_trajectory', RELIABLE)
        self.skeleton_pub = self.create_publisher(SkeletonFrame, 'skeleton', 10)
        self.marker_pub = self.create_publisher(MarkerArray, 'visualization_marker_array', 10)
        self.diagnostics_pub = self.create_publisher(DiagnosticArray, '/diagnostics', 10)
        self.create_subscription(Prosody, 'prosody', self.on_prosody, RELIABLE)
        self.create_subscription(Bool, '~/enable', self.on_enable, 10)
        self.create_subscription(JointState, p('joint_states_topic'), self.on_joint_states, 10)
        self.create_service(GenerateGesture, 'generate_gesture', self.on_generate)
        self.create_timer(TICK_FRAMES * FRAME_PERIOD, self.on_tick)
        self.create_timer(1.0, self.publish_diagnostics)
        self.get_logger().info(f'model {self.bundle.path} ({self.bundle.kind}), robot '
                               f'{self.robot.name}, trajectories on /{self.controller}/joint_trajectory')

    def _stream_settings(self) -> StreamSettings:
        p = lambda name: self.get_parameter(name).value  # noqa: E731
        lookahead = p('lookahead_frames')
        return StreamSettings(p('context_frames'), lookahead, p('hop_frames'),
                              min(p('blend_frames'), lookahead), p('chunk_frames') or None, p('seed'))

    # -- input ---------------------------------------------------------------------------------
    def on_joint_states(self, msg: JointState) -> None:
        if len(msg.position) != len(msg.name):
            return
        position = dict(zip(msg.name, msg.position))
        if all(name in position for name in self.robot.joint_names):
            self.measured = (time.monotonic(), np.array([position[n] for n in self.robot.joint_names]))

    def on_enable(self, msg: Bool) -> None:
        if msg.data != self.enabled:
            self.get_logger().info('gestures enabled' if msg.data else 'gestures muted: going to rest')
        self.enabled = bool(msg.data)

    def on_prosody(self, msg: Prosody) -> None:
        received = time.perf_counter()
        self.last_prosody_wall = time.monotonic()
        features = np.asarray(msg.features, dtype=np.float64)
        if features.shape != (FEATURE_COUNT,):
            self.once.warn('count', f'dropping Prosody frames with {len(features)} features: the '
                                    f'model needs {FEATURE_COUNT} (f0, intensity and their first and '
                                    f'second derivatives)')
            return
        if not np.all(np.isfinite(features)):
            self.once.warn('nan', 'dropping Prosody frames with NaN or Inf features')
            return
        if msg.seq == 0 or self.expected_seq is None:
            self._new_stream(msg)
        elif msg.seq < self.expected_seq:
            self.once.warn('order', f'dropping out-of-order Prosody (seq {msg.seq}, expected '
                                    f'{self.expected_seq})')
            return
        elif msg.seq > self.expected_seq:
            self.once.warn('gap', f'{msg.seq - self.expected_seq} Prosody frames missing: '
                                  f'restarting the gesture stream')
            self._new_stream(msg)
        self.expected_seq = msg.seq + 1
        if msg.voiced:
            self.last_voiced_ns = to_ns(msg.header.stamp)
        frames = self.streamer.push(features)
        if frames:
            self.emit(frames, predicted=self.streamer.predicted())
            self.hop_latency = time.perf_counter() - received
            self.get_logger().debug(f'hop of {len(frames)} frames in {1e3 * self.hop_latency:.1f} ms')
            if self.hop_latency > len(frames) * FRAME_PERIOD:
                self.once.warn('slow', f'generation takes {1e3 * self.hop_latency:.0f} ms for '
                                       f'{1e3 * len(frames) * FRAME_PERIOD:.0f} ms of speech: '
                                       f'cannot keep up with real time')

    def _new_stream(self, msg: Prosody) -> None:
        if self.streamer.frames_received > self.streamer.frames_emitted:
            self.emit(self.streamer.flush())
        self.streamer = GestureStreamer(self.bundle, self._stream_settings())
        self.stream_start_ns = to_ns(msg.header.stamp) - round((msg.seq + 0.5) * FRAME_PERIOD * 1e9)
        self.last_voiced_ns = None      # a new stream's clock may start anywhere (e.g. a replay)

    def on_tick(self) -> None:
        """Without prosody, glide to rest (and flush the stream's tail)."""
        idle = time.monotonic() - self.last_prosody_wall
        if self.streamer.frames_received > self.streamer.frames_emitted and idle > 0.3:
            self.emit(self.streamer.flush())
            return
        away = np.any(np.abs(self.planner.position - self.robot.rest) > 1e-4)
        if idle > self.get_parameter('rest_after').value and self.last_pose is not None and (
                self.activity > 0 or away):
            self.emit([(None, self.last_pose)] * TICK_FRAMES, voiced_recently=False)

    # -- output --------------------------------------------------------------------------------
    def emit(self, frames: list, voiced_recently: bool | None = None, predicted: list = ()) -> None:
        """Publish a hop of final frames, followed by `predicted` ones.

        The next hop replaces the predicted frames, but if it comes late the arm keeps moving
        instead of stopping and lurching.
        """
        if not frames:
            return
        step = FRAME_PERIOD / self.get_parameter('transition').value
        activities = []
        for index, _ in frames:
            speaking = voiced_recently
            if speaking is None:
                t = self.stream_start_ns + round((index + 0.5) * FRAME_PERIOD * 1e9)
                speaking = self.last_voiced_ns is not None and \
                    (t - self.last_voiced_ns) / 1e9 <= self.get_parameter('rest_after').value
            target = 1.0 if (speaking and self.enabled) else 0.0
            self.activity = float(np.clip(self.activity + np.sign(target - self.activity) * step, 0, 1))
            activities.append(self.activity * self.activity * (3 - 2 * self.activity))  # smoothstep
        poses = np.array([pose for _, pose in frames])
        self.last_pose = poses[-1]
        first = self.get_parameter('lead_time').value or FRAME_PERIOD
        fresh = self.measured is not None and time.monotonic() - self.measured[0] < 0.5
        self.planner.resync_threshold = self.get_parameter('resync_threshold').value
        positions, gap = self.planner.plan(
            poses, np.array(activities), np.array([pose for _, pose in predicted]) if predicted else None,
            self.measured[1] if fresh else None, first)
        if gap is not None:
            self.once.warn('desync', f'the arm is {gap:.2f} rad from where the last trajectories '
                                     f'should have put it (did the controller reject them?): going on '
                                     f'from its measured position')
        if time.monotonic() < self.suppressed_until:
            return
        trajectory = make_trajectory(self.robot.joint_names, positions, FRAME_PERIOD, first=first)
        reason = rejection_reason(trajectory, self.robot.joint_names)
        if reason is not None:   # never publish what the controller would refuse
            self.once.warn('invalid', f'not publishing an invalid trajectory: {reason}')
            return
        self.trajectory_pub.publish(trajectory)
        self.published += 1
        header = Header(frame_id=self.get_parameter('frame_id').value,
                        stamp=self.get_clock().now().to_msg())
        joints_m = to_rep103_metres(poses[-1])
        if np.all(np.isfinite(joints_m)):
            self.skeleton_pub.publish(skeleton_frame(joints_m, header))
            self.marker_pub.publish(skeleton_markers(joints_m, header))

    def publish_diagnostics(self) -> None:
        status = DiagnosticStatus(name='gesture_node', hardware_id=self.robot.name,
                                  level=DiagnosticStatus.OK, message='ok')
        values = {'speaking': self.activity > 0.5, 'enabled': self.enabled,
                  'model': self.bundle.path, 'robot': self.robot.name,
                  'hop_latency_ms': round(1e3 * self.hop_latency, 2),
                  'trajectories_published': self.published,
                  'prosody_problems': sum(self.once.counts.values())}
        status.values = [KeyValue(key=k, value=str(v)) for k, v in values.items()]
        array = DiagnosticArray(status=[status])
        array.header.stamp = self.get_clock().now().to_msg()
        self.diagnostics_pub.publish(array)

    # -- whole utterances ----------------------------------------------------------------------
    def on_generate(self, request: GenerateGesture.Request, response: GenerateGesture.Response):
        try:
            chunk = decode_chunk(request.audio)
        except AudioFormatError as err:
            response.success, response.message = False, f'unusable audio: {err}'
            return response
        prosody = extract_prosody(Audio(chunk.samples, chunk.format.sample_rate))
        if not len(prosody):
            response.success, response.message = False, 'the audio is shorter than one 50 ms frame'
            return response
        seed = None if request.seed < 0 else int(request.seed)
        chunk_frames = int(request.chunk_frames) or (self.get_parameter('chunk_frames').value or None)
        poses = generate_poses(self.bundle, prosody.features, seed, chunk_frames)
        positions = Retargeter(self.robot, FRAME_PERIOD).retarget(poses)
        response.trajectory = make_trajectory(self.robot.joint_names, positions, FRAME_PERIOD)
        response.trajectory.header.stamp = request.start_stamp
        start_ns = to_ns(request.start_stamp)
        frame_id = self.get_parameter('frame_id').value
        for i, joints_m in enumerate(to_rep103_metres(poses)):
            stamp = time_msg(start_ns + round((i + 1) * FRAME_PERIOD * 1e9))
            header = Header(frame_id=frame_id, stamp=stamp)
            response.frames.append(skeleton_frame(joints_m, header))
        reason = rejection_reason(response.trajectory, self.robot.joint_names,
                                  self.get_clock().now().nanoseconds / 1e9)
        if reason is not None:
            response.success, response.message = False, f'the trajectory would be rejected: {reason}'
            return response
        if request.publish:
            self.trajectory_pub.publish(response.trajectory)
            ahead_ns = start_ns - self.get_clock().now().nanoseconds if start_ns else 0
            self.suppressed_until = time.monotonic() + max(0.0, ahead_ns / 1e9) + len(poses) * FRAME_PERIOD
        response.success = True
        response.message = f'{len(poses)} frames ({len(poses) * FRAME_PERIOD:.2f} s)' + \
            (' published' if request.publish else '')
        return response


def main(args=None) -> None:
    spin_node(GestureNode, args, 'gesture_node')


if __name__ == '__main__':
    main()
