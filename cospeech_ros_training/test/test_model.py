"""Networks (parity with the authors' checkpoint), padding, scalers, noise scheduler, bundles."""

from __future__ import annotations

import itertools
import json

import numpy as np
import pytest
import safetensors.torch
import torch
from cospeech_ros_training.model.networks import Discriminator, Generator
from hypothesis import given, settings
from hypothesis import strategies as st
from inputs import shared_path
from sklearn.preprocessing import MinMaxScaler as SkMinMaxScaler

from cospeech_ros.features.prosody import PITCH
from cospeech_ros.model.bundle import BundleError, build_meta, load_bundle, save_bundle
from cospeech_ros.model.noise import NoiseChunkScheduler, chunk_index, noise_sequence
from cospeech_ros.model.scaler import MinMaxScaler


@pytest.mark.parametrize('name', ['en_gb_f', 'en_us_m', 'ja'])
def test_generator_reproduces_the_released_checkpoint(name):
    checkpoint = shared_path('reference', 'checkpoint', 'unroll_1000.pt')
    ref = np.load(shared_path('reference', 'prosody', f'{name}.ref.npz'))
    G = Generator(6, 10, 33, 128)
    G.load_state_dict(torch.load(checkpoint, map_location='cpu', weights_only=True))
    G.eval()
    with torch.no_grad():
        out = G(torch.from_numpy(ref['gen_input']).unsqueeze(1),
                torch.from_numpy(ref['gen_noise']).unsqueeze(1))[:, 0].numpy()
    np.testing.assert_allclose(out, ref['gen_output'], rtol=0, atol=1e-5)


def test_layer_shapes_follow_table_2():
    G, D = Generator(), Discriminator()
    shapes = {k: tuple(v.shape) for k, v in G.state_dict().items()}
    assert shapes['i_fc.weight'] == (64, 6) and shapes['n_fc.weight'] == (64, 10)
    assert shapes['o_fc.weight'] == (33, 256) and shapes['rnn.weight_hh_l1_reverse'] == (512, 128)
    assert sum(p.numel() for p in G.parameters()) == 669089
    d = {k: tuple(v.shape) for k, v in D.state_dict().items()}
    assert d['i_fc.weight'] == (64, 33) and d['c_fc.weight'] == (64, 6) and d['o_fc.weight'] == (1, 256)
    assert Generator(noise_size=0).i_fc.weight.shape == (128, 6)


def test_padded_batches_give_each_sequence_its_own_outputs():
    torch.manual_seed(0)
    G, D = Generator(), Discriminator()
    lengths = [41, 17, 3, 41]
    speech = [torch.randn(n, 6) for n in lengths]
    noise = [torch.randn(n, 10) for n in lengths]
    pad = torch.nn.utils.rnn.pad_sequence
    with torch.no_grad():
        out = G(pad(speech), pad(noise), torch.tensor(lengths))
        scores = D(out, pad(speech), torch.tensor(lengths))
        for b, n in enumerate(lengths):
            alone = G(speech[b][:, None], noise[b][:, None])[:, 0]
            torch.testing.assert_close(out[:n, b], alone, atol=1e-5, rtol=0)
            torch.testing.assert_close(scores[:n, b], D(alone[:, None], speech[b][:, None])[:, 0],
                                       atol=1e-5, rtol=0)


def test_scaler_matches_sklearn():
    rng = np.random.default_rng(0)
    data = rng.normal(size=(200, 5)) * [1, 10, 100, 0, 3]
    data[:, 3] = 7.0  # a constant column
    ours = MinMaxScaler.fit(data)
    theirs = SkMinMaxScaler((-1, 1)).fit(data)
    probe = rng.normal(size=(50, 5)) * 50
    np.testing.assert_allclose(ours.transform(probe), theirs.transform(probe), atol=1e-12)
    np.testing.assert_allclose(ours.inverse_transform(probe), theirs.inverse_transform(probe),
                               atol=1e-9)
    np.testing.assert_allclose(ours.transform(data).min(0)[[0, 1, 2, 4]], -1)


def voicing(voiced: list[bool]) -> np.ndarray:
    """Prosody features whose pitch column is voiced (> 0) exactly where `voiced` says."""
    features = np.full((len(voiced), 6), 0.5)
    features[:, PITCH] = np.where(voiced, 1.2, 0.0)
    return features


@settings(max_examples=80, deadline=None)
@given(frames=st.integers(0, 400), chunk=st.one_of(st.none(), st.integers(1, 80)),
       pause=st.one_of(st.none(), st.integers(1, 8)), seed=st.integers(0, 2**31),
       pieces=st.lists(st.integers(1, 37), min_size=1, max_size=30), voice_seed=st.integers(0, 99))
def test_incremental_noise_equals_offline(frames, chunk, pause, seed, pieces, voice_seed):
    """Streaming draws (any piece sizes) are the offline ones, phrase-aligned chunks included."""
    runs = np.random.default_rng(voice_seed).integers(1, 12, size=frames + 1)
    feats = voicing(list(np.repeat(np.arange(len(runs)) % 2 == 0, runs)[:frames]))
    offline = noise_sequence(frames, 10, chunk, seed, pause, feats)
    scheduler = NoiseChunkScheduler(10, chunk, seed, pause_frames=pause)
    parts, done, i = [], 0, 0
    while done < frames:
        n = min(pieces[i % len(pieces)], frames - done)
        parts.append(scheduler.next_frames(n, feats[done:done + n]))
        done += n
        i += 1
    online = np.concatenate(parts) if parts else np.zeros((0, 10), np.float32)
    np.testing.assert_array_equal(online, offline)
    if pause is None:               # Algorithm 1 needs no features and ignores them
        np.testing.assert_array_equal(noise_sequence(frames, 10, chunk, seed), offline)


@settings(max_examples=60, deadline=None)
@given(frames=st.integers(1, 300), chunk=st.one_of(st.none(), st.integers(1, 80)),
       pause=st.one_of(st.none(), st.integers(1, 8)), voice_seed=st.integers(0, 99))
def test_chunk_index_cuts_where_the_scheduler_does(frames, chunk, pause, voice_seed):
    """Training's chunk numbers are the chunks generation draws (a fresh vector each here)."""
    runs = np.random.default_rng(voice_seed).integers(1, 12, size=frames + 1)
    feats = voicing(list(np.repeat(np.arange(len(runs)) % 2 == 0, runs)[:frames]))
    scheduler = NoiseChunkScheduler(10, chunk, 0, keep_probability=0.0, pause_frames=pause)
    z = scheduler.next_frames(frames, feats if pause else None)
    changes = np.concatenate([[0], np.cumsum(np.any(z[1:] != z[:-1], axis=1))])
    np.testing.assert_array_equal(chunk_index(feats, chunk, pause), changes)
    assert chunk_index(feats, chunk, pause)[-1] + 1 == scheduler.chunks_started


def test_phrase_aligned_chunks_start_at_each_onset_after_a_long_enough_pause():
    # speech 20, pause 6, speech 30, a short gap of 3, speech 10, pause 5, speech 12
    pattern = [True] * 20 + [False] * 6 + [True] * 30 + [False] * 3 + [True] * 10 + [False] * 5 + [True] * 12
    feats = voicing(pattern)
    fresh = NoiseChunkScheduler(10, None, seed=4, keep_probability=0.0, pause_frames=5)
    z = fresh.next_frames(len(pattern), feats)
    starts = [0] + [k for k in range(1, len(z)) if not np.array_equal(z[k], z[k - 1])]
    assert starts == [0, 26, 74] and fresh.chunks_started == 3      # the gap of 3 is no pause
    capped = NoiseChunkScheduler(10, 25, seed=4, keep_probability=0.0, pause_frames=5)
    z = capped.next_frames(len(pattern), feats)
    starts = [0] + [k for k in range(1, len(z)) if not np.array_equal(z[k], z[k - 1])]
    assert starts == [0, 25, 26, 51, 74]                            # at most F frames a chunk
    with pytest.raises(ValueError, match='prosody features'):
        NoiseChunkScheduler(10, 40, pause_frames=5).next_frames(3)
    with pytest.raises(ValueError, match='pause_frames'):
        NoiseChunkScheduler(10, 40, pause_frames=0)


def test_noise_chunks_follow_algorithm_1():
    z = noise_sequence(1000, 10, 40, seed=3)
    starts = np.arange(0, 1000, 40)
    for s in starts:   # constant within every chunk
        assert np.all(z[s:s + 40] == z[s])
    changes = [not np.array_equal(z[a], z[b]) for a, b in itertools.pairwise(starts)]
    assert 0.3 < np.mean(changes) < 0.7        # kept with p = 0.5
    assert np.all(noise_sequence(130, 10, None, 1) == noise_sequence(130, 10, None, 1)[0])
    many = np.stack([noise_sequence(1, 10, 40, s)[0] for s in range(400)])
    assert abs(many.mean()) < 0.05 and abs(many.std() - 1) < 0.05
    assert noise_sequence(17, 10, 40, 0).shape == (17, 10)
    with pytest.raises(ValueError):
        NoiseChunkScheduler(10, 0)


def _bundle(tmp_path, kind='cgan'):
    torch.manual_seed(1)
    G = Generator(noise_size=0 if kind == 'deterministic' else 10)
    speech = MinMaxScaler(np.zeros(6), np.ones(6) * 2)
    pose = MinMaxScaler(np.full(33, -50.0), np.full(33, 150.0))
    path = tmp_path / f'{kind}.safetensors'
    save_bundle(path, G, speech, pose, build_meta(kind, G, {'iterations': 1}, {'test': True}))
    return path, G


def test_bundle_round_trip_generates_like_the_network(tmp_path):
    path, G = _bundle(tmp_path)
    bundle = load_bundle(path)
    assert bundle.kind == 'cgan' and bundle.noise_size == 10
    features = np.random.default_rng(0).uniform(0, 2, size=(25, 6))
    noise = noise_sequence(25, 10, 40, 0)
    poses = bundle.generate(features, noise)
    with torch.no_grad():
        raw = G(torch.tensor(features * 1.0 - 1.0, dtype=torch.float32)[:, None],
                torch.from_numpy(noise)[:, None])[:, 0].numpy()
    np.testing.assert_allclose(poses, (raw + 1) * 100 - 50, atol=1e-4)
    det = load_bundle(_bundle(tmp_path, 'deterministic')[0])
    assert det.generate(features, None).shape == (25, 33)


def test_bad_bundles_fail_with_the_reason(tmp_path):
    with pytest.raises(BundleError, match='not found'):
        load_bundle(tmp_path / 'nope.safetensors')
    (tmp_path / 'junk.safetensors').write_bytes(b'\x00' * 100)
    with pytest.raises(BundleError, match='not a readable safetensors'):
        load_bundle(tmp_path / 'junk.safetensors')
    safetensors.torch.save_file({'x': torch.zeros(1)}, str(tmp_path / 'other.safetensors'))
    with pytest.raises(BundleError, match='not a cospeech_ros bundle'):
        load_bundle(tmp_path / 'other.safetensors')
    path, _ = _bundle(tmp_path)
    tensors = safetensors.torch.load_file(str(path))
    with safetensors.safe_open(str(path), 'pt') as f:
        meta = json.loads(f.metadata()['cospeech_bundle'])

    def variant(name, tensors=tensors, **changes):
        m = json.loads(json.dumps(meta))
        for dotted, value in changes.items():
            *head, last = dotted.split('__')
            target = m
            for key in head:
                target = target[key]
            target[last] = value
        out = tmp_path / f'{name}.safetensors'
        safetensors.torch.save_file(tensors, str(out), metadata={'cospeech_bundle': json.dumps(m)})
        return out

    with pytest.raises(BundleError, match='version'):
        load_bundle(variant('v', version=99))
    with pytest.raises(BundleError, match='kind'):
        load_bundle(variant('k', model__kind='diffusion'))
    with pytest.raises(BundleError, match=r'hidden|do not fit'):
        load_bundle(variant('h', model__hidden_size=64))
    with pytest.raises(BundleError, match='skeleton'):
        load_bundle(variant('s', skeleton__joints=['Hips']))
    broken = dict(tensors)
    broken['generator.o_fc.bias'] = torch.full((33,), float('nan'))
    with pytest.raises(BundleError, match='NaN'):
        load_bundle(variant('n', tensors=broken))
    missing = {k: v for k, v in tensors.items() if k != 'scaler.pose.max'}
    with pytest.raises(BundleError, match='scaler'):
        load_bundle(variant('m', tensors=missing))


def test_chunk_frames_come_from_the_request_or_the_models_choice(tmp_path):
    from cospeech_ros.model.bundle import copy_with_meta
    from cospeech_ros.model.generate import chunk_frames_for

    plain = load_bundle(_bundle(tmp_path)[0])
    assert plain.chunk_frames is None and chunk_frames_for(plain) == 40
    chosen = load_bundle(copy_with_meta(plain.path, tmp_path / 'chosen.safetensors',
                                        generation={'chunk_frames': 20}))
    assert chunk_frames_for(chosen) == 20 and chunk_frames_for(chosen, 50) == 50
    assert chunk_frames_for(chosen, 0) is None
    one_vector = load_bundle(copy_with_meta(plain.path, tmp_path / 'one.safetensors',
                                            generation={'chunk_frames': 0}))
    assert chunk_frames_for(one_vector) is None
    with pytest.raises(ValueError, match='chunk_frames'):
        chunk_frames_for(plain, -2)


def test_a_phrase_aligned_choice_travels_with_the_bundle_into_generation_and_the_tables(tmp_path):
    from cospeech_ros_training.evaluation.report import proposed_label, selected_labels, table_rows

    from cospeech_ros.model.bundle import copy_with_meta
    from cospeech_ros.model.generate import generate_poses, pause_frames_for

    plain = load_bundle(_bundle(tmp_path)[0])
    assert plain.pause_frames is None and pause_frames_for(plain) is None
    chosen = load_bundle(copy_with_meta(plain.path, tmp_path / 'phrases.safetensors',
                                        generation={'chunk_frames': 0, 'pause_frames': 5}))
    assert pause_frames_for(chosen) == 5 and pause_frames_for(chosen, 0) is None
    assert pause_frames_for(plain, 7) == 7 and 'per phrase (pauses >= 5 frames)' in chosen.description
    with pytest.raises(ValueError, match='pause_frames'):
        pause_frames_for(plain, -2)
    features = np.full((80, 6), 0.5)
    features[30:40, PITCH] = 0.0                     # a pause: the second phrase from 40
    own = generate_poses(chosen, features, seed=2)           # the model's choice by default
    np.testing.assert_array_equal(own, generate_poses(plain, features, 2, None, 5))
    assert not np.array_equal(own, generate_poses(chosen, features, 2, None, None))
    # Table 3 names and draws the model as it ships; the fixed-F rows stay Algorithm 1
    rows = {r.label: r for r in table_rows({'unrolled': chosen, 'cgan': chosen}, (40,))}
    label = 'Proposed (F = -, phrases P = 5) **'
    assert proposed_label({'unrolled': chosen}) == label and rows[label].pause_frames == 5
    assert rows['Proposed (F = 40) **'].pause_frames is None
    assert selected_labels({'unrolled': chosen, 'cgan': chosen}) == [
        'CGAN (F = -, phrases P = 5) **', label]


def test_the_shipped_models_by_name():
    """The default is stochastic with the F chosen on dev; the deterministic baseline ships beside
    it (model:=baseline); a bundle path still works and an unknown name is a clear error."""
    from cospeech_ros.model.generate import chunk_frames_for, generate_poses, load_model

    default, baseline = load_model(None), load_model('baseline')
    assert load_model('default').path == default.path
    assert default.kind in ('cgan', 'unrolled') and default.noise_size > 0
    assert default.chunk_frames is not None and chunk_frames_for(default) == (default.chunk_frames or None)
    assert baseline.kind == 'deterministic' and load_model(baseline.path).kind == 'deterministic'
    # named for people by their training variant (both GANs' kind is cgan) and F
    variant = {'unrolled': 'unrolled CGAN (Algorithm 2)', 'cgan': 'plain CGAN'}
    schedule = f'F = {default.chunk_frames}' if default.chunk_frames else 'one noise vector'
    assert default.description == f'{variant[default.meta["training"]["variant"]]}, {schedule}'
    assert baseline.description == 'deterministic baseline (L1)'
    features = np.random.default_rng(0).normal(0, 0.01, (60, 6))
    a, b = (generate_poses(default, features, seed, chunk_frames_for(default)) for seed in (1, 2))
    assert np.abs(a - b).max() > 1.0       # cm: the same speech, two noise draws, two motions
    with pytest.raises(BundleError):
        load_model('no-such-model')
