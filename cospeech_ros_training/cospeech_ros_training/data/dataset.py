"""A prepared dataset: per-take features and poses, the split, train-only scalers, provenance.

Stored as one .npz of plain arrays (loaded with allow_pickle=False) plus a JSON string.
"""

from __future__ import annotations

import json
from dataclasses import dataclass
from pathlib import Path

import numpy as np

from cospeech_ros.features.prosody import FEATURE_COUNT
from cospeech_ros.model.scaler import MinMaxScaler
from cospeech_ros.motion.skeleton import POSE_SIZE, bone_lengths


@dataclass
class Dataset:
    names: list[str]
    splits: list[str]
    features: list[np.ndarray]     # per take (T, 6), unscaled
    poses: list[np.ndarray]        # per take (T, 33), cm
    provenance: dict

    def indices(self, split: str) -> list[int]:
        return [i for i, s in enumerate(self.splits) if s == split]

    def bone_lengths(self) -> np.ndarray:
        """The train split's median length of each bone (cm): the skeleton shown to people."""
        train = self.indices('train')
        if not train:
            raise ValueError('the dataset has no training takes')
        return np.median(bone_lengths(np.concatenate([self.poses[i] for i in train])), axis=0)

    def save(self, path: str | Path) -> None:
        lengths = np.array([len(f) for f in self.features], dtype=np.int64)
        np.savez_compressed(
            Path(path),
            features=np.concatenate(self.features).astype(np.float64),
            poses=np.concatenate(self.poses).astype(np.float64),
            lengths=lengths,
            names=np.array(self.names, dtype=str),
            splits=np.array(self.splits, dtype=str),
            provenance=np.array(json.dumps(self.provenance)),
        )

    @staticmethod
    def load(path: str | Path) -> Dataset:
        path = Path(path)
        if not path.is_file():
            raise ValueError(f'dataset {path} not found: make one with cospeech-prepare')
        try:
            with np.load(path, allow_pickle=False) as z:
                arrays = {k: z[k] for k in z.files}
        except (OSError, ValueError) as err:
            raise ValueError(f'{path} is not a readable dataset file ({err})') from err
        needed = {'features', 'poses', 'lengths', 'names', 'splits', 'provenance'}
        if not needed <= set(arrays):
            raise ValueError(f'{path}: not a cospeech_ros dataset (missing {needed - set(arrays)})')
        cuts = np.cumsum(arrays['lengths'])[:-1]
        features = np.split(arrays['features'], cuts)
        poses = np.split(arrays['poses'], cuts)
        if features and (features[0].shape[1] != FEATURE_COUNT or poses[0].shape[1] != POSE_SIZE):
            raise ValueError(f'{path}: expected {FEATURE_COUNT} features and {POSE_SIZE} pose values')
        return Dataset(arrays['names'].tolist(), arrays['splits'].tolist(), features, poses,
                       json.loads(str(arrays['provenance'])))


def fit_scalers(dataset: Dataset) -> tuple[MinMaxScaler, MinMaxScaler]:
    """(speech, pose) scalers fitted on the dataset's train split only, as the authors do."""
    train = dataset.indices('train')
    if not train:
        raise ValueError('the dataset has no training takes')
    return (MinMaxScaler.fit(np.concatenate([dataset.features[i] for i in train])),
            MinMaxScaler.fit(np.concatenate([dataset.poses[i] for i in train])))
