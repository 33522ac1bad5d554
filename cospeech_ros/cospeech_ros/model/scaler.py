"""Min-max scaling to [-1, 1] (Eqs. 2-3).

Training fits it on the training split only (cospeech_ros_training.data.dataset.fit_scalers).
The same arithmetic as sklearn's MinMaxScaler(feature_range=(-1, 1)) (tested against it), kept
as two arrays so that a bundle stores plain tensors and loading never unpickles an object.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np


@dataclass(frozen=True)
class MinMaxScaler:
    data_min: np.ndarray
    data_max: np.ndarray

    @staticmethod
    def fit(values: np.ndarray) -> MinMaxScaler:
        values = np.asarray(values, dtype=np.float64)
        if values.ndim != 2 or not len(values):
            raise ValueError(f'fit needs a non-empty (N, D) array, got shape {values.shape}')
        return MinMaxScaler(values.min(axis=0), values.max(axis=0))

    @property
    def _scale(self) -> np.ndarray:
        span = self.data_max - self.data_min
        # sklearn's rule for constant columns: a span of 0 scales by 1.
        return 2.0 / np.where(span == 0.0, 1.0, span)

    def transform(self, values: np.ndarray) -> np.ndarray:
        return (np.asarray(values, dtype=np.float64) - self.data_min) * self._scale - 1.0

    def inverse_transform(self, scaled: np.ndarray) -> np.ndarray:
        return (np.asarray(scaled, dtype=np.float64) + 1.0) / self._scale + self.data_min

