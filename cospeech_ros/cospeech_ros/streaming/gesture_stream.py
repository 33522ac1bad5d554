"""Continuous gestures from a stream of 20 fps prosody frames.

The generator is a bi-LSTM over whole utterances; to follow live speech it is re-run every
`hop_frames` on a window of `context_frames` past frames plus `lookahead_frames` future ones,
and only the frames with a full lookahead are emitted. Consecutive windows overlap; where a
newly emitted frame was already predicted by the previous window (as part of its lookahead),
the two predictions are cross-faded over `blend_frames`, so the output has no jump at a seam:
the step between two consecutive output frames is at most the larger of the two windows' own
steps plus the largest difference between the two windows over the cross-fade divided by
(blend_frames + 1).

The silence gate (features/silence_gate.py), when set, is causal and applied as frames arrive,
so it gates each frame as offline generation does. Noise follows Algorithm 1 per absolute frame
index (the incremental scheduler; phrase-aligned chunks find each onset from the frames
received), so every window sees the same noise for the same frame, the stream is reproducible
from its seed and matches offline generation.
"""

from __future__ import annotations

from collections import deque
from dataclasses import dataclass

import numpy as np

from cospeech_ros.features.prosody import FEATURE_COUNT
from cospeech_ros.features.silence_gate import SilenceGate
from cospeech_ros.model.bundle import ModelBundle
from cospeech_ros.model.noise import NoiseChunkScheduler


@dataclass(frozen=True)
class StreamSettings:
    context_frames: int = 40        # 2 s of past prosody per window
    lookahead_frames: int = 6       # 0.3 s of future prosody before a frame is emitted
    hop_frames: int = 2             # re-run every 100 ms
    blend_frames: int = 4           # cross-fade length at a seam
    chunk_frames: int | None = 40   # Algorithm 1's F (None = replicated noise)
    seed: int = 0
    pause_frames: int | None = None  # chunks also start at phrase onsets after such pauses
    silence_gate_db: float | None = None  # frames this far under the voiced median read as silence

    def __post_init__(self) -> None:
        if self.context_frames < 0 or self.lookahead_frames < 0:
            raise ValueError('context_frames and lookahead_frames must be >= 0')
        if self.hop_frames < 1:
            raise ValueError('hop_frames must be >= 1')
        if not 0 <= self.blend_frames <= self.lookahead_frames:
            raise ValueError('blend_frames must be in [0, lookahead_frames]: only frames the '
                             'previous window predicted can be blended')

    @property
    def latency_frames(self) -> int:
        """Frames between a frame's arrival and its emission, at most."""
        return self.lookahead_frames + self.hop_frames - 1


class GestureStreamer:
    """Feed prosody frames in order with `push`; get (frame index, pose cm) pairs back."""

    def __init__(self, bundle: ModelBundle, settings: StreamSettings = StreamSettings()) -> None:
        self.bundle = bundle
        self.settings = settings
        self.reset()

    def reset(self) -> None:
        s = self.settings
        self._features: deque[np.ndarray] = deque()
        self._noise: deque[np.ndarray] = deque()
        self._first = 0                    # absolute index of _features[0]
        self._received = 0                 # frames received
        self._emitted = 0                  # next frame index to emit
        self._previous: dict[int, np.ndarray] = {}   # last window's predictions of future frames
        self._scheduler = NoiseChunkScheduler(self.bundle.noise_size or 1, s.chunk_frames, s.seed,
                                              pause_frames=s.pause_frames)
        self._gate = None if s.silence_gate_db is None else SilenceGate(s.silence_gate_db)

    @property
    def frames_received(self) -> int:
        return self._received

    @property
    def frames_emitted(self) -> int:
        return self._emitted

    def push(self, features: np.ndarray) -> list[tuple[int, np.ndarray]]:
        """Append one frame's six unscaled features; return the frames that became final."""
        features = np.asarray(features, dtype=np.float64).reshape(-1)
        if features.shape != (FEATURE_COUNT,) or not np.all(np.isfinite(features)):
            raise ValueError(f'a prosody frame needs {FEATURE_COUNT} finite features, got '
                             f'{features.shape[0]} values')
        if self._gate is not None:
            features = self._gate.apply(features[None])[0]
        self._features.append(features)
        self._noise.append(self._scheduler.next_frames(1, features[None])[0])
        self._received += 1
        s = self.settings
        if self._received - self._emitted < s.hop_frames + s.lookahead_frames:
            return []
        return self._run_window(self._emitted + s.hop_frames)

    def predicted(self) -> list[tuple[int, np.ndarray]]:
        """The latest window's (blended) estimates of the frames received but not yet emitted.

        What the next push will most likely emit: it keeps a robot moving if that comes late.
        """
        return sorted(self._previous.items())

    def flush(self) -> list[tuple[int, np.ndarray]]:
        """End of the utterance: emit everything left (its lookahead is the utterance's end)."""
        if self._received <= self._emitted:
            return []
        return self._run_window(self._received)

    def _run_window(self, stop: int) -> list[tuple[int, np.ndarray]]:
        s = self.settings
        start = max(self._first, self._emitted - s.context_frames)
        offset = start - self._first
        feats = np.array(list(self._features)[offset:])
        noise = np.array(list(self._noise)[offset:]) if self.bundle.noise_size else None
        poses = self.bundle.generate(feats, noise)            # frames start .. received-1
        # Cross-fade from the previous estimate of each frame to this window's, along the
        # whole overlap, and keep the blended estimate of the frames not yet emitted.
        blended = {}
        for k in range(self._emitted, self._received):
            pose = poses[k - start]
            if k in self._previous:
                n = k - self._emitted
                weight = (n + 1) / (s.blend_frames + 1) if n < s.blend_frames else 1.0
                pose = weight * pose + (1.0 - weight) * self._previous[k]
            blended[k] = pose
        out = [(k, blended[k]) for k in range(self._emitted, stop)]
        self._previous = {k: blended[k] for k in range(stop, self._received)}
        self._emitted = stop
        drop = max(0, self._emitted - s.context_frames - self._first)
        for _ in range(drop):
            self._features.popleft()
            self._noise.popleft()
        self._first += drop
        return out
