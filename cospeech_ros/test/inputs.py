"""The tests' inputs: the ../shared data and espeak-ng speech (BVH motion: motion_inputs.py).

A module of its own (shared_fixtures.py holds the fixtures) so the tests import these by a name that
is theirs alone, not `conftest`, which every test folder has.
"""

from __future__ import annotations

import os
import shutil
import subprocess
from pathlib import Path

import pytest
from suite_policy import current_nodeid, record_kind

REPO = Path(__file__).resolve().parents[2]
SHARED = Path(os.environ.get('COSPEECH_SHARED', REPO.parent / 'shared'))


def shared_path(*parts: str) -> Path:
    nodeid = current_nodeid()
    if nodeid and parts[0] in ('reference', 'data'):
        record_kind(nodeid, 'parity' if parts[0] == 'reference' else 'real_data')
    path = SHARED.joinpath(*parts)
    if not path.exists():
        pytest.skip(f'{path} not present (the ../shared reference data is only on CI and '
                    f'developer machines)')
    return path


def espeak(path: Path, text: str, voice: str = 'en-us', pitch: int = 50, speed: int = 160,
           amplitude: int = 100) -> Path:
    if shutil.which('espeak-ng') is None:
        pytest.fail('espeak-ng is missing: run make setup')
    subprocess.run(['espeak-ng', '-v', voice, '-p', str(pitch), '-s', str(speed),
                    '-a', str(amplitude), '-w', str(path), text], check=True)
    return path


def copy_of_repository(target: Path) -> Path:
    """The repository's files as git sees them (tracked, and new ones it does not ignore) copied
    to `target`: a clone of the working tree, without its .venv, build or install."""
    files = subprocess.run(['git', 'ls-files', '-co', '--exclude-standard', '-z'], cwd=REPO,
                           capture_output=True, check=True).stdout.decode().split('\0')
    for name in filter(None, files):
        if (REPO / name).is_file():
            (target / name).parent.mkdir(parents=True, exist_ok=True)
            shutil.copy2(REPO / name, target / name)
    return target
