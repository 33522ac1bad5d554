"""The authors' corpus layout and split, and their released generator as a model bundle.

Their `prepare_data.py` reads `speech/audio<ID>.wav` + `motion/gesture<ID>.bvh` and splits by
ID: 20 … 1091 train, the even IDs 1092 … 1182 test, the odd IDs 1093 … 1181 dev; it fits
`MinMaxScaler((-1, 1))` on the concatenated train features and train positions. With the same
features and FK (proven equal to theirs by the tests), the train split of their corpus gives
their scalers exactly, which their released checkpoint needs to turn speech into motion.
"""

from __future__ import annotations

import hashlib
import re
from pathlib import Path

import torch

from cospeech_ros.data.dataset import Dataset
from cospeech_ros.data.prepare import Take
from cospeech_ros.model.bundle import build_meta, save_bundle
from cospeech_ros.model.networks import Generator

FIRST_ID, LAST_TRAIN_ID, LAST_ID = 20, 1091, 1182
_ID = re.compile(r'^(?:audio|gesture)(\d+)$')


def authors_split(take_id: int) -> str | None:
    """'train', 'dev', 'test', or None for an ID outside their corpus."""
    if FIRST_ID <= take_id <= LAST_TRAIN_ID:
        return 'train'
    if LAST_TRAIN_ID < take_id <= LAST_ID:
        return 'test' if take_id % 2 == 0 else 'dev'
    return None


def authors_takes(root: str | Path) -> tuple[list[Take], dict[str, list]]:
    """The takes of a corpus in the authors' layout, and a report of what does not fit.

    Returns (takes with both files and an ID in their range, sorted by ID) and
    {'missing': IDs in their range with no file at all, 'incomplete': IDs with only one of
    the two files, 'outside': IDs outside their range, 'unrecognised': other file names}.
    """
    root = Path(root)
    if not (root / 'speech').is_dir() or not (root / 'motion').is_dir():
        raise ValueError(f'{root}: expected speech/audio<ID>.wav and motion/gesture<ID>.bvh '
                         f'(the authors\' corpus layout)')
    found: dict[int, dict[str, Path]] = {}
    unrecognised = []
    for folder, suffix, kind in (('speech', '.wav', 'wav'), ('motion', '.bvh', 'bvh')):
        for path in sorted((root / folder).iterdir()):
            match = _ID.match(path.stem) if path.suffix.lower() == suffix else None
            if match is None or (kind == 'wav') != path.stem.startswith('audio'):
                unrecognised.append(str(path.relative_to(root)))
                continue
            found.setdefault(int(match.group(1)), {})[kind] = path
    in_range = [i for i in sorted(found) if authors_split(i) is not None]
    takes = [Take(str(i), found[i]['wav'], found[i]['bvh']) for i in in_range
             if set(found[i]) == {'wav', 'bvh'}]
    report = {
        'missing': [i for i in range(FIRST_ID, LAST_ID + 1) if i not in found],
        'incomplete': [i for i in in_range if set(found[i]) != {'wav', 'bvh'}],
        'outside': [i for i in sorted(found) if authors_split(i) is None],
        'unrecognised': unrecognised,
    }
    return takes, report


def split_rule(name: str) -> str:
    return authors_split(int(name))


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
    speech_scaler, pose_scaler = dataset.fit_scalers()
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


def corpus_file_count(root: str | Path) -> int:
    root = Path(root)
    return sum(1 for folder in ('speech', 'motion') for p in (root / folder).iterdir() if p.is_file())


def summary(report: dict) -> list[str]:
    """One line per kind of problem, with at most a few IDs each."""
    lines = []
    for key, label in (('incomplete', 'with only one of speech/motion (skipped)'),
                       ('outside', 'outside IDs 20-1182 (skipped)'),
                       ('unrecognised', 'files not named audio<ID>.wav / gesture<ID>.bvh (ignored)'),
                       ('missing', 'IDs 20-1182 absent')):
        items = report.get(key, [])
        if items:
            shown = ', '.join(map(str, items[:8])) + (' ...' if len(items) > 8 else '')
            lines.append(f'{len(items)} {label}: {shown}')
    return lines

