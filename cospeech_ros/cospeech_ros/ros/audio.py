"""Audio messages <-> samples, for every common ROS 2 audio format.

cospeech_ros_msgs/AudioChunk (ours); ros-drivers audio_common's AudioDataStamped with its
AudioInfo (raw bytes, format on a second topic); mgonzs13's audio_common AudioStamped (typed
arrays, PortAudio format codes in the message). Both audio_common variants call their package
audio_common_msgs, so only one can be installed: `audio_common_variant()` says which.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from cospeech_ros.features.audio import PCM_ENCODINGS, AudioFormatError, decode_pcm, to_mono_float
from cospeech_ros.ros.stamps import to_ns


@dataclass(frozen=True)
class AudioFormat:
    sample_rate: int
    channels: int
    encoding: str


@dataclass(frozen=True)
class DecodedChunk:
    stamp_ns: int
    format: AudioFormat
    samples: np.ndarray         # mono float64

    @property
    def duration_ns(self) -> int:
        return round(len(self.samples) * 1e9 / self.format.sample_rate)


def check_format(fmt: AudioFormat) -> None:
    if fmt.sample_rate <= 0:
        raise AudioFormatError(f'sample_rate must be > 0, got {fmt.sample_rate}')
    if fmt.channels < 1:
        raise AudioFormatError(f'channels must be >= 1, got {fmt.channels}')
    if fmt.encoding not in PCM_ENCODINGS:
        raise AudioFormatError(f'unknown encoding {fmt.encoding!r}: publish one of '
                               f'{", ".join(PCM_ENCODINGS)}')


def decode_chunk(msg) -> DecodedChunk:
    """cospeech_ros_msgs/AudioChunk -> samples; AudioFormatError says what is wrong."""
    fmt = AudioFormat(int(msg.sample_rate), int(msg.channels), str(msg.encoding))
    check_format(fmt)
    return DecodedChunk(to_ns(msg.header.stamp), fmt, decode_pcm(bytes(msg.data), fmt.encoding,
                                                                   fmt.channels))


def format_from_audio_info(info) -> AudioFormat:
    """audio_common_msgs/AudioInfo -> AudioFormat; only raw PCM ('wave') can be analysed."""
    coding = str(info.coding_format).lower()
    if coding != 'wave':
        raise AudioFormatError(f'audio_common publishes {coding!r}; prosody needs raw PCM: start '
                               f'the capture node with format:=wave')
    fmt = AudioFormat(int(info.sample_rate), int(info.channels), str(info.sample_format).upper())
    check_format(fmt)
    return fmt


def decode_audio_data(stamped, fmt: AudioFormat) -> DecodedChunk:
    """audio_common_msgs/AudioDataStamped with a known AudioInfo format -> samples."""
    return DecodedChunk(to_ns(stamped.header.stamp), fmt,
                        decode_pcm(bytes(stamped.audio.data), fmt.encoding, fmt.channels))


# PortAudio's sample formats (portaudio.h), as mgonzs13's audio_common_msgs/AudioInfo.format
PA_FLOAT32, PA_INT32, PA_INT24, PA_INT16, PA_INT8, PA_UINT8 = 0x1, 0x2, 0x4, 0x8, 0x10, 0x20
PA_ARRAYS = {PA_FLOAT32: ('float32_data', 1.0, 0.0), PA_INT32: ('int32_data', 2.0 ** 31, 0.0),
             PA_INT16: ('int16_data', 2.0 ** 15, 0.0), PA_INT8: ('int8_data', 2.0 ** 7, 0.0),
             PA_UINT8: ('uint8_data', 2.0 ** 7, 128.0)}
AUDIO_MESSAGES = ('AudioChunk', 'AudioDataStamped', 'AudioStamped')


def audio_common_variant() -> str | None:
    """'ros-drivers', 'mgonzs13' or None: which audio_common_msgs is installed."""
    try:
        import audio_common_msgs.msg as msgs
    except ImportError:
        return None
    if hasattr(msgs, 'AudioStamped'):
        return 'mgonzs13'
    return 'ros-drivers' if hasattr(msgs, 'AudioDataStamped') else None


def audio_message_type(name: str):
    """The message class for `audio_message` = name; ValueError says what to install."""
    if name == 'AudioChunk':
        from cospeech_ros_msgs.msg import AudioChunk
        return AudioChunk
    if name not in AUDIO_MESSAGES:
        raise ValueError(f'audio_message must be one of {", ".join(AUDIO_MESSAGES)}, got {name!r}')
    wanted = 'ros-drivers' if name == 'AudioDataStamped' else 'mgonzs13'
    installed = audio_common_variant()
    if installed != wanted:
        source = ('sudo apt install ros-$ROS_DISTRO-audio-common-msgs (github.com/ros-drivers/audio_common, '
                  'branch ros2)' if wanted == 'ros-drivers' else
                  'build github.com/mgonzs13/audio_common in your workspace')
        now = f"the installed audio_common_msgs is {installed}'s" if installed else \
            'audio_common_msgs is not installed'
        raise ValueError(f'audio_message {name} needs {wanted}\'s audio_common_msgs ({source}); {now}')
    import audio_common_msgs.msg as msgs
    return getattr(msgs, name)


def decode_audio_stamped(msg) -> DecodedChunk:
    """mgonzs13's audio_common_msgs/AudioStamped -> samples (the format travels with them)."""
    info = msg.audio.info
    if int(info.format) not in PA_ARRAYS:
        raise AudioFormatError(f'AudioStamped format {int(info.format)} is not supported: use paFloat32 '
                               f'(1), paInt32 (2), paInt16 (8), paInt8 (16) or paUInt8 (32)')
    field_name, scale, offset = PA_ARRAYS[int(info.format)]
    fmt = AudioFormat(int(info.rate), int(info.channels), f'pa{int(info.format)}')
    if fmt.sample_rate <= 0 or fmt.channels < 1:
        raise AudioFormatError(f'AudioStamped rate {fmt.sample_rate} and channels {fmt.channels} '
                               f'must be > 0')
    values = np.asarray(getattr(msg.audio.audio_data, field_name), dtype=np.float64)
    if len(values) % fmt.channels:
        raise AudioFormatError(f'{len(values)} samples is not a whole number of '
                               f'{fmt.channels}-channel frames')
    # (to_mono_float, as for every other message: the channels averaged, NaN and Inf refused)
    samples = to_mono_float(((values - offset) / scale).reshape(-1, fmt.channels))
    return DecodedChunk(to_ns(msg.header.stamp), fmt, samples)


def encode_audio_stamped(message_type, samples: np.ndarray, sample_rate: int, stamp) -> object:
    """Mono float samples -> an AudioStamped of paInt16 (what mgonzs13's player plays)."""
    msg = message_type()
    msg.header.stamp = stamp
    msg.audio.info.format, msg.audio.info.channels = PA_INT16, 1
    msg.audio.info.rate, msg.audio.info.chunk = int(sample_rate), len(samples)
    msg.audio.audio_data.int16_data = np.clip(np.round(np.asarray(samples) * 32767), -32768,
                                              32767).astype(np.int16).tolist()
    return msg
