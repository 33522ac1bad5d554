"""gesture_node's behaviour without ROS: Prosody frames and clock ticks in, trajectories out.

One object holds everything the node decides: the gesture stream (GestureStreamer); the activity
that ramps between rest (0) and gesturing (1) over `transition` seconds, up with the voice and
down `rest_after` seconds after it or when muted; a new stream on seq 0 or a gap; the flush of a
stream's tail on its last frame (marked end_of_stream) or when Prosody stops, and the glide to
rest; whole utterances (the GenerateGesture service). The node only converts messages; the
tests drive this class directly (test_safety.py, test_session.py).

**When a frame plays.** Frame k of a stream plays at its audio stamp + an offset that is fixed
for the stream: `latency` when the stream is synchronised to a sound played that much after its
stamps, else (latency 0, or audio not stamped on the ROS clock) the delay of the stream's first
hop, which adapts by whole frames to how late the pipeline runs (a frame up with each hop that
would come late, a frame down after ADAPT_QUIET_S with two to spare). A hop never queues behind
a late one: its frames that can no longer play on time are skipped, the rest play at their own
times, so the motion never drifts behind its sound.

**What a trajectory is**: streaming/arm.py (ArmPlan), which plans every hop from what the
controller executes; `ready` plans one again when it would be sent too late for its lead.

Every time is a ROS-clock time in integer nanoseconds, passed in (so simulated time works).
"""

from __future__ import annotations

from dataclasses import dataclass, field

import numpy as np

from cospeech_ros.features.prosody import FEATURE_COUNT
from cospeech_ros.model.bundle import ModelBundle
from cospeech_ros.retarget.robot import Retargeter, RobotConfig
from cospeech_ros.streaming.arm import REST_TOLERANCE, ArmPlan, Hop, grid_from
from cospeech_ros.streaming.gesture_stream import GestureStreamer, StreamSettings
from cospeech_ros.timebase import FRAME_NS, FRAME_PERIOD

TICK_FRAMES = 2          # the idle work (flush, glide to rest) runs every 100 ms
UNTIL_RELEASED = 2**63 - 1   # ns: an utterance's hold with no end yet (int64's largest stamp)
LATE_S = 0.01            # a hop whose first frame is later than this behind its schedule is reported
SETTLE_FRAMES = 40       # a glide's prediction runs at most 2 s past its ramp, until at rest
# an unsynchronised stream's latency adapts by whole frames: a frame up with each hop that would
# be late (what it is later still is skipped: a stall does not raise it for long), a frame down
# once every hop for ADAPT_QUIET_S had two frames to spare
ADAPT_QUIET_S = 2.0


@dataclass(frozen=True)
class SessionSettings:
    stream: StreamSettings = field(default_factory=StreamSettings)
    rest_after: float = 1.0       # s without voice before returning to rest
    transition: float = 0.6       # s to glide to or from rest
    lead_time: float = 0.15       # s from planning a hop to its first new point (>= 50 ms)
    resync_threshold: float = 0.1  # rad beyond velocity x lead_time; 0 = never
    flush_after: float = 0.3      # s without Prosody before the tail of a stream is emitted
                                  # (when its last frame came without end_of_stream)
    latency: float = 0.0          # s from a frame's audio stamp to its motion; 0 = as soon as possible
    # the plans use this fraction of each joint's acceleration limit: an arm that follows its
    # commands a control step late overshoots a reversal planned at the full limit (up to 0.46
    # rad with a vigorous model, bench/bench_tracking.py); read when the session is made
    acceleration_scale: float = 0.7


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


def smoothstep(x: np.ndarray | float) -> np.ndarray:
    x = np.clip(x, 0.0, 1.0)
    return x * x * (3 - 2 * x)


class GestureSession:
    def __init__(self, bundle: ModelBundle, robot: RobotConfig,
                 settings: SessionSettings = SessionSettings(), reporter=None) -> None:
        self.bundle, self.settings = bundle, settings
        self.robot = robot.with_acceleration_scale(settings.acceleration_scale)
        self.report = reporter or Reporter()
        self.arm = ArmPlan(self.robot, self.report)      # what the controller executes
        self.streamer = GestureStreamer(bundle, settings.stream)
        self.enabled = True
        self.activity = 0.0
        self.expected_seq: int | None = None
        self.stream_start_ns = 0
        self.last_voiced_ns: int | None = None
        self.last_prosody_ns: int | None = None
        self.idle_tick = False            # the last tick found the stream's tail waiting
        self.last_pose: np.ndarray | None = None
        self.utterance_until_ns = 0       # a service utterance owns the arm until then
        self.drop_before_ns = 0           # Prosody stamped before this belongs to a stopped utterance
        self.stopping = False             # stopped: gliding to rest until voice comes again
        self.synchronised = False         # this stream's motion is held to audio + latency
        self.offset_ns: int | None = None   # this stream's frame k plays at its audio stamp + this
        self.roomy_since_ns: int | None = None   # adapting: every hop since then had room to spare
        self.lateness_s = 0.0             # how late the last hop's first frame was (0 = on time)
        self.fell_back = False            # this stream could not be held to its latency
        self.counts = {'late_hops': 0, 'skipped_frames': 0}

    def configure(self, settings: SessionSettings) -> None:
        """New settings; the stream settings apply from the next stream."""
        self.settings = settings

    @property
    def behind_s(self) -> float:
        """How far the motion is behind its sound now.

        The last hop's lateness, or all of this stream's when it could not be held to the latency.
        """
        if self.fell_back:
            return max(0.0, self.offset_ns / 1e9 - self.settings.latency)
        return self.lateness_s

    @property
    def latency_s(self) -> float:
        """From a frame's audio stamp to its motion, in this stream (the setting before one)."""
        if self.offset_ns is None or self.synchronised:
            return self.settings.latency
        return self.offset_ns / 1e9

    # -- input ---------------------------------------------------------------------------------
    def set_enabled(self, enabled: bool) -> None:
        self.enabled = bool(enabled)

    def joint_states(self, positions: np.ndarray, stamp_ns: int) -> None:
        """The joints as measured at `stamp_ns` (ArmPlan.joint_states: refused when impossible)."""
        self.arm.joint_states(positions, stamp_ns)

    @property
    def playback(self):
        """What the controller executes (retarget/playback.TrajectoryPlayback)."""
        return self.arm.playback

    def prosody(self, features, seq: int, stamp_ns: int, voiced: bool, now_ns: int,
                end_of_stream: bool = False) -> list[Hop]:
        """One Prosody frame; the hops it completes (usually none or one).

        `end_of_stream`: the stream's last frame, so its tail is emitted now rather than
        `flush_after` later, when its first frames may be due to play already.
        """
        if stamp_ns < self.drop_before_ns:
            return []          # the tail of a stopped utterance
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
        if end_of_stream and self.expected_seq is not None and seq == self.expected_seq - 1:
            # the stream's last frame again, marked: its end came after the frame had left
            waiting = self.streamer.frames_received > self.streamer.frames_emitted
            return self._emit(self.streamer.flush(), now_ns) if waiting else []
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
        self.last_prosody_ns = now_ns     # (only usable frames count as a stream going on)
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
        self.offset_ns = None
        self.roomy_since_ns = None
        self.lateness_s = 0.0
        self.fell_back = False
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
        waiting = self.streamer.frames_received > self.streamer.frames_emitted and \
            idle > self.settings.flush_after
        # on two ticks in a row: the first after a stall of the node itself may come before the
        # Prosody queued meanwhile
        flush, self.idle_tick = waiting and self.idle_tick, waiting
        if flush:
            # (an unmarked stream's tail: late by design, its predictions played meanwhile)
            return self._emit(self.streamer.flush(), now_ns, report=False)
        if now_ns < self.utterance_until_ns:
            return []
        away = not self.arm.ends_at_rest()
        if (idle > self.settings.rest_after or self.stopping) and self.last_pose is not None and \
                (self.activity > 0 or away):
            return self._glide(now_ns)
        return []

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
        self.stopping = True
        if self.last_pose is None:
            return []
        return self._glide(now_ns, at_once=True)

    def to_rest(self, now_ns: int) -> Hop | None:
        """One trajectory from where the controller is to rest, for shutdown.

        It glides as the stream does (the activity ramps down over `transition`, under the
        limits), in one message, since none can follow. None when the arm is at rest already.
        """
        t = now_ns / 1e9
        if np.abs(self.playback.sample(t) - self.robot.rest).max() <= REST_TOLERANCE and \
                not np.any(self.playback.velocity(t)):
            return None
        activity = np.concatenate([self._ramp_down(self.activity), np.zeros(SETTLE_FRAMES)])
        pose = self.last_pose if self.last_pose is not None else np.zeros(33)
        poses = np.tile(pose, (len(activity), 1))

        def plan(now: int) -> Hop | None:
            return self.arm.anchored(now, self.arm.on_grid(self._earliest(now), now), poses, activity,
                                  kind='rest', replan=plan)

        return plan(now_ns)

    # -- whole utterances ----------------------------------------------------------------------
    def plan_utterance(self, poses: np.ndarray) -> np.ndarray:
        """An utterance's joint positions from rest, for a caller that plays it itself."""
        return Retargeter(self.robot, FRAME_PERIOD).retarget(poses)

    def utterance(self, poses: np.ndarray, start_ns: int, now_ns: int) -> Hop:
        """An utterance whose audio starts at `start_ns` (0 = as soon as possible), to publish now.

        Frame i's pose plays at start + (i + 0.5) frames, the centre of its audio frame, on the
        moving arm's grid (interpolated between frames when the grid is offset); it glides in
        and, after the last frame, back to rest. Frames that can no longer be played on time
        are skipped; ValueError when none is left.
        """
        poses = np.asarray(poses, dtype=np.float64)
        # as soon as possible: a frame after the earliest, for the response to reach the sound
        start = start_ns or self._earliest(now_ns) + FRAME_NS // 2
        centres = start + (np.arange(len(poses)) + 0.5) * FRAME_NS
        step = FRAME_PERIOD / self.settings.transition
        rise = self.activity + step * (1 + np.arange(len(poses)))

        def plan(now: int) -> Hop | None:
            earliest = self._earliest(now)
            running = self.arm.running(now)
            # (on a running grid the first point may come up to half a frame before frame 0's
            # centre, holding its pose: never before the sound starts)
            ref = self.arm.next_ns if running else int(centres[0])
            first = grid_from(ref, max(int(centres[0]) - (FRAME_NS // 2 if running else 0), earliest))
            if first > centres[-1]:
                return None
            grid = np.arange(first, centres[-1] + 1, FRAME_NS, dtype=np.float64)
            sampled = np.column_stack([np.interp(grid, centres, poses[:, j]) for j in range(poses.shape[1])])
            activity = np.concatenate([smoothstep(np.interp(grid, centres, rise)),
                                       self._ramp_down(1.0), np.zeros(SETTLE_FRAMES)])
            held = np.vstack([sampled, np.tile(sampled[-1], (len(activity) - len(grid), 1))])
            kept = centres >= min(first, earliest) - FRAME_NS // 2
            frames = [(round(c), round(c), pose) for c, pose in zip(centres[kept], poses[kept])]
            end_activity = float(min(1.0, np.interp(grid[-1], centres, rise)))
            # (the glide back to rest after its last frame is a prediction: speech that goes on
            # takes over from there)
            hop = self.arm.anchored(now, first, held, activity, kind='utterance', frames=frames,
                                 final=len(grid), lateness=max(0.0, (earliest - centres[0]) / 1e9),
                                 skipped=int(np.sum(~kept)), replan=plan)
            if hop is not None:
                hop.end_activity = end_activity
            return hop

        hop = plan(now_ns)
        if hop is None:
            raise ValueError(f'start_stamp is {(now_ns - start) / 1e9:.3f} s in the past: the '
                             f'utterance would be over before its first point could play')
        return hop


    def utterance_holds_until(self, until_ns: int) -> None:
        """The utterance owns the arm until `until_ns` (UNTIL_RELEASED: until the next call).

        A FollowJointTrajectory goal plays from when the controller accepted it, which may be well
        after `utterance()`, until its result came.
        """
        self.utterance_until_ns = until_ns

    # -- output --------------------------------------------------------------------------------
    def ready(self, hop: Hop, now_ns: int) -> Hop | None:
        """`hop` as it may be sent at `now_ns`: itself, planned again from now, or None.

        Planning took so long (a busy computer) that, sent now, it could reach the controller
        after the path it starts with: it is planned again from now (its frames that can no
        longer play on time are skipped). None when nothing of it can still play.
        """
        if now_ns <= hop.send_by_ns:
            return hop
        return hop.replan(now_ns) if hop.replan is not None else None

    def sent(self, hop: Hop, now_ns: int) -> None:
        """`hop` was published at `now_ns`: the controller now executes it."""
        self.arm.sent(hop, now_ns)
        self.lateness_s = hop.lateness_s
        if hop.skipped:
            self._count_late(hop.skipped)
        if hop.kind == 'utterance':
            # the stream waits until its last frame; then it glides back to rest, unless speech
            # goes on
            self.utterance_until_ns = max(self.utterance_until_ns, hop.final_end_ns)
            self.last_pose, self.activity = hop.pose, hop.end_activity
        elif hop.kind == 'rest':
            self.activity = 0.0

    def _emit(self, frames: list, now_ns: int, voiced_recently: bool | None = None,
              predicted: list = (), report: bool = True) -> list[Hop]:
        """Plan a hop of a stream's final frames followed by its `predicted` ones.

        The next hop replaces the predicted ones, but if it comes late the arm keeps moving
        instead of stopping and lurching.
        """
        if not frames:
            return []
        activities = self._ramp([index for index, _ in frames], voiced_recently)
        poses = np.array([pose for _, pose in frames])
        self.last_pose = poses[-1]
        if now_ns < self.utterance_until_ns:
            return []         # an utterance owns the arm
        index0 = frames[0][0]
        resyncs = self.arm.resyncs
        earliest = self._earliest(now_ns)
        if self.offset_ns is None:
            self.offset_ns = self._first_offset(index0, earliest, now_ns)
            if self.synchronised and self._frame_ns(index0) < earliest:
                # from its first hop on it could not keep up: as soon as possible, not at all
                self.synchronised, self.fell_back = False, True
                self.offset_ns = self._first_offset(index0, earliest, now_ns)
        if not self.synchronised:
            self._adapt((earliest - self._frame_ns(index0)) / 1e9, now_ns)
        if self.fell_back:
            self.report.warn('behind', f'the pipeline needs more than latency = '
                                       f'{self.settings.latency} s: this stream plays as soon as it '
                                       f'can, {1e3 * self.behind_s:.0f} ms behind its sound; raise '
                                       f'latency (gesture_node, in seconds)')
        elif self.synchronised:
            self.report.clear('behind')
        audio = [self._audio_ns(index) for index, _ in frames]
        ahead = np.array([pose for _, pose in predicted]) if len(predicted) else np.zeros((0, poses.shape[1]))
        everything = np.vstack([poses, ahead])
        activity = np.concatenate([activities, np.full(len(ahead), activities[-1])])
        start = self._frame_ns(index0)

        def plan(now: int) -> Hop | None:
            soon = self._earliest(now)
            skip = max(0, -(-(soon - start) // FRAME_NS))     # frames that can no longer play on time
            if skip >= len(everything):
                return None
            kept = [(a, start + (skip + j) * FRAME_NS, pose)
                    for j, (a, pose) in enumerate(zip(audio[skip:], poses[skip:]))]
            return self.arm.anchored(now, start + skip * FRAME_NS, everything[skip:], activity[skip:],
                                  kind='stream', frames=kept, final=max(0, len(poses) - skip),
                                  lateness=max(0.0, (soon - start) / 1e9) if report else 0.0,
                                  skipped=min(skip, len(poses)) if report else 0, replan=plan)

        hop = plan(now_ns)
        if report:
            self._report_lateness(hop.lateness_s if hop else (earliest - start) / 1e9)
            if hop is None:                   # nothing of it could still play
                self._count_late(len(poses))
        if hop is None and self.arm.resyncs > resyncs:     # found elsewhere now: send it to hold there
            hop = self.arm.hold(now_ns, self.last_pose)
        return [hop] if hop is not None else []

    def _ramp(self, indices: list, voiced_recently: bool | None) -> np.ndarray:
        """The activity (smoothstepped) at each frame: towards 1 while speaking, else towards 0."""
        s = self.settings
        step = FRAME_PERIOD / s.transition
        out = []
        for index in indices:
            speaking = voiced_recently
            if speaking is None:
                t = self._audio_ns(index)
                speaking = self.last_voiced_ns is not None and (t - self.last_voiced_ns) / 1e9 <= s.rest_after
            target = 1.0 if (speaking and self.enabled) else 0.0
            self.activity = float(np.clip(self.activity + np.sign(target - self.activity) * step, 0, 1))
            out.append(smoothstep(self.activity))
        return np.array(out)

    def _ramp_down(self, activity: float) -> np.ndarray:
        """The smoothstepped activity of the frames after one at `activity`, down to 0."""
        step = FRAME_PERIOD / self.settings.transition
        return smoothstep(activity - step * np.arange(1, int(np.ceil(activity / step)) + 1))

    def _glide(self, now_ns: int, at_once: bool = False) -> list[Hop]:
        """A hop toward rest, with the rest of the way predicted (a late tick does not stall it)."""
        activity = np.concatenate([self._ramp([None] * TICK_FRAMES, False),
                                   self._ramp_down(self.activity), np.zeros(SETTLE_FRAMES)])
        poses = np.tile(self.last_pose, (len(activity), 1))
        follow_on = None if at_once else self.arm.next_ns

        def plan(now: int) -> Hop | None:
            earliest = self._earliest(now)
            start = follow_on if follow_on is not None and follow_on >= earliest else \
                self.arm.on_grid(earliest, now)
            return self.arm.anchored(now, start, poses, activity, kind='glide', final=TICK_FRAMES,
                                  replan=plan)

        hop = plan(now_ns)
        return [hop] if hop is not None else []

    # -- planning --------------------------------------------------------------------------------
    def _earliest(self, now_ns: int) -> int:
        return self.arm.earliest(now_ns, self.settings.lead_time, self.settings.resync_threshold)

    def _first_offset(self, index0: int, earliest: int, now_ns: int) -> int:
        """The stream's offset from audio stamp to play time, set by its first hop."""
        audio = self._audio_ns(index0)
        if self.synchronised:
            return self.arm.on_grid(audio + round(self.settings.latency * 1e9), now_ns, nearest=True) - audio
        return self.arm.on_grid(earliest, now_ns) - audio

    def _adapt(self, lateness: float, now_ns: int) -> None:
        """An unsynchronised stream's latency, adapted to how late its hops come.

        A frame up when this hop would be late (the rest of its lateness skips ahead), a frame
        down once every hop for ADAPT_QUIET_S had two frames to spare.
        """
        if lateness > 0:
            self.offset_ns += FRAME_NS
            self.roomy_since_ns = None
        elif lateness <= -2 * FRAME_PERIOD:
            if self.roomy_since_ns is None:
                self.roomy_since_ns = now_ns
            elif now_ns - self.roomy_since_ns >= ADAPT_QUIET_S * 1e9:
                self.offset_ns -= FRAME_NS
                self.roomy_since_ns = now_ns
        else:
            self.roomy_since_ns = None

    def _count_late(self, skipped: int) -> None:
        self.counts['late_hops'] += 1
        self.counts['skipped_frames'] += skipped

    def _report_lateness(self, lateness: float) -> None:
        if lateness > LATE_S:
            what = 'its sound' if self.synchronised else 'the stream\'s schedule'
            self.report.warn('late', f'motion is {1e3 * lateness:.0f} ms behind {what}: skipping the '
                                     f'frames it can no longer play on time (is the computer too busy?)')
        else:
            self.report.clear('late')

    def _frame_ns(self, index: int) -> int:
        """When frame `index` of the current stream plays."""
        return self._audio_ns(index) + self.offset_ns

    def _audio_ns(self, index: int) -> int:
        """The audio stamp of frame `index`'s centre in the current stream."""
        return self.stream_start_ns + round((index + 0.5) * FRAME_NS)
