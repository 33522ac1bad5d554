"""Both ROS 2 audio_common variants, against their real message types built at test time (they
share the package name audio_common_msgs, so each gets a workspace of its own): prosody_node
analyses the robot's speech in either (audio_message parameter), says what to install when the
other variant is there, and speech_node plays to mgonzs13's audio player topic."""

from __future__ import annotations

import json

import pytest

pytest.importorskip('rclpy', reason='rclpy is not importable')

from interface_packages import build_interfaces
from ros_env import NodeProcess, isolated_ros_env, start_python, stop

from cospeech_ros.ros.audio import PA_INT16

VARIANTS = {'ros-drivers': 'AudioDataStamped', 'mgonzs13': 'AudioStamped'}

# Speaks a sentence into /robot_speech in the variant's message, in 20 ms chunks at real time,
# and prints how many Prosody frames came back and how many were voiced.
CLIENT = r'''
import json, time
import numpy as np, rclpy
from rclpy.qos import qos_profile_sensor_data
from cospeech_ros_msgs.msg import Prosody
from cospeech_ros.features.audio import encode_pcm
from cospeech_ros.ros.stamps import time_msg
from cospeech_ros.speech.tts import EspeakNG
import audio_common_msgs.msg as msgs
speech = EspeakNG().synthesize('Hello, I am a robot and I like to talk with people.')
rclpy.init()
node = rclpy.create_node('format_test')
frames = []
node.create_subscription(Prosody, '/prosody', frames.append, 500)
kind = 'KIND'
pub = node.create_publisher(getattr(msgs, kind), '/robot_speech', qos_profile_sensor_data)
if kind == 'AudioDataStamped':
    info = node.create_publisher(msgs.AudioInfo, '/robot_speech_info', 10)
deadline = time.monotonic() + 30
while not pub.get_subscription_count():
    rclpy.spin_once(node, timeout_sec=0.1)
    assert time.monotonic() < deadline, 'prosody_node did not subscribe'
if kind == 'AudioDataStamped':      # the format first, as a capture node starts with it
    while not info.get_subscription_count():
        rclpy.spin_once(node, timeout_sec=0.1)
    info.publish(msgs.AudioInfo(channels=1, sample_rate=speech.sample_rate, sample_format='S16LE',
                                coding_format='wave', bitrate=16 * speech.sample_rate))
time.sleep(0.5)
rate, step = speech.sample_rate, round(0.02 * speech.sample_rate)
start = node.get_clock().now().nanoseconds
began = time.monotonic()
for n, i in enumerate(range(0, len(speech.samples), step)):
    part = speech.samples[i:i + step]
    msg = getattr(msgs, kind)()
    msg.header.stamp = time_msg(start + round(i * 1e9 / rate))
    if kind == 'AudioDataStamped':
        info.publish(msgs.AudioInfo(channels=1, sample_rate=rate, sample_format='S16LE',
                                    coding_format='wave', bitrate=16 * rate))
        msg.audio.data = encode_pcm(part, 'S16LE')
    else:
        msg.audio.info.format, msg.audio.info.channels, msg.audio.info.rate = 1, 2, rate  # paFloat32
        msg.audio.audio_data.float32_data = np.repeat(part, 2).tolist()                    # stereo
    pub.publish(msg)
    rclpy.spin_once(node, timeout_sec=0)
    time.sleep(max(0.0, began + (n + 1) * 0.02 - time.monotonic()))
end = time.monotonic() + 3
while time.monotonic() < end:
    rclpy.spin_once(node, timeout_sec=0.05)
print(json.dumps({'frames': len(frames), 'voiced': sum(f.voiced for f in frames),
                  'seconds': speech.duration}))
'''


@pytest.fixture(scope='module', params=list(VARIANTS))
def variant(request, tmp_path_factory):
    workspace = tmp_path_factory.mktemp(f'audio_common_{request.param}')
    env = build_interfaces(workspace, 'audio_common_msgs', ('std_msgs',),
                           definitions=f'audio_common_msgs-{request.param}')
    return request.param, env


def test_prosody_node_analyses_the_robots_speech_in_either_variant(variant, tmp_path):
    name, built = variant
    env = {**isolated_ros_env(tmp_path), **built}
    prosody = NodeProcess('prosody_node', env, tmp_path, ('-p', f'audio_message:={VARIANTS[name]}'))
    client = start_python(CLIENT.replace("'KIND'", repr(VARIANTS[name])), env)
    try:
        out, err = client.communicate(timeout=90)
    finally:
        stop(client)
        prosody.stop()
    assert client.returncode == 0, err[-3000:] + prosody.output()[-2000:]
    got = json.loads(out.strip().splitlines()[-1])
    # every 50 ms frame of the sentence, once (give or take the last partial frame)
    assert abs(got['frames'] - got['seconds'] * 20) <= 2, (got, prosody.output()[-2000:])
    assert got['voiced'] > 0.3 * got['frames']
    assert 'dropping' not in prosody.output() and 'Traceback' not in prosody.output()


def test_the_other_variant_is_refused_with_what_to_install(variant, tmp_path):
    name, built = variant
    other = VARIANTS['mgonzs13' if name == 'ros-drivers' else 'ros-drivers']
    env = {**isolated_ros_env(tmp_path), **built}
    prosody = NodeProcess('prosody_node', env, tmp_path, ('-p', f'audio_message:={other}'))
    prosody.proc.wait(60)
    assert prosody.proc.returncode == 1
    assert f"the installed audio_common_msgs is {name}'s" in prosody.output()


def test_speech_node_plays_to_that_variants_audio_player(variant, tmp_path):
    """mgonzs13's audio_player_node takes AudioStamped, ros-drivers' audio_play AudioData."""
    name, built = variant
    playback = 'AudioStamped' if name == 'mgonzs13' else 'AudioData'
    env = {**isolated_ros_env(tmp_path), **built}
    speech = NodeProcess('speech_node', env, tmp_path, ('-p', f'playback:={playback}', '-p', 'latency:=0.2'))
    code = r'''
import json, time, rclpy
import numpy as np
from std_msgs.msg import String
import audio_common_msgs.msg as msgs
from cospeech_ros.features.audio import decode_pcm
from cospeech_ros.ros.audio import decode_audio_stamped
rclpy.init()
node = rclpy.create_node('player')
got = []
node.create_subscription(getattr(msgs, 'KIND'), '/speaker', got.append, 500)
say = node.create_publisher(String, '/say', 10)
deadline = time.monotonic() + 30
while not say.get_subscription_count():
    rclpy.spin_once(node, timeout_sec=0.1)
    assert time.monotonic() < deadline
time.sleep(0.5)
say.publish(String(data='Good morning.'))
end = time.monotonic() + 4
while time.monotonic() < end:
    rclpy.spin_once(node, timeout_sec=0.05)
if 'KIND' == 'AudioStamped':
    formats = [[m.audio.info.format, m.audio.info.channels, m.audio.info.rate] for m in got]
    samples = np.concatenate([decode_audio_stamped(m).samples for m in got]) if got else []
else:
    formats = []
    samples = np.concatenate([decode_pcm(bytes(m.data), 'S16LE', 1) for m in got]) if got else []
print(json.dumps({'formats': formats, 'seconds': len(samples) / 22050,
                  'peak': float(np.abs(samples).max()) if len(samples) else 0.0}))
'''.replace('KIND', playback)
    client = start_python(code, env)
    try:
        out, err = client.communicate(timeout=60)
    finally:
        stop(client)
        speech.stop()
    assert client.returncode == 0, err[-3000:]
    got = json.loads(out.strip().splitlines()[-1])
    assert 0.5 < got['seconds'] < 2.0 and got['peak'] > 0.1, got
    assert all(f == [PA_INT16, 1, 22050] for f in got['formats'])
    assert 'Traceback' not in speech.output()


# Fuzzes decoding either variant's message (on its real type) into the streaming extractor:
# sample values including NaN, Inf and +-1e6, every array type and format code, any channel
# count and rate; finite frames or a clear AudioFormatError, never a crash, never NaN analysed.
FUZZ = r'''
import numpy as np
from hypothesis import given, settings, strategies as st
import audio_common_msgs.msg as msgs
from cospeech_ros.features.audio import PCM_ENCODINGS, AudioFormatError, encode_pcm
from cospeech_ros.features.streaming import StreamingProsodyExtractor
from cospeech_ros.ros.audio import PA_ARRAYS, decode_audio_data, decode_audio_stamped, format_from_audio_info
KIND = 'KIND'
KINDS = ['silence', 'tone', 'huge', 'nan', 'inf']
TYPES = {'float32_data': np.float32, 'int32_data': np.int32, 'int16_data': np.int16,
         'int8_data': np.int8, 'uint8_data': np.uint8}

def values_of(kind, n, rate, rng):
    t = np.arange(n) / rate
    return {'silence': np.zeros(n), 'tone': 0.5 * np.sin(2 * np.pi * 180 * t),
            'huge': rng.uniform(-1e6, 1e6, n),
            'nan': np.where(rng.random(n) < 0.05, np.nan, 0.1), 'inf': np.full(n, np.inf)}[kind]

def message(kind, rate, channels, code, n, seed):
    """(decode(), whether NaN or Inf samples travel in it as floats)."""
    rng = np.random.default_rng(seed)
    mono = values_of(kind, n, rate, rng)
    data = np.repeat(mono[:, None], max(channels, 1), axis=1).reshape(-1)
    nonfinite = not np.all(np.isfinite(data))
    if KIND == 'AudioStamped':
        msg = msgs.AudioStamped()
        msg.audio.info.format, msg.audio.info.channels, msg.audio.info.rate = code, channels, rate
        field, scale, offset = PA_ARRAYS.get(code, ('float32_data', 1.0, 0.0))
        dtype = TYPES[field]
        if np.issubdtype(dtype, np.integer):        # (integers cannot hold NaN: clipped in range)
            info = np.iinfo(dtype)
            data = np.clip(np.nan_to_num(data * scale + offset), info.min, info.max)
        setattr(msg.audio.audio_data, field, data.astype(dtype).tolist())
        return (lambda: decode_audio_stamped(msg)), nonfinite and field == 'float32_data'
    msg = msgs.AudioDataStamped()
    encoding = ['S16LE', 'F32LE', 'S32LE', 'U8', 'mp3'][code % 5]
    if encoding in PCM_ENCODINGS and encoding != 'F32LE':
        msg.audio.data = encode_pcm(np.nan_to_num(data), encoding)
    else:                       # (floats, and bytes in a format the node must refuse)
        msg.audio.data = data.astype(np.float32).tobytes()
    info = msgs.AudioInfo(channels=channels, sample_rate=rate, sample_format=encoding,
                          coding_format='wave' if code % 7 else 'mp3')
    return (lambda: decode_audio_data(msg, format_from_audio_info(info))), nonfinite and encoding == 'F32LE'

@settings(max_examples=60, deadline=None, derandomize=True)
@given(kind=st.sampled_from(KINDS), rate=st.sampled_from([0, 8000, 16000, 44100]), channels=st.integers(0, 3),
       code=st.sampled_from([0, 1, 2, 4, 8, 16, 32, 64]), n=st.integers(1, 6000), seed=st.integers(0, 99))
def fuzz(kind, rate, channels, code, n, seed):
    decode, nonfinite = message(kind, rate, channels, code, n, seed)
    try:
        chunk = decode()
    except AudioFormatError as err:
        assert str(err)
        return
    assert not nonfinite, 'NaN or Inf samples were accepted'
    assert np.all(np.isfinite(chunk.samples)) and chunk.format.sample_rate > 0
    extractor = StreamingProsodyExtractor(chunk.format.sample_rate)
    frames = [extractor.push(chunk.samples), extractor.flush()]
    assert all(np.all(np.isfinite(f.features)) for f in frames)

fuzz()
print('fuzzed')
'''


def test_either_variant_gives_finite_frames_or_a_clear_error_for_any_message(variant, tmp_path):
    name, built = variant
    env = {**isolated_ros_env(tmp_path), **built}
    client = start_python(FUZZ.replace("'KIND'", repr(VARIANTS[name])), env)
    out, err = client.communicate(timeout=300)
    assert client.returncode == 0 and 'fuzzed' in out, err[-4000:]
