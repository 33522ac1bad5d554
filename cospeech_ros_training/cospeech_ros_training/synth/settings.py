"""The synthetic corpus's settings, apart from its generator.

`cospeech-synth-corpus --help` reads them without importing it.
"""

from __future__ import annotations

from dataclasses import dataclass


@dataclass(frozen=True)
class CorpusSettings:
    utterances: int = 170
    samples: int = 5          # ground-truth draws per utterance (K)
    seed: int = 0
