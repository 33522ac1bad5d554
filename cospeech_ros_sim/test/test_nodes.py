"""The nodes together in one process: prosody rate and stamps, trajectories the controller
accepts, markers, mute/unmute, rest after speech, the silence gate on a live stream, and the
GenerateGesture service."""

from __future__ import annotations

import os
import threading
import time

import numpy as np
import pytest

rclpy = pytest.importorskip('rclpy', reason='rclpy is not importable: run the tests through make test')

from diagnostic_msgs.msg import DiagnosticArray  # noqa: E402
from inputs import espeak  # noqa: E402
from rclpy.executors import SingleThreadedExecutor  # noqa: E402
from rclpy.qos import qos_profile_sensor_data  # noqa: E402
from ros_env import isolated_ros_env  # noqa: E402
from std_msgs.msg import Bool  # noqa: E402
from trajectory_msgs.msg import JointTrajectory  # noqa: E402
from untrained import UntrainedGenerator  # noqa: E402
from visualization_msgs.msg import Marker, MarkerArray  # noqa: E402
from waiting import steady_publishing, trajectories_ended_at, wait_until  # noqa: E402

from cospeech_ros.features.audio import encode_pcm, read_wav  # noqa: E402
from cospeech_ros.features.prosody import extract_prosody  # noqa: E402
from cospeech_ros.model.bundle import build_meta, save_bundle  # noqa: E402
from cospeech_ros.model.scaler import MinMaxScaler  # noqa: E402
from cospeech_ros.nodes.bringup import build_nodes  # noqa: E402
from cospeech_ros.retarget.robot import RobotConfig  # noqa: E402
from cospeech_ros.ros.audio_stream import audio_chunks, publish_paced  # noqa: E402
from cospeech_ros.ros.diagnostics import status_values  # noqa: E402
from cospeech_ros.ros.stamps import time_msg, to_ns, to_seconds  # noqa: E402
from cospeech_ros.ros.trajectory import rejection_reason  # noqa: E402
from cospeech_ros_msgs.msg import AudioChunk, Prosody, SkeletonFrame  # noqa: E402
from cospeech_ros_msgs.srv import GenerateGesture  # noqa: E402

CONTROLLER = '/upper_body_controller/joint_trajectory'


def random_bundle(path, noise_gain: float = 1.0):
    """An untrained CGAN; `noise_gain` scales its noise input layer (at initialisation the noise
    moves the arms by well under a centimetre)."""
    G = UntrainedGenerator(seed=0, noise_gain=noise_gain)
    save_bundle(path, G, MinMaxScaler(np.zeros(6), np.array([1.5, .03, .004, 2.2, .02, .004])),
                MinMaxScaler(np.tile([-20.0, 60.0, -40.0], 11), np.tile([20.0, 140.0, 10.0], 11)),
                build_meta('cgan', G, {}, {}))
    return path


class Pipeline:
    """prosody_node + gesture_node + sim_arm_node spinning in a thread, and a test node."""

    def __init__(self, tmp_path):
        self.saved = dict(os.environ)
        os.environ.update(isolated_ros_env(tmp_path))
        rclpy.init()
        self.nodes = build_nodes(model=str(random_bundle(tmp_path / 'm.safetensors')), use_sim_arm=True)
        self.test = rclpy.create_node('pipeline_test')
        self.executor = SingleThreadedExecutor()
        for node in [*self.nodes, self.test]:
            self.executor.add_node(node)
        self.got = {'prosody': [], 'trajectory': [], 'markers': [], 'skeleton': [], 'status': []}
        self.lock = threading.Lock()
        sub = self.test.create_subscription
        sub(Prosody, 'prosody', self._keep('prosody'), 500)
        sub(JointTrajectory, CONTROLLER, self._keep('trajectory'), 500)
        sub(MarkerArray, 'visualization_marker_array', self._keep('markers'), 100)
        sub(SkeletonFrame, 'skeleton', self._keep('skeleton'), 100)
        sub(DiagnosticArray, '/diagnostics', self._keep('status'), 10)
        self.audio = self.test.create_publisher(AudioChunk, 'robot_speech', qos_profile_sensor_data)
        self.enable = self.test.create_publisher(Bool, '/gesture_node/enable', 10)
        self.thread = threading.Thread(target=self.executor.spin, daemon=True)
        self.thread.start()
        wait_until(self.audio.get_subscription_count, 30, 'prosody_node subscribed to audio')
        prosody = next(n for n in self.nodes if n.get_name() == 'prosody_node')
        wait_until(prosody.audio_sub.get_publisher_count, 30, "prosody_node's side matched too")

    def _keep(self, key):
        def keep(msg):
            if key == 'status' and status_values(msg, 'sim_arm_node') is None:
                return              # gesture_node's diagnostics
            with self.lock:
                self.got[key].append((time.monotonic(), msg))
        return keep

    def stream(self, wav, chunk_s=0.02, realtime=1.0, start_ns=None, encoding='S16LE',
               end_of_stream=False):
        audio = read_wav(wav)
        start_ns = start_ns if start_ns is not None else self.test.get_clock().now().nanoseconds
        chunks = audio_chunks(audio.samples, audio.sample_rate, start_ns,
                              int(chunk_s * audio.sample_rate), encoding, end_of_stream=end_of_stream)
        with steady_publishing():
            publish_paced(self.audio.publish, chunks, audio.sample_rate, realtime)
        return audio, start_ns

    def snapshot(self) -> dict[str, list]:
        with self.lock:
            return {k: list(v) for k, v in self.got.items()}

    def back_at_rest(self) -> bool:
        """The last trajectory ends at rest, nothing new came for a second, and a status came
        after it (so the arm's counters include every trajectory)."""
        got = self.snapshot()
        return (trajectories_ended_at(got['trajectory'], RobotConfig.load('sim').rest, 1.0)
                and bool(got['status']) and got['status'][-1][0] > got['trajectory'][-1][0])

    def set_enabled(self, enabled: bool) -> None:
        self.enable.publish(Bool(data=enabled))
        gesture = self.nodes[1]
        wait_until(lambda: gesture.session.enabled == enabled, 10, f'gesture_node enabled={enabled}')

    def close(self):
        self.executor.shutdown()
        self.thread.join(timeout=5)   # a timer callback still running would publish on a destroyed node
        for node in [*self.nodes, self.test]:
            node.destroy_node()
        rclpy.try_shutdown()
        os.environ.clear()
        os.environ.update(self.saved)


@pytest.fixture(scope='module')
def speech(tmp_path_factory):
    return espeak(tmp_path_factory.mktemp('nodes') / 's.wav',
                  'Hello. This is a test of the gesture pipeline, with a pause. And then more words.')


@pytest.fixture
def pipeline(tmp_path):
    p = Pipeline(tmp_path)
    yield p
    p.close()


def test_stream_to_trajectories_markers_and_rest(pipeline, speech):
    audio, start_ns = pipeline.stream(speech)
    wait_until(pipeline.back_at_rest, 20, 'the arm back at rest after the speech')
    got = pipeline.snapshot()
    frames = [m for _, m in got['prosody']]
    expected = len(extract_prosody(audio))
    # the very first sensor-data chunk may be lost before discovery settles: one frame of slack
    assert expected - 1 <= len(frames) <= expected
    assert [f.seq for f in frames] == list(range(len(frames)))
    stamps = np.array([to_seconds(f.header.stamp) for f in frames])
    np.testing.assert_allclose(np.diff(stamps), 0.05, atol=1e-6)     # 20 fps on the audio clock
    first = start_ns / 1e9 + 0.025
    assert abs(stamps[0] - first) < 0.03 or abs(stamps[0] - first - 0.02) < 0.03
    joints = RobotConfig.load('sim').joint_names
    trajectories = [m for _, m in got['trajectory']]
    assert len(trajectories) > 10
    for _, t in got['trajectory']:
        assert rejection_reason(t, joints) is None
        # stamped when it was planned (the points' times are absolute), the first point after
        assert t.header.stamp.sec > 0 and to_seconds(t.points[0].time_from_start) > 0
    status = status_values(got['status'][-1][1], 'sim_arm_node')
    assert status['rejected'] == '0' and status['limit_violations'] == '0'
    assert int(status['accepted']) == len(trajectories)
    # back at rest after the speech
    last = np.array(trajectories[-1].points[-1].positions)
    np.testing.assert_allclose(last, RobotConfig.load('sim').rest, atol=1e-3)
    # markers: DELETEALL first, a SPHERE_LIST of 11 joints, an even LINE_LIST, unique ids, finite
    for _, array in got['markers'][-5:]:
        kinds = [m.type if m.action != Marker.DELETEALL else 'clear' for m in array.markers]
        assert kinds == ['clear', Marker.SPHERE_LIST, Marker.LINE_LIST]
        assert len({(m.ns, m.id) for m in array.markers}) == 3
        spheres, lines = array.markers[1], array.markers[2]
        assert len(spheres.points) == 11 and len(lines.points) % 2 == 0
        assert spheres.color.a > 0 and lines.color.a > 0 and spheres.lifetime.nanosec > 0
        assert all(np.isfinite([p.x, p.y, p.z]).all() for p in spheres.points + lines.points)
    skeleton = got['skeleton'][-1][1]
    assert len(skeleton.joint_names) == 11 and skeleton.header.frame_id == 'torso'


def test_a_marked_end_of_stream_is_flushed_at_once_and_ends_the_stream(pipeline, speech):
    """Two utterances back to back, each with its last chunk marked (as speech_node sends them).

    Their stamps are contiguous, so only the mark can end the first stream (unmarked, the second
    would continue it: no gap); and gesture_node flushes a tail only on the mark here, its
    timeout being set beyond the test, so the second utterance's last frame moves the arm only
    if the mark emitted it.
    """
    import dataclasses

    gesture = pipeline.nodes[1]
    gesture.session.configure(dataclasses.replace(gesture.session.settings, flush_after=1e6))
    first, start_ns = pipeline.stream(speech, end_of_stream=True)
    pipeline.stream(speech, start_ns=start_ns + round(len(first.samples) * 1e9 / first.sample_rate),
                    end_of_stream=True)
    wait_until(pipeline.back_at_rest, 20, 'the arm back at rest after the speech')
    got = pipeline.snapshot()
    frames = [m for _, m in got['prosody']]
    restart = [i for i, f in enumerate(frames) if f.seq == 0]
    assert len(restart) == 2, f'streams started at {restart}: the mark did not end the first'
    expected = len(extract_prosody(first))
    for stream in (frames[:restart[1]], frames[restart[1]:]):
        assert expected - 1 <= len(stream) <= expected       # the first chunk may be lost (sensor data)
        assert [f.end_of_stream for f in stream] == [False] * (len(stream) - 1) + [True]
    played = np.array([to_seconds(s.audio_stamp) for _, s in got['skeleton']])
    for last in (frames[restart[1] - 1], frames[-1]):
        assert np.abs(played - to_seconds(last.header.stamp)).min() < 1e-3, 'a marked tail was not emitted'


def test_the_mark_comes_even_when_every_frame_left_before_the_end(pipeline, speech, tmp_path):
    """With the shortest lookahead, one-frame hops and an utterance 47 ms longer than its last
    frame, prosody_node has published every frame by the time the marked last chunk arrives, so
    its final flush is empty: the last frame comes again, marked, and gesture_node emits its
    tail on it (its timeout is set beyond the test)."""
    import dataclasses

    from rclpy.parameter import Parameter

    from cospeech_ros.features.audio import Audio, write_wav

    audio = read_wav(speech)
    frames_s = int(audio.duration / 0.05) - 1
    trimmed = tmp_path / 'trimmed.wav'
    write_wav(trimmed, Audio(audio.samples[:round((frames_s * 0.05 + 0.047) * audio.sample_rate)],
                             audio.sample_rate))
    prosody, gesture = pipeline.nodes[0], pipeline.nodes[1]
    prosody.set_parameters([Parameter('lookahead', value=0.04), Parameter('hop_frames', value=1)])
    gesture.session.configure(dataclasses.replace(gesture.session.settings, flush_after=1e6))
    try:
        pipeline.stream(trimmed, end_of_stream=True)
        wait_until(pipeline.back_at_rest, 20, 'the arm back at rest after the speech')
    finally:
        prosody.set_parameters([Parameter('lookahead', value=0.1), Parameter('hop_frames', value=2)])
    frames = [m for _, m in pipeline.snapshot()['prosody']]
    last = frames[-1]
    assert last.end_of_stream and [f.seq for f in frames[-2:]] == [last.seq] * 2, \
        'the flush was not empty (the scenario did not happen) or the mark was lost'
    played = np.array([to_seconds(s.audio_stamp) for _, s in pipeline.snapshot()['skeleton']])
    assert np.abs(played - to_seconds(last.header.stamp)).min() < 1e-3, 'the marked tail was not emitted'


def test_mute_glides_to_rest_and_unmute_resumes(pipeline, speech):
    pipeline.set_enabled(False)
    pipeline.stream(speech)
    wait_until(pipeline.back_at_rest, 20, 'the muted arm at rest after the speech')
    rest = RobotConfig.load('sim').rest
    muted = [m for _, m in pipeline.snapshot()['trajectory']]
    tail = np.array([p.positions for t in muted[-5:] for p in t.points])
    np.testing.assert_allclose(tail, np.broadcast_to(rest, tail.shape), atol=1e-3)
    pipeline.set_enabled(True)
    with pipeline.lock:
        pipeline.got['trajectory'].clear()
    pipeline.stream(speech, start_ns=pipeline.test.get_clock().now().nanoseconds)
    with pipeline.lock:
        resumed = np.array([p.positions for _, t in pipeline.got['trajectory'] for p in t.points])
    assert np.abs(resumed - rest).max() > 0.05, 'gestures did not resume after unmute'


def test_prosody_with_a_wrong_feature_count_is_dropped_with_one_message(pipeline):
    # Prosody.features is float32[6], but rclpy does not check the length of a fixed array when
    # a message is built, so an intra-process publisher (or a composed node) can hand one over.
    gesture = pipeline.nodes[1]
    published = gesture.published
    for seq in range(10):
        msg = Prosody(seq=seq, voiced=True)
        msg.features = [0.1] * 4
        gesture.on_prosody(msg)
    assert gesture.once.counts['count'] == 10
    assert gesture.published == published and gesture.session.streamer.frames_received == 0


def test_generate_gesture_service(pipeline, speech):
    from rclpy.parameter import Parameter
    client = pipeline.test.create_client(GenerateGesture, '/gesture_node/generate_gesture')
    assert client.wait_for_service(timeout_sec=20)
    audio = read_wav(speech)
    request = GenerateGesture.Request(seed=3, chunk_frames=40, publish=True)
    request.audio = AudioChunk(sample_rate=audio.sample_rate, channels=1, encoding='F32LE',
                               data=encode_pcm(audio.samples, 'F32LE'))
    start = pipeline.test.get_clock().now().nanoseconds + 2_000_000_000   # 2 s from now
    request.start_stamp = time_msg(start)
    response = client.call(request, timeout_sec=30)
    assert response.success, response.message
    frames = len(extract_prosody(audio))
    # a frame each, playing at the centre of its 50 ms of audio from start_stamp
    assert [to_ns(f.header.stamp) for f in response.frames] == \
        [start + round((i + 0.5) * 50_000_000) for i in range(frames)]
    # what was sent: from where the arm is, the utterance, and the glide back to rest
    sent = response.trajectory
    assert len(sent.points) > frames
    assert rejection_reason(sent, RobotConfig.load('sim').joint_names,
                            pipeline.test.get_clock().now().nanoseconds / 1e9) is None
    published = wait_until(lambda: [t for _, t in pipeline.snapshot()['trajectory']
                                    if t.header.stamp == sent.header.stamp], 10,
                           'the service\'s trajectory published')
    assert len(published[-1].points) == len(sent.points)
    # the same seed gives the same utterance (planned from rest when the caller plays it: a
    # published one starts from wherever the controller is)
    request.publish = False
    once, again = client.call(request, timeout_sec=30), client.call(request, timeout_sec=30)
    np.testing.assert_array_equal([p.positions for p in again.trajectory.points],
                                  [p.positions for p in once.trajectory.points])
    # a noise floor under the same speech (a microphone's): silence_gate_db makes its pauses
    # silent again, so the motion changes
    noisy = audio.samples + np.random.default_rng(0).normal(0.0, 1e-3, len(audio.samples))
    request.audio.data = encode_pcm(noisy.astype(np.float32), 'F32LE')
    ungated = client.call(request, timeout_sec=30)
    pipeline.nodes[1].set_parameters([Parameter('silence_gate_db', value=10.0)])
    assert pipeline.nodes[1].session.settings.stream.silence_gate_db == 10.0   # the live streams' too
    gated = client.call(request, timeout_sec=30)
    assert ungated.success and gated.success, (ungated.message, gated.message)
    difference = np.abs(np.subtract([p.positions for p in gated.trajectory.points],
                                    [p.positions for p in ungated.trajectory.points]))
    assert difference.max() > 0.05
    bad = GenerateGesture.Request()
    bad.audio = AudioChunk(sample_rate=16000, channels=1, encoding='MP3', data=b'\x00' * 10)
    refused = client.call(bad, timeout_sec=30)
    assert not refused.success and 'unknown encoding' in refused.message


def test_a_gated_noisy_recording_streams_what_offline_gating_of_its_prosody_gives(pipeline, speech,
                                                                                  tmp_path):
    """A microphone's noise floor under the speech, streamed with silence_gate_db set.

    Each SkeletonFrame (the stream's own pose, matched to its Prosody frame by audio stamp) is
    what a fresh gated GestureStreamer makes of the Prosody frames gesture_node received; the
    same frames ungated give other poses, so the gate acted on the live stream.
    """
    import dataclasses

    from rclpy.parameter import Parameter

    from cospeech_ros.features.audio import Audio, write_wav
    from cospeech_ros.motion.skeleton import to_rep103_metres
    from cospeech_ros.streaming.gesture_stream import GestureStreamer

    audio = read_wav(speech)
    noisy = tmp_path / 'noisy.wav'
    floor = np.random.default_rng(0).normal(0.0, 1e-3, len(audio.samples))
    write_wav(noisy, Audio((audio.samples + floor).astype(np.float32), audio.sample_rate))
    gesture = pipeline.nodes[1]
    gesture.set_parameters([Parameter('silence_gate_db', value=10.0)])
    # the tail only on the marked last frame, as the replay flushes it (not on a stall's timeout)
    gesture.session.configure(dataclasses.replace(gesture.session.settings, flush_after=1e6))
    settings = gesture.session.settings.stream
    assert settings.silence_gate_db == 10.0
    pipeline.stream(noisy, end_of_stream=True)
    wait_until(pipeline.back_at_rest, 20, 'the arm back at rest after the speech')
    got = pipeline.snapshot()
    frames = [m for _, m in got['prosody']]
    assert [f.seq for f in frames] == list(range(frames[0].seq, frames[0].seq + len(frames))), \
        'a Prosody frame was lost inside the stream: the replay would not be the same stream'
    features = np.array([f.features for f in frames], dtype=np.float64)

    def replay(stream_settings):
        streamer = GestureStreamer(gesture.bundle, stream_settings)
        out = [pose for row in features for _, pose in streamer.push(row)]
        out += [pose for _, pose in streamer.flush()]
        return to_rep103_metres(gesture.bundle.rigid(np.array(out)))

    gated, ungated = replay(settings), replay(dataclasses.replace(settings, silence_gate_db=None))
    index = {to_ns(f.header.stamp): k for k, f in enumerate(frames)}
    shown = [(index[to_ns(s.audio_stamp)], [[p.x, p.y, p.z] for p in s.positions])
             for _, s in got['skeleton'] if to_ns(s.audio_stamp) in index]
    assert len(shown) >= 0.8 * len(frames), f'{len(shown)} of {len(frames)} frames shown'
    k, published = np.array([i for i, _ in shown]), np.array([p for _, p in shown])
    np.testing.assert_allclose(published, gated[k], atol=1e-9)
    assert np.abs(published - ungated[k]).max() > 1e-3, 'the gate changed nothing (the noise ' \
        'floor did not reach the features, or the pauses were not gated)'


def test_a_missing_or_broken_model_fails_configure_with_its_reason(tmp_path):
    from lifecycle_msgs.msg import State

    from cospeech_ros.nodes.gesture_node import GestureNode
    from cospeech_ros.ros.lifecycle import FAILURE, SUCCESS

    saved = dict(os.environ)
    os.environ.update(isolated_ros_env(tmp_path))
    rclpy.init()
    (tmp_path / 'broken.safetensors').write_bytes(b'garbage')
    cases = [(f'model:={tmp_path / "none.safetensors"}', 'not found'),
             (f'model:={tmp_path / "broken.safetensors"}', 'not a readable safetensors'),
             ('robot:=r2d2', 'robot config')]
    try:
        for override, reason in cases:
            node = GestureNode(cli_args=['--ros-args', '-p', override])
            assert node.trigger_configure() == FAILURE
            assert node.failure.startswith('configure failed: ') and reason in node.failure
            assert node._state_machine.current_state[0] == State.PRIMARY_STATE_UNCONFIGURED
            node.destroy_node()
        model = random_bundle(tmp_path / 'm.safetensors')
        node = GestureNode(cli_args=['--ros-args', '-p', f'model:={model}'])
        assert node.trigger_configure() == SUCCESS and node.failure == '' and node.state == 'inactive'
        node.destroy_node()
    finally:
        rclpy.try_shutdown()
        os.environ.clear()
        os.environ.update(saved)
