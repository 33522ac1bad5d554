"""joint_trajectory_controller's acceptance rules, and the audio message adapters."""

from __future__ import annotations

from types import SimpleNamespace

import numpy as np
import pytest

pytest.importorskip('trajectory_msgs', reason='ROS messages are not importable: run through make test')

from builtin_interfaces.msg import Time
from trajectory_msgs.msg import JointTrajectory, JointTrajectoryPoint

from cospeech_ros.features.audio import AudioFormatError, encode_pcm
from cospeech_ros.ros.audio import decode_audio_data, format_from_audio_info
from cospeech_ros.ros.stamps import duration_msg, time_msg, to_ns, to_seconds
from cospeech_ros.ros.trajectory import make_trajectory, rejection_reason

JOINTS = ['a', 'b']


def good() -> JointTrajectory:
    return make_trajectory(JOINTS, np.array([[0.0, 0.1], [0.1, 0.2], [0.2, 0.3]]), 0.05)


def test_a_well_formed_trajectory_is_accepted():
    msg = good()
    assert rejection_reason(msg, JOINTS) is None
    assert [p.time_from_start.nanosec for p in msg.points] == [50_000_000, 100_000_000, 150_000_000]


@pytest.mark.parametrize(('change', 'reason'), [
    (lambda m: setattr(m, 'joint_names', []), 'joint_names is empty'),
    (lambda m: setattr(m, 'joint_names', ['a', 'x']), 'unknown joints'),
    (lambda m: setattr(m, 'joint_names', ['a']), 'joints missing'),
    (lambda m: setattr(m, 'points', []), 'points is empty'),
    (lambda m: setattr(m.points[1], 'time_from_start', duration_msg(0.05)), 'not strictly increasing'),
    (lambda m: setattr(m.points[0], 'positions', [0.0]), 'positions for 2 joints'),
    (lambda m: setattr(m.points[0], 'velocities', [0.0]), 'velocities for 2 joints'),
    (lambda m: setattr(m.points[0], 'effort', [1.0, 1.0]), 'effort'),
    (lambda m: setattr(m.points[-1], 'velocities', [0.0, 0.1]), 'non-zero velocity'),
    (lambda m: setattr(m.points[1], 'positions', [float('nan'), 0.0]), 'NaN'),
    (lambda m: setattr(m.header, 'stamp', Time(sec=10)), 'in the past'),
])
def test_each_rule_rejects_with_its_reason(change, reason):
    msg = good()
    change(msg)
    assert reason in rejection_reason(msg, JOINTS, now_s=100.0)


def test_a_future_stamp_and_zero_final_velocity_are_fine():
    msg = good()
    msg.header.stamp = Time(sec=200)
    msg.points[-1].velocities = [0.0, 0.0]
    msg.points[0].velocities = [0.3, 0.3]
    assert rejection_reason(msg, JOINTS, now_s=100.0) is None
    partial = JointTrajectory(joint_names=['a'], points=[JointTrajectoryPoint(
        positions=[0.0], time_from_start=duration_msg(0.1))])
    assert rejection_reason(partial, JOINTS, allow_partial=True) is None


def test_audio_common_adapter():
    info = SimpleNamespace(channels=2, sample_rate=16000, sample_format='S16LE', bitrate=0,
                           coding_format='wave')
    fmt = format_from_audio_info(info)
    assert (fmt.sample_rate, fmt.channels, fmt.encoding) == (16000, 2, 'S16LE')
    mono = np.sin(np.linspace(0, 10, 320)) * 0.5
    stereo = np.repeat(np.frombuffer(encode_pcm(mono, 'S16LE'), '<i2'), 2).astype('<i2').tobytes()
    stamped = SimpleNamespace(header=SimpleNamespace(stamp=Time(sec=3, nanosec=5)),
                              audio=SimpleNamespace(data=stereo))
    chunk = decode_audio_data(stamped, fmt)
    assert chunk.stamp_ns == 3_000_000_005 and len(chunk.samples) == 320
    np.testing.assert_allclose(chunk.samples, mono, atol=1 / 32768)
    with pytest.raises(AudioFormatError, match='format:=wave'):
        format_from_audio_info(SimpleNamespace(**{**vars(info), 'coding_format': 'mp3'}))
    with pytest.raises(AudioFormatError, match='unknown encoding'):
        format_from_audio_info(SimpleNamespace(**{**vars(info), 'sample_format': 'U8'}))


@pytest.mark.parametrize('seconds, sec, nanosec', [
    (1.9999999996, 2, 0), (0.05, 0, 50_000_000), (2.5, 2, 500_000_000), (0.0, 0, 0),
    (-0.25, -1, 750_000_000), (1e-10, 0, 0)])
def test_durations_round_to_the_nearest_nanosecond(seconds, sec, nanosec):
    # floor-then-round gave Duration(1, 0) for 1.9999999996 s: a point 1 s early
    msg = duration_msg(seconds)
    assert (msg.sec, msg.nanosec) == (sec, nanosec)
    assert abs(to_seconds(msg) - seconds) <= 1e-9


def test_time_messages_round_trip_nanoseconds():
    for ns in (0, 1, 999_999_999, 1_000_000_000, 1_750_000_000_123_456_789):
        assert to_ns(time_msg(ns)) == ns
