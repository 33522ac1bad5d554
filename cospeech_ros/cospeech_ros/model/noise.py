"""Algorithm 1 of the paper: the noise vector re-sampled chunk by chunk.

The first chunk is a fresh N(0, I) vector repeated F frames; each further chunk keeps the
previous vector with probability 0.5 or draws a new one; the last chunk may be partial.
`chunk_frames=None` (F = infinity) is replicated noise: one vector for the whole utterance.

Phrase-aligned chunks (`pause_frames=P`): a chunk also starts at every phrase onset, the first
voiced frame after at least P unvoiced ones, so the noise changes where the speech pauses rather
than at arbitrary frames; chunks are then at most F frames (F = None: one chunk per phrase).
Algorithm 1 is the special case P = None. The onset is found from the frames seen so far, so
streaming and offline generation agree.

The scheduler is incremental (`next_frames`) and the offline call is the same code from a fresh
state, so streaming and offline generation see the identical noise for the same seed.
`chunk_index` numbers the chunks of an utterance the same way (training draws one vector per
chunk and takes the variety loss's closest draw per chunk).
"""

from __future__ import annotations

import numpy as np

from cospeech_ros.features.prosody import PITCH


def phrase_onsets(voiced: np.ndarray, pause_frames: int, unvoiced_run: int = 0
                  ) -> tuple[np.ndarray, int]:
    """Which frames start a phrase (voiced after >= `pause_frames` unvoiced ones).

    Also returns the unvoiced run at the end; `unvoiced_run` carries it from the frames before.
    """
    onsets = np.zeros(len(voiced), dtype=bool)
    run = unvoiced_run
    for i, v in enumerate(voiced):
        onsets[i] = v and run >= pause_frames
        run = 0 if v else run + 1
    return onsets, run


def chunk_index(features: np.ndarray, chunk_frames: int | None, pause_frames: int | None
                ) -> np.ndarray:
    """(T,) int: each frame's noise chunk, numbered from 0, as NoiseChunkScheduler cuts them.

    A chunk starts at frame 0, at each phrase onset (with `pause_frames`) and after
    `chunk_frames` frames of the chunk (None: no length limit).
    """
    frames = len(features)
    starts = np.zeros(frames, dtype=bool)
    if pause_frames is not None:
        starts = phrase_onsets(np.asarray(features)[:, PITCH] > 0, pause_frames)[0]
    index = np.empty(frames, dtype=np.int64)
    chunk, length = -1, 0
    for t in range(frames):
        if t == 0 or starts[t] or (chunk_frames is not None and length >= chunk_frames):
            chunk, length = chunk + 1, 0
        index[t] = chunk
        length += 1
    return index


class NoiseChunkScheduler:
    def __init__(self, noise_size: int = 10, chunk_frames: int | None = 40,
                 seed: int | None = None, keep_probability: float = 0.5,
                 pause_frames: int | None = None) -> None:
        if noise_size < 1:
            raise ValueError(f'noise_size must be >= 1, got {noise_size}')
        if chunk_frames is not None and chunk_frames < 1:
            raise ValueError(f'chunk_frames (F) must be >= 1 or None for replicated noise, '
                             f'got {chunk_frames}')
        if pause_frames is not None and pause_frames < 1:
            raise ValueError(f'pause_frames must be >= 1 or None for fixed chunks, got {pause_frames}')
        if not 0.0 <= keep_probability <= 1.0:
            raise ValueError(f'keep_probability must be in [0, 1], got {keep_probability}')
        self.noise_size = noise_size
        self.chunk_frames = chunk_frames
        self.pause_frames = pause_frames
        self.keep_probability = keep_probability
        self._rng = np.random.default_rng(seed)
        self._vector: np.ndarray | None = None
        self._left_in_chunk = 0
        self._unvoiced_run = 0            # unvoiced frames just before the next frame
        self.chunks_started = 0

    def _start_chunk(self) -> None:
        if self._vector is None or self._rng.uniform() >= self.keep_probability:
            self._vector = self._rng.standard_normal(self.noise_size)
        self._left_in_chunk = self.chunk_frames if self.chunk_frames is not None else np.inf
        self.chunks_started += 1

    def next_frames(self, count: int, features: np.ndarray | None = None) -> np.ndarray:
        """The noise of the next `count` frames, (count, noise_size) float32.

        `features`: those frames' (count, 6) prosody features, needed for phrase-aligned chunks.
        """
        onsets = None
        if self.pause_frames is not None:
            if features is None or len(features) != count:
                raise ValueError('phrase-aligned noise needs the prosody features of the frames '
                                 'it is drawn for')
            onsets, self._unvoiced_run = phrase_onsets(np.asarray(features)[:, PITCH] > 0,
                                                       self.pause_frames, self._unvoiced_run)
        out = np.empty((count, self.noise_size), dtype=np.float32)
        done = 0
        while done < count:
            if self._left_in_chunk <= 0 or (onsets is not None and onsets[done]):
                self._start_chunk()
            take = int(min(count - done, self._left_in_chunk))
            if onsets is not None:               # this chunk ends where the next phrase begins
                later = np.flatnonzero(onsets[done + 1:done + take])
                take = int(later[0]) + 1 if len(later) else take
            out[done:done + take] = self._vector
            self._left_in_chunk -= take
            done += take
        return out


def noise_sequence(frames: int, noise_size: int = 10, chunk_frames: int | None = 40,
                   seed: int | None = None, pause_frames: int | None = None,
                   features: np.ndarray | None = None) -> np.ndarray:
    """Algorithm 1 offline (phrase-aligned with `pause_frames` and `features`)."""
    scheduler = NoiseChunkScheduler(noise_size, chunk_frames, seed, pause_frames=pause_frames)
    return scheduler.next_frames(frames, features)
