"""streaming/session.py: gesture_node's decisions on a simulated clock (no ROS).

What the controller is commanded is checked with retarget/audit.py, which rebuilds it from the
messages by the controller's rules without the session's own playback or planning code.
"""

from __future__ import annotations

import numpy as np
import pytest

from cospeech_ros.model.generate import generate_poses, load_model
from cospeech_ros.retarget.audit import LimitAudit
from cospeech_ros.retarget.limits import JointLimits, RateLimiter
from cospeech_ros.retarget.robot import RobotConfig
from cospeech_ros.streaming.arm import DELIVERY_MIN_NS, Hop
from cospeech_ros.streaming.session import (
    TICK_FRAMES,
    UNTIL_RELEASED,
    GestureSession,
    SessionSettings,
)
from cospeech_ros.timebase import FRAME_NS, FRAME_PERIOD

UPSTREAM_NS = 150_000_000     # Prosody arrives 150 ms after its stamp (prosody lookahead, hop)
LEAD_NS = round(SessionSettings().lead_time * 1e9)


@pytest.fixture(scope='module')
def bundle():
    return load_model(None)


def speech_features(n: int, seed: int = 0) -> np.ndarray:
    """Loud, varying prosody (the shipped model gestures on it)."""
    rng = np.random.default_rng(seed)
    t = np.arange(n) * FRAME_PERIOD
    f0 = 1.2 + 0.3 * np.sin(2 * np.pi * 0.7 * t)
    energy = 0.02 + 0.01 * np.abs(np.sin(2 * np.pi * 1.3 * t))
    return np.column_stack([energy, rng.normal(0, .003, n), rng.normal(0, .0005, n),
                            f0, rng.normal(0, .01, n), rng.normal(0, .001, n)])


def audit_for(robot: RobotConfig) -> LimitAudit:
    lim = robot.limits
    return LimitAudit(lim.lower, lim.upper, lim.velocity, lim.acceleration, robot.rest)


def received(audit: LimitAudit, hop, arrival_ns: int) -> list:
    return audit.receive(arrival_ns / 1e9, hop.stamp_ns / 1e9,
                         hop.first + FRAME_PERIOD * np.arange(len(hop.positions)), hop.positions)


class Clock:
    """Drives a session as gesture_node does and hands what it sends to an independent audit,
    each message landing `delay_ns` after it was sent (a callable of the message's number)."""

    def __init__(self, session: GestureSession, delay_ns=lambda k: 0) -> None:
        self.session, self.now, self.seq, self.sent = session, 0, 0, []
        self.audit = audit_for(session.robot)
        self.audit.acceleration = session.robot.limits.acceleration / session.settings.acceleration_scale
        self.delay_ns = delay_ns

    def send(self, hops) -> None:
        for hop in hops:
            hop = self.session.ready(hop, self.now)
            if hop is None:
                continue
            self.session.sent(hop, self.now)
            self.sent.append((self.now, hop))
            received(self.audit, hop, self.now + self.delay_ns(len(self.sent)))

    def speak(self, features, stamp_ns=None, upstream_ns: int = FRAME_NS) -> None:
        """Real-time Prosody, each frame arriving `upstream_ns` after its audio stamp (the stamps
        go on from the stream's first frame; `stamp_ns(seq)` gives others)."""
        for frame in features:
            if self.seq == 0:
                self.stamp0 = self.now + FRAME_NS - upstream_ns - FRAME_NS // 2
            stamp = stamp_ns(self.seq) if stamp_ns else self.stamp0 + round((self.seq + 0.5) * FRAME_NS)
            self.now = max(self.now, stamp + upstream_ns)      # (a backlog comes at once)
            self.send(self.session.prosody(frame, self.seq, stamp, True, self.now))
            self.seq += 1
            if self.seq % TICK_FRAMES == 0:
                self.send(self.session.tick(self.now))

    def idle(self, seconds: float) -> None:
        for _ in range(round(seconds / (TICK_FRAMES * FRAME_PERIOD))):
            self.now += TICK_FRAMES * FRAME_NS
            self.send(self.session.tick(self.now))

    def at(self, t_ns: int) -> np.ndarray:
        """What the controller is commanded at `t_ns` (by the audit's account)."""
        return self.audit.state(t_ns / 1e9)[0]


def gesturing(bundle, name: str, settings: SessionSettings | None = None):
    """A session that has streamed 3 s of speech: (robot, session, clock)."""
    robot = RobotConfig.load(name)
    session = GestureSession(bundle, robot, settings or SessionSettings())
    clock = Clock(session)
    clock.speak(speech_features(60))
    assert np.abs(clock.at(clock.now) - robot.rest).max() > 0.1, 'the arm should be gesturing by now'
    return robot, session, clock


def frame_times(sent) -> dict[int, tuple[int, int]]:
    """Audio stamp -> (when its pose plays, when its hop was sent), over the hops sent."""
    return {audio: (play, at) for at, hop in sent for audio, play, _ in hop.frames if audio}


def test_a_stream_is_led_in_by_the_path_the_controller_executes_and_ends_in_a_stop(bundle):
    _, session, clock = gesturing(bundle, 'sim')
    assert clock.audit.violations == []
    lim = session.robot.limits
    for (_, previous), (at, hop) in zip(clock.sent, clock.sent[1:]):
        # before its new motion, each hop repeats what the one before commanded at those times
        times = np.array([hop.time_ns(i) for i in range(hop.new_at)])
        assert len(times) and times[0] > at and hop.time_ns(hop.new_at) >= at + LEAD_NS
        before = np.array([previous.positions[(t - previous.time_ns(0)) // FRAME_NS] for t in times
                           if t <= previous.time_ns(len(previous.positions) - 1)])
        np.testing.assert_allclose(hop.positions[:len(before)], before, atol=1e-12)
        # and ends still: its last steps brake within the planned acceleration
        v = np.diff(hop.positions[-3:], axis=0) / FRAME_PERIOD
        assert np.all(np.abs(v[-1]) <= lim.acceleration * FRAME_PERIOD * (1 + 1e-9))


def test_every_frame_plays_once_on_its_schedule_and_the_hops_are_always_in_time(bundle):
    # latency 0: the stream's frames play a fixed delay after their audio, the first hop's
    _, session, clock = gesturing(bundle, 'nao')
    played = frame_times(clock.sent)
    delays = {play - audio for audio, (play, _) in played.items()}
    assert len(delays) == 1, f'the delay changed within the stream: {sorted(delays)}'
    assert session.latency_s == pytest.approx(delays.pop() / 1e9)
    # each frame was sent at least lead_time - one frame - DELIVERY_MIN before it plays
    assert min(play - at for play, at in played.values()) >= LEAD_NS - FRAME_NS - DELIVERY_MIN_NS
    assert session.counts == {'late_hops': 0, 'skipped_frames': 0}


@pytest.mark.parametrize('latency', [0.75, 0.9])
def test_with_a_latency_each_frame_plays_at_its_audio_stamp_plus_latency(bundle, latency):
    _, session, clock = gesturing(bundle, 'sim', SessionSettings(latency=latency))
    clock.speak(speech_features(40, seed=1), upstream_ns=UPSTREAM_NS)
    played = frame_times(clock.sent)
    assert len(played) > 90
    assert all(play - audio == round(latency * 1e9) for audio, (play, _) in played.items())
    assert 'late' not in {cause for cause, _ in session.report.warnings}
    assert clock.audit.violations == []


@pytest.mark.parametrize('robot_name', ['sim', 'nao', 'pepper'])
def test_messages_landing_up_to_lead_time_minus_a_frame_late_join_within_every_limit(bundle, robot_name):
    """Each hop starts with the controller's own path: whenever the message lands within its
    lead, the controller goes on along that path into the new motion. Later than that, the
    audit sees the jump (so the audit, and this test, can fail)."""
    robot = RobotConfig.load(robot_name)
    tolerance = LEAD_NS - FRAME_NS - DELIVERY_MIN_NS
    for latency in (0.0, 0.7):
        rng = np.random.default_rng(1)
        session = GestureSession(bundle, robot, SessionSettings(latency=latency))
        clock = Clock(session, lambda k, rng=rng: round(rng.uniform(0, tolerance)))
        clock.speak(speech_features(100), upstream_ns=UPSTREAM_NS)
        clock.idle(3.0)
        assert clock.audit.violations == [], clock.audit.summary()
        np.testing.assert_allclose(clock.at(clock.now + 5 * 10**9), robot.rest, atol=1e-9)
    late = Clock(GestureSession(bundle, robot), lambda k: LEAD_NS + FRAME_NS)
    late.speak(speech_features(100))
    assert {v.kind for v in late.audit.violations} >= {'jump'}


def test_a_stalled_pipeline_skips_ahead_instead_of_queueing(bundle):
    """Prosody held up for 0.8 s and then delivered at once (a busy computer): the frames that
    can no longer play on time are skipped, the rest play at audio + latency as before, and the
    hop is reported late with how late; the motion does not fall behind for the rest of it."""
    latency = 0.7
    session = GestureSession(bundle, RobotConfig.load('sim'), SessionSettings(latency=latency))
    clock = Clock(session)
    features = speech_features(120)
    stall = range(40, 56)                       # frames 40-55 arrive together, 0.8 s late
    for seq, frame in enumerate(features):
        stamp = 10**9 + round((seq + 0.5) * FRAME_NS)
        clock.now = max(clock.now, stamp + UPSTREAM_NS + (stall.stop - seq) * FRAME_NS * (seq in stall))
        clock.send(session.prosody(frame, seq, stamp, True, clock.now, seq == len(features) - 1))
        if seq % TICK_FRAMES == 0:
            clock.send(session.tick(clock.now))
    played = frame_times(clock.sent)
    assert all(play - audio == round(latency * 1e9) for audio, (play, _) in played.items())
    late = [message for cause, message in session.report.warnings if cause == 'late']
    assert late and 'ms behind its sound' in late[0]
    assert session.counts['late_hops'] >= 1 and session.counts['skipped_frames'] >= 4
    skipped = {10**9 + round((k + 0.5) * FRAME_NS) for k in range(len(features))} - set(played)
    assert skipped and max(skipped) < 10**9 + 60 * FRAME_NS, 'frames after the stall were skipped'
    assert session.behind_s == 0 and clock.audit.violations == []


def test_an_unsynchronised_stream_adapts_its_delay_by_whole_frames(bundle):
    """Latency 0: the first hop sets the delay; each hop that comes later raises it a frame (what
    it is later still is skipped), and room to spare for ADAPT_QUIET_S lowers it again."""
    from cospeech_ros.streaming.session import ADAPT_QUIET_S

    session = GestureSession(bundle, RobotConfig.load('sim'))
    clock = Clock(session)
    clock.speak(speech_features(20))
    first = session.offset_ns
    clock.speak(speech_features(20, seed=1), upstream_ns=FRAME_NS + 70_000_000)   # 70 ms slower
    raised = session.offset_ns
    assert raised - first == 2 * FRAME_NS
    clock.speak(speech_features(round(ADAPT_QUIET_S / FRAME_PERIOD) + 20, seed=2))  # fast again
    assert first <= session.offset_ns < raised
    # (70 ms: a frame up and one skipped, then the next frame up)
    assert session.counts['skipped_frames'] == 1 and clock.audit.violations == []
    delays = sorted({play - audio for audio, (play, _) in frame_times(clock.sent).items()})
    assert delays[0] == first and delays[-1] == raised
    assert all(d % FRAME_NS == first % FRAME_NS for d in delays)


def planned_not_sent(session, clock) -> Hop:
    """The last of the hops 4 more frames of speech bring, planned but not sent yet."""
    hops = []
    for frame in speech_features(4, seed=3):
        clock.now += FRAME_NS
        hops += session.prosody(frame, clock.seq, clock.now - FRAME_NS, True, clock.now)
        clock.seq += 1
    return hops[-1]


def test_a_hop_sent_too_late_for_its_lead_is_planned_again_from_then(bundle):
    _, session, clock = gesturing(bundle, 'sim')
    hop = planned_not_sent(session, clock)
    assert session.ready(hop, hop.send_by_ns) is hop
    later = hop.send_by_ns + 5_000_000                  # planning took 5 ms too long
    again = session.ready(hop, later)
    assert again is not hop and again.stamp_ns == later
    assert again.time_ns(again.new_at) >= later + LEAD_NS - 1
    # its frames keep their schedule; those that can no longer play on time are left out
    assert again.skipped >= 1 and again.lateness_s > 0
    assert [play for _, play, _ in again.frames] == [play for _, play, _ in hop.frames][again.skipped:]
    clock.now = later
    clock.send([again])
    assert clock.audit.violations == []
    assert session.ready(hop, hop.time_ns(len(hop.positions) - 1) + 1) is None


def test_a_hop_sent_at_its_deadline_may_still_take_the_delivery_margin_to_arrive(bundle):
    # sent as late as ready() lets it go out unchanged, and delivered up to 40 ms after that
    # (a loaded machine's middleware): the controller is still on the path the hop starts with
    _, session, clock = gesturing(bundle, 'sim')
    hop = planned_not_sent(session, clock)
    clock.now = hop.send_by_ns
    clock.delay_ns = lambda k: 40_000_000
    clock.send([hop])
    assert clock.sent[-1][1] is hop and clock.audit.violations == []


def test_a_trajectory_never_followed_stops_the_arm_within_the_limits(bundle):
    # the last hop of a stream that then stalls for good: the arm brakes to a stop
    _, _, clock = gesturing(bundle, 'pepper')
    last = clock.sent[-1][1]
    state = clock.audit.state(last.time_ns(len(last.positions) - 1) / 1e9)
    assert not np.any(state[1]), 'the commanded path should end still'
    assert clock.audit.violations == []


def test_a_service_utterance_mid_gesture_plays_each_frame_at_its_audio_centre(bundle):
    robot, session, clock = gesturing(bundle, 'sim')
    poses = generate_poses(bundle, speech_features(40, seed=1), 0, None)
    start = clock.now + 200_000_000 + 12_345_678      # off the running trajectory's 50 ms grid
    hop = session.utterance(poses, start, clock.now)
    assert hop.kind == 'utterance' and hop.skipped == 0 and hop.lateness_s == 0
    assert [play for _, play, _ in hop.frames] == [start + round((i + 0.5) * FRAME_NS) for i in range(40)]
    clock.send([hop])
    # the points lie on the moving arm's grid; the poses between them are interpolated
    point_times = {hop.time_ns(i) % FRAME_NS for i in range(len(hop.positions))}
    assert len(point_times) == 1
    # while it plays (and glides back to rest) the stream publishes nothing
    sent_before = len(clock.sent)
    clock.speak(speech_features(30, seed=2))
    assert len(clock.sent) == sent_before
    end = hop.time_ns(len(hop.positions) - 1)
    np.testing.assert_allclose(clock.at(end), robot.rest, atol=1e-9)
    # after it, new speech gestures again, within the limits all the way
    clock.now, clock.seq = max(clock.now, end), 0
    clock.speak(speech_features(40, seed=3))
    assert len(clock.sent) > sent_before and clock.audit.violations == []


def test_an_utterance_starting_too_soon_skips_what_it_cannot_play_on_time(bundle):
    session = GestureSession(bundle, RobotConfig.load('sim'))
    poses = generate_poses(bundle, speech_features(20), 0, None)
    now = 2_000_000_000
    hop = session.utterance(poses, now - 60_000_000, now)        # its sound started 60 ms ago
    plays = [play for _, play, _ in hop.frames]
    assert plays[0] >= now + LEAD_NS - FRAME_NS // 2 and hop.skipped == 20 - len(plays)
    assert hop.lateness_s == pytest.approx(LEAD_NS / 1e9 + 0.06 - 0.025, abs=1e-9)
    assert all(p == now - 60_000_000 + round((i + 0.5) * FRAME_NS)
               for i, p in zip(range(hop.skipped, 20), plays))
    with pytest.raises(ValueError, match='in the past'):
        session.utterance(poses, now - 1_500_000_000, now)


def test_an_utterance_held_past_its_planned_end_keeps_the_arm_until_released(bundle):
    # a FollowJointTrajectory goal accepted late plays past the end utterance() planned: the
    # glide to rest on the topic would abort it, so nothing goes out until its result came
    _, session, clock = gesturing(bundle, 'sim')
    clock.idle(3.0)
    poses = generate_poses(bundle, speech_features(20, seed=1), 0, None)
    hop = session.utterance(poses, 0, clock.now)
    session.utterance_holds_until(UNTIL_RELEASED)
    clock.send([hop])
    sent_before = len(clock.sent)
    clock.speak(speech_features(60, seed=2))
    clock.idle(3.0)                       # well past the 1 s it was planned to play
    assert len(clock.sent) == sent_before
    session.utterance_holds_until(clock.now)
    clock.seq = 0
    clock.speak(speech_features(20, seed=3))
    assert len(clock.sent) > sent_before


def test_mute_and_silence_glide_to_rest(bundle):
    robot = RobotConfig.load('nao')
    session = GestureSession(bundle, robot)
    clock = Clock(session)
    clock.speak(speech_features(60))
    assert session.activity == 1.0
    session.set_enabled(False)
    clock.speak(speech_features(int(0.8 / FRAME_PERIOD), seed=4))   # transition 0.6 s + a hop
    assert session.activity == 0.0
    session.set_enabled(True)
    clock.speak(speech_features(40, seed=5))
    assert session.activity == 1.0
    clock.idle(3.0)                      # the stream's tail is flushed, then the arm goes to rest
    # on rest, not near it: the glide lands on it once within 1e-4 rad
    np.testing.assert_array_equal(clock.at(clock.now), robot.rest)
    assert session.streamer.frames_emitted == session.streamer.frames_received
    assert clock.audit.violations == []
    sent = len(clock.sent)
    clock.idle(1.0)
    assert len(clock.sent) == sent, 'at rest, nothing more to send'


@pytest.mark.parametrize('name', ['nao', 'pepper'])
def test_the_glide_to_rest_goes_on_smoothly_even_when_a_tick_comes_late(bundle, name):
    # each glide hop predicts the rest of the way, so a tick that comes 0.4 s late does not stop it
    robot = RobotConfig.load(name)
    session = GestureSession(bundle, robot)
    clock = Clock(session)
    clock.speak(speech_features(30))
    spoken = len(clock.sent)
    clock.idle(1.4)
    clock.now += 400_000_000
    clock.idle(2.0)
    glide = [hop for _, hop in clock.sent[spoken:] if hop.kind == 'glide']
    assert len(glide) > 5
    t = np.arange(clock.sent[spoken][0], clock.now, 10_000_000)
    path = np.array([clock.at(u) for u in t])
    assert np.abs(np.diff(path, axis=0)).max() > 0, 'the glide should move the arm'
    speed = np.abs(np.diff(path, axis=0)) / 0.01
    assert np.all(speed <= robot.limits.velocity * (1 + 1e-6))
    np.testing.assert_array_equal(path[-1], robot.rest)
    assert clock.audit.violations == []


@pytest.mark.parametrize('scale', [1.0, 0.7, 0.4])
def test_motion_is_planned_within_the_acceleration_scale(bundle, scale):
    # a hop's points change speed by at most scale x the limit per frame: the margin that lets
    # an arm a control step behind its commands brake for a reversal (bench/bench_tracking.py)
    robot = RobotConfig.load('sim')
    session = GestureSession(bundle, robot, SessionSettings(acceleration_scale=scale))
    clock = Clock(session)
    clock.speak(speech_features(120))
    clock.idle(3.0)
    used = max(float((np.abs(np.diff(hop.positions, 2, axis=0)) /
                      (robot.limits.acceleration * FRAME_PERIOD ** 2)).max())
               for _, hop in clock.sent if len(hop.positions) > 2)
    assert used == pytest.approx(scale, rel=1e-6)      # all of the budget, none beyond it
    with pytest.raises(ValueError, match='acceleration scale'):
        robot.with_acceleration_scale(1.5)


def test_a_problem_is_reported_again_after_it_cleared(bundle):
    session = GestureSession(bundle, RobotConfig.load('sim'))
    bad = np.full(6, np.nan)
    session.prosody(bad, 0, FRAME_NS, True, FRAME_NS)
    session.prosody(speech_features(1)[0], 0, 2 * FRAME_NS, True, 2 * FRAME_NS)
    session.prosody(bad, 1, 3 * FRAME_NS, True, 3 * FRAME_NS)
    assert [c for c, _ in session.report.warnings] == ['nan', 'nan']
    assert 'nan' in session.report.cleared


def test_frames_that_cannot_be_used_do_not_keep_the_arm_up(bundle):
    # NaN frames after speech are no speech: the arm rests as after silence
    robot, session, clock = gesturing(bundle, 'sim')
    for _ in range(round(3.0 / FRAME_PERIOD)):
        clock.now += FRAME_NS
        clock.send(session.prosody(np.full(6, np.nan), clock.seq, clock.now, True, clock.now))
        clock.seq += 1
        if clock.seq % TICK_FRAMES == 0:
            clock.send(session.tick(clock.now))
    np.testing.assert_array_equal(clock.at(clock.now), robot.rest)


def test_a_nonfinite_target_holds_the_joint_instead_of_moving_it():
    limits = JointLimits([-1, -1], [1, 1], [10, 10], [100, 100])
    limiter = RateLimiter(limits, 0.05, [0.5, 0.5])
    for _ in range(20):
        limiter.step([0.8, 0.8])
    held = limiter.position.copy()
    for target in ([np.nan, 0.8], [np.inf, 0.8], [-np.inf, 0.8]):
        position = limiter.step(target)
    assert position[0] == pytest.approx(held[0])          # not 0 rad, not a joint limit
    assert limiter.nonfinite_targets == 3


def test_the_brake_stops_every_joint_within_its_limits():
    limits = JointLimits([-1, -1, -1], [1, 1, 1], [3, 3, 3], [10, 10, 10])
    limiter = RateLimiter(limits, 0.05, [0.0, 0.9, -0.5], velocity=[2.5, 0.5, -1.0])
    stop = limiter.brake()
    path = np.vstack([[0.0, 0.9, -0.5], stop])
    v = np.vstack([[2.5, 0.5, -1.0], np.diff(path, axis=0) / 0.05, [0, 0, 0]])
    assert np.all(np.abs(np.diff(v, axis=0)) <= 10 * 0.05 + 1e-9)
    assert np.all(path <= 1) and np.all(path >= -1) and not np.any(limiter.velocity)
    assert len(RateLimiter(limits, 0.05, [0.2, 0, 0]).brake()) == 0


def test_shutdown_glides_to_rest_within_the_limits_in_one_trajectory(bundle):
    robot, session, clock = gesturing(bundle, 'pepper')
    hop = session.to_rest(clock.now)
    assert hop is not None and hop.kind == 'rest'
    clock.send([hop])
    np.testing.assert_array_equal(hop.positions[-1], robot.rest)
    assert clock.audit.violations == []
    assert session.to_rest(hop.time_ns(len(hop.positions) - 1) + FRAME_NS) is None   # at rest


def test_a_tail_flushed_after_its_lookahead_played_goes_on_along_the_path(bundle, tmp_path):
    # The stream's last hop carries its lookahead as predicted points; once Prosody stops, the
    # tail comes flush_after later, when the controller has played those predictions. The frames
    # due by then are left out and the rest play on the stream's schedule, so the arm goes on
    # instead of turning back: test_launch_pipeline's sim arm lagged 0.52 rad behind that turn.
    from inputs import espeak

    from cospeech_ros.features.audio import read_wav
    from cospeech_ros.features.prosody import extract_prosody
    from cospeech_ros.model.generate import chunk_frames_for
    from cospeech_ros.streaming.gesture_stream import StreamSettings

    wav = espeak(tmp_path / 'en.wav', 'Hello! I am a robot, and when I speak my arms move with my voice.')
    robot = RobotConfig.load('sim')
    stream = StreamSettings(chunk_frames=chunk_frames_for(bundle, -1))   # as gesture_node runs
    session = GestureSession(bundle, robot, SessionSettings(stream=stream))
    clock = Clock(session)
    arm = RateLimiter(robot.limits, 0.01, robot.rest)     # the arm, at 100 Hz
    lag, t = [], 0

    def follow():                         # the arm up to now, on what the controller commands
        nonlocal t
        while t < clock.now:
            t += 10_000_000
            target = clock.at(t)
            lag.append(float(np.abs(target - arm.step(target)).max()))

    for frame in extract_prosody(read_wav(wav)).features:
        clock.speak([frame])
        follow()
    speech_end, speaking = clock.now, len(lag)
    for _ in range(10):
        clock.idle(TICK_FRAMES * FRAME_PERIOD)
        follow()
    # what plays of the tail plays on the stream's schedule; the rest played as predictions
    # (late by design, not reported: speech_node marks its last frame instead)
    played = frame_times(clock.sent)
    tail = [play - audio for audio, (play, at) in played.items() if at > speech_end]
    assert set(tail) <= {session.offset_ns}
    assert len({(play - audio) % FRAME_NS for audio, (play, _) in played.items()}) == 1
    assert len(played) < session.streamer.frames_emitted and session.counts['skipped_frames'] == 0
    assert clock.audit.violations == []
    # the arm follows the tail as closely as the speech (turning back along its path, seed 2's
    # tail lagged 0.28 rad behind against 0.17 in its speech; its brake and glide: a few 0.01)
    assert max(lag[speaking:]) <= max(max(lag[:speaking]), 0.05), \
        f'the arm lagged {max(lag[speaking:]):.3f} rad behind the tail, ' \
        f'{max(lag[:speaking]):.3f} in the speech'


@pytest.mark.parametrize('marked', [True, False])
def test_a_last_frame_marked_end_of_stream_emits_the_tail_when_it_comes(bundle, marked):
    """speech_node marks an utterance's end: its last lookahead_frames leave with the last frame,
    each on its sound; unmarked, they wait for flush_after without Prosody, and those that can
    no longer play on time are skipped."""
    from cospeech_ros.speech.playout import SPEECH_LATENCY

    session = GestureSession(bundle, RobotConfig.load('sim'), SessionSettings(latency=SPEECH_LATENCY))
    clock = Clock(session)
    features = speech_features(80)
    for seq, frame in enumerate(features):
        stamp = 10 ** 9 + round((seq + 0.5) * FRAME_NS)
        clock.now = stamp + UPSTREAM_NS
        end = marked and seq == len(features) - 1
        clock.send(session.prosody(frame, seq, stamp, True, clock.now, end_of_stream=end))
        if seq % TICK_FRAMES == 0:
            clock.send(session.tick(clock.now))
    last_arrived = clock.now
    clock.idle(1.0)                                    # 1 s without Prosody
    played = frame_times(clock.sent)
    audio = [10 ** 9 + round((k + 0.5) * FRAME_NS) for k in range(len(features))]
    assert all(play - a == round(SPEECH_LATENCY * 1e9) for a, (play, _) in played.items())
    if not marked:
        # its tail waited for flush_after without Prosody (on two ticks: the first after a stall
        # may come before the frames); what of it could no longer play on time is left out
        if audio[-1] in played:
            assert played[audio[-1]][1] - last_arrived > session.settings.flush_after * 1e9
        return
    assert sorted(played) == audio
    assert played[audio[-1]][1] == last_arrived
    assert 'late' not in {cause for cause, _ in session.report.warnings}


def test_a_latency_the_pipeline_cannot_meet_is_reported_with_how_late(bundle):
    # 0.2 s: no frame could play at audio + latency, so the stream plays as soon as it can, a
    # fixed delay behind its sound (never queued, never growing), and says by how much
    session = GestureSession(bundle, RobotConfig.load('sim'), SessionSettings(latency=0.2))
    clock = Clock(session)
    clock.speak(speech_features(40), upstream_ns=UPSTREAM_NS)
    behind = [message for cause, message in session.report.warnings if cause == 'behind']
    assert behind and 'raise latency' in behind[0]
    delays = {play - audio for audio, (play, _) in frame_times(clock.sent).items()}
    assert len(delays) == 1 and delays.pop() > 0.4e9
    assert session.behind_s == pytest.approx(session.latency_s - 0.2) and session.behind_s > 0.2
    assert clock.audit.violations == []


def test_stop_glides_to_rest_from_where_the_controller_is_and_drops_the_rest(bundle):
    robot, session, clock = gesturing(bundle, 'sim', SessionSettings(latency=0.6))
    clock.now += 10_000_000
    assert np.abs(clock.at(clock.now) - robot.rest).max() > 0.05, 'not gesturing: nothing to stop'
    hops = session.stop(clock.now, clock.now)
    assert len(hops) == 1 and hops[0].kind == 'glide'
    assert hops[0].time_ns(hops[0].new_at) < clock.now + LEAD_NS + FRAME_NS   # at once
    clock.send(hops)
    # the stopped utterance's Prosody, still arriving, is dropped
    assert session.prosody(speech_features(1)[0], 999, clock.now - FRAME_NS, True, clock.now) == []
    # the glide goes on without waiting rest_after, and reaches rest within the limits
    clock.idle(1.5)
    np.testing.assert_array_equal(clock.at(clock.now), robot.rest)
    assert clock.audit.violations == []
    # new speech after the stop starts a new stream and gestures again
    clock.seq = 0
    before = len(clock.sent)
    clock.speak(speech_features(40))
    assert any(hop.frames for _, hop in clock.sent[before:])


def test_a_stream_stamped_off_the_ros_clock_plays_as_soon_as_possible(bundle):
    """A bag replayed with its recorded stamps: no latency can be held to, so no hop waits for
    one (nor is reported late); the stream's delay is its first hop's, as with latency 0."""
    session = GestureSession(bundle, RobotConfig.load('sim'), SessionSettings(latency=0.7))
    clock = Clock(session)
    clock.now = 3600 * 10 ** 9                 # the clock runs an hour ahead of the stamps
    clock.speak(speech_features(60), stamp_ns=lambda seq: 10 ** 9 + round((seq + 0.5) * FRAME_NS))
    causes = {cause for cause, _ in session.report.warnings}
    assert 'late' not in causes
    assert not session.synchronised
    played = frame_times(clock.sent)
    assert played and min(play - at for play, at in played.values()) < 0.2e9


def test_an_hour_old_stream_is_not_held_to_its_latency(bundle):
    session = GestureSession(bundle, RobotConfig.load('sim'), SessionSettings(latency=0.7))
    stamp = 10 ** 9
    session.prosody(speech_features(1)[0], 0, stamp, True, stamp + 3600 * 10 ** 9)
    assert 'clock' in {cause for cause, _ in session.report.warnings} and not session.synchronised


@pytest.mark.parametrize('latency', [0.0, 0.45])
def test_a_hop_planned_from_the_measured_joints_leaves_time_for_either_join(bundle, latency):
    """The arm is measured far from where the trajectories should have put it (the controller
    rejected them): the next trajectory starts where it was measured, timed so that the
    controller reaches it within the velocity limit from there or from the state it was
    commanded, landing as late as its lead allows. 0.45 s: a latency the pipeline cannot quite
    meet."""
    robot = RobotConfig.load('sim')
    session = GestureSession(bundle, robot, SessionSettings(latency=latency))
    clock = Clock(session)
    tolerance = (LEAD_NS - FRAME_NS - DELIVERY_MIN_NS) / 1e9
    for seq, frame in enumerate(speech_features(80)):
        stamp = 10 ** 9 + round((seq + 0.5) * FRAME_NS)
        clock.now = stamp + UPSTREAM_NS
        if seq == 50:      # (within the joint limits, as far from the commanded position as they allow)
            lim, arm = robot.limits, clock.at(clock.now)
            measured = np.where(arm > (lim.lower + lim.upper) / 2, lim.lower, lim.upper) * 0.95
            session.joint_states(measured, clock.now)
        hops = session.prosody(frame, seq, stamp, True, clock.now)
        if 'desync' in {c for c, _ in session.report.warnings}:
            hop = hops[0]
            np.testing.assert_allclose(hop.positions[0], measured)
            for delay in np.linspace(0, tolerance, 5):
                arrival = clock.now / 1e9 + delay
                for state in (measured, clock.audit.state(arrival)[0]):
                    speed = np.abs(hop.positions[0] - state) / (hop.stamp_ns / 1e9 + hop.first - arrival)
                    assert np.all(speed <= robot.limits.velocity * (1 + 1e-9))
            return
        clock.send(hops)
    pytest.fail('the measured joints never caused a replan')


@pytest.mark.parametrize('value', [np.inf, -np.inf, np.nan, 1000.0])
def test_a_measured_joint_that_cannot_be_is_refused_not_planned_from(bundle, value):
    """One impossible value for one joint (a driver publishing garbage): refused with its cause,
    the last good measurement kept; planned from, an infinity or 1000 rad was clipped to the
    joint's limit and driven there, and a NaN made every later hop NaN for that joint."""
    robot, session, clock = gesturing(bundle, 'sim')
    good = clock.at(clock.now)
    session.joint_states(good, clock.now)
    bad = good.copy()
    bad[2] = value
    before = len(clock.sent)
    for _ in range(20):          # 1 s of speech, the garbage measured at every frame
        session.joint_states(bad, clock.now)
        clock.speak(speech_features(1, seed=clock.seq))
    causes = [cause for cause, _ in session.report.warnings]
    assert 'joint_states' in causes and 'desync' not in causes
    assert session.arm.measured is not None and np.all(np.isfinite(session.arm.measured[1]))
    hops = [hop for _, hop in clock.sent[before:]]
    assert hops and all(np.all(np.isfinite(hop.positions)) for hop in hops)
    # the joint went on gesturing, nowhere near the limit the garbage would have clipped to
    lim = robot.limits
    assert max(np.abs(hop.positions[:, 2] - lim.upper[2]).min() for hop in hops) > 0.05
    assert clock.audit.violations == []


def test_the_last_frame_again_marked_emits_the_tail_at_once(bundle):
    """prosody_node's mark when every frame had left before the stream ended: the last frame
    once more (same seq) with end_of_stream; not an out-of-order frame."""
    session = GestureSession(bundle, RobotConfig.load('sim'))
    clock = Clock(session)
    features = speech_features(40)
    clock.speak(features)
    waiting = session.streamer.frames_received - session.streamer.frames_emitted
    assert waiting > 0
    last = clock.stamp0 + round((clock.seq - 0.5) * FRAME_NS)
    clock.send(session.prosody(features[-1], clock.seq - 1, last, True, clock.now, end_of_stream=True))
    assert session.streamer.frames_emitted == session.streamer.frames_received
    assert clock.sent[-1][0] == clock.now and 'order' not in {c for c, _ in session.report.warnings}
