"""The authors' released generator (their `unroll_*.pt`) as a model bundle.

With the same features and FK as theirs (proven by the tests), the train split of their corpus
(data/authors.py) gives their scalers exactly, which their checkpoint needs to turn speech into
motion.
"""

from __future__ import annotations

import hashlib
from pathlib import Path

import torch

from cospeech_ros.model.bundle import build_meta, save_bundle
from cospeech_ros_training.data.dataset import Dataset, fit_scalers
from cospeech_ros_training.model.networks import Generator


def file_sha256(path: str | Path) -> str:
    digest = hashlib.sha256()
    with Path(path).open('rb') as f:
        for block in iter(lambda: f.read(1 << 20), b''):
            digest.update(block)
    return digest.hexdigest()


def load_authors_checkpoint(path: str | Path) -> Generator:
    """Their `unroll_*.pt` (a state_dict, possibly saved on CUDA) -> our Generator.

    Every key and shape is checked against Generator(6, 10, 33, 128) first.
    """
    path = Path(path)
    if not path.is_file():
        raise ValueError(f'checkpoint {path} not found')
    try:
        state = torch.load(path, map_location='cpu', weights_only=True)
    except Exception as err:       # torch raises several unrelated types for a bad file
        raise ValueError(f'{path} is not a PyTorch state_dict: {err}') from err
    if isinstance(state, dict) and 'G' in state and isinstance(state['G'], dict):
        state = state['G']         # a cospeech-train checkpoint.pt holds it under 'G'
    generator = Generator(6, 10, 33, 128)
    expected = {k: tuple(v.shape) for k, v in generator.state_dict().items()}
    got = {k: tuple(v.shape) for k, v in state.items()} if isinstance(state, dict) else {}
    problems = [f'missing {k}' for k in expected if k not in got] + \
        [f'unexpected {k}' for k in got if k not in expected] + \
        [f'{k}: shape {got[k]}, expected {expected[k]}' for k in expected
         if k in got and got[k] != expected[k]]
    if problems:
        raise ValueError(f'{path} is not the authors\' generator (Generator(6, 10, 33, 128)): '
                         + '; '.join(problems[:8]))
    generator.load_state_dict(state)
    return generator.eval()


def import_authors_model(dataset: Dataset, checkpoint: str | Path, output: str | Path,
                         corpus_files: int, report: dict) -> dict:
    """Write their generator with the train-split scalers of `dataset` as a bundle.

    Returns the provenance written into it.
    """
    if not dataset.indices('train'):
        raise ValueError('the dataset has no train takes: prepare it with --split authors')
    generator = load_authors_checkpoint(checkpoint)
    speech_scaler, pose_scaler = fit_scalers(dataset)
    provenance = {
        'source': 'Wu, Liu, Ishi, Ishiguro (2021): the authors\' released generator',
        'checkpoint': Path(checkpoint).name, 'checkpoint_sha256': file_sha256(checkpoint),
        'corpus_files': corpus_files,
        'split': 'authors (train 20-1091, test even 1092-1182, dev odd 1093-1181)',
        'takes': {s: len(dataset.indices(s)) for s in ('train', 'dev', 'test')},
        'train_frames': int(sum(len(dataset.features[i]) for i in dataset.indices('train'))),
        'missing_ids': len(report.get('missing', [])),
        'scalers': {'speech_min': speech_scaler.data_min.tolist(),
                    'speech_max': speech_scaler.data_max.tolist(),
                    'pose_min': pose_scaler.data_min.tolist(), 'pose_max': pose_scaler.data_max.tolist()},
    }
    save_bundle(output, generator, speech_scaler, pose_scaler,
                build_meta('cgan', generator, {'variant': 'unrolled', 'by': 'the authors'}, provenance))
    return provenance
