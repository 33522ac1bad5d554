"""gesture_node's behaviour without ROS: Prosody frames and clock ticks in, trajectories out.

One object holds everything the node decides: the gesture stream (GestureStreamer) and the
planner under the robot's limits; the activity that ramps between rest (0) and gesturing (1)
over `transition` seconds, up with the voice and down `rest_after` seconds after it or when
muted; a new stream on seq 0 or a gap; the flush of a stream's tail on its last frame (marked
end_of_stream) or when Prosody stops, and the glide to rest; whole utterances (the
GenerateGesture service) that start from where the controller is and hand the plan back to the
stream when they end. The node only converts
messages; the tests drive this class directly (test_safety.py, test_session.py).

With `latency` > 0 the motion of the audio frame stamped t plays at t + latency (a speech node
that plays its sound `latency` after the stamps then hears and sees them together): each hop is
stamped now, its first point set to that time, and the final points of the previous hops that
have not played yet lead it, so that the replacement on arrival loses none of them. With
latency 0 a hop plays `lead_time` after it arrives, as soon as possible; so does a stream whose
audio is not stamped on the ROS clock (a bag replayed with its recorded stamps), which no
latency can be held to. `stop()` ends an
utterance at once (barge-in): its remaining Prosody is dropped and the arm glides to rest.

Every time is a ROS-clock time in integer nanoseconds, passed in (so simulated time works). The
session also keeps what the controller is executing (retarget/playback.py, the released
joint_trajectory_controller's rules), so that no trajectory's first point asks for more than
the velocity limit from where the controller will be when it arrives, and so that a hop that
comes after the controller played its frames as predictions (the stream's tail) goes on from
there instead of playing them again.
"""

from __future__ import annotations

import copy
from dataclasses import dataclass, field

import numpy as np

from cospeech_ros.features.prosody import FEATURE_COUNT
from cospeech_ros.model.bundle import ModelBundle
from cospeech_ros.retarget.limits import RateLimiter
from cospeech_ros.retarget.planner import TrajectoryPlanner
from cospeech_ros.retarget.playback import TrajectoryPlayback
from cospeech_ros.retarget.robot import Retargeter, RobotConfig
from cospeech_ros.streaming.gesture_stream import GestureStreamer, StreamSettings
from cospeech_ros.timebase import FRAME_NS, FRAME_PERIOD

TICK_FRAMES = 2          # the idle work (flush, glide to rest) runs every 100 ms
MEASURED_FRESH_S = 0.5   # joint states older than this are not used
SLACK = 1e-9             # rad: float noise allowed on a velocity bound
# s a trajectory may take to reach the controller: it joins from where it is when the message
# lands, which moves on meanwhile (and the previous one may have landed late as well); joins
# are checked, and planned, for any such delay up to this
DELIVERY_S = 0.03
DELIVERY_NS = round(DELIVERY_S * 1e9)
UNTIL_RELEASED = 2**63 - 1   # ns: an utterance's hold with no end yet (int64's largest stamp)
LATE_S = 0.01            # a synchronised hop later than this behind its sound is reported


@dataclass(frozen=True)
class SessionSettings:
    stream: StreamSettings = field(default_factory=StreamSettings)
    rest_after: float = 1.0       # s without voice before returning to rest
    transition: float = 0.6       # s to glide to or from rest
    lead_time: float = 0.1        # time_from_start of a hop's first point (0 = one frame)
    resync_threshold: float = 0.1  # rad beyond velocity x lead_time; 0 = never
    flush_after: float = 0.3      # s without Prosody before the tail of a stream is emitted
                                  # (when its last frame came without end_of_stream)
    latency: float = 0.0          # s from a frame's audio stamp to its motion; 0 = lead_time after arrival
    # the plans use this fraction of each joint's acceleration limit: an arm that follows its
    # commands a control step late overshoots a reversal planned at the full limit (up to 0.46
    # rad with a vigorous model, bench/bench_tracking.py); read when the session is made
    acceleration_scale: float = 0.7


@dataclass
class Hop:
    """One trajectory to publish.

    header.stamp `stamp_ns` (0 = on arrival), a point every frame from `first` seconds, and the
    last final skeleton pose (cm) for the markers. `frames`: the new final frames, (audio stamp ns,
    index of their point in `positions`, pose cm), for the skeleton topic (a negative index: a
    frame that played already as the previous hop's prediction, at that point's time).
    `first_index`: the stream's frame index of the first point (None: not a stream's frames).
    """

    positions: np.ndarray
    first: float
    stamp_ns: int = 0
    pose: np.ndarray | None = None
    frames: list = field(default_factory=list)
    first_index: int | None = None


class Reporter:
    """Where the session reports problems: `warn(cause, message)` and `clear(*causes)`.

    ros/node_tools.OncePerCause is one; this default keeps them for tests.
    """

    def __init__(self) -> None:
        self.warnings: list[tuple[str, str]] = []
        self.cleared: list[str] = []

    def warn(self, cause: str, message: str) -> None:
        self.warnings.append((cause, message))

    def clear(self, *causes: str) -> None:
        self.cleared.extend(causes)


class GestureSession:
    def __init__(self, bundle: ModelBundle, robot: RobotConfig,
                 settings: SessionSettings = SessionSettings(), reporter=None) -> None:
        self.bundle, self.settings = bundle, settings
        self.robot = robot.with_acceleration_scale(settings.acceleration_scale)
        self.report = reporter or Reporter()
        self.planner = TrajectoryPlanner(self.robot, FRAME_PERIOD, settings.resync_threshold)
        self.streamer = GestureStreamer(bundle, settings.stream)
        self.playback = TrajectoryPlayback(robot.rest)
        self.enabled = True
        self.activity = 0.0
        self.expected_seq: int | None = None
        self.stream_start_ns = 0
        self.last_voiced_ns: int | None = None
        self.last_prosody_ns: int | None = None
        self.last_pose: np.ndarray | None = None
        self.utterance_until_ns = 0       # a service utterance is playing until then
        self.measured: tuple[int, np.ndarray] | None = None
        self.pending: list[tuple[int, int, np.ndarray]] = []   # (frame index, play ns, point) not played yet
        self.behind_s = 0.0              # how late the last synchronised hop was (0 = on time)
        self.drop_before_ns = 0          # Prosody stamped before this belongs to a stopped utterance
        self.stopping = False            # stopped: gliding to rest until voice comes again
        self.synchronised = False        # this stream's motion is held to audio + latency
        # the running trajectory as the stream's frames: (index of its first point, when that
        # plays ns, index of its last point); None when it is not the stream's (rest, utterance)
        self.schedule: tuple[int, int, int] | None = None

    def configure(self, settings: SessionSettings) -> None:
        """New settings; the stream settings apply from the next stream."""
        self.settings = settings
        self.planner.resync_threshold = settings.resync_threshold

    # -- input ---------------------------------------------------------------------------------
    def set_enabled(self, enabled: bool) -> None:
        self.enabled = bool(enabled)

    def joint_states(self, positions: np.ndarray, stamp_ns: int) -> None:
        """The joints as measured at `stamp_ns` (the message's own stamp: a late message is old)."""
        self.measured = (stamp_ns, np.asarray(positions, dtype=np.float64))

    def prosody(self, features, seq: int, stamp_ns: int, voiced: bool, now_ns: int,
                end_of_stream: bool = False) -> list[Hop]:
        """One Prosody frame; the hops it completes (usually none or one).

        `end_of_stream`: the stream's last frame, so its tail is emitted now rather than
        `flush_after` later, when its first frames may be due to play already.
        """
        if stamp_ns < self.drop_before_ns:
            return []          # the tail of a stopped utterance
        self.last_prosody_ns = now_ns
        features = np.asarray(features, dtype=np.float64)
        if features.shape != (FEATURE_COUNT,):
            self.report.warn('count', f'dropping Prosody frames with {features.size} features: the '
                                      f'model needs {FEATURE_COUNT} (f0, intensity and their first and '
                                      f'second derivatives)')
            return []
        if not np.all(np.isfinite(features)):
            self.report.warn('nan', 'dropping Prosody frames with NaN or Inf features')
            return []
        self.report.clear('count', 'nan')
        hops = []
        if seq == 0 or self.expected_seq is None:
            hops += self._new_stream(seq, stamp_ns, now_ns)
        elif seq < self.expected_seq:
            self.report.warn('order', f'dropping out-of-order Prosody (seq {seq}, expected '
                                      f'{self.expected_seq})')
            return hops
        elif seq > self.expected_seq:
            self.report.warn('gap', f'{seq - self.expected_seq} Prosody frames missing: '
                                    f'restarting the gesture stream')
            hops += self._new_stream(seq, stamp_ns, now_ns)
        else:
            self.report.clear('order', 'gap')
        self.expected_seq = seq + 1
        if voiced:
            self.last_voiced_ns = stamp_ns
            self.stopping = False
        frames = self.streamer.push(features)
        if end_of_stream:
            frames += self.streamer.flush()      # one hop to the end, nothing left to predict
        if frames:
            hops += self._emit(frames, now_ns, predicted=self.streamer.predicted())
        return hops

    def _new_stream(self, seq: int, stamp_ns: int, now_ns: int) -> list[Hop]:
        hops = []
        if self.streamer.frames_received > self.streamer.frames_emitted:
            hops = self._emit(self.streamer.flush(), now_ns)
        self.streamer = GestureStreamer(self.bundle, self.settings.stream)
        self.stream_start_ns = stamp_ns - round((seq + 0.5) * FRAME_NS)
        self.pending = []
        self.schedule = None
        self.behind_s = 0.0
        self.synchronised = self._can_synchronise(stamp_ns, now_ns)
        self.last_voiced_ns = None      # a new stream's clock may start anywhere (e.g. a replay)
        return hops

    def _can_synchronise(self, stamp_ns: int, now_ns: int) -> bool:
        """Whether this stream's motion can be held to audio + latency.

        Its frame stamped `stamp_ns` arrived at `now_ns`: the stamps must be on the ROS clock,
        no later than now + 1 s and no earlier than now - latency (then its first frame could
        not play on time).
        """
        latency = self.settings.latency
        if latency <= 0:
            return False
        offset = (now_ns - stamp_ns) / 1e9
        if -1.0 <= offset <= latency:
            self.report.clear('clock')
            return True
        self.report.warn('clock', f'audio stamped {offset:.1f} s before the ROS clock: its motion '
                                  f'cannot be held to latency = {latency} s, so this stream plays as '
                                  f'soon as possible (stamp the speech with the ROS clock, or is the '
                                  f'pipeline slower than the latency?)')
        return False

    def tick(self, now_ns: int) -> list[Hop]:
        """Every TICK_FRAMES frames: without Prosody, flush the stream's tail, then glide to rest."""
        idle = (now_ns - self.last_prosody_ns) / 1e9 if self.last_prosody_ns is not None else np.inf
        if self.streamer.frames_received > self.streamer.frames_emitted and idle > self.settings.flush_after:
            return self._emit(self.streamer.flush(), now_ns)
        away = np.any(np.abs(self.planner.position - self.robot.rest) > 1e-4)
        if (idle > self.settings.rest_after or self.stopping) and self.last_pose is not None and \
                (self.activity > 0 or away):
            return self._glide(now_ns)
        return []

    def _glide(self, now_ns: int) -> list[Hop]:
        """A hop toward rest; once within 1e-4 rad of it (at rest, for the session), on it."""
        hops = self._emit([(None, self.last_pose)] * TICK_FRAMES, now_ns, voiced_recently=False)
        rest = self.robot.rest
        for hop in hops:
            settled = np.all(np.abs(hop.positions - rest) <= 1e-4, axis=1)
            if self.activity == 0 and settled[-1]:
                # the limiter approaches a target without reaching it; 1e-4 rad in one step is
                # far below any joint's velocity and acceleration limits
                trailing = len(settled) if settled.all() else int(np.argmin(settled[::-1]))
                hop.positions[len(settled) - trailing:] = rest
                self.planner.retargeter.limiter.reset(rest)
        return hops

    def stop(self, before_ns: int, now_ns: int) -> list[Hop]:
        """The speech stopped (barge-in, cancel): glide to rest from where the controller is, now.

        Prosody stamped before `before_ns` (the stopped utterance's, still on its way) is dropped;
        the next frame after it starts a new stream, and voice brings the gestures back.
        """
        self.drop_before_ns = max(self.drop_before_ns, before_ns)
        self.streamer = GestureStreamer(self.bundle, self.settings.stream)
        self.expected_seq = None
        self.last_voiced_ns = None
        self.utterance_until_ns = 0
        self.pending = []
        self.schedule = None
        self.stopping = True
        if self.last_pose is None:
            return []
        # the plan went on to the stream's last final point, which may be well ahead of the
        # controller (with a latency, up to that much): glide from where the controller is
        self.planner.retargeter.limiter = self._retargeter_from_controller(now_ns).limiter
        return self._glide(now_ns)

    # -- output --------------------------------------------------------------------------------
    def _emit(self, frames: list, now_ns: int, voiced_recently: bool | None = None,
              predicted: list = ()) -> list[Hop]:
        """Plan a hop of final frames followed by `predicted` ones.

        The next hop replaces the predicted ones, but if it comes late the arm keeps moving
        instead of stopping and lurching.
        """
        if not frames:
            return []
        s = self.settings
        step = FRAME_PERIOD / s.transition
        activities = []
        for index, _ in frames:
            speaking = voiced_recently
            if speaking is None:
                t = self._audio_ns(index)
                speaking = self.last_voiced_ns is not None and (t - self.last_voiced_ns) / 1e9 <= s.rest_after
            target = 1.0 if (speaking and self.enabled) else 0.0
            self.activity = float(np.clip(self.activity + np.sign(target - self.activity) * step, 0, 1))
            activities.append(self.activity * self.activity * (3 - 2 * self.activity))  # smoothstep
        poses = np.array([pose for _, pose in frames])
        self.last_pose = poses[-1]
        if now_ns < self.utterance_until_ns:
            return []         # an utterance owns the arm: it hands the plan over when it ends
        first = s.lead_time or FRAME_PERIOD
        index0 = frames[0][0]
        sync = self.synchronised and index0 is not None
        carry = []
        if sync:
            target_ns = self._audio_ns(index0) + round(s.latency * 1e9)
            # the final points already sent that have not played: they lead this hop at their own
            # times, since it replaces the running trajectory on arrival (a join that stretched
            # their hop left them, and so this hop, some ms behind the schedule)
            carry = [(k, t, q) for k, t, q in self.pending if t >= now_ns + 2 * DELIVERY_NS]
            if carry and carry[-1][0] != index0 - 1:
                carry = []
            start_ns = carry[0][1] if carry else target_ns
            first = max((start_ns - now_ns) / 1e9, DELIVERY_S)
        played = 0 if sync or index0 is None else \
            self._played_ahead(index0, len(frames), now_ns + round(first * 1e9))
        if played:     # the rest at the times their predictions had
            first = max(first, (self._scheduled_ns(index0 + played) - now_ns) / 1e9)
            poses, activities = poses[played:], activities[played:]
        before_first_ns = now_ns + round((first - FRAME_PERIOD) * 1e9)
        if played or (not sync and self.playback.end_time < before_first_ns / 1e9 - 1e-6):
            # planned on from where the controller is then, position and velocity (holding, when
            # its trajectory ended; the plan's own state was moving): the final frames may differ
            # from the predicted ones, and the arm reaches them within its acceleration limit.
            # (A trajectory that ends on that time, as each hop of the glide to rest does, in float
            # seconds a few ulp before it, runs on into this hop: not held.)
            self.planner.retargeter.limiter = self._retargeter_from_controller(before_first_ns).limiter
        measured, age = None, 0.0
        if self.measured is not None and (now_ns - self.measured[0]) / 1e9 < MEASURED_FRESH_S:
            measured, age = self.measured[1], max(0.0, (now_ns - self.measured[0]) / 1e9)
        before = copy.deepcopy(self.planner.retargeter.limiter)
        before_nonfinite = before.nonfinite_targets
        ahead = np.array([pose for _, pose in predicted]) if predicted else None
        # (measured `age` ago, against the first new point, which plays after the carried ones)
        positions, gap = self.planner.plan(poses, np.array(activities), ahead, measured,
                                           age + first + len(carry) * FRAME_PERIOD)
        if gap is not None:
            carry = []
            # planned a step from the measured joints; the controller may join from its commanded
            # state instead (interpolate_from_desired_state): time enough for either join
            delivery = DELIVERY_S if sync else 0.0
            first = max(first, FRAME_PERIOD + delivery,
                        self._join_time(positions[0], now_ns / 1e9) + delivery)
            self.report.warn('desync', f'the arm is {gap:.2f} rad from where the last trajectories '
                                       f'should have put it (did the controller reject them?): going '
                                       f'on from its measured position')
        else:
            self.report.clear('desync')
        # carried points are the running trajectory's own, at their own times: joining them is
        # following it, so only a hop without them has a join to check (checked as a join, they
        # were stretched behind their sound, and the next hop dropped them)
        if gap is None and not carry:
            t = now_ns / 1e9
            late = self._join_time(positions[0], t)
            delivery = DELIVERY_S if sync else 0.0
            # held to its sound, a hop that cannot join in time; otherwise one far from where the
            # controller is (it came very early or late): plan it again from there, with the
            # controller's velocity (on time beats a few ms closer to the generated pose)
            if late > first + (-DELIVERY_S if sync else 2 * DELIVERY_S):
                self.planner.retargeter.limiter = before
                self.planner.retargeter.limiter.position = self.playback.sample(t)
                self.planner.retargeter.limiter.velocity = self._commanded_velocity(now_ns)
                positions, _ = self.planner.plan(poses, np.array(activities), ahead, None, first)
                late = self._join_time(positions[0], t)
            # the first point a little later when the join needs it, so it stays within the
            # velocity limit from wherever the controller is when the message lands (stamped
            # now, a synchronised hop's delivery comes out of that time)
            first = max(first, late + delivery)
        if self.planner.retargeter.limiter.nonfinite_targets > before_nonfinite:
            self.report.warn('nonfinite', 'the retargeted pose has NaN or Inf angles (a degenerate '
                                          'skeleton): those joints hold their last target')
        if carry:
            positions = np.vstack([np.array([q for _, _, q in carry]), positions])
        n = len(carry) - played
        hop = Hop(positions, first, now_ns if sync else 0, poses[-1],
                  [(self._audio_ns(k), n + j, pose) for j, (k, pose) in enumerate(frames) if k is not None],
                  None if index0 is None else index0 - n)
        if sync:
            first_ns = round(first * 1e9)
            start = carry[0][0] if carry else index0
            self.pending = [(start + j, now_ns + first_ns + j * FRAME_NS, positions[j])
                            for j in range(n + len(frames))]
            self.behind_s = max(0.0, (now_ns + first_ns + n * FRAME_NS - target_ns) / 1e9)
            if self.behind_s > LATE_S:
                self.report.warn('late', f'motion is {1e3 * self.behind_s:.0f} ms behind its sound: '
                                         f'the pipeline needs more than latency = {s.latency} s; '
                                         f'raise it (gesture_node latency, in seconds)')
            else:
                self.report.clear('late')
        return [hop]

    def _played_ahead(self, index0: int, count: int, first_ns: int) -> int:
        """How many of a hop's `count` frames from `index0` the controller has played already.

        A hop that comes late (the stream's tail, flushed once Prosody stopped; a stalled
        generator) brings frames whose predictions the running trajectory has been playing: put
        first at `first_ns`, they would play again, the arm turning back along its path (the
        join then reverses it at once, faster than it can brake). The frames due by then are
        left out, the last one always kept; joining the next is following the path.
        """
        if self.schedule is None:
            return 0
        played = 0
        for k in range(index0, min(index0 + count - 1, self.schedule[2] + 1)):
            if self._scheduled_ns(k) >= first_ns - FRAME_NS // 2:
                break
            played += 1
        return played

    def _scheduled_ns(self, index: int) -> int:
        """When the running trajectory plays (or played) the stream's frame `index`."""
        first_index, first_ns, _ = self.schedule
        return first_ns + (index - first_index) * FRAME_NS

    def _audio_ns(self, index: int) -> int:
        """The audio stamp of frame `index`'s centre in the current stream."""
        return self.stream_start_ns + round((index + 0.5) * FRAME_NS)

    def _join_time(self, point: np.ndarray, t: float) -> float:
        """The shortest time from the controller's state to `point` within the velocity limit.

        For this message, or the one before it, landing up to DELIVERY_S early or late.
        """
        arrivals = self.playback.sample(t + np.linspace(-DELIVERY_S, DELIVERY_S, 7))
        return float(np.max(np.abs(point - arrivals) / self.robot.limits.velocity)) * (1 + 1e-9)

    def _retargeter_from_controller(self, now_ns: int) -> Retargeter:
        """A retargeter whose limiter starts where the controller is (position and velocity)."""
        path = Retargeter(self.robot, FRAME_PERIOD)
        path.limiter = RateLimiter(self.robot.limits, FRAME_PERIOD, self.playback.sample(now_ns / 1e9),
                                   self._commanded_velocity(now_ns))
        return path

    def _commanded_velocity(self, now_ns: int) -> np.ndarray:
        # (a join planned from a measured position may be faster than the limit: the controller
        # moves from the measured state, not along it, so it is no velocity to continue)
        v = self.robot.limits.velocity
        return np.clip(self.playback.velocity(now_ns / 1e9), -v, v)

    def sent(self, hop: Hop, now_ns: int) -> None:
        """`hop` was published at `now_ns`: the controller now executes it."""
        start = hop.stamp_ns if hop.stamp_ns else now_ns
        times = hop.first + FRAME_PERIOD * np.arange(len(hop.positions))
        self.playback.replace(now_ns / 1e9, start / 1e9, times, hop.positions)
        self.schedule = None if hop.first_index is None else \
            (hop.first_index, start + round(hop.first * 1e9), hop.first_index + len(hop.positions) - 1)

    def to_rest(self, now_ns: int) -> Hop | None:
        """One trajectory from where the controller is to rest, for shutdown.

        It glides as the stream does (the activity ramps down over `transition`, under the
        limits), in one message, since none can follow. None when the arm is at rest already.
        """
        t = now_ns / 1e9
        if np.abs(self.playback.sample(t) - self.robot.rest).max() <= 1e-4 and \
                not np.any(self.playback.velocity(t)):
            return None
        path = self._retargeter_from_controller(now_ns)
        ramp = np.clip(self.activity - FRAME_PERIOD / self.settings.transition *
                       np.arange(1, 1 + int(np.ceil(self.settings.transition / FRAME_PERIOD))), 0, 1)
        activity = np.concatenate([ramp * ramp * (3 - 2 * ramp), np.zeros(round(10 / FRAME_PERIOD))])
        pose = self.last_pose if self.last_pose is not None else np.zeros(33)
        positions = path.retarget(np.tile(pose, (len(activity), 1)), activity)
        settled = np.all(np.abs(positions - self.robot.rest) <= 1e-4, axis=1)
        end = int(np.argmax(settled)) + 1 if settled.any() else len(positions)
        positions[end - 1:] = self.robot.rest      # (within 1e-4 rad of it: the same point)
        return Hop(positions[:end], FRAME_PERIOD)

    # -- whole utterances ----------------------------------------------------------------------
    def plan_utterance(self, poses: np.ndarray) -> np.ndarray:
        """An utterance's joint positions from rest, for a caller that plays it itself."""
        return Retargeter(self.robot, FRAME_PERIOD).retarget(poses)

    def utterance(self, poses: np.ndarray, start_ns: int, now_ns: int) -> Hop:
        """An utterance to publish now that starts at `start_ns` (0 = on arrival).

        It is planned from where the controller is (position and velocity), and the stream's
        plan continues from its end. Raises ValueError when its first point is already due.
        """
        start = start_ns or now_ns
        if start + FRAME_NS <= now_ns:
            raise ValueError(f'start_stamp is {(now_ns - start) / 1e9:.3f} s in the past: its first '
                             f'point is already due, and the controller would jump onto it')
        path = self._retargeter_from_controller(now_ns)
        positions = path.retarget(poses)
        self._before_utterance = (self.planner.retargeter.limiter, self.last_pose, self.utterance_until_ns)
        self.planner.retargeter.limiter = path.limiter
        self.last_pose = np.asarray(poses)[-1]
        self.utterance_until_ns = start + len(poses) * FRAME_NS
        return Hop(positions, FRAME_PERIOD, start_ns, self.last_pose)

    def utterance_holds_until(self, until_ns: int) -> None:
        """The utterance owns the arm until `until_ns` (UNTIL_RELEASED: until the next call).

        A FollowJointTrajectory goal plays from when the controller accepted it, which may be well
        after `utterance()`, until its result came.
        """
        self.utterance_until_ns = until_ns

    def utterance_refused(self) -> None:
        """The utterance from `utterance()` did not go out (refused): the stream goes on as before."""
        self.planner.retargeter.limiter, self.last_pose, self.utterance_until_ns = self._before_utterance
