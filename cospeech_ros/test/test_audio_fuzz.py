"""Property-based fuzz of prosody_node's input path (AudioChunk -> decode -> streaming
extractor): any chunk sizes, encodings, channel counts and sample values either give finite
prosody frames, one per 50 ms received, or a clear AudioFormatError; never a crash."""

from __future__ import annotations

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from cospeech_ros.features.audio import PCM_ENCODINGS, AudioFormatError, encode_pcm
from cospeech_ros.features.streaming import StreamingProsodyExtractor

pytest.importorskip('cospeech_ros_msgs.msg', reason='the messages are not built: run make test')
from cospeech_ros.ros.audio import decode_chunk
from cospeech_ros_msgs.msg import AudioChunk

values = st.sampled_from(['silence', 'noise', 'tone', 'full_scale', 'huge', 'nan', 'inf', 'raw'])


def samples_of(kind: str, n: int, rate: int, rng) -> np.ndarray:
    t = np.arange(n) / rate
    return {'silence': np.zeros(n), 'noise': rng.uniform(-0.3, 0.3, n),
            'tone': 0.5 * np.sin(2 * np.pi * 180 * t) * (1 + 0.3 * np.sin(2 * np.pi * 3 * t)),
            'full_scale': np.sign(np.sin(2 * np.pi * 120 * t)), 'huge': rng.uniform(-1e6, 1e6, n),
            'nan': np.where(rng.random(n) < 0.01, np.nan, 0.1), 'inf': np.full(n, np.inf),
            'raw': rng.uniform(-1, 1, n)}[kind]


@settings(max_examples=40, deadline=None)
@given(rate=st.sampled_from([8000, 11025, 16000, 22050, 44100, 48000]),
       encoding=st.sampled_from([*PCM_ENCODINGS, 'U8', 'mp3', '']),
       channels=st.integers(0, 3), chunk_ms=st.integers(1, 400), seconds=st.floats(0.05, 1.5),
       kind=values, seed=st.integers(0, 2**16), extra_bytes=st.integers(0, 3))
def test_any_audio_gives_finite_frames_or_a_clear_error(rate, encoding, channels, chunk_ms, seconds,
                                                       kind, seed, extra_bytes):
    rng = np.random.default_rng(seed)
    n = max(1, round(seconds * rate))
    mono = samples_of(kind, n, rate, rng)
    extractor = StreamingProsodyExtractor(rate)
    step = max(1, round(chunk_ms / 1000 * rate))
    frames, errors, accepted = [], [], 0
    for i in range(0, n, step):
        part = np.repeat(mono[i:i + step, None], max(channels, 1), axis=1).reshape(-1)
        try:
            data = encode_pcm(part, encoding) if encoding in PCM_ENCODINGS else part.tobytes()
        except AudioFormatError:
            data = b''
        msg = AudioChunk(sample_rate=rate, channels=channels, encoding=encoding,
                         data=data + b'\x01' * (extra_bytes if i == 0 else 0))
        try:
            chunk = decode_chunk(msg)
        except AudioFormatError as err:
            assert str(err)                        # says what is wrong
            errors.append(err)
            continue
        accepted += len(chunk.samples)
        frames.append(extractor.push(chunk.samples))
    frames.append(extractor.flush())
    f0 = np.concatenate([f.f0 for f in frames])
    features = np.concatenate([f.features for f in frames])
    assert np.all(np.isfinite(features)) and np.all(f0 >= 0)
    assert len(features) <= accepted / rate / 0.05 + 1
    valid = encoding in PCM_ENCODINGS and channels >= 1
    if not valid:
        assert not accepted and errors
    if kind in ('nan', 'inf') and encoding == 'F32LE':
        assert errors                              # never analysed as if they were numbers
