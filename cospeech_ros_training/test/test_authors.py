"""The authors' split and their released generator imported as a bundle, on a small corpus in
their exact layout built at test time (espeak-ng speech, synthetic BVH in their naming)."""

from __future__ import annotations

import hashlib
import subprocess
import sys

import numpy as np
import pytest
import torch
from cospeech_ros_training.data.authors import authors_split, authors_takes
from cospeech_ros_training.data.dataset import Dataset, fit_scalers
from cospeech_ros_training.model.networks import Discriminator, Generator
from cospeech_ros_training.motion.bvh import write_bvh
from inputs import espeak, shared_path
from motion_inputs import smooth_motion, upper_body_joints
from sklearn.preprocessing import MinMaxScaler as SkMinMaxScaler

from cospeech_ros.features.audio import read_wav
from cospeech_ros.model.bundle import load_bundle
from cospeech_ros.model.generate import generate_poses

IDS = [20, 21, 1091, 1092, 1093, 1182]


@pytest.fixture(scope='module')
def corpus(tmp_path_factory):
    root = tmp_path_factory.mktemp('takeuchi')
    (root / 'speech').mkdir()
    (root / 'motion').mkdir()
    joints = upper_body_joints()
    texts = ['Good morning to you.', 'I think so too.', 'That is a fine idea.',
             'Let me show you.', 'It depends on the weather.', 'Thank you very much.', 'Extra take.']
    for i, take_id in enumerate([*IDS, 1200]):
        wav = espeak(root / 'speech' / f'audio{take_id}.wav', texts[i], pitch=30 + 8 * i)
        frames = int(read_wav(wav).duration * 24) + 2
        write_bvh(root / 'motion' / f'gesture{take_id}.bvh', joints,
                  smooth_motion(joints, frames, 24, seed=i), 1 / 24)
    espeak(root / 'speech' / 'audio30.wav', 'No motion for this one.')
    (root / 'speech' / 'notes.txt').write_text('not a take')
    return root


def run(*args):
    return subprocess.run([sys.executable, '-m', *args], capture_output=True, text=True, timeout=300)


def test_the_split_rule_is_theirs():
    assert [authors_split(i) for i in (19, 20, 555, 1091, 1092, 1093, 1181, 1182, 1183)] == \
        [None, 'train', 'train', 'train', 'test', 'dev', 'dev', 'test', None]
    assert sum(authors_split(i) == 'test' for i in range(20, 1183)) == 46
    assert sum(authors_split(i) == 'dev' for i in range(20, 1183)) == 45


def test_takes_and_what_does_not_fit_are_reported(corpus):
    takes, report = authors_takes(corpus)
    assert [t.name for t in takes] == [str(i) for i in IDS]
    assert report['incomplete'] == [30] and report['outside'] == [1200]
    assert report['unrecognised'] == ['speech/notes.txt']
    assert len(report['missing']) == 1182 - 20 + 1 - len(IDS) - 1


@pytest.fixture(scope='module')
def prepared(corpus, tmp_path_factory):
    out = tmp_path_factory.mktemp('prepared') / 'takeuchi.npz'
    result = run('cospeech_ros_training.cli.prepare', str(corpus), '-o', str(out), '--split', 'authors',
                 '--no-progress')
    assert result.returncode == 0, result.stderr
    assert '1 with only one of speech/motion' in result.stdout and '1 outside' in result.stdout
    return out


def test_prepare_split_authors_and_the_scalers_are_the_train_min_max(prepared):
    dataset = Dataset.load(prepared)
    assert dict(zip(dataset.names, dataset.splits)) == {
        '20': 'train', '21': 'train', '1091': 'train', '1092': 'test', '1093': 'dev', '1182': 'test'}
    assert dataset.provenance['settings']['split_rule'] == 'authors'
    train = [i for i, n in enumerate(dataset.names) if int(n) <= 1091]     # independently
    speech, poses = fit_scalers(dataset)
    sk_speech = SkMinMaxScaler((-1, 1)).fit(np.concatenate([dataset.features[i] for i in train]))
    sk_poses = SkMinMaxScaler((-1, 1)).fit(np.concatenate([dataset.poses[i] for i in train]))
    np.testing.assert_array_equal(speech.data_min, sk_speech.data_min_)
    np.testing.assert_array_equal(speech.data_max, sk_speech.data_max_)
    np.testing.assert_array_equal(poses.data_min, sk_poses.data_min_)
    np.testing.assert_array_equal(poses.data_max, sk_poses.data_max_)


def import_model(corpus, prepared, checkpoint, out):
    return run('cospeech_ros_training.cli.import_authors_model', '--corpus', str(corpus), '--dataset',
               str(prepared), '--checkpoint', str(checkpoint), '-o', str(out))


def check_bundle(path, checkpoint, prepared, wav):
    bundle = load_bundle(path)
    provenance = bundle.meta['provenance']
    assert provenance['checkpoint_sha256'] == hashlib.sha256(checkpoint.read_bytes()).hexdigest()
    assert provenance['takes'] == {'train': 3, 'dev': 1, 'test': 2}
    assert provenance['corpus_files'] == 2 * 7 + 2
    dataset = Dataset.load(prepared)
    speech, poses = fit_scalers(dataset)
    np.testing.assert_array_equal(bundle.speech_scaler.data_min, speech.data_min)
    np.testing.assert_array_equal(bundle.pose_scaler.data_max, poses.data_max)
    from cospeech_ros.features.prosody import extract_prosody
    generated = generate_poses(bundle, extract_prosody(read_wav(wav)).features, seed=0)
    assert generated.shape[1] == 33 and np.all(np.isfinite(generated))
    return generated


def test_import_a_generator_checkpoint_as_a_bundle(corpus, prepared, tmp_path):
    torch.manual_seed(0)
    checkpoint = tmp_path / 'unroll_7.pt'
    torch.save(Generator(6, 10, 33, 128).state_dict(), checkpoint)
    out = tmp_path / 'imported.safetensors'
    result = import_model(corpus, prepared, checkpoint, out)
    assert result.returncode == 0, result.stderr
    check_bundle(out, checkpoint, prepared, corpus / 'speech' / 'audio1092.wav')


def test_a_checkpoint_that_is_not_their_generator_is_refused(corpus, prepared, tmp_path):
    for name, state in (('d.pt', Discriminator().state_dict()),
                        ('g0.pt', Generator(noise_size=0).state_dict())):
        torch.save(state, tmp_path / name)
        result = import_model(corpus, prepared, tmp_path / name, tmp_path / 'x.safetensors')
        assert result.returncode == 2 and "not the authors' generator" in result.stderr
        assert 'Traceback' not in result.stderr
    (tmp_path / 'junk.pt').write_bytes(b'junk')
    result = import_model(corpus, prepared, tmp_path / 'junk.pt', tmp_path / 'x.safetensors')
    assert result.returncode == 2 and 'not a PyTorch state_dict' in result.stderr


def test_the_released_checkpoint_imports_and_generates_bounded_motion(corpus, prepared, tmp_path):
    checkpoint = shared_path('reference', 'checkpoint', 'unroll_1000.pt')
    out = tmp_path / 'takeuchi.safetensors'
    result = import_model(corpus, prepared, checkpoint, out)
    assert result.returncode == 0, result.stderr
    check_bundle(out, checkpoint, prepared, corpus / 'speech' / 'audio1093.wav')
    # The imported bundle is their generator: on the authors' own scaled inputs and noise it
    # gives their code's output (the reference vectors), for every recording
    bundle = load_bundle(out)
    for name in ('ja', 'en_us_m', 'en_gb_f'):
        ref = np.load(shared_path('reference', 'prosody', f'{name}.ref.npz'))
        scaled = bundle.generator(ref['gen_input'][:, None].astype(np.float32),
                                  ref['gen_noise'][:, None].astype(np.float32))[:, 0]
        np.testing.assert_allclose(scaled, ref['gen_output'], rtol=0, atol=1e-5)
