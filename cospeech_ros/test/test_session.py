"""streaming/session.py: gesture_node's decisions on a simulated clock (no ROS)."""

from __future__ import annotations

import numpy as np
import pytest

from cospeech_ros.model.generate import generate_poses, load_model
from cospeech_ros.retarget.limits import JointLimits, RateLimiter
from cospeech_ros.retarget.playback import TrajectoryPlayback
from cospeech_ros.retarget.robot import Retargeter, RobotConfig
from cospeech_ros.streaming.session import FRAME_NS, LATE_S, TICK_FRAMES, UNTIL_RELEASED, GestureSession
from cospeech_ros.timebase import FRAME_PERIOD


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


class Clock:
    """Drives a session as gesture_node does and plays what it sends like the controller."""

    def __init__(self, session: GestureSession) -> None:
        self.session, self.now, self.seq, self.sent = session, 0, 0, []

    def send(self, hops) -> None:
        for hop in hops:
            self.sent.append((self.now, hop))
            self.session.sent(hop, self.now)

    def speak(self, features) -> None:
        for frame in features:
            self.now += FRAME_NS
            self.send(self.session.prosody(frame, self.seq, self.now, True, self.now))
            self.seq += 1
            if self.seq % TICK_FRAMES == 0:
                self.send(self.session.tick(self.now))

    def idle(self, seconds: float) -> None:
        for _ in range(round(seconds / (TICK_FRAMES * FRAME_PERIOD))):
            self.now += TICK_FRAMES * FRAME_NS
            self.send(self.session.tick(self.now))


def gesturing(bundle, name: str):
    """A session that has streamed 3 s of speech: (robot, session, clock, where the arm is)."""
    robot = RobotConfig.load(name)
    session = GestureSession(bundle, robot)
    clock = Clock(session)
    clock.speak(speech_features(60))
    arm = session.playback.sample(clock.now / 1e9)
    assert np.abs(arm - robot.rest).max() > 0.1, 'the arm should be gesturing by now'
    return robot, session, clock, arm


def test_a_service_utterance_mid_gesture_starts_where_the_arm_is(bundle):
    robot, session, clock, arm = gesturing(bundle, 'sim')
    now = clock.now
    poses = generate_poses(bundle, speech_features(40, seed=1), 0, None)
    start = now + 100_000_000
    hop = session.utterance(poses, start, now)
    # the controller goes from where it is at arrival to the first point at start + one frame
    span = (start - now) / 1e9 + FRAME_PERIOD
    assert np.all(np.abs(hop.positions[0] - arm) <= robot.limits.velocity * span + 1e-9)
    # the bug this replaces: planned from a fresh retargeter at rest, the first point is a rush
    old = Retargeter(robot, FRAME_PERIOD).retarget(poses)
    assert np.any(np.abs(old[0] - arm) > robot.limits.velocity * span)
    clock.send([hop])
    # while it plays the stream publishes nothing and does not advance its plan
    sent_before = len(clock.sent)
    clock.speak(speech_features(30, seed=2))
    assert len(clock.sent) == sent_before
    np.testing.assert_allclose(session.planner.position, hop.positions[-1])
    # after it, the stream joins from its last point within the velocity limit
    clock.speak(speech_features(20, seed=3))
    assert len(clock.sent) > sent_before
    arrival, first = clock.sent[sent_before]
    assert arrival >= start + len(poses) * FRAME_NS
    distance = np.abs(first.positions[0] - hop.positions[-1])
    assert np.all(distance <= robot.limits.velocity * first.first + 1e-9)


def test_an_utterance_whose_first_point_is_due_is_refused(bundle):
    session = GestureSession(bundle, RobotConfig.load('sim'))
    poses = generate_poses(bundle, speech_features(20), 0, None)
    with pytest.raises(ValueError, match='in the past'):
        session.utterance(poses, 1_000_000_000, 2_000_000_000)


def test_an_utterance_held_past_its_planned_end_keeps_the_arm_until_released(bundle):
    # a FollowJointTrajectory goal accepted late plays past the end utterance() planned: the
    # glide to rest on the topic would abort it, so nothing goes out until its result came
    robot, session, clock, _ = gesturing(bundle, 'sim')
    clock.idle(3.0)
    poses = generate_poses(bundle, speech_features(20, seed=1), 0, None)
    hop = session.utterance(poses, 0, clock.now)
    session.utterance_holds_until(UNTIL_RELEASED)
    clock.send([hop])
    sent_before = len(clock.sent)
    clock.idle(3.0)                       # well past the 1 s it was planned to play
    assert len(clock.sent) == sent_before
    session.utterance_holds_until(clock.now)
    clock.idle(3.0)
    assert len(clock.sent) > sent_before  # then the stream glides to rest, as after any utterance
    np.testing.assert_allclose(session.playback.sample(clock.now / 1e9), robot.rest, atol=1e-4)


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
    np.testing.assert_array_equal(session.playback.sample(clock.now / 1e9), robot.rest)
    np.testing.assert_array_equal(session.planner.position, robot.rest)
    assert session.streamer.frames_emitted == session.streamer.frames_received


def test_a_problem_is_reported_again_after_it_cleared(bundle):
    session = GestureSession(bundle, RobotConfig.load('sim'))
    bad = np.full(6, np.nan)
    session.prosody(bad, 0, FRAME_NS, True, FRAME_NS)
    session.prosody(speech_features(1)[0], 0, 2 * FRAME_NS, True, 2 * FRAME_NS)
    session.prosody(bad, 1, 3 * FRAME_NS, True, 3 * FRAME_NS)
    assert [c for c, _ in session.report.warnings] == ['nan', 'nan']
    assert 'nan' in session.report.cleared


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


def test_shutdown_glides_to_rest_within_the_limits_in_one_trajectory(bundle):
    robot, session, clock, arm = gesturing(bundle, 'pepper')
    now = clock.now
    hop = session.to_rest(now)
    assert hop is not None and hop.stamp_ns == 0
    lim = robot.limits
    assert np.all(np.abs(hop.positions[0] - arm) <= lim.velocity * hop.first + 1e-9)
    assert np.all(np.abs(np.diff(hop.positions, axis=0)) <= lim.velocity * FRAME_PERIOD + 1e-9)
    np.testing.assert_allclose(hop.positions[-1], robot.rest)
    # already at rest: nothing to send
    clock.send([hop])
    assert session.to_rest(now + round(len(hop.positions) * FRAME_PERIOD * 1e9) + FRAME_NS) is None


def test_a_tail_flushed_after_its_lookahead_played_goes_on_along_the_path(bundle, tmp_path):
    # The stream's last hop carries its lookahead as predicted points; once Prosody stops, the
    # tail comes flush_after later, when the controller has played those predictions. The frames
    # due by then are left out and the rest play when their predictions would, so the arm goes
    # on instead of turning back: test_launch_pipeline's sim arm lagged 0.52 rad behind that turn.
    from inputs import espeak

    from cospeech_ros.features.audio import read_wav
    from cospeech_ros.features.prosody import extract_prosody
    from cospeech_ros.model.generate import chunk_frames_for
    from cospeech_ros.streaming.gesture_stream import StreamSettings
    from cospeech_ros.streaming.session import SessionSettings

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
            target = session.playback.sample(t / 1e9)
            lag.append(float(np.abs(target - arm.step(target)).max()))

    for frame in extract_prosody(read_wav(wav)).features:
        clock.speak([frame])
        follow()
    speech_end, (last_at, last) = clock.now, clock.sent[-1]
    speaking = len(lag)
    for _ in range(10):
        clock.idle(TICK_FRAMES * FRAME_PERIOD)
        follow()
    at, tail = next((at, hop) for at, hop in clock.sent if at > speech_end)
    assert tail.frames, 'the first hop after the speech should be its tail'

    def when(hop, sent_ns, audio_ns):     # when the hop plays the frame of that audio stamp
        audio0, point0, _ = hop.frames[0]
        return sent_ns + round(hop.first * 1e9) + (point0 + (audio_ns - audio0) // FRAME_NS) * FRAME_NS

    lead_ns = round(session.settings.lead_time * 1e9)
    for audio, point, _ in tail.frames:
        predicted = when(last, last_at, audio)
        if point < 0:           # left out: its prediction had played by the tail's first point
            assert predicted < at + lead_ns
        elif predicted >= at + lead_ns - FRAME_NS // 2:       # it plays when its prediction would
            assert abs(when(tail, at, audio) - predicted) <= FRAME_NS // 2
    assert tail.frames[-1][1] >= 0, 'the last frame is always sent'
    # the tail lags no more than the speech did (turning back, seed 2's tail lagged 0.28 rad
    # behind against 0.17 in its speech; on the path 0.09)
    assert max(lag[speaking:]) <= max(lag[:speaking]), \
        f'the arm lagged {max(lag[speaking:]):.3f} rad behind the tail, ' \
        f'{max(lag[:speaking]):.3f} in the speech'


@pytest.mark.parametrize('name', ['nao', 'pepper'])
def test_the_glide_to_rest_keeps_its_speed_from_hop_to_hop(bundle, name):
    # each hop of the glide goes on from the previous one's last point, one frame later, with its
    # velocity: the controller runs on into it (it once counted as holding there, by a few ulp of
    # float time, and the plan stopped and started again every 0.5 s on its way to rest)
    # (1.5 s of speech: the glide's hops are sent at 2.5 s and on, where such float times are)
    robot = RobotConfig.load(name)
    session = GestureSession(bundle, robot)
    clock = Clock(session)
    clock.speak(speech_features(30))
    spoken = len(clock.sent)
    clock.idle(3.0)
    glide = [hop for _, hop in clock.sent[spoken:] if hop.first_index is None]
    assert len(glide) > 5 and all(hop.first == pytest.approx(0.1) for hop in glide)
    path = np.vstack([hop.positions for hop in glide])
    np.testing.assert_array_equal(path[-1], robot.rest)
    assert np.abs(np.diff(path, axis=0)).max() / FRAME_PERIOD > 1.0, 'the glide should move the arm'
    budget = session.planner.robot.limits.acceleration * FRAME_PERIOD ** 2
    assert np.all(np.abs(np.diff(path, 2, axis=0)) <= budget * (1 + 1e-6)), \
        f'{(np.abs(np.diff(path, 2, axis=0)) / budget).max():.2f} x the planned acceleration'


@pytest.mark.parametrize('scale', [1.0, 0.7, 0.4])
def test_motion_is_planned_within_the_acceleration_scale(bundle, scale):
    # a hop's points change speed by at most scale x the limit per frame: the margin that lets
    # an arm a control step behind its commands brake for a reversal (bench/bench_tracking.py)
    from cospeech_ros.streaming.session import SessionSettings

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


UPSTREAM_NS = 150_000_000     # Prosody arrives 150 ms after its stamp (prosody lookahead, hop)


def synchronised(bundle, latency: float, seconds: float = 4.0, robot: RobotConfig | None = None):
    """A session with `latency` fed real-time Prosody: (session, [(sent ns, hop)])."""
    from cospeech_ros.streaming.session import SessionSettings

    session = GestureSession(bundle, robot or RobotConfig.load('sim'), SessionSettings(latency=latency))
    sent = []
    features = speech_features(round(seconds / FRAME_PERIOD))
    for seq, frame in enumerate(features):
        stamp = 10 ** 9 + round((seq + 0.5) * FRAME_NS)
        now = stamp + UPSTREAM_NS
        for hop in session.prosody(frame, seq, stamp, True, now) + \
                (session.tick(now) if seq % TICK_FRAMES == 0 else []):
            session.sent(hop, now)
            sent.append((now, hop))
    return session, sent


def plays_at(hop, point: int) -> int:
    return hop.stamp_ns + round(hop.first * 1e9) + point * FRAME_NS


@pytest.mark.parametrize('latency', [0.6, 0.8])
def test_with_a_latency_each_frame_plays_at_its_audio_stamp_plus_latency(bundle, latency):
    session, sent = synchronised(bundle, latency)
    frames = [(hop, point, audio) for _, hop in sent for audio, point, _ in hop.frames]
    assert len(frames) > 60
    behind = np.array([plays_at(hop, point) - (audio + round(latency * 1e9)) for hop, point, audio in frames])
    # on time to the nanosecond's rounding, but where a join needs a few ms more than the
    # velocity limit allows from where the controller may be (it is reported beyond LATE_S)
    assert np.mean(np.abs(behind) <= 1_000) >= 0.9
    assert behind.min() >= -1_000 and behind.max() <= LATE_S * 1e9
    assert 'late' not in {cause for cause, _ in session.report.warnings}
    assert session.behind_s <= LATE_S
    # a hop replaces the running trajectory on arrival: every final point sent before that has
    # not played yet leads the new one, at the same time and position
    final, checked = {}, 0
    for now, hop in sent:
        times = {plays_at(hop, i): hop.positions[i] for i in range(len(hop.positions))}
        for t, q in final.items():
            if t >= now + 60_000_000 and hop.frames:
                near = [u for u in times if abs(u - t) <= LATE_S * 1e9]   # (a join may stretch it)
                assert near and np.allclose(times[near[0]], q), (now, t)
                checked += 1
        final.update({plays_at(hop, point): hop.positions[point] for _, point, _ in hop.frames})
    if latency > 0.7:     # hops come 300 ms before their first frame plays: points carried over
        assert checked > len(frames)


@pytest.mark.parametrize('latency', [0.6, 0.8])
@pytest.mark.parametrize('robot_name,slower', [('sim', 1.0), ('nao', 1.0), ('sim', 0.5), ('pepper', 0.5)])
def test_joins_keep_every_frame_on_its_sound_within_the_velocity_limit(bundle, latency, robot_name, slower):
    """Where a hop's first point is further from the controller than the velocity limit allows
    in time: it was stretched a few ms late, and the next hop then dropped the final points
    carried over from it (on the NAO with the shipped model, and at half the velocity limits).
    Now such a hop is planned again from where the controller is, and carried points keep their
    times: every frame on time, none dropped, every join within the limit."""
    import dataclasses

    from cospeech_ros.streaming.session import DELIVERY_S

    robot = RobotConfig.load(robot_name)
    robot = dataclasses.replace(robot, joints=tuple(dataclasses.replace(j, velocity=j.velocity * slower)
                                                    for j in robot.joints))
    session, sent = synchronised(bundle, latency, robot=robot)
    frames = [(hop, point, audio) for _, hop in sent for audio, point, _ in hop.frames]
    behind = np.array([plays_at(hop, point) - (audio + round(latency * 1e9)) for hop, point, audio in frames])
    assert np.abs(behind).max() <= 1_000, behind.max() / 1e6
    assert 'late' not in {cause for cause, _ in session.report.warnings}
    final, playback = {}, TrajectoryPlayback(robot.rest)
    for now, hop in sent:
        times = {plays_at(hop, i): hop.positions[i] for i in range(len(hop.positions))}
        for t, q in final.items():
            if t >= now + 60_000_000 and hop.frames:
                assert t in times and np.allclose(times[t], q), (now, t)
        final.update({plays_at(hop, point): hop.positions[point] for _, point, _ in hop.frames})
        for delay in (0.0, DELIVERY_S):       # landing now, or up to DELIVERY_S later
            at = now / 1e9 + delay
            speed = np.abs(hop.positions[0] - playback.sample(at)) / (hop.first - delay)
            assert np.all(speed <= robot.limits.velocity * (1 + 1e-6)), (now, delay)
        playback.replace(now / 1e9, (hop.stamp_ns or now) / 1e9,
                         hop.first + FRAME_PERIOD * np.arange(len(hop.positions)), hop.positions)


@pytest.mark.parametrize('marked', [True, False])
def test_a_last_frame_marked_end_of_stream_emits_the_tail_when_it_comes(bundle, marked):
    """speech_node marks an utterance's end: its last lookahead_frames leave with the last frame,
    each on its sound; unmarked, they wait for flush_after without Prosody, and the frames the
    controller played as predictions meanwhile are not played again."""
    from cospeech_ros.speech.playout import SPEECH_LATENCY
    from cospeech_ros.streaming.session import SessionSettings

    session = GestureSession(bundle, RobotConfig.load('sim'), SessionSettings(latency=SPEECH_LATENCY))
    features = speech_features(80)
    sent = []
    for seq, frame in enumerate(features):
        stamp = 10 ** 9 + round((seq + 0.5) * FRAME_NS)
        now = stamp + UPSTREAM_NS
        end = marked and seq == len(features) - 1
        for hop in session.prosody(frame, seq, stamp, True, now, end_of_stream=end) + \
                (session.tick(now) if seq % TICK_FRAMES == 0 else []):
            session.sent(hop, now)
            sent.append((now, hop))
    last_arrived = now
    for _ in range(10):                                   # 1 s without Prosody
        now += TICK_FRAMES * FRAME_NS
        for hop in session.tick(now):
            session.sent(hop, now)
            sent.append((now, hop))
    final = {audio: (sent_ns, hop, point) for sent_ns, hop in sent for audio, point, _ in hop.frames if audio}
    assert sorted(final) == [10 ** 9 + round((k + 0.5) * FRAME_NS) for k in range(len(features))]
    tail_sent = final[max(final)][0]
    if not marked:
        assert tail_sent - last_arrived > session.settings.flush_after * 1e9
        return
    assert tail_sent == last_arrived
    behind = np.array([plays_at(hop, point) - (audio + round(SPEECH_LATENCY * 1e9))
                       for audio, (_, hop, point) in final.items()])
    assert np.abs(behind).max() <= LATE_S * 1e9
    assert 'late' not in {cause for cause, _ in session.report.warnings}


def test_a_latency_the_pipeline_cannot_meet_is_reported_with_how_late(bundle):
    session, _ = synchronised(bundle, 0.2, seconds=2.0)
    late = [message for cause, message in session.report.warnings if cause == 'late']
    assert late and 'raise it' in late[0]
    # the frames play as soon as the join allows, not at audio + 0.2 s
    assert session.behind_s > 0.1


def test_stop_glides_to_rest_from_where_the_controller_is_and_drops_the_rest(bundle):
    session, sent = synchronised(bundle, 0.6)
    robot, lim = session.robot, session.robot.limits
    now = sent[-1][0] + 10_000_000
    arm = session.playback.sample(now / 1e9)
    assert np.abs(arm - robot.rest).max() > 0.05, 'not gesturing: nothing to stop'
    hops = session.stop(now, now)
    assert len(hops) == 1
    hop = hops[0]
    assert np.all(np.abs(hop.positions[0] - arm) <= lim.velocity * hop.first + 1e-9)
    session.sent(hop, now)
    # the stopped utterance's Prosody, still arriving, is dropped
    assert session.prosody(speech_features(1)[0], 999, now - FRAME_NS, True, now) == []
    # the glide goes on without waiting rest_after, and reaches rest within the limits
    glide = [hop]
    for _ in range(round(1.5 / (TICK_FRAMES * FRAME_PERIOD))):
        now += TICK_FRAMES * FRAME_NS
        for hop in session.tick(now):
            session.sent(hop, now)
            glide.append(hop)
    assert np.abs(session.playback.sample(now / 1e9) - robot.rest).max() <= 1e-3
    for hop in glide:
        assert np.all(np.abs(np.diff(hop.positions, axis=0)) <= lim.velocity * FRAME_PERIOD + 1e-9)
    # new speech after the stop starts a new stream and gestures again
    stamp = now
    out = []
    for seq, frame in enumerate(speech_features(40)):
        out += session.prosody(frame, seq, stamp + seq * FRAME_NS, True, now + seq * FRAME_NS + UPSTREAM_NS)
    assert out and out[-1].frames


def test_a_stream_stamped_off_the_ros_clock_plays_as_soon_as_possible(bundle):
    """A bag replayed with its recorded stamps: no latency can be held to, so no hop waits for
    one (nor is reported late); it plays lead_time after it is computed, as with latency 0."""
    from cospeech_ros.streaming.session import SessionSettings

    session = GestureSession(bundle, RobotConfig.load('sim'), SessionSettings(latency=0.7))
    hops = []
    for seq, frame in enumerate(speech_features(60)):
        stamp = 10 ** 9 + round((seq + 0.5) * FRAME_NS)
        now = stamp + 3600 * 10 ** 9 + UPSTREAM_NS          # recorded an hour ago
        for hop in session.prosody(frame, seq, stamp, True, now):
            session.sent(hop, now)
            hops.append(hop)
    causes = {cause for cause, _ in session.report.warnings}
    assert 'clock' in causes and 'late' not in causes
    assert hops and all(hop.stamp_ns == 0 for hop in hops)
    assert min(hop.first for hop in hops) == pytest.approx(session.settings.lead_time)


@pytest.mark.parametrize('latency', [0.0, 0.45])
def test_a_hop_planned_from_the_measured_joints_joins_within_the_limits(bundle, latency):
    """From the measured joints, and from the commanded state, which the shipped controller
    joins from (interpolate_from_desired_state). 0.45 s: a latency the pipeline cannot quite
    meet, so hops come late and their first points as soon as allowed."""
    from cospeech_ros.streaming.session import DELIVERY_S, SessionSettings

    robot = RobotConfig.load('sim')
    session = GestureSession(bundle, robot, SessionSettings(latency=latency))
    features = speech_features(80)
    for seq, frame in enumerate(features):
        stamp = 10 ** 9 + round((seq + 0.5) * FRAME_NS)
        now = stamp + UPSTREAM_NS
        if seq == 50:      # the arm is not where the trajectories put it (a rejected one)
            lim, arm = robot.limits, session.playback.sample(now / 1e9)
            # (within the joint limits, as far from the commanded position as they allow)
            measured = np.where(arm > (lim.lower + lim.upper) / 2, lim.lower, lim.upper) * 0.95
            session.joint_states(measured, now)
        for hop in session.prosody(frame, seq, stamp, True, now):
            commanded = session.playback.sample(now / 1e9)
            session.sent(hop, now)
            if seq >= 50 and 'desync' in {c for c, _ in session.report.warnings}:
                # stamped now, the message may land up to DELIVERY_S later (stamped 0: on arrival)
                span = hop.first - (DELIVERY_S if hop.stamp_ns else 0.0)
                for state in (measured, commanded):
                    speed = np.abs(hop.positions[0] - state) / span
                    assert np.all(speed <= robot.limits.velocity * (1 + 1e-9))
                return
    pytest.fail('the measured joints never caused a replan')

