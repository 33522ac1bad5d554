"""The library's generation draws its noise with the model's own chunk length F, as the nodes do."""

from __future__ import annotations

import numpy as np
import pytest
from untrained import UntrainedGenerator

from cospeech_ros.model.bundle import build_meta, save_bundle
from cospeech_ros.model.generate import DEFAULT_CHUNK_FRAMES, generate_poses, load_model
from cospeech_ros.model.scaler import MinMaxScaler


def features(frames: int = 300) -> np.ndarray:
    rng = np.random.default_rng(4)
    return np.column_stack([rng.uniform(0, 1.5, frames), rng.normal(0, .02, frames),
                            rng.normal(0, .003, frames), rng.uniform(0, 2.2, frames),
                            rng.normal(0, .02, frames), rng.normal(0, .003, frames)])


def test_by_default_the_shipped_model_draws_with_its_own_f():
    bundle = load_model()
    own = bundle.chunk_frames or None          # chosen on dev; 0 = one noise vector per utterance
    assert bundle.chunk_frames is not None
    f = features()
    np.testing.assert_array_equal(generate_poses(bundle, f, seed=3), generate_poses(bundle, f, 3, own))
    other = 20 if own != 20 else 40
    assert not np.allclose(generate_poses(bundle, f, seed=3), generate_poses(bundle, f, 3, other))


def test_a_bundle_without_an_f_draws_with_the_default_one(tmp_path):
    G = UntrainedGenerator(seed=0, noise_gain=10.0)
    path = tmp_path / 'untrained.safetensors'
    save_bundle(path, G, MinMaxScaler(np.zeros(6), np.ones(6)),
                MinMaxScaler(np.tile([-20.0, 60.0, -40.0], 11), np.tile([20.0, 140.0, 10.0], 11)),
                build_meta('cgan', G, {}, {}))
    bundle = load_model(path)
    assert bundle.chunk_frames is None
    f = features()
    np.testing.assert_array_equal(generate_poses(bundle, f, seed=1),
                                  generate_poses(bundle, f, 1, DEFAULT_CHUNK_FRAMES))


def test_zero_means_off_as_in_a_bundles_header():
    bundle = load_model()
    f = features()
    np.testing.assert_array_equal(generate_poses(bundle, f, 3, 40, pause_frames=0),
                                  generate_poses(bundle, f, 3, 40, pause_frames=None))
    np.testing.assert_array_equal(generate_poses(bundle, f, 3, 0, pause_frames=0),
                                  generate_poses(bundle, f, 3, None, pause_frames=None))
    assert not np.allclose(generate_poses(bundle, f, 3, 40, pause_frames=0),
                           generate_poses(bundle, f, 3, None, pause_frames=None))
    for wrong in ({'chunk_frames': -2}, {'pause_frames': -5}):
        with pytest.raises(ValueError, match='must be -1'):
            generate_poses(bundle, f, 3, **wrong)
