"""Streaming prosody: audio chunks of any size in, each 20 fps frame out once it is final.

Praat's pitch and intensity are analyses of a whole sound (centred frame grid, Viterbi path,
global peak). Here they run on a window around each block of `hop_frames` frames: `context`
seconds of past audio and `lookahead` seconds beyond the block's end. Praat's voicing decision
compares each frame's peak with the peak of the whole sound; a window's own peak would make
quiet stretches look loud, so each window starts with one extra sample at the stream's running
peak (it sits `context` before the frames that are read, outside their analysis windows). This
keeps voicing agreement with the offline extractor on the real BEAT take above 98 %.
A block is analysed as
soon as its lookahead has arrived, and the window boundaries depend only on the frame index,
never on how the audio was chunked, so any chunking gives identical frames. Memory is bounded
by the window (the audio before the next window's start is dropped).

Latency: frame k (covering [50k, 50k + 50) ms of the stream) is emitted once the audio up to
the end of its block plus `lookahead` has arrived, i.e. at most
(hop_frames - 1) * 50 ms + lookahead after the end of the frame itself.
At the end of the stream, `flush()` emits the remaining frames exactly as many as the offline
extractor gives for the same audio.
"""

from __future__ import annotations

import math

import numpy as np

from cospeech_ros.features.prosody import (
    SAMPLES_PER_FRAME,
    STEP,
    FeatureAccumulator,
    ProsodyFrames,
    make_sound,
    praat_samples,
    sample_times,
)

FRAME_SAMPLES_S = SAMPLES_PER_FRAME * STEP   # 50 ms
# Defaults: 0.15 s worst-case latency beyond a frame's end, ~5x the audio analysed (see
# docs/pipeline.md for the agreement with the offline extractor at these settings).
DEFAULT_LOOKAHEAD = 0.1
DEFAULT_CONTEXT = 0.3
DEFAULT_HOP_FRAMES = 2
# s: the peak sample must lie beyond half of Praat's 64 ms intensity window from every frame read
MIN_CONTEXT = 0.04


class StreamingProsodyExtractor:
    """Incremental twin of `extract_prosody` for one audio stream at a fixed sample rate."""

    def __init__(self, sample_rate: int, lookahead: float = DEFAULT_LOOKAHEAD,
                 context: float = DEFAULT_CONTEXT, hop_frames: int = DEFAULT_HOP_FRAMES) -> None:
        if sample_rate <= 0:
            raise ValueError(f'sample_rate must be > 0, got {sample_rate}')
        if not 0.04 <= lookahead <= 5.0:
            raise ValueError(f'lookahead must be in [0.04, 5] s (Praat needs half its 64 ms '
                             f'intensity window beyond a sample), got {lookahead}')
        if not MIN_CONTEXT <= context <= 10.0:
            raise ValueError(f'context must be in [{MIN_CONTEXT}, 10] s (each window\'s peak sample sits '
                             f'that far before its frames, outside their analysis windows), got {context}')
        if hop_frames < 1:
            raise ValueError(f'hop_frames must be >= 1, got {hop_frames}')
        self.sample_rate = int(sample_rate)
        self.lookahead = float(lookahead)
        self.context = float(context)
        self.hop_frames = int(hop_frames)
        self.reset()

    def reset(self) -> None:
        """Forget the stream: the next sample pushed is t = 0 of a new one."""
        self._buffer = np.zeros(0)
        self._buffer_start = 0        # stream index of _buffer[0]
        self._received = 0            # samples received so far
        self._next_frame = 0          # index of the next frame to emit
        self._peak = 0.0              # running absolute peak of the analysed audio
        self._accumulator = FeatureAccumulator()

    @property
    def frames_emitted(self) -> int:
        return self._next_frame

    @property
    def received_seconds(self) -> float:
        return self._received / self.sample_rate

    @property
    def max_latency(self) -> float:
        """Seconds of audio beyond a frame's end needed before it is emitted."""
        return (self.hop_frames - 1) * FRAME_SAMPLES_S + self.lookahead

    def push(self, samples: np.ndarray) -> ProsodyFrames:
        """Append mono float samples; return the frames that became final."""
        samples = np.asarray(samples, dtype=np.float64).reshape(-1)
        if len(samples):
            self._buffer = np.concatenate([self._buffer, samples])
            self._received += len(samples)
        out = []
        while True:
            block_end = self._next_frame + self.hop_frames
            end = self._sample_at(block_end * FRAME_SAMPLES_S + self.lookahead)
            if end > self._received:
                break
            out.append(self._analyse(self._next_frame, block_end, end))
        return ProsodyFrames.concatenate(out)

    def flush(self) -> ProsodyFrames:
        """End of stream: the frames left, then reset for a new stream."""
        total = len(sample_times(self.received_seconds)) // SAMPLES_PER_FRAME
        frames = ProsodyFrames.empty()
        if total > self._next_frame:
            frames = self._analyse(self._next_frame, total, self._received)
        self.reset()
        return frames

    def stream(self, samples: np.ndarray, chunk: int) -> ProsodyFrames:
        """A whole recording fed in chunks of `chunk` samples, then flushed: every frame."""
        parts = [self.push(samples[i:i + chunk]) for i in range(0, len(samples), max(1, chunk))]
        return ProsodyFrames.concatenate([*parts, self.flush()])

    def _sample_at(self, seconds: float) -> int:
        """First sample index at or after `seconds` (robust to float noise in the product)."""
        return max(0, math.ceil(seconds * self.sample_rate - 1e-6))

    def _analyse(self, first: int, stop: int, end: int) -> ProsodyFrames:
        """Frames [first, stop) from the audio window ending before sample `end`."""
        rate = self.sample_rate
        start = self._sample_at(first * FRAME_SAMPLES_S - self.context)
        window = self._buffer[start - self._buffer_start:end - self._buffer_start]
        times = np.arange(first * SAMPLES_PER_FRAME, stop * SAMPLES_PER_FRAME) * STEP
        if len(window) >= 2:
            self._peak = max(self._peak, float(np.abs(window).max()))
            sound = make_sound(np.concatenate([[self._peak], window]), rate, (start - 1) / rate)
            f0, intensity = praat_samples(sound, times)
        else:
            f0, intensity = np.zeros(len(times)), np.full(len(times), np.finfo(float).eps)
        frames = self._accumulator.push(f0, intensity)
        self._next_frame = stop
        keep_from = self._sample_at(stop * FRAME_SAMPLES_S - self.context)
        if keep_from > self._buffer_start:
            self._buffer = self._buffer[keep_from - self._buffer_start:]
            self._buffer_start = keep_from
        return frames
