"""Evaluation settings, apart from the evaluation code.

`cospeech-evaluate --help` reads them without importing scikit-learn or matplotlib.
"""

from __future__ import annotations

from dataclasses import dataclass, field

CHUNK_FRAMES = (20, 30, 40, 50, 60)     # the Algorithm 1 chunk lengths F that Table 3 lists


@dataclass
class EvaluationSettings:
    runs: int = 5                        # the paper averages five calculations
    samples: int = 5                     # motions per test utterance for the known-answer metrics
    seed: int = 0
    probe_seeds: int = 10
    histogram_bins: int = 40
    extra: dict = field(default_factory=dict)
