"""Audio messages -> samples: our AudioChunk, and ros-drivers audio_common's AudioData(+Info)."""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from cospeech_ros.features.audio import PCM_ENCODINGS, AudioFormatError, decode_pcm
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
