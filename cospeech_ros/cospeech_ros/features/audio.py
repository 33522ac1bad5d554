"""Audio as float samples: WAV files and raw PCM chunks, mixed down to mono.

Praat reads integer PCM as value / full scale and treats the result as pascals; every path into
the feature extractors goes through here so that a file, a ROS chunk and a test array agree.
"""

from __future__ import annotations

from dataclasses import dataclass
from pathlib import Path

import numpy as np

# encoding name -> (numpy dtype, full scale)
PCM_ENCODINGS = {
    'S16LE': (np.dtype('<i2'), 32768.0),
    'S32LE': (np.dtype('<i4'), 2147483648.0),
    'F32LE': (np.dtype('<f4'), 1.0),
}


class AudioFormatError(ValueError):
    """Audio that cannot be turned into samples; the message says what is wrong and what to do."""


@dataclass(frozen=True)
class Audio:
    """Mono float64 samples (Praat's scale: full scale = 1.0) at `sample_rate` Hz."""

    samples: np.ndarray
    sample_rate: int

    @property
    def duration(self) -> float:
        return len(self.samples) / self.sample_rate


def to_mono_float(data: np.ndarray) -> np.ndarray:
    """Scale integer or float samples to full scale 1.0 and average the channels (axis 1)."""
    data = np.asarray(data)
    if data.dtype == np.uint8:
        samples = (data.astype(np.float64) - 128.0) / 128.0
    elif np.issubdtype(data.dtype, np.signedinteger):
        samples = data.astype(np.float64) / float(2 ** (8 * data.dtype.itemsize - 1))
    elif np.issubdtype(data.dtype, np.floating):
        samples = data.astype(np.float64)
    else:
        raise AudioFormatError(f'unsupported sample type {data.dtype}')
    if samples.ndim == 2:
        samples = samples.mean(axis=1)
    elif samples.ndim != 1:
        raise AudioFormatError(f'expected (samples,) or (samples, channels), got {samples.shape}')
    if not np.all(np.isfinite(samples)):
        raise AudioFormatError('audio contains NaN or Inf samples')
    return samples


def read_wav(path: str | Path) -> Audio:
    """Read a PCM or float WAV (8/16/24/32-bit integer, 32/64-bit float, any channel count)."""
    path = Path(path)
    if not path.is_file():
        raise AudioFormatError(f'{path}: no such file')
    import scipy.io.wavfile  # here, not at the top: the nodes never read WAVs, and scipy.io
    # costs their start-up ~0.1 s

    try:
        rate, data = scipy.io.wavfile.read(path)
    except (ValueError, OSError) as err:
        raise AudioFormatError(f'{path}: not a readable WAV file ({err})') from err
    if rate <= 0:
        raise AudioFormatError(f'{path}: invalid sample rate {rate}')
    try:
        return Audio(to_mono_float(data), int(rate))
    except AudioFormatError as err:
        raise AudioFormatError(f'{path}: {err}') from err


def write_wav(path: str | Path, audio: Audio) -> None:
    """Write 16-bit PCM (clipped to full scale)."""
    import scipy.io.wavfile  # see read_wav

    pcm = np.clip(np.round(audio.samples * 32768.0), -32768, 32767).astype('<i2')
    scipy.io.wavfile.write(Path(path), audio.sample_rate, pcm)


def decode_pcm(data: bytes | np.ndarray, encoding: str, channels: int) -> np.ndarray:
    """Interleaved little-endian PCM bytes -> mono float64 samples."""
    if encoding not in PCM_ENCODINGS:
        raise AudioFormatError(
            f'unknown PCM encoding {encoding!r}; use one of {", ".join(PCM_ENCODINGS)}')
    if channels < 1:
        raise AudioFormatError(f'channel count must be >= 1, got {channels}')
    dtype, _ = PCM_ENCODINGS[encoding]
    raw = np.frombuffer(bytes(data) if not isinstance(data, np.ndarray) else data.tobytes(),
                        dtype=np.uint8)
    frame_bytes = dtype.itemsize * channels
    if len(raw) % frame_bytes:
        raise AudioFormatError(
            f'{len(raw)} bytes is not a whole number of {channels}-channel {encoding} frames '
            f'({frame_bytes} bytes each)')
    values = raw.view(dtype).reshape(-1, channels)
    return to_mono_float(values)


def encode_pcm(samples: np.ndarray, encoding: str) -> bytes:
    """Mono float samples -> little-endian PCM bytes (integer encodings are clipped)."""
    if encoding not in PCM_ENCODINGS:
        raise AudioFormatError(f'unknown PCM encoding {encoding!r}')
    dtype, scale = PCM_ENCODINGS[encoding]
    if dtype.kind == 'f':
        return np.asarray(samples, dtype=dtype).tobytes()
    info = np.iinfo(dtype)
    return np.clip(np.round(np.asarray(samples) * scale), info.min, info.max).astype(dtype).tobytes()
