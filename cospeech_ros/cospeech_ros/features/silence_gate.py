"""A causal silence gate on the model's features, for speech recorded with a noise floor.

The benchmark the shipped model learned from is synthetic speech that is digitally silent
between phrases (the energy feature exactly 0); a microphone, a recording or a neural voice
never is, so its pauses read as quiet speech and the model hardly ends a gesture. The gate
makes each unvoiced frame more than `below_db` under the speaker's typical voiced level read
as silence (energy 0), as those pauses did in training; voiced frames are never gated, so a
drop in gain does not silence speech. The level is the median intensity of the voiced frames
so far (the last WINDOW_FRAMES of them), so a stream gates each frame exactly as offline
generation of the whole utterance does. The derivative features stay as they are. Off (None)
by default: the authors' features are unchanged; docs/notes.md has what the gate does to the
model's liveliness on human speech.
"""

from __future__ import annotations

import bisect
from collections import deque

import numpy as np

from cospeech_ros.features.prosody import ENERGY, FEATURE_COUNT, PITCH, intensity_db

WINDOW_FRAMES = 1200     # 60 s of voiced speech: the level follows a change of speaker or gain


class SilenceGate:
    """Feed (T, 6) features in order with `apply`; get them back with the quiet frames silent."""

    def __init__(self, below_db: float) -> None:
        if not np.isfinite(below_db) or below_db <= 0:
            raise ValueError(f'the silence gate needs a level > 0 dB under the voiced median, got '
                             f'{below_db}')
        self.below_db = float(below_db)
        # A sorted window for an exact running median: neither numpy nor scipy keeps one
        # incrementally, and at 20 fps a bisect insertion per voiced frame costs nothing.
        self._order: deque[float] = deque()
        self._sorted: list[float] = []

    @property
    def voiced_median_db(self) -> float | None:
        """The level the gate is under (None before the first voiced frame)."""
        if not self._sorted:
            return None
        n = len(self._sorted)
        return 0.5 * (self._sorted[(n - 1) // 2] + self._sorted[n // 2])

    def apply(self, features: np.ndarray) -> np.ndarray:
        out = np.array(features, dtype=np.float64).reshape(-1, FEATURE_COUNT)
        levels = intensity_db(out)
        for k in range(len(out)):
            if out[k, PITCH] > 0:
                self._add(float(levels[k]))
                continue
            median = self.voiced_median_db
            if median is not None and out[k, ENERGY] > 0 and levels[k] < median - self.below_db:
                out[k, ENERGY] = 0.0
        return out

    def _add(self, level: float) -> None:
        self._order.append(level)
        bisect.insort(self._sorted, level)
        if len(self._order) > WINDOW_FRAMES:
            del self._sorted[bisect.bisect_left(self._sorted, self._order.popleft())]


def silence_gated(features: np.ndarray, below_db: float | None) -> np.ndarray:
    """One utterance's (T, 6) features through a fresh gate (unchanged when `below_db` is None)."""
    if below_db is None:
        return np.asarray(features)
    return SilenceGate(below_db).apply(features)
