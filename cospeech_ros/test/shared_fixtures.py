"""Fixtures every package's tests share: speech (its helpers are in inputs.py)."""

from __future__ import annotations

from pathlib import Path

import pytest
from inputs import espeak


@pytest.fixture(scope='session')
def speech_wav(tmp_path_factory) -> Path:
    """About 3 s of English speech (espeak-ng, 22.05 kHz, 16-bit)."""
    return espeak(tmp_path_factory.mktemp('speech') / 'hello.wav',
                  'Hello there. I am a robot, and I like to talk with my hands.')
