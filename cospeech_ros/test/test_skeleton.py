"""What people are shown: the generated skeleton with rigid bones, its limbs pointing as generated."""

from __future__ import annotations

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st
from hypothesis.extra.numpy import arrays
from untrained import UntrainedGenerator

from cospeech_ros.model.bundle import BundleError, build_meta, load_bundle, save_bundle
from cospeech_ros.model.generate import generate_poses, load_model
from cospeech_ros.model.scaler import MinMaxScaler
from cospeech_ros.motion.skeleton import BONES, as_joints, bone_lengths, rigid_bones

LENGTHS = np.array([22.0, 14.0, 9.1, 16.0, 21.6, 28.0, 25.0, 21.6, 28.0, 25.0])


def speech(frames: int = 400, seed: int = 0) -> np.ndarray:
    rng = np.random.default_rng(seed)
    t = np.arange(frames) / 20
    return np.column_stack([60 + 10 * np.sin(t), rng.normal(0, 1, frames), rng.normal(0, 1, frames),
                            200 + 30 * np.sin(2 * t), rng.normal(0, 5, frames), rng.normal(0, 5, frames)])


@settings(max_examples=60, deadline=None)
@given(arrays(np.float64, (5, 33), elements=st.floats(-100, 200)))
def test_every_bone_gets_its_length_and_keeps_its_direction(poses):
    out = rigid_bones(poses, LENGTHS)
    before, after = as_joints(poses), as_joints(out)
    np.testing.assert_array_equal(after[:, 0], before[:, 0])        # the root stays
    for k, (parent, child) in enumerate(BONES):
        old = before[:, child] - before[:, parent]
        new = after[:, child] - after[:, parent]
        norm = np.linalg.norm(old, axis=-1)
        moving = norm > 1e-6
        np.testing.assert_allclose(np.linalg.norm(new[moving], axis=-1), LENGTHS[k], rtol=1e-9)
        np.testing.assert_allclose(new[moving] / LENGTHS[k], old[moving] / norm[moving, None], atol=1e-9)


def test_a_zero_length_bone_keeps_its_offset():
    poses = np.zeros((1, 33))
    out = as_joints(rigid_bones(poses, LENGTHS))
    assert np.all(np.isfinite(out)) and np.all(out == 0)


def test_the_shipped_model_is_shown_with_rigid_bones():
    bundle = load_model()
    np.testing.assert_allclose(bundle.bone_lengths, [22.0, 14.0357, 9.1241, 16.0, 21.6333, 28.0, 25.0,
                                                     21.6333, 28.0, 25.0])
    poses = generate_poses(bundle, speech(), seed=1)
    generated = bone_lengths(poses)
    assert np.abs(generated / bundle.bone_lengths - 1).max() > 0.05     # what it fixes
    shown = bundle.rigid(poses)
    assert np.abs(bone_lengths(shown) / bundle.bone_lengths - 1).max() <= 0.01
    # the robot is retargeted from the generated poses; the shown ones point its limbs the same way
    before, after = as_joints(poses), as_joints(shown)
    for parent, child in BONES:
        old, new = before[:, child] - before[:, parent], after[:, child] - after[:, parent]
        cosine = np.sum(old * new, axis=-1) / np.linalg.norm(old, axis=-1) / np.linalg.norm(new, axis=-1)
        assert cosine.min() > 1 - 1e-12


def untrained_bundle(tmp_path, **meta_extra):
    G = UntrainedGenerator(seed=0, hidden_size=16)
    path = tmp_path / 'bundle.safetensors'
    meta = build_meta('cgan', G, {}, {}, **meta_extra)
    save_bundle(path, G, MinMaxScaler(np.zeros(6), np.ones(6)),
                MinMaxScaler(np.full(33, -60.0), np.full(33, 160.0)), meta)
    return path


def test_a_bundle_without_bone_lengths_is_shown_as_generated(tmp_path):
    bundle = load_bundle(untrained_bundle(tmp_path))
    assert bundle.bone_lengths is None
    poses = generate_poses(bundle, speech(50), seed=0)
    np.testing.assert_array_equal(bundle.rigid(poses), poses)


@pytest.mark.parametrize('lengths', [[1.0] * 9, [1.0] * 9 + [-2.0], [1.0] * 9 + [float('nan')]])
def test_bad_bone_lengths_in_a_bundle_are_refused(tmp_path, lengths):
    path = untrained_bundle(tmp_path, bone_lengths=np.array(lengths))
    with pytest.raises(BundleError, match='bone_lengths'):
        load_bundle(path)
