"""cospeech-bag: WAV -> rosbag2 (MCAP, v9, our types, offered QoS) and replay with rclpy."""

from __future__ import annotations

import os
import subprocess
import sys
import threading
import time
from contextlib import contextmanager
from pathlib import Path

import numpy as np
import pytest
import yaml

rclpy = pytest.importorskip('rclpy', reason='rclpy is not importable: run the tests through make test')

from rclpy.qos import QoSProfile, ReliabilityPolicy  # noqa: E402
from rclpy.serialization import deserialize_message  # noqa: E402
from ros_env import isolated_ros_env  # noqa: E402
from rosbags.rosbag2 import Reader  # noqa: E402
from waiting import wait_until  # noqa: E402

from cospeech_ros.features.audio import decode_pcm, encode_pcm, read_wav  # noqa: E402
from cospeech_ros.ros.bag import BagPlayer, write_audio_bag  # noqa: E402
from cospeech_ros.ros.stamps import to_ns  # noqa: E402
from cospeech_ros_msgs.msg import AudioChunk  # noqa: E402


def cli(*args, env=None):
    return subprocess.run([sys.executable, '-m', 'cospeech_ros.cli.bag', *args], capture_output=True,
                          text=True, env=env, timeout=120)


def test_record_writes_a_rosbag2_mcap_bag_rclpy_can_read(tmp_path, speech_wav):
    bag = tmp_path / 'speech'
    result = cli('record', str(speech_wav), '-o', str(bag), '--chunk', '0.05', '--start-stamp', '12.5')
    assert result.returncode == 0, result.stderr
    meta = yaml.safe_load((bag / 'metadata.yaml').read_text())['rosbag2_bagfile_information']
    assert meta['version'] == 9 and meta['storage_identifier'] == 'mcap'
    topic = meta['topics_with_message_count'][0]
    assert topic['topic_metadata']['name'] == '/robot_speech'
    assert topic['topic_metadata']['type'] == 'cospeech_ros_msgs/msg/AudioChunk'
    assert topic['topic_metadata']['type_description_hash'].startswith('RIHS01_')
    offered = topic['topic_metadata']['offered_qos_profiles']
    assert offered[0]['reliability'] == 'best_effort' and offered[0]['durability'] == 'volatile'
    audio = read_wav(speech_wav)
    expected = int(np.ceil(len(audio.samples) / round(0.05 * audio.sample_rate)))
    assert topic['message_count'] == expected
    samples, stamps, ends = [], [], []
    with Reader(bag) as reader:
        for _, timestamp, data in reader.messages():
            msg = deserialize_message(data, AudioChunk)         # what rclpy subscribers receive
            stamp = to_ns(msg.header.stamp)
            assert stamp == timestamp and msg.encoding == 'S16LE' and msg.channels == 1
            samples.append(decode_pcm(bytes(msg.data), msg.encoding, msg.channels))
            stamps.append(stamp)
            ends.append(msg.end_of_stream)
    assert ends == [False] * (expected - 1) + [True]            # one utterance: its end is marked
    assert stamps[0] == 12_500_000_000
    step = round(0.05 * audio.sample_rate)                      # whole samples per chunk
    np.testing.assert_allclose(np.diff(stamps), step / audio.sample_rate * 1e9, atol=1)
    np.testing.assert_allclose(np.concatenate(samples), audio.samples, atol=1 / 32768)


def test_record_refuses_to_overwrite_and_explains_bad_input(tmp_path, speech_wav):
    bag = tmp_path / 'b'
    assert cli('record', str(speech_wav), '-o', str(bag)).returncode == 0
    again = cli('record', str(speech_wav), '-o', str(bag))
    assert again.returncode == 2 and 'exists' in again.stderr and 'Traceback' not in again.stderr
    missing = cli('record', str(tmp_path / 'none.wav'), '-o', str(tmp_path / 'c'))
    assert missing.returncode == 2 and 'none.wav' in missing.stderr
    not_a_bag = cli('play', str(tmp_path))
    assert not_a_bag.returncode == 2 and 'not a rosbag2 bag' in not_a_bag.stderr
    with pytest.raises(ValueError, match='chunk_s'):
        write_audio_bag(read_wav(speech_wav), tmp_path / 'd', chunk_s=0)


@contextmanager
def player_and_subscriber(tmp_path, bag, rate: float, qos):
    """(node, BagPlayer of `bag`, the AudioChunks received on /robot_speech), spinning, with a
    subscriber matched; rclpy and the environment restored afterwards."""
    saved = dict(os.environ)
    os.environ.update(isolated_ros_env(tmp_path))
    rclpy.init()
    try:
        node = rclpy.create_node('bag_test')
        got = []
        node.create_subscription(AudioChunk, '/robot_speech', got.append, qos)
        player = BagPlayer(node, bag, rate=rate)
        executor = rclpy.executors.SingleThreadedExecutor()
        executor.add_node(node)
        threading.Thread(target=executor.spin, daemon=True).start()
        assert player.wait_for_subscribers(10)
        time.sleep(0.5)
        try:
            yield node, player, got
        finally:
            executor.shutdown()
            player.close()
    finally:
        rclpy.try_shutdown()
        os.environ.clear()
        os.environ.update(saved)


def test_player_publishes_the_recorded_messages_paced_by_rate(tmp_path, speech_wav):
    bag = tmp_path / 'b'
    count = write_audio_bag(read_wav(speech_wav), bag, start_ns=5 * 10**9)
    # best effort, as the bag offers it, with a history deep enough that a subscriber starved of
    # CPU for a moment (a busy machine) loses nothing it was sent
    deep = QoSProfile(depth=1000, reliability=ReliabilityPolicy.BEST_EFFORT)
    with player_and_subscriber(tmp_path, bag, 4.0, deep) as (node, player, got):
        started = time.monotonic()
        assert player.play() == count
        took = time.monotonic() - started
        rate = read_wav(speech_wav).sample_rate
        last = 5 * 10**9 + round((count - 1) * round(0.02 * rate) * 1e9 / rate)
        wait_until(lambda: got and to_ns(got[-1].header.stamp) == last, 10, 'the last chunk delivered')
        duration = read_wav(speech_wav).duration
        assert duration / 4 * 0.9 < took < duration / 4 + 1.0
        assert len(got) >= count - 1            # best effort, as recorded
        with pytest.raises(ValueError, match='no topic'):
            BagPlayer(node, bag, topics=['/elsewhere'])


def old_audio_chunk_bag(path, audio, chunk: int):
    """A bag recorded before AudioChunk had end_of_stream: the definition and bytes of then."""
    from rosbags.rosbag2 import StoragePlugin, Writer
    from rosbags.typesys import Stores, get_types_from_msg, get_typestore

    from cospeech_ros.ros.bag import AUDIO_MSGTYPE

    msg_folder = Path(__file__).resolve().parents[2] / 'cospeech_ros_msgs' / 'msg'
    current = (msg_folder / 'AudioChunk.msg').read_text()
    then = current[:current.index('# True on a stream')]
    assert 'end_of_stream' not in then
    store = get_typestore(Stores.ROS2_JAZZY)
    store.register(get_types_from_msg(then, AUDIO_MSGTYPE))
    Chunk, Header = store.types[AUDIO_MSGTYPE], store.types['std_msgs/msg/Header']
    Time = store.types['builtin_interfaces/msg/Time']
    sent = []
    with Writer(path, version=9, storage_plugin=StoragePlugin.MCAP) as writer:
        connection = writer.add_connection('/robot_speech', AUDIO_MSGTYPE, typestore=store)
        for i in range(0, len(audio.samples), chunk):
            ns = 7 * 10**9 + i * 10**9 // audio.sample_rate
            data = np.frombuffer(encode_pcm(audio.samples[i:i + chunk], 'S16LE'), dtype=np.uint8)
            msg = Chunk(header=Header(stamp=Time(sec=ns // 10**9, nanosec=ns % 10**9), frame_id='tts'),
                        sample_rate=audio.sample_rate, channels=1, encoding='S16LE', data=data)
            writer.write(connection, ns, store.serialize_cdr(msg, AUDIO_MSGTYPE))
            sent.append((ns, bytes(data)))
    return sent


def test_a_bag_recorded_under_an_earlier_definition_replays_with_the_new_fields_at_their_defaults(
        tmp_path, speech_wav):
    from cospeech_ros.ros.bag import definition_upgrade

    audio = read_wav(speech_wav)
    sent = old_audio_chunk_bag(tmp_path / 'old', audio, 1600)
    with Reader(tmp_path / 'old') as reader:
        connection, = reader.connections
        upgrade = definition_upgrade(connection)
        assert upgrade is not None
        for (ns, data), (_, _, raw) in zip(sent, reader.messages(), strict=True):
            with pytest.raises(Exception, match='deserialize'):   # as recorded: unreadable today
                deserialize_message(raw, AudioChunk)
            msg = deserialize_message(upgrade(raw), AudioChunk)
            assert (to_ns(msg.header.stamp), bytes(msg.data)) == (ns, data)
            assert msg.header.frame_id == 'tts' and msg.sample_rate == audio.sample_rate
            assert msg.end_of_stream is False
    write_audio_bag(audio, tmp_path / 'new')
    with Reader(tmp_path / 'new') as reader:                     # today's: published as recorded
        assert definition_upgrade(reader.connections[0]) is None
    # and BagPlayer publishes the upgraded bytes, which a subscriber of today's AudioChunk reads
    with player_and_subscriber(tmp_path, tmp_path / 'old', 20.0, 500) as (_, player, got):
        assert player.play() == len(sent)
        wait_until(lambda: len(got) == len(sent), 10, 'every chunk of the old bag delivered')
    assert [(to_ns(m.header.stamp), bytes(m.data)) for m in got] == sent

