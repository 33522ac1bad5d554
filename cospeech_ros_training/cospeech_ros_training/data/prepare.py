"""Corpus -> Dataset: find speech/motion pairs, extract features and poses, split by take.

A pair that is missing, unreadable or mismatched is reported and skipped; the rest goes on.
"""

from __future__ import annotations

import csv
import hashlib
import re
from dataclasses import dataclass
from pathlib import Path

import numpy as np
import yaml
from tqdm import tqdm

from cospeech_ros.features.audio import AudioFormatError, read_wav
from cospeech_ros.features.prosody import extract_prosody
from cospeech_ros.timebase import FRAME_RATE
from cospeech_ros_training.data.dataset import Dataset
from cospeech_ros_training.motion.bvh import BvhError, read_bvh
from cospeech_ros_training.motion.joint_maps import bvh_to_poses, resolve_map

# Speech and motion lengths may differ by 1 s + 5 % of the longer (the shorter one is kept, as
# the authors do); more means another take or a wrong motion frame rate.
MAX_LENGTH_MISMATCH_S = 1.0
MAX_LENGTH_MISMATCH_FRACTION = 0.05
_PREFIX = re.compile(r'^(audio|gesture|speech|motion)[_-]?', re.IGNORECASE)


@dataclass(frozen=True)
class Take:
    name: str
    wav: Path | None
    bvh: Path | None
    fps: float | None = None


@dataclass(frozen=True)
class Skipped:
    name: str
    reason: str


def _key(stem: str) -> str:
    return _PREFIX.sub('', stem)


def find_corpus_takes(root: str | Path) -> list[Take]:
    """The authors' layout: speech/*.wav and motion/*.bvh, paired by stem.

    Stems pair when equal or equal without an audio/gesture prefix (audio20.wav + gesture20.bvh).
    A file without a partner becomes a Take with the other path None, reported by prepare.
    """
    root = Path(root)
    if not (root / 'speech').is_dir() or not (root / 'motion').is_dir():
        raise ValueError(f'{root}: expected speech/*.wav and motion/*.bvh (the authors\' layout), '
                         f'or pass a manifest (.csv/.yaml with wav, bvh[, fps])')
    wavs = {_key(p.stem): p for p in sorted((root / 'speech').glob('*.wav'))}
    bvhs = {_key(p.stem): p for p in sorted((root / 'motion').glob('*.bvh'))}
    return [Take(k, wavs.get(k), bvhs.get(k)) for k in sorted(set(wavs) | set(bvhs),
                                                              key=_natural)]


def _natural(text: str):
    return [int(t) if t.isdigit() else t for t in re.split(r'(\d+)', text)]


def read_manifest(path: str | Path) -> list[Take]:
    """Takes of a manifest: CSV (header wav,bvh[,fps][,name]) or YAML (a list of such maps).

    Relative paths are relative to the manifest.
    """
    path = Path(path)
    if path.suffix.lower() in ('.yaml', '.yml'):
        rows = yaml.safe_load(path.read_text()) or []
    else:
        with path.open(newline='') as f:
            rows = list(csv.DictReader(f))
    takes = []
    for i, row in enumerate(rows):
        if not isinstance(row, dict) or 'wav' not in row or 'bvh' not in row:
            raise ValueError(f'{path}: entry {i + 1} needs wav and bvh')
        wav, bvh = (path.parent / str(row[k]) for k in ('wav', 'bvh'))
        fps = row.get('fps')
        takes.append(Take(str(row.get('name') or Path(str(row['wav'])).stem), wav, bvh,
                          float(fps) if fps not in (None, '') else None))
    return takes


def split_of(name: str, dev_fraction: float, test_fraction: float) -> str:
    """Deterministic split by take name (a hash, so adding takes never moves old ones)."""
    u = int(hashlib.sha256(name.encode()).hexdigest()[:8], 16) / 2**32
    if u < test_fraction:
        return 'test'
    if u < test_fraction + dev_fraction:
        return 'dev'
    return 'train'


def file_hash(path: Path) -> str:
    h = hashlib.sha256()
    with path.open('rb') as f:
        for block in iter(lambda: f.read(1 << 20), b''):
            h.update(block)
    return h.hexdigest()


def prepare_take(take: Take, joint_map: str | None = None, fps: float | None = None):
    """(features (T, 6), poses (T, 33), info) of one take; raises ValueError with the reason."""
    if take.wav is None or not take.wav.is_file():
        raise ValueError(f'no speech file ({take.wav or "none paired"})')
    if take.bvh is None or not take.bvh.is_file():
        raise ValueError(f'no motion file ({take.bvh or "none paired"})')
    audio = read_wav(take.wav)
    true_fps = take.fps or fps
    bvh = read_bvh(take.bvh, fps=true_fps)
    if not bvh.header_consistent and true_fps is None:
        raise ValueError(bvh.warnings[0])
    jm = resolve_map(bvh, joint_map)
    features = extract_prosody(audio).features
    poses = bvh_to_poses(bvh, jm)
    diff = abs(len(features) - len(poses)) / FRAME_RATE
    longest_s = max(len(features), len(poses)) / FRAME_RATE
    if diff > MAX_LENGTH_MISMATCH_S + MAX_LENGTH_MISMATCH_FRACTION * longest_s:
        raise ValueError(f'speech gives {len(features) / FRAME_RATE:.1f} s but motion '
                         f'{len(poses) / FRAME_RATE:.1f} s at {bvh.fps:g} fps: not the same take, or '
                         f'the motion frame rate is wrong (give fps)')
    n = min(len(features), len(poses))
    if n == 0:
        raise ValueError('no frames (speech or motion shorter than one 50 ms frame)')
    info = {'name': take.name, 'wav': str(take.wav), 'bvh': str(take.bvh),
            'wav_sha256': file_hash(take.wav), 'bvh_sha256': file_hash(take.bvh),
            'joint_map': jm.name, 'bvh_fps': bvh.fps, 'frames': n,
            'dropped_frames': {'speech': len(features) - n, 'motion': len(poses) - n}}
    return features[:n], poses[:n], info


def prepare_dataset(takes: list[Take], joint_map: str | None = None, fps: float | None = None,
                    dev_fraction: float = 0.05, test_fraction: float = 0.1,
                    split_rule=None, progress: bool = True,
                    split_name: str = 'custom') -> tuple[Dataset, list[Skipped]]:
    """All takes -> Dataset (skipping bad ones) and the list of what was skipped and why."""
    rule = split_rule or (lambda name: split_of(name, dev_fraction, test_fraction))
    names, splits, feats, poses, infos, skipped = [], [], [], [], [], []
    for take in tqdm(takes, desc='prepare', unit='take', disable=not progress):
        try:
            f, p, info = prepare_take(take, joint_map, fps)
        except (ValueError, AudioFormatError, BvhError) as err:
            skipped.append(Skipped(take.name, str(err)))
            continue
        names.append(take.name)
        splits.append(rule(take.name))
        feats.append(f.astype(np.float64))
        poses.append(p.astype(np.float64))
        infos.append(info)
    if 'train' not in splits:
        raise ValueError(f'no usable training takes ({len(names)} usable of {len(takes)}); '
                         f'skipped: ' + '; '.join(f'{s.name}: {s.reason}' for s in skipped[:5]))
    provenance = {
        'takes': infos,
        'skipped': [{'name': s.name, 'reason': s.reason} for s in skipped],
        'settings': {'joint_map': joint_map, 'fps': fps, 'dev_fraction': dev_fraction,
                     'test_fraction': test_fraction,
                     'split_rule': split_name if split_rule else 'sha256(name)'},
    }
    return Dataset(names, splits, feats, poses, provenance), skipped
