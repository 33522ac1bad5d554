"""The lab's fixtures: a tiny corpus in the authors' layout."""

from __future__ import annotations

from pathlib import Path

import pytest
from cospeech_ros_training.motion.bvh import write_bvh
from inputs import espeak
from motion_inputs import smooth_motion, upper_body_joints


@pytest.fixture(scope='session')
def tiny_corpus(tmp_path_factory) -> Path:
    """Six takes in the authors' layout: espeak-ng speech + smooth 24 fps BVH of equal length."""

    from cospeech_ros.features.audio import read_wav

    root = tmp_path_factory.mktemp('corpus')
    (root / 'speech').mkdir()
    (root / 'motion').mkdir()
    sentences = ['Good morning, how are you today?', 'I think we should go outside.',
                 'This is a very important point.', 'Let me show you what I mean.',
                 'Well, that depends on the weather.', 'Thank you for listening to me.']
    joints = upper_body_joints()
    for i, text in enumerate(sentences):
        wav = espeak(root / 'speech' / f'audio{20 + i}.wav', text,
                     voice='en-us' if i % 2 else 'en-gb', pitch=30 + 10 * i)
        frames = int(read_wav(wav).duration * 24) + 2
        write_bvh(root / 'motion' / f'gesture{20 + i}.bvh', joints,
                  smooth_motion(joints, frames, 24, seed=i), 1 / 24)
    return root
