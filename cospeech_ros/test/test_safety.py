"""The guarantees a robot needs before it runs the package (README, "Safety"), property-based:
for any noise and any prosody, extremes included, with mute, silence, new streams, stalls and
service utterances in between, every trajectory gesture_node's own logic (streaming/session.py,
which the node only wraps) publishes is one joint_trajectory_controller accepts, and what the
controller is commanded (rebuilt by retarget/audit.py, independently of the session's planning
and playback code, each message landing anywhere within its lead) stays within the robot's
position, velocity and acceleration limits, joins included."""

from __future__ import annotations

import numpy as np
import pytest
from hypothesis import HealthCheck, given, settings
from hypothesis import strategies as st
from hypothesis.extra.numpy import arrays
from untrained import UntrainedGenerator

from cospeech_ros.features.prosody import FEATURE_COUNT
from cospeech_ros.model.bundle import ModelBundle, build_meta, load_bundle, save_bundle
from cospeech_ros.model.generate import generate_poses, load_model
from cospeech_ros.model.scaler import MinMaxScaler
from cospeech_ros.retarget.audit import LimitAudit
from cospeech_ros.retarget.robot import RobotConfig
from cospeech_ros.streaming.arm import DELIVERY_MIN_NS
from cospeech_ros.streaming.gesture_stream import StreamSettings
from cospeech_ros.streaming.session import TICK_FRAMES, GestureSession, SessionSettings
from cospeech_ros.timebase import FRAME_NS, FRAME_PERIOD

trajectory = pytest.importorskip('cospeech_ros.ros.trajectory', reason='trajectory_msgs is not importable')
time_msg = pytest.importorskip('cospeech_ros.ros.stamps',
                               reason='builtin_interfaces is not importable').time_msg

extreme = st.one_of(st.floats(-1e6, 1e6, allow_nan=False), st.sampled_from([0.0, -1e6, 1e6, 1e-12]))


@pytest.fixture(scope='module')
def bundles(tmp_path_factory) -> dict[str, ModelBundle]:
    """The shipped model and an untrained CGAN (wild, noise-driven motion)."""
    G = UntrainedGenerator(seed=1)
    path = tmp_path_factory.mktemp('safety') / 'random.safetensors'
    save_bundle(path, G, MinMaxScaler(np.zeros(6), np.array([1.5, .03, .004, 2.2, .02, .004])),
                MinMaxScaler(np.tile([-40.0, 40.0, -60.0], 11), np.tile([40.0, 160.0, 40.0], 11)),
                build_meta('cgan', G, {}, {}))
    return {'shipped': load_model(None), 'random': load_bundle(path)}


def run_session(bundle, robot, features, seed, chunk, events, measured_every, latency):
    """Drive gesture_node's own logic (GestureSession) frame by frame on a simulated clock, with
    mute, silence, a stall, a new stream and a service utterance where `events` says; return
    each published hop with its send time, the resyncs and the end time."""
    settings = SessionSettings(StreamSettings(chunk_frames=chunk, seed=seed), latency=latency)
    session = GestureSession(bundle, robot, settings)
    rng = np.random.default_rng(seed)
    sent = []
    now, seq = 0, 0

    def send(hops):
        nonlocal now
        for hop in hops:
            now += int(rng.integers(0, 60_000_000))   # planned some ms before it can be sent:
            hop = session.ready(hop, now)             # planned again then, or not sent
            if hop is not None:
                sent.append((now, hop))
                session.sent(hop, now)

    for i, frame in enumerate(features):
        now += FRAME_NS
        event = events.get(i)
        if event == 'mute':
            session.set_enabled(False)
        elif event == 'unmute':
            session.set_enabled(True)
        elif event == 'silence':               # 2 s without Prosody: flush, then glide to rest
            for _ in range(2 * 20 // TICK_FRAMES):
                now += TICK_FRAMES * FRAME_NS
                send(session.tick(now))
        elif event == 'new_stream':
            seq = 0
        elif event == 'stall':                 # the computer stops the node for 0.7 s
            now += 700_000_000
        elif event == 'utterance':             # GenerateGesture with publish: true, mid-gesture
            poses = generate_poses(bundle, features[:30], seed, chunk)
            send([session.utterance(poses, now + 200_000_000, now)])
        if measured_every and i % measured_every == 0:   # the arm somewhere else entirely
            session.joint_states(rng.uniform(robot.limits.lower, robot.limits.upper), now)
        send(session.prosody(frame, seq, now, bool(i % 3), now))
        seq += 1
        if i % TICK_FRAMES == 0:
            send(session.tick(now))
    for _ in range(3 * 20 // TICK_FRAMES):          # the end of speech: back to rest
        now += TICK_FRAMES * FRAME_NS
        send(session.tick(now))
    resyncs = [cause for cause, _ in session.report.warnings if cause == 'desync']
    return sent, resyncs, now


EVENTS = st.dictionaries(st.integers(0, 59), st.sampled_from(
    ['mute', 'unmute', 'silence', 'new_stream', 'utterance', 'stall']), max_size=4)


# Any model, robot, prosody (extremes included), noise, events and arm; derandomized so that CI
# runs the same examples every time.
@settings(max_examples=40, deadline=None, derandomize=True,
          suppress_health_check=[HealthCheck.function_scoped_fixture])
@given(model=st.sampled_from(['shipped', 'random']), robot_name=st.sampled_from(['sim', 'nao', 'pepper']),
       features=st.integers(20, 60).flatmap(
           lambda n: arrays(np.float64, (n, FEATURE_COUNT), elements=extreme)),
       seed=st.integers(0, 2**31 - 1), chunk=st.one_of(st.none(), st.integers(1, 80)),
       events=EVENTS, measured_every=st.sampled_from([0, 0, 7]), latency=st.sampled_from([0.0, 0.7]))
def test_every_trajectory_is_within_the_limits_and_accepted(bundles, model, robot_name, features, seed,
                                                           chunk, events, measured_every, latency):
    robot = RobotConfig.load(robot_name)
    lim = robot.limits
    sent, resyncs, end = run_session(bundles[model], robot, features, seed, chunk,
                                     events, measured_every, latency)
    assert sent
    audit = LimitAudit(lim.lower, lim.upper, lim.velocity, lim.acceleration, robot.rest)
    # each message in flight until lead_time less a frame after it was planned (README), or
    # DELIVERY_MIN_NS after it was sent, whichever is later: within its lead-in
    rng = np.random.default_rng(seed)
    now = 0
    for sent_at, hop in sent:
        margin = hop.time_ns(hop.new_at) - FRAME_NS - sent_at
        assert margin >= DELIVERY_MIN_NS
        lead_ns = round(SessionSettings().lead_time * 1e9)
        latest = max(hop.stamp_ns + lead_ns - FRAME_NS, sent_at + DELIVERY_MIN_NS)
        # (when the controller has it, in order)
        now = max(now, sent_at + int(rng.integers(0, min(margin, latest - sent_at) + 1)))
        positions = hop.positions
        assert np.all(np.isfinite(positions))
        msg = trajectory.make_trajectory(robot.joint_names, positions, FRAME_PERIOD, first=hop.first)
        msg.header.stamp = time_msg(hop.stamp_ns)
        assert trajectory.rejection_reason(msg, robot.joint_names, now / 1e9) is None
        audit.receive(now / 1e9, hop.stamp_ns / 1e9, hop.first + FRAME_PERIOD * np.arange(len(positions)),
                      positions)
    # within the limits everywhere; where the plan restarted from a measured position (the arm
    # was elsewhere, README "No rush after a rejection") the controller is sent to it within the
    # velocity limit from where it was commanded, though not within the acceleration limit
    kinds = {v.kind for v in audit.violations}
    assert audit.refused == 0
    assert kinds <= ({'acceleration'} if resyncs else set()), audit.violations[:3]
    # and it ends at rest
    np.testing.assert_allclose(audit.state(end / 1e9 + 5)[0], robot.rest, atol=1e-3)
