"""cospeech-demo end to end on a short utterance: video, plot, summary and a readable bag."""

from __future__ import annotations

import io
import json
import subprocess
import sys
from pathlib import Path

import numpy as np
import pytest

pytest.importorskip('rclpy', reason='rclpy is not importable: run the tests through make test')

from inputs import espeak
from ros_env import isolated_ros_env
from rosbags.highlevel import AnyReader
from test_nodes import random_bundle


def test_repetitions_are_aligned_by_their_audio_stamps():
    from cospeech_ros_sim.demo import repetition_distance_cm, repetition_motions

    start, period = 10**9, 3.0
    pose = np.zeros((11, 3))
    frames = [(start + int((r * period + k * 0.05) * 1e9), pose + r * 0.02 * (k % 2))
              for r in range(2) for k in range(20)] + [(0, pose + 9)]       # + a glide's held pose
    motions = repetition_motions(frames, start, period, 2)
    assert [sorted(m) for m in motions] == [list(range(20))] * 2
    # repetition 2 is 2 cm off in every coordinate on odd frames: sqrt(3) * 2 cm on half of them
    assert repetition_distance_cm(motions) == pytest.approx(np.sqrt(3) * 2 / 2)
    assert repetition_distance_cm(motions[:1]) is None


@pytest.fixture(scope='module')
def demo_out(tmp_path_factory) -> Path:
    """One cospeech-demo run (two repetitions at twice real time) that the tests below read."""
    tmp_path = tmp_path_factory.mktemp('demo')
    wav = espeak(tmp_path / 'hi.wav', 'Hello there, I am moving my arms while I talk.')
    # a noise that moves the arms (an untrained G's barely does: 0.3-0.4 cm, below the bound)
    model = random_bundle(tmp_path / 'm.safetensors', noise_gain=10.0)
    out = tmp_path / 'demo'
    result = subprocess.run([sys.executable, '-m', 'cospeech_ros_sim.demo', '-o', str(out), '--wav', str(wav),
                             '--model', str(model), '--realtime', '2'], env=isolated_ros_env(tmp_path),
                            capture_output=True, text=True, timeout=240)
    assert result.returncode == 0, result.stderr[-3000:]
    return out


def test_demo_leaves_what_a_person_wants_to_look_at(demo_out):
    out = demo_out
    summary = json.loads((out / 'summary.json').read_text())
    assert summary['prosody_frames'] > 40 and summary['trajectories_accepted'] > 5
    assert summary['trajectories_rejected'] == 0 and summary['limit_violations'] == 0
    assert (out / 'joints.png').stat().st_size > 10_000
    # spoken twice: a stochastic model moves differently the second time
    assert summary['repetitions'] == 2 and summary['model_kind'] == 'cgan'
    assert summary['repetition_distance_cm'] > 0.5
    assert (out / 'repeat.png').stat().st_size > 10_000
    probe = subprocess.run(['ffprobe', '-v', 'error', '-show_entries', 'stream=codec_type', '-of',
                            'csv=p=0', str(out / 'demo.mp4')], capture_output=True, text=True)
    assert probe.stdout.split() == ['video', 'audio']
    metadata = (out / 'bag' / 'metadata.yaml').read_text()
    assert 'version: 9' in metadata and 'storage_identifier: mcap' in metadata
    with AnyReader([out / 'bag']) as reader:
        counts = {c.topic: c.msgcount for c in reader.connections}
        assert counts['/robot_speech'] > 50 and counts['/prosody'] == summary['prosody_frames']
        assert counts['/upper_body_controller/joint_trajectory'] >= summary['trajectories_accepted']
        prosody = next(c for c in reader.connections if c.topic == '/prosody')
        for _, _, raw in reader.messages(connections=[prosody]):
            msg = reader.deserialize(raw, prosody.msgtype)
            assert msg.seq == 0 and len(msg.features) == 6
            break


def test_the_bag_replays_in_3d_the_transforms_move_the_hands_as_the_joint_states_say(demo_out):
    """Read with the MCAP project's own ROS 2 decoder (not rosbags, which wrote it): the robot's
    description and static transforms, latched, and for each joint state a /tf message whose
    transforms put the hands where the URDF's forward kinematics (yourdfpy) puts them."""
    from mcap.reader import make_reader
    from mcap_ros2.decoder import DecoderFactory
    from yourdfpy import URDF

    [mcap_file] = (demo_out / 'bag').glob('*.mcap')
    with open(mcap_file, 'rb') as f:
        reader = make_reader(f, decoder_factories=[DecoderFactory()])
        channels = {c.topic: c for c in reader.get_summary().channels.values()}
        for topic in ('/robot_description', '/tf_static'):
            assert 'durability: transient_local' in channels[topic].metadata['offered_qos_profiles'], topic
        messages = [(channel.topic, msg) for _, channel, _, msg in reader.iter_decoded_messages(
            topics=['/robot_description', '/tf_static', '/tf', '/joint_states'])]
    def stamp(header):
        return header.stamp.sec * 10**9 + header.stamp.nanosec

    [description] = [m.data for t, m in messages if t == '/robot_description']
    urdf = URDF.load(io.StringIO(description), load_meshes=False, build_scene_graph=True)
    states = [m for t, m in messages if t == '/joint_states']
    tf = {stamp(m.transforms[0].header): m for t, m in messages if t == '/tf'}
    assert len(states) > 50 and abs(len(tf) - len(states)) <= 1      # the last may miss the bag's end
    [static] = [m for t, m in messages if t == '/tf_static']
    assert not static.transforms          # the simulated body has no fixed joint

    hands = {'left_elbow_bend_link', 'right_elbow_bend_link'}
    moved = 0.0
    for state in states[:-1:10]:
        transforms = tf[stamp(state.header)]
        assert {stamp(t.header) for t in transforms.transforms} == {stamp(state.header)}
        assert {t.child_frame_id for t in transforms.transforms} >= hands
        expected = dict(zip(state.name, state.position))
        urdf.update_cfg(expected)
        for hand in hands:
            np.testing.assert_allclose(chain_position(transforms.transforms, hand, urdf.base_link),
                                       urdf.get_transform(hand, urdf.base_link)[:3, 3], atol=1e-6)
        moved = max(moved, abs(expected['right_shoulder_pitch'] - states[0].position[
            list(states[0].name).index('right_shoulder_pitch')]))
    assert moved > 0.05, 'the arm never moved: nothing was checked'


def chain_position(transforms, link: str, root: str) -> np.ndarray:
    """The origin of `link` in `root`, composed from a TFMessage's edges (parent <- child)."""
    from scipy.spatial.transform import Rotation

    edges = {t.child_frame_id: t for t in transforms}
    position = np.zeros(3)
    while link != root:
        t = edges[link].transform
        rotation = Rotation.from_quat([t.rotation.x, t.rotation.y, t.rotation.z, t.rotation.w])
        position = rotation.apply(position) + np.array([t.translation.x, t.translation.y, t.translation.z])
        link = edges[link].header.frame_id
    return position


def test_say_goes_from_text_to_speech_and_motion_in_sync(tmp_path):
    """make demo-speech: the WAV as played, the video with it, and each word's offset."""
    out = tmp_path / 'say'
    result = subprocess.run([sys.executable, '-m', 'cospeech_ros_sim.say', 'Hello there, I am moving my '
                             'arms while I talk.', '-o', str(out)], env=isolated_ros_env(tmp_path),
                            capture_output=True, text=True, timeout=240)
    assert result.returncode == 0, result.stderr[-3000:] + result.stdout[-2000:]
    summary = json.loads((out / 'summary.json').read_text())
    [sentence] = summary['sentences']
    assert sentence['error_code'] == 0 and sentence['words'] >= 7
    # in sync: the typical word's motion within half a frame of its sound (as soon as possible
    # it would trail by most of the 0.8 s latency); one word late on a busy machine is the
    # benchmark's to count (bench/bench_speech_sync.py), not a test's
    assert sentence['abs_p50_ms'] < 25, sentence['offsets_ms']
    assert (out / 'speech' / 'utterance-0001.wav').stat().st_size > 40_000
    assert (out / 'speech_and_motion.png').stat().st_size > 10_000
    probe = subprocess.run(['ffprobe', '-v', 'error', '-show_entries', 'stream=codec_type', '-of',
                            'csv=p=0', str(out / 'say.mp4')], capture_output=True, text=True)
    assert probe.stdout.split() == ['video', 'audio']


def test_the_sound_as_played_puts_every_block_at_its_time():
    import numpy as np
    from cospeech_ros_sim.say import as_played

    from cospeech_ros.features.audio import Audio

    rate, t0 = 100, 10 ** 9
    first = {'played': [[0, t0], [10, t0 + 100_000_000], [20, t0 + 300_000_000]], 'played_samples': 25}
    second = {'played': [[0, t0 + 600_000_000]], 'played_samples': 10}
    timeline = as_played([(first, Audio(np.arange(1, 26, dtype=float), rate)),
                          (second, Audio(-np.ones(10), rate))], t0, 1.0)
    expected = np.zeros(100)
    expected[0:20] = np.arange(1, 21)             # two blocks back to back
    expected[30:35] = np.arange(21, 26)           # the third played 100 ms late
    expected[60:70] = -1                          # the next utterance
    np.testing.assert_array_equal(timeline, expected)
