"""Algorithm 1 of the paper: the noise vector re-sampled chunk by chunk.

The first chunk is a fresh N(0, I) vector repeated F frames; each further chunk keeps the
previous vector with probability 0.5 or draws a new one; the last chunk may be partial.
`chunk_frames=None` (F = infinity) is replicated noise: one vector for the whole utterance.
The scheduler is incremental (`next_frames`) and the offline call is the same code from a fresh
state, so streaming and offline generation see the identical noise for the same seed.
"""

from __future__ import annotations

import numpy as np


class NoiseChunkScheduler:
    def __init__(self, noise_size: int = 10, chunk_frames: int | None = 40,
                 seed: int | None = None, keep_probability: float = 0.5) -> None:
        if noise_size < 1:
            raise ValueError(f'noise_size must be >= 1, got {noise_size}')
        if chunk_frames is not None and chunk_frames < 1:
            raise ValueError(f'chunk_frames (F) must be >= 1 or None for replicated noise, '
                             f'got {chunk_frames}')
        if not 0.0 <= keep_probability <= 1.0:
            raise ValueError(f'keep_probability must be in [0, 1], got {keep_probability}')
        self.noise_size = noise_size
        self.chunk_frames = chunk_frames
        self.keep_probability = keep_probability
        self._rng = np.random.default_rng(seed)
        self._vector: np.ndarray | None = None
        self._left_in_chunk = 0
        self.chunks_started = 0

    def _start_chunk(self) -> None:
        if self._vector is None or self._rng.uniform() >= self.keep_probability:
            self._vector = self._rng.standard_normal(self.noise_size)
        self._left_in_chunk = self.chunk_frames if self.chunk_frames is not None else np.inf
        self.chunks_started += 1

    def next_frames(self, count: int) -> np.ndarray:
        """The noise of the next `count` frames, (count, noise_size) float32."""
        out = np.empty((count, self.noise_size), dtype=np.float32)
        done = 0
        while done < count:
            if self._left_in_chunk <= 0:
                self._start_chunk()
            take = int(min(count - done, self._left_in_chunk))
            out[done:done + take] = self._vector
            self._left_in_chunk -= take
            done += take
        return out


def noise_sequence(frames: int, noise_size: int = 10, chunk_frames: int | None = 40,
                   seed: int | None = None) -> np.ndarray:
    """Algorithm 1 offline: (frames, noise_size) float32."""
    return NoiseChunkScheduler(noise_size, chunk_frames, seed).next_frames(frames)
