"""End to end on a tiny corpus: prepare -> train (every variant) -> resume -> generate, CLIs."""

from __future__ import annotations

import copy
import csv
import dataclasses
import os
import subprocess
import sys

import numpy as np
import pytest
import torch
from cospeech_ros_training.data.dataset import Dataset, fit_scalers
from cospeech_ros_training.data.prepare import (
    Take,
    find_corpus_takes,
    prepare_dataset,
    read_manifest,
    split_of,
)
from cospeech_ros_training.model.train import TrainConfig, Trainer, closest_draw_l1
from cospeech_ros_training.motion.bvh import read_bvh, write_bvh
from cospeech_ros_training.motion.joint_maps import bvh_to_poses
from inputs import espeak, shared_path
from motion_inputs import smooth_motion, upper_body_joints
from ros_env import without_packages

from cospeech_ros.features.audio import read_wav
from cospeech_ros.features.prosody import extract_prosody
from cospeech_ros.model.bundle import load_bundle
from cospeech_ros.model.generate import generate_from_audio
from cospeech_ros.model.noise import chunk_index
from cospeech_ros.motion.skeleton import JOINT_NAMES, bone_lengths

ALL_TRAIN = {'dev_fraction': 0.0, 'test_fraction': 0.0}


@pytest.fixture(scope='module')
def dataset(tiny_corpus, tmp_path_factory):
    takes = find_corpus_takes(tiny_corpus)
    ds, skipped = prepare_dataset(takes, progress=False, **ALL_TRAIN)
    assert not skipped
    path = tmp_path_factory.mktemp('ds') / 'data.npz'
    ds.save(path)
    return path


def test_prepare_aligns_features_and_poses(tiny_corpus, dataset):
    ds = Dataset.load(dataset)
    assert ds.names == [str(i) for i in range(20, 26)]
    for name, feats, poses in zip(ds.names, ds.features, ds.poses):
        audio = read_wav(tiny_corpus / 'speech' / f'audio{name}.wav')
        expected = extract_prosody(audio).features
        bvh_poses = bvh_to_poses(read_bvh(tiny_corpus / 'motion' / f'gesture{name}.bvh'))
        n = min(len(expected), len(bvh_poses))
        assert len(feats) == len(poses) == n
        np.testing.assert_allclose(feats, expected[:n])
        np.testing.assert_allclose(poses, bvh_poses[:n])
    _, pose = fit_scalers(ds)
    np.testing.assert_allclose(pose.data_min, np.concatenate(ds.poses).min(0))
    prov = ds.provenance
    assert len(prov['takes']) == 6 and len(prov['takes'][0]['wav_sha256']) == 64


def test_split_is_deterministic_by_take_and_scalers_use_train_only(tiny_corpus):
    names = [f'take{i}' for i in range(2000)]
    splits = [split_of(n, 0.05, 0.1) for n in names]
    assert splits == [split_of(n, 0.05, 0.1) for n in names]
    share = {s: splits.count(s) / len(names) for s in ('train', 'dev', 'test')}
    assert abs(share['test'] - 0.1) < 0.02 and abs(share['dev'] - 0.05) < 0.02
    takes = find_corpus_takes(tiny_corpus)
    rule = {t.name: ('test' if t.name == '20' else 'train') for t in takes}
    ds, _ = prepare_dataset(takes, split_rule=rule.get, progress=False)
    speech, _ = fit_scalers(ds)
    train = np.concatenate([ds.features[i] for i in ds.indices('train')])
    np.testing.assert_allclose(speech.data_max, train.max(0))
    assert ds.indices('test') == [0]


def test_bad_pairs_are_skipped_and_reported(tiny_corpus, tmp_path):
    takes = find_corpus_takes(tiny_corpus)
    (tmp_path / 'broken.bvh').write_text('HIERARCHY\nnonsense')
    short = tmp_path / 'short.bvh'
    write_bvh(short, upper_body_joints(), smooth_motion(upper_body_joints(), 10, 24), 1 / 24)
    wav = takes[0].wav
    bad = [Take('no-motion', wav, None), Take('broken', wav, tmp_path / 'broken.bvh'),
           Take('short', wav, short), Take('no-speech', tmp_path / 'none.wav', short)]
    ds, skipped = prepare_dataset(takes + bad, progress=False, **ALL_TRAIN)
    assert len(ds.names) == 6
    reasons = {s.name: s.reason for s in skipped}
    assert set(reasons) == {'no-motion', 'broken', 'short', 'no-speech'}
    assert 'no motion file' in reasons['no-motion'] and 'unexpected token' in reasons['broken']
    assert 'not the same take' in reasons['short'] and 'no speech file' in reasons['no-speech']
    assert ds.provenance['skipped'][0]['name'] == 'no-motion'


def test_manifest_with_true_fps_for_the_beat_take(tmp_path):
    wav = shared_path('data', 'beat_2_scott_0_1_1', '2_scott_0_1_1.wav')
    bvh = wav.with_suffix('.bvh')
    manifest = tmp_path / 'beat.csv'
    manifest.write_text(f'wav,bvh,fps\n{wav},{bvh},15\n')
    ds, skipped = prepare_dataset(read_manifest(manifest), progress=False, **ALL_TRAIN)
    assert not skipped and len(ds.features[0]) == 1276
    manifest.write_text(f'wav,bvh\n{wav},{bvh}\n')
    with pytest.raises(ValueError, match='about 15 fps'):
        prepare_dataset(read_manifest(manifest), progress=False, **ALL_TRAIN)


@pytest.mark.parametrize('variant', ['unrolled', 'cgan', 'deterministic'])
def test_training_runs_resumes_and_exports(dataset, tmp_path, variant):
    config = TrainConfig(variant=variant, iterations=4, batch_size=4, unroll_steps=2,
                         checkpoint_every=2, seed=0)
    trainer = Trainer(Dataset.load(dataset), config, tmp_path, progress=False)
    bundle_path = trainer.run()
    assert (tmp_path / 'losses.png').stat().st_size > 1000
    rows = list(csv.DictReader((tmp_path / 'losses.csv').open()))
    assert len(rows) == 4 and all(np.isfinite(float(r['g_loss'])) for r in rows)
    bundle = load_bundle(bundle_path)
    assert bundle.kind == ('deterministic' if variant == 'deterministic' else 'cgan')
    # the skeleton people are shown: the train split's median bone lengths
    ds = Dataset.load(dataset)
    train_poses = np.concatenate([ds.poses[i] for i in ds.indices('train')])
    np.testing.assert_allclose(bundle.bone_lengths, np.median(bone_lengths(train_poses), axis=0), atol=1e-4)
    # resume: the same 6 iterations in two runs give the same weights as in one run
    Trainer(Dataset.load(dataset), TrainConfig(**{**config.__dict__, 'iterations': 6}),
            tmp_path, progress=False).run(resume=True)
    one_run = tmp_path / 'straight'
    Trainer(Dataset.load(dataset), TrainConfig(**{**config.__dict__, 'iterations': 6}),
            one_run, progress=False).run()
    a = torch.load(tmp_path / 'checkpoint.pt', weights_only=True)
    b = torch.load(one_run / 'checkpoint.pt', weights_only=True)
    assert a['iteration'] == b['iteration'] == 6
    for key in a['G']:
        torch.testing.assert_close(a['G'][key], b['G'][key], rtol=0, atol=1e-6)


def test_label_smoothing_changes_d_and_old_checkpoints_resume(dataset, tmp_path):
    def trainer(folder, **kw):
        return Trainer(Dataset.load(dataset), TrainConfig(iterations=1, batch_size=4, unroll_steps=0,
                                                          **kw), tmp_path / folder, progress=False)

    plain, smooth = trainer('plain'), trainer('smooth', real_label=0.9)
    plain.step()
    smooth.step()
    assert any(not torch.allclose(v, plain.D.state_dict()[k]) for k, v in smooth.D.state_dict().items())
    with pytest.raises(ValueError, match='real_label'):
        TrainConfig(real_label=0.4)
    # a checkpoint written before real_label existed resumes with its default (1.0)
    plain.save_checkpoint()
    state = torch.load(tmp_path / 'plain' / 'checkpoint.pt', weights_only=True)
    del state['config']['real_label']
    torch.save(state, tmp_path / 'plain' / 'checkpoint.pt')
    assert trainer('plain').load_checkpoint()
    with pytest.raises(ValueError, match='other settings'):
        trainer('plain', real_label=0.9).load_checkpoint()


def test_unrolling_restores_the_discriminator(dataset, tmp_path):
    """After an Algorithm 2 iteration D is D after its single step: the unrolled steps are undone."""
    def trainer(name, unroll, restore=True):
        return Trainer(Dataset.load(dataset), TrainConfig(iterations=1, batch_size=4,
                                                          unroll_steps=unroll,
                                                          restore_discriminator=restore),
                       tmp_path / name, progress=False)

    plain, unrolled, authors = trainer('plain', 0), trainer('unrolled', 3), trainer('authors', 3, False)
    initial = {k: v.clone() for k, v in unrolled.D.state_dict().items()}
    for t in (plain, unrolled, authors):
        t.step()
    for key, value in unrolled.D.state_dict().items():
        torch.testing.assert_close(value, plain.D.state_dict()[key], rtol=0, atol=1e-6)
        assert not torch.equal(value, initial[key]) or 'bias' in key
    # without the restore (the authors' code), D keeps all 1 + 3 steps
    assert any(not torch.allclose(v, plain.D.state_dict()[k])
               for k, v in authors.D.state_dict().items())


@pytest.mark.parametrize('chunk', [0, 7])
def test_variety_loss_is_the_l1_of_the_closest_draw(dataset, tmp_path, chunk):
    """G's extra term equals an independent best-of-K L1 (per noise chunk) from the same batch."""
    config = TrainConfig(variant='cgan', iterations=1, batch_size=4, variety_samples=3,
                         variety_weight=0.5, noise_chunk_frames=chunk)
    trainer = Trainer(Dataset.load(dataset), config, tmp_path, progress=False)
    before = copy.deepcopy(trainer.G)
    rng_state = copy.deepcopy(trainer.rng.bit_generator.state)
    loss, variety = trainer._g_step()

    trainer.rng.bit_generator.state = rng_state
    speech, real, lengths = trainer.batcher.sample(4)
    noise = trainer.batcher.noise(config.noise_size, chunk, draws=3)
    changes = (noise[1:] != noise[:-1]).any(-1).any(-1).nonzero().flatten() + 1
    assert changes.tolist() == (list(range(chunk, len(noise), chunk)) if chunk else [])
    with torch.no_grad():
        fake = before(speech.repeat(1, 3, 1), noise, lengths.repeat(3)).numpy()
    real, lengths = real.numpy(), lengths.numpy()
    step = chunk or len(real)
    best, average = [], []
    for b in range(4):
        per_chunk = np.array([[np.abs(fake[s:min(s + step, lengths[b]), j * 4 + b]
                                      - real[s:min(s + step, lengths[b]), b]).mean(-1).sum()
                               for s in range(0, lengths[b], step)] for j in range(3)])
        best.append(per_chunk.min(0).sum() / lengths[b])
        average.append(per_chunk.mean(0).sum() / lengths[b])
    assert variety == pytest.approx(np.mean(best), rel=1e-5)
    assert variety < np.mean(average)       # the closest draw, not the average one
    assert loss > 0.5 * variety             # the adversarial term is still there
    row = trainer.step()
    assert row['variety_l1'] > 0 and row['g_loss'] > 0.5 * row['variety_l1']

    with pytest.raises(ValueError, match='needs noise'):
        TrainConfig(variant='deterministic', variety_samples=2)
    with pytest.raises(ValueError, match='variety'):
        TrainConfig(variety_samples=-1)
    with pytest.raises(ValueError, match='noise_chunk_frames'):
        TrainConfig(noise_chunk_frames=-1)
    # a bundle trained with fixed chunks does not name the phrase option (the file it always was)
    assert 'noise_pause_frames' not in load_bundle(trainer.export_bundle()).meta['training']


def test_phrase_aligned_training_draws_and_scores_one_chunk_per_phrase(dataset, tmp_path):
    """With noise_pause_frames the noise changes exactly at chunk_index's cuts (phrase onsets and
    every F frames) and the variety term is an independent best-of-K L1 per such chunk."""
    data = Dataset.load(dataset)
    config = TrainConfig(variant='cgan', iterations=1, batch_size=4, variety_samples=3,
                         variety_weight=0.5, noise_chunk_frames=40, noise_pause_frames=3)
    trainer = Trainer(data, config, tmp_path, progress=False)
    before = copy.deepcopy(trainer.G)
    rng_state = copy.deepcopy(trainer.rng.bit_generator.state)
    loss, variety = trainer._g_step()

    trainer.rng.bit_generator.state = rng_state
    speech, real, lengths = trainer.batcher.sample(4)
    noise = trainer.batcher.noise(config.noise_size, 40, draws=3).numpy()
    takes = [data.indices('train')[i] for i in trainer.batcher._idx]
    ids = [chunk_index(data.features[i], 40, 3) for i in takes]
    assert any(np.any(np.diff(np.flatnonzero(np.diff(c)) + 1, prepend=0) % 40) for c in ids), \
        'the tiny corpus has no phrase onset inside a 40-frame chunk: the test would not tell'
    with torch.no_grad():
        fake = before(speech.repeat(1, 3, 1), torch.as_tensor(noise), lengths.repeat(3)).numpy()
    real, lengths = real.numpy(), lengths.numpy()
    best = []
    for b, chunks in enumerate(ids):
        n = lengths[b]
        for j in range(3):
            column = noise[:n, j * 4 + b]
            np.testing.assert_array_equal(np.any(column[1:] != column[:-1], axis=1),
                                          chunks[1:] != chunks[:-1])
        per_frame = np.stack([np.abs(fake[:n, j * 4 + b] - real[:n, b]).mean(-1) for j in range(3)])
        per_chunk = np.stack([per_frame[:, chunks == c].sum(1) for c in np.unique(chunks)], 1)
        best.append(per_chunk.min(0).sum() / n)
    assert variety == pytest.approx(np.mean(best), rel=1e-5)
    assert loss > 0.5 * variety
    assert load_bundle(trainer.export_bundle()).meta['training']['noise_pause_frames'] == 3
    with pytest.raises(ValueError, match='noise_pause_frames'):
        TrainConfig(noise_pause_frames=-1)


def _warm_start_step(dataset, tmp_path, **terms):
    """One G step without D (3 draws, 7-frame noise chunks, variety weight 0.5, plus `terms`):
    its loss and variety term, and the batch, noise draws and G's outputs it came from, redrawn
    from the same RNG state through a copy of G as it was before the step (numpy arrays)."""
    config = TrainConfig(variant='cgan', iterations=1, batch_size=4, variety_samples=3,
                         variety_weight=0.5, noise_chunk_frames=7, pretrain_iterations=1, **terms)
    trainer = Trainer(Dataset.load(dataset), config, tmp_path, progress=False)
    before = copy.deepcopy(trainer.G)
    rng_state = copy.deepcopy(trainer.rng.bit_generator.state)
    loss, variety = trainer._g_step(adversarial=False)

    trainer.rng.bit_generator.state = rng_state
    speech, real, lengths = trainer.batcher.sample(4)
    noise = trainer.batcher.noise(config.noise_size, 7, draws=3)
    with torch.no_grad():
        fake = before(speech.repeat(1, 3, 1), noise, lengths.repeat(3)).numpy()
    return loss, variety, speech.numpy(), real.numpy(), lengths.numpy(), fake


def test_relaxed_variety_loss_weighs_the_closest_draw_1_minus_eps_and_the_others_eps(dataset,
                                                                                     tmp_path):
    """Without D, G's loss is W_v x per 7-frame chunk (1 - eps) closest + eps / (K - 1) others."""
    loss, variety, _, real, lengths, fake = _warm_start_step(dataset, tmp_path,
                                                             variety_relaxation=0.2)
    relaxed, hard = [], []
    for b in range(4):
        per_chunk = np.array([[np.abs(fake[s:min(s + 7, lengths[b]), j * 4 + b]
                                      - real[s:min(s + 7, lengths[b]), b]).mean(-1).sum()
                               for s in range(0, lengths[b], 7)] for j in range(3)])   # (K, C)
        best = per_chunk.min(0)
        others = (per_chunk.sum(0) - best) / 2
        relaxed.append((0.8 * best + 0.2 * others).sum() / lengths[b])
        hard.append(best.sum() / lengths[b])
    assert variety == pytest.approx(np.mean(relaxed), rel=1e-5)
    assert loss == pytest.approx(0.5 * variety, rel=1e-5)
    assert variety > np.mean(hard)          # the other draws count too
    for eps in (-0.1, 1.0):
        with pytest.raises(ValueError, match='variety_relaxation'):
            TrainConfig(variety_relaxation=eps)


def test_winners_by_raised_hands_are_the_draws_that_raise_the_real_motions_hands():
    """Per chunk, the draws whose raised-hand states mismatch the real one's on the fewest frames
    (+ tolerance x frames) share the loss, whatever their L1: a closer draw that raises the
    other hand does not count."""
    real = torch.zeros(4, 1, 2)
    fake = torch.stack([torch.full((4, 2), 0.1), torch.full((4, 2), 0.5),
                        torch.full((4, 2), 0.3)], 1)                          # (T, K*B, D), K = 3
    real_state = torch.tensor([[1., 0.]] * 4).unsqueeze(1)                   # the right hand up
    fake_state = torch.stack([torch.tensor([[0., 1.]] * 4), torch.tensor([[1., 0.]] * 4),
                              torch.tensor([[1., 0.]] * 3 + [[0., 0.]])], 1)
    lengths = torch.tensor([4])
    states = (fake_state, real_state)
    # one chunk: draw 1 agrees on every frame, draw 2 misses one hand-frame, draw 0 all eight
    assert closest_draw_l1(fake, real, lengths, 3, states=states).item() == pytest.approx(0.5)
    assert closest_draw_l1(fake, real, lengths, 3, states=states,
                           state_tolerance=0.25).item() == pytest.approx(0.4)
    assert closest_draw_l1(fake, real, lengths, 3).item() == pytest.approx(0.1)
    # chunks of two frames: in the second, draws 1 and 2 (one miss, within 0.5 x 2 frames) win
    both = closest_draw_l1(fake, real, lengths, 3, chunk_frames=2, states=states,
                           state_tolerance=0.5).item()
    assert both == pytest.approx((2 * 0.4 + 2 * 0.4) / 4)
    # velocity: draw 0 steps by 0.4 from frame 1 to 2, so that frame's error grows by w x 0.4
    stepping = fake.clone()
    stepping[2:, 0] += 0.4
    assert closest_draw_l1(stepping[:, :1], real, lengths, 1, velocity_weight=2.0).item() == \
        pytest.approx((0.1 + 0.1 + 1.3 + 0.5) / 4)
    with pytest.raises(ValueError, match='variety_velocity_weight'):
        TrainConfig(variant='cgan', variety_samples=3, variety_velocity_weight=-1.0)
    with pytest.raises(ValueError, match='variety_raised_cm'):
        TrainConfig(variant='cgan', variety_samples=3, variety_raised_cm=-1.0)
    with pytest.raises(ValueError, match='variety_raised_cm'):
        TrainConfig(variant='cgan', variety_samples=3, variety_raised_cm=8.0, variety_relaxation=0.1)


def test_the_raised_hands_loss_in_training_is_its_numpy_recomputation(dataset, tmp_path):
    """G's loss without D with variety_raised_cm: per 7-frame chunk the mean L1 of the draws
    whose hands (scaled height columns above rest + 8 cm, rest = the training heights' 5th
    percentile) are raised on the fewest frames other than the real motion's (+ 0.1 x frames)."""
    loss, variety, _, real, lengths, fake = _warm_start_step(dataset, tmp_path,
                                                             variety_raised_cm=8.0)
    data = Dataset.load(dataset)
    _, pose_scaler = fit_scalers(data)
    columns = [3 * JOINT_NAMES.index(h) + 1 for h in ('RightHand', 'LeftHand')]
    heights = np.concatenate([data.poses[i] for i in data.indices('train')])[:, columns]
    above = np.percentile(heights, 5, axis=0) + 8.0
    threshold = np.array(pose_scaler.data_min, dtype=np.float64)
    threshold[columns] = above
    threshold = pose_scaler.transform(threshold[None])[0, columns]
    assert (real[..., columns] > threshold).any(), 'no hand is raised in the batch: nothing tested'
    chosen, hard = [], []
    for b in range(4):
        n, total, total_hard = lengths[b], 0.0, 0.0
        for s in range(0, n, 7):
            e = min(s + 7, n)
            l1 = np.array([np.abs(fake[s:e, j * 4 + b] - real[s:e, b]).mean(-1).sum()
                           for j in range(3)])
            miss = np.array([((fake[s:e, j * 4 + b, columns] > threshold)
                              != (real[s:e, b, columns] > threshold)).sum() for j in range(3)])
            winners = miss <= miss.min() + 0.1 * (e - s)
            total += l1[winners].mean()
            total_hard += l1.min()
        chosen.append(total / n)
        hard.append(total_hard / n)
    assert variety == pytest.approx(np.mean(chosen), rel=1e-5)
    assert loss == pytest.approx(0.5 * variety, rel=1e-5)
    assert variety != pytest.approx(np.mean(hard), rel=1e-3)


def test_draw_mean_loss_is_the_l1_of_the_mean_of_the_draws(dataset, tmp_path):
    """Without D (the warm start), G's loss is W_v * best-of-K L1 + W_m * L1 of the draws' mean."""
    loss, variety, _, real, lengths, fake = _warm_start_step(dataset, tmp_path,
                                                             draw_mean_weight=2.0)
    per_take = [np.abs(np.mean([fake[:lengths[b], j * 4 + b] for j in range(3)], axis=0)
                       - real[:lengths[b], b]).mean() for b in range(4)]
    assert loss == pytest.approx(0.5 * variety + 2.0 * np.mean(per_take), rel=1e-5)
    assert np.mean(per_take) > 0
    with pytest.raises(ValueError, match='draw_mean_weight'):
        TrainConfig(variant='cgan', draw_mean_weight=1.0, variety_samples=1)
    with pytest.raises(ValueError, match='draw_mean_weight'):
        TrainConfig(variant='cgan', draw_mean_weight=-1.0, variety_samples=3)


def test_cross_covariance_loss_matches_numpy_on_the_real_frames(dataset, tmp_path):
    """G's loss without D is W_v * best-of-K + W_c * mean over draws of mean |C_draw - C_real|,
    C = the speech-motion cross-covariance over the batch's real frames (np.cov, padding out)."""
    loss, variety, speech, real, lengths, fake = _warm_start_step(dataset, tmp_path,
                                                                  cross_covariance_weight=3.0)
    assert len(set(lengths)) > 1                    # padding to leave out

    def cross_covariance(motion):                   # (T, B, 33) -> (6, 33)
        s = np.concatenate([speech[:n, b] for b, n in enumerate(lengths)])
        m = np.concatenate([motion[:n, b] for b, n in enumerate(lengths)])
        return np.cov(s.T, m.T, bias=True)[:s.shape[1], s.shape[1]:]

    target = cross_covariance(real)
    term = np.mean([np.abs(cross_covariance(fake[:, j * 4:(j + 1) * 4]) - target).mean()
                    for j in range(3)])
    assert loss == pytest.approx(0.5 * variety + 3.0 * term, rel=1e-5)
    assert term > 0
    with pytest.raises(ValueError, match='cross_covariance_weight'):
        TrainConfig(variant='cgan', cross_covariance_weight=1.0)          # no draws
    with pytest.raises(ValueError, match='cross_covariance_weight'):
        TrainConfig(variant='cgan', cross_covariance_weight=-1.0, variety_samples=3)


def test_a_branch_from_a_kept_checkpoint_continues_the_run_with_its_own_settings(dataset, tmp_path):
    """Same settings: the branch from iteration 2 ends where the straight run does, bit for bit;
    another loss: it differs, and its bundle says where it branched; other networks: refused."""
    config = TrainConfig(variant='cgan', iterations=4, batch_size=4, variety_samples=2,
                         noise_chunk_frames=7, ema_decay=0.9, checkpoint_every=3)
    straight = Trainer(Dataset.load(dataset), config, tmp_path / 'a', progress=False)
    straight.run(keep=(2,))
    kept = tmp_path / 'a' / 'checkpoints' / 'iteration-00002.pt'
    assert torch.load(kept, weights_only=True)['iteration'] == 2

    same = Trainer(Dataset.load(dataset), config, tmp_path / 'b', progress=False)
    same.run(branch=kept)
    for key, value in straight.G_ema.module.state_dict().items():
        torch.testing.assert_close(same.G_ema.module.state_dict()[key], value, rtol=0, atol=0)
    assert [r['iteration'] for r in same.history] == [1, 2, 3, 4]

    other = TrainConfig(**{**config.__dict__, 'cross_covariance_weight': 5.0, 'lr_g': 3e-4})
    branch = Trainer(Dataset.load(dataset), other, tmp_path / 'c', progress=False)
    meta = load_bundle(branch.run(branch=kept)).meta['training']
    assert meta['branched_from']['iteration'] == 2
    assert set(meta['branched_from']['changed']) == {'cross_covariance_weight', 'lr_g'}
    assert branch.opt_g.param_groups[0]['lr'] == 3e-4
    assert not torch.equal(branch.G.o_fc.weight, straight.G.o_fc.weight)
    # resumed, the branch stays a branch
    again = Trainer(Dataset.load(dataset), TrainConfig(**{**other.__dict__, 'iterations': 5}),
                    tmp_path / 'c', progress=False)
    again.run(resume=True, branch=kept)
    assert again.iteration == 5 and again.branched_from['iteration'] == 2

    with pytest.raises(ValueError, match='hidden_size'):
        Trainer(Dataset.load(dataset), TrainConfig(**{**config.__dict__, 'hidden_size': 16}),
                tmp_path / 'd', progress=False).branch_from(kept)
    with pytest.raises(ValueError, match='no such checkpoint'):
        Trainer(Dataset.load(dataset), config, tmp_path / 'e', progress=False).branch_from(
            tmp_path / 'missing.pt')


FAULTS_OF_REPEATED_ALLOCATIONS = """
import resource, sys, torch
from cospeech_ros_training.model.train import keep_freed_memory
kept = keep_freed_memory() if sys.argv[1] == 'keep' else None
counts = []
for _ in range(12):
    before = resource.getrusage(resource.RUSAGE_SELF).ru_minflt
    buffer = torch.empty(16 << 20)          # 64 MB, as an LSTM step's buffers
    buffer.fill_(1.0)
    del buffer
    counts.append(resource.getrusage(resource.RUSAGE_SELF).ru_minflt - before)
print(kept, sum(counts[-4:]))      # once the heap has grown to hold it
"""


@pytest.mark.skipif(not sys.platform.startswith('linux'), reason='glibc\'s mallopt')
def test_training_keeps_freed_buffers_instead_of_faulting_them_in_again():
    """A 64 MB buffer freed and allocated again: by default glibc maps it fresh each time (a page
    fault per 4 kB page); after keep_freed_memory() (every CPU Trainer calls it), once the heap
    has grown to hold it, it is reused."""
    def faults(mode):
        out = subprocess.run([sys.executable, '-c', FAULTS_OF_REPEATED_ALLOCATIONS, mode],
                             capture_output=True, text=True, check=True).stdout.split()
        return out[0], int(out[1])

    pages = 4 * (64 << 20) // 4096
    default, kept = faults('default'), faults('keep')
    assert default[0] == 'None' and default[1] > pages / 2
    assert kept[0] == 'True' and kept[1] < pages / 20


def test_both_gans_can_branch_from_one_warm_start_and_end_where_their_own_runs_do(dataset,
                                                                                  tmp_path):
    """A warm start trains G alone, the same computation for both GANs: the unrolled run branched
    from a plain CGAN's warm-start checkpoint ends bit for bit where a straight unrolled run does.
    After the warm start (D trained) or into the baseline, another variant is refused."""
    def config(variant, **changes):
        return TrainConfig(**{'variant': variant, 'iterations': 4, 'batch_size': 4,
                              'variety_samples': 2, 'noise_chunk_frames': 7,
                              'pretrain_iterations': 2, 'l1_warm_start_iterations': 1,
                              'unroll_steps': 2, 'ema_decay': 0.9, **changes})

    warm = Trainer(Dataset.load(dataset), config('cgan', iterations=2), tmp_path / 'warm',
                   progress=False)
    warm.run()
    straight = Trainer(Dataset.load(dataset), config('unrolled'), tmp_path / 'u', progress=False)
    straight.run(keep=(3,))
    branch = Trainer(Dataset.load(dataset), config('unrolled'), tmp_path / 'b', progress=False)
    meta = load_bundle(branch.run(branch=tmp_path / 'warm' / 'checkpoint.pt')).meta['training']
    for key, value in straight.G_ema.module.state_dict().items():
        torch.testing.assert_close(branch.G_ema.module.state_dict()[key], value, rtol=0, atol=0)
    for key, value in straight.D.state_dict().items():
        torch.testing.assert_close(branch.D.state_dict()[key], value, rtol=0, atol=0)
    assert meta['branched_from']['changed']['variant'] == ['cgan', 'unrolled']

    with pytest.raises(ValueError, match='variant'):    # iteration 3: D has trained
        Trainer(Dataset.load(dataset), config('cgan'), tmp_path / 'c', progress=False
                ).branch_from(tmp_path / 'u' / 'checkpoints' / 'iteration-00003.pt')
    with pytest.raises(ValueError, match='variant'):
        Trainer(Dataset.load(dataset), TrainConfig(variant='deterministic', iterations=4,
                                                   batch_size=4), tmp_path / 'd', progress=False
                ).branch_from(tmp_path / 'warm' / 'checkpoint.pt')


def test_the_l1_warm_start_draws_one_noise_vector_per_take(dataset, tmp_path):
    """Its first iterations' loss is the L1 of one draw per take; then the best of K draws."""
    config = TrainConfig(variant='cgan', iterations=2, batch_size=4, variety_samples=3,
                         variety_weight=0.5, noise_chunk_frames=7, pretrain_iterations=2,
                         l1_warm_start_iterations=1)
    trainer = Trainer(Dataset.load(dataset), config, tmp_path, progress=False)
    for draws in (1, 3):
        before = copy.deepcopy(trainer.G)
        rng_state = copy.deepcopy(trainer.rng.bit_generator.state)
        loss, variety = trainer._g_step(adversarial=False)
        trainer.iteration += 1
        after = copy.deepcopy(trainer.rng.bit_generator.state)
        trainer.rng.bit_generator.state = rng_state
        speech, real, lengths = trainer.batcher.sample(4)
        noise = trainer.batcher.noise(config.noise_size, 7, draws=draws)
        trainer.rng.bit_generator.state = after
        with torch.no_grad():
            fake = before(speech.repeat(1, draws, 1), noise, lengths.repeat(draws)).numpy()
        real, lengths = real.numpy(), lengths.numpy()
        per_take = []
        for b in range(4):
            error = np.stack([np.abs(fake[:lengths[b], j * 4 + b] - real[:lengths[b], b]).mean(-1)
                              for j in range(draws)])                          # (K, T)
            chunks = [error[:, t:t + 7].sum(1).min() for t in range(0, lengths[b], 7)]
            per_take.append(sum(chunks) / lengths[b])
        assert variety == pytest.approx(np.mean(per_take), rel=1e-5)
        assert loss == pytest.approx(0.5 * variety, rel=1e-5)
    with pytest.raises(ValueError, match='l1_warm_start_iterations'):
        TrainConfig(variant='cgan', variety_samples=3, pretrain_iterations=2,
                    l1_warm_start_iterations=3)


def test_the_l1_warm_start_trains_at_its_own_learning_rate(dataset, tmp_path):
    """l1_lr_g is G's rate in the one-draw iterations (Adam's first step moves every weight by
    about its rate) and lr_g from the first iteration with several draws on, also in a run
    resumed there; a bundle's header records it only when it is set."""
    config = TrainConfig(variant='cgan', iterations=4, batch_size=4, variety_samples=2,
                         noise_chunk_frames=7, pretrain_iterations=3, l1_warm_start_iterations=2,
                         lr_g=1e-4, l1_lr_g=1e-3, checkpoint_every=1)
    trainer = Trainer(Dataset.load(dataset), config, tmp_path / 'run', progress=False)
    before = copy.deepcopy(trainer.G.state_dict())
    trainer.step()
    moved = max(float((trainer.G.state_dict()[k] - v).abs().max()) for k, v in before.items())
    assert moved == pytest.approx(1e-3, rel=1e-2)
    rates = [trainer.opt_g.param_groups[0]['lr']]
    for _ in range(2):
        trainer.step()
        rates.append(trainer.opt_g.param_groups[0]['lr'])
    assert rates == [1e-3, 1e-3, 1e-4]
    trainer.save_checkpoint()
    resumed = Trainer(Dataset.load(dataset), config, tmp_path / 'run', progress=False)
    assert resumed.load_checkpoint() and resumed.iteration == 3
    resumed.step()
    assert resumed.opt_g.param_groups[0]['lr'] == 1e-4
    assert load_bundle(resumed.export_bundle()).meta['training']['l1_lr_g'] == 1e-3
    plain = Trainer(Dataset.load(dataset), dataclasses.replace(config, l1_lr_g=0.0, iterations=1),
                    tmp_path / 'plain', progress=False)
    assert 'l1_lr_g' not in load_bundle(plain.run()).meta['training']
    with pytest.raises(ValueError, match='l1_lr_g'):
        dataclasses.replace(config, l1_warm_start_iterations=0)


def test_ema_is_the_stated_average_and_is_what_ships_and_resumes(dataset, tmp_path):
    """ema_1 = G_1, ema_k = d ema_(k-1) + (1 - d) G_k after every G step, by hand."""
    decay = 0.8
    config = TrainConfig(variant='cgan', iterations=4, batch_size=4, ema_decay=decay,
                         snapshot_every=2, checkpoint_every=2)
    trainer = Trainer(Dataset.load(dataset), config, tmp_path / 'a', progress=False)
    expected = None
    for _ in range(4):
        trainer.step()
        g = {k: v.detach().double().clone() for k, v in trainer.G.state_dict().items()}
        expected = g if expected is None else {k: decay * expected[k] + (1 - decay) * g[k]
                                               for k in g}
    averaged = trainer.G_ema.module.state_dict()
    for key, value in expected.items():
        torch.testing.assert_close(averaged[key].double(), value, rtol=0, atol=1e-6)
    assert any(not torch.allclose(averaged[k], v) for k, v in trainer.G.state_dict().items())
    bundle = load_bundle(trainer.export_bundle())
    assert bundle.meta['training']['weights'] == 'ema'
    np.testing.assert_array_equal(bundle.generator.o_fc[0], averaged['o_fc.weight'].numpy().T)
    # resumed halfway, the average is the one of the straight run; snapshots every 2
    Trainer(Dataset.load(dataset), TrainConfig(**{**config.__dict__, 'iterations': 2}),
            tmp_path / 'b', progress=False).run()
    resumed = Trainer(Dataset.load(dataset), config, tmp_path / 'b', progress=False)
    resumed.run(resume=True)
    for key, value in resumed.G_ema.module.state_dict().items():
        torch.testing.assert_close(value, averaged[key], rtol=0, atol=1e-6)
    assert [p.name for p in resumed.snapshots()] == ['iteration-00002.safetensors',
                                                     'iteration-00004.safetensors']
    with pytest.raises(ValueError, match='ema_decay'):
        TrainConfig(ema_decay=1.0)


def test_warm_start_trains_g_alone_on_the_variety_loss_then_the_gan(dataset, tmp_path):
    config = TrainConfig(variant='unrolled', iterations=3, batch_size=4, unroll_steps=1,
                         variety_samples=2, variety_weight=2.0, pretrain_iterations=2)
    trainer = Trainer(Dataset.load(dataset), config, tmp_path, progress=False)
    d_before = {k: v.clone() for k, v in trainer.D.state_dict().items()}
    warm = [trainer.step() for _ in range(2)]
    assert all('d_real' not in row for row in warm)
    assert all(row['g_loss'] == pytest.approx(2.0 * row['variety_l1'], rel=1e-6) for row in warm)
    for key, value in trainer.D.state_dict().items():
        assert torch.equal(value, d_before[key])          # D is not trained in the warm start
    gan = trainer.step()
    assert 'd_real' in gan and gan['g_loss'] > 2.0 * gan['variety_l1']   # + the adversarial term
    with pytest.raises(ValueError, match='variety-samples'):
        TrainConfig(pretrain_iterations=5)


@pytest.mark.parametrize('variant', ['unrolled', 'unrolled-phrases', 'deterministic'])
def test_torchrun_with_two_processes_trains_what_one_process_does(dataset, tmp_path, variant):
    """DDP (gloo) over 2 processes, each on half the global batch = one process on all of it
    (with phrase-aligned noise too: each process keeps its share of the global batch's chunks)."""
    flags = ['--variant', variant.split('-')[0], '--iterations', '3', '--batch-size', '4',
             '--seed', '3', '--no-progress', '--checkpoint-every', '1']
    if variant == 'unrolled-phrases':
        flags += ['--noise-pause-frames', '3']
    if variant.startswith('unrolled'):
        # (the cross-covariance term is not a mean over frames: it is reduced over the processes)
        flags += ['--unroll-steps', '1', '--variety-samples', '2', '--noise-chunk-frames', '7',
                  '--pretrain-iterations', '1', '--ema-decay', '0.5',
                  '--cross-covariance-weight', '1.0']
    env = {**os.environ, 'OMP_NUM_THREADS': '1'}
    torchrun = [sys.executable, '-m', 'torch.distributed.run', '--standalone',
                '--nproc-per-node', '2', '-m', 'cospeech_ros_training.cli.train']
    subprocess.run([*torchrun, str(dataset), '-o', str(tmp_path / 'ddp'), *flags], check=True,
                   env=env, timeout=300)
    subprocess.run([sys.executable, '-m', 'cospeech_ros_training.cli.train', str(dataset), '-o',
                    str(tmp_path / 'one'), *flags], check=True, env=env, timeout=300)
    ddp = torch.load(tmp_path / 'ddp' / 'checkpoint.pt', weights_only=True)
    one = torch.load(tmp_path / 'one' / 'checkpoint.pt', weights_only=True)
    assert ddp['iteration'] == one['iteration'] == 3
    for part in ('G', 'D', 'G_ema'):
        assert ddp[part].keys() == one[part].keys()
        for key in one[part]:
            if one[part][key].is_floating_point():
                torch.testing.assert_close(ddp[part][key], one[part][key], rtol=1e-4, atol=1e-5)
    for a, b in zip(ddp['history'], one['history']):     # the global batch's losses
        assert a['g_loss'] == pytest.approx(b['g_loss'], rel=1e-4)
    # a batch that does not split over the processes is refused with what to do
    bad = subprocess.run([*torchrun, str(dataset), '-o', str(tmp_path / 'bad'), *flags[:4],
                          '--batch-size', '3', '--no-progress'], env=env, timeout=300,
                         capture_output=True, text=True)
    assert bad.returncode != 0 and 'multiple of 2' in bad.stderr


def test_generation_is_seeded_and_finite(dataset, tmp_path, speech_wav):
    bundle_path = Trainer(Dataset.load(dataset), TrainConfig(iterations=2, batch_size=4,
                                                             unroll_steps=1), tmp_path,
                          progress=False).run()
    bundle = load_bundle(bundle_path)
    audio = read_wav(speech_wav)
    a = generate_from_audio(bundle, audio, seed=5, samples=3)
    b = generate_from_audio(bundle, audio, seed=5, samples=3)
    assert a.shape[0] == 3 and a.shape[2] == 33 and np.all(np.isfinite(a))
    np.testing.assert_array_equal(a, b)
    assert not np.allclose(a[0], a[1])
    # in the training poses' units and frame: each coordinate's mean over the utterance lies
    # inside that coordinate's range over the train split (a 2-iteration model still sits near
    # the middle of the scaled range; unscaled output or the wrong scaler lands far outside)
    lo, hi = bundle.pose_scaler.data_min, bundle.pose_scaler.data_max
    means = a.mean(axis=1)
    assert np.all((means >= lo) & (means <= hi)), np.flatnonzero((means < lo) | (means > hi))


def run_cli(*args):
    return subprocess.run([sys.executable, '-m', *args], capture_output=True, text=True,
                          timeout=600)


def test_clis_end_to_end(tiny_corpus, tmp_path, speech_wav):
    data = tmp_path / 'data.npz'
    r = run_cli('cospeech_ros_training.cli.prepare', str(tiny_corpus), '-o', str(data), '--no-progress',
                '--test-fraction', '0')
    assert r.returncode == 0, r.stderr
    assert '6 takes' in r.stdout
    r = run_cli('cospeech_ros_training.cli.train', str(data), '-o', str(tmp_path / 'run'), '--iterations',
                '2', '--batch-size', '2', '--unroll-steps', '1', '--no-progress')
    assert r.returncode == 0, r.stderr
    model = tmp_path / 'run' / 'model.safetensors'
    out = tmp_path / 'poses.npy'
    r = run_cli('cospeech_ros.cli.generate', str(speech_wav), '-o', str(out), '--model', str(model),
                '--samples', '2', '--preview', str(tmp_path / 'preview.mp4'))
    assert r.returncode == 0, r.stderr
    poses = np.load(out)
    assert poses.shape[0] == 2 and poses.shape[2] == 33
    probe = subprocess.run(['ffprobe', '-v', 'error', '-show_entries', 'stream=codec_type',
                            '-of', 'csv=p=0', str(tmp_path / 'preview.mp4')],
                           capture_output=True, text=True)
    assert probe.stdout.split() == ['video', 'audio']
    without_torch = without_packages(os.environ, tmp_path / 'blocked')
    r = subprocess.run([sys.executable, '-m', 'cospeech_ros.cli.generate', str(speech_wav), '-o',
                        str(tmp_path / 'runtime.npy'), '--model', str(model), '--samples', '2'],
                       capture_output=True, text=True, timeout=600, env=without_torch)
    assert r.returncode == 0, r.stderr          # generation needs no torch (runtime profile)
    np.testing.assert_allclose(np.load(tmp_path / 'runtime.npy'), poses, rtol=0, atol=1e-9)
    # noise chunks at the speech's pauses: other noise, so other motion, for the same seed
    r = run_cli('cospeech_ros.cli.generate', str(speech_wav), '-o', str(tmp_path / 'phrases.npy'),
                '--model', str(model), '--samples', '2', '--pause-frames', '2')
    assert r.returncode == 0, r.stderr
    assert np.load(tmp_path / 'phrases.npy').shape == poses.shape
    assert not np.array_equal(np.load(tmp_path / 'phrases.npy'), poses)
    csv_out = tmp_path / 'f.csv'
    r = run_cli('cospeech_ros.cli.features', str(speech_wav), '-o', str(csv_out), '--raw',
                '--streaming', '--chunk-ms', '7')
    assert r.returncode == 0, r.stderr
    header = csv_out.read_text().splitlines()[0].split(',')
    assert header[-3:] == ['f0_hz', 'intensity_db', 'voiced'] and len(header) == 9
    r = run_cli('cospeech_ros.cli.generate', str(speech_wav), '-o', str(out), '--model',
                str(tmp_path / 'missing.safetensors'))
    assert r.returncode == 2 and 'not found' in r.stderr and 'Traceback' not in r.stderr
    bad_wav = tmp_path / 'bad.wav'
    bad_wav.write_bytes(b'nope')
    r = run_cli('cospeech_ros.cli.features', str(bad_wav), '-o', str(csv_out))
    assert r.returncode == 2 and 'not a readable WAV' in r.stderr


def test_espeak_helper_makes_japanese_too(tmp_path):
    audio = read_wav(espeak(tmp_path / 'ja.wav', 'こんにちは、元気ですか', voice='ja'))
    assert audio.duration > 0.5


@pytest.mark.parametrize('avx512_bf16, amx, warned', [(False, False, True), (True, False, False),
                                                      (False, True, False)])
def test_bf16_on_a_cpu_without_bf16_units_warns(dataset, tmp_path, monkeypatch, avx512_bf16, amx,
                                                 warned):
    """Emulated bfloat16 is about 10x slower than fp32: --bf16 there says so (the CPU's answer is
    replaced, as this machine has one CPU)."""
    import warnings

    from cospeech_ros_training.model.train import native_bf16

    monkeypatch.setattr(torch.cpu, '_is_avx512_bf16_supported', lambda: avx512_bf16)
    monkeypatch.setattr(torch.cpu, '_is_amx_tile_supported', lambda: amx)
    assert native_bf16(torch.device('cpu')) is not warned
    with warnings.catch_warnings(record=True) as caught:
        warnings.simplefilter('always')
        Trainer(Dataset.load(dataset), TrainConfig(iterations=1, batch_size=4, bf16=True,
                                                   device='cpu'), tmp_path, progress=False)
        Trainer(Dataset.load(dataset), TrainConfig(iterations=1, batch_size=4, device='cpu'),
                tmp_path, progress=False)
    messages = [str(w.message) for w in caught if 'bfloat16' in str(w.message)]
    assert len(messages) == int(warned)
    assert not warned or 'leave --bf16 out' in messages[0]
