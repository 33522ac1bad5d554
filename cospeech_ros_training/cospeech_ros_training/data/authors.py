"""The authors' corpus layout and split (their released generator: model/authors.py).

Their `prepare_data.py` reads `speech/audio<ID>.wav` + `motion/gesture<ID>.bvh` and splits by
ID: 20 … 1091 train, the even IDs 1092 … 1182 test, the odd IDs 1093 … 1181 dev; it fits
`MinMaxScaler((-1, 1))` on the concatenated train features and train positions. With the same
features and FK (proven equal to theirs by the tests), the train split of their corpus gives
their scalers exactly, which their released checkpoint needs to turn speech into motion.
"""

from __future__ import annotations

import re
from pathlib import Path

from cospeech_ros_training.data.prepare import Take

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

