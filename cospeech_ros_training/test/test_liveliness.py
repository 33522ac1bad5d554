"""evaluation/liveliness.py against motions whose figures are known, and bench_liveliness.py end to end."""

from __future__ import annotations

import json
import subprocess
import sys
from pathlib import Path

import numpy as np
import pytest
from cospeech_ros_training.data.prepare import find_corpus_takes, prepare_dataset
from cospeech_ros_training.evaluation.liveliness import (
    HANDS,
    liveliness,
    speaker_normalised,
    voiced_medians,
)
from cospeech_ros_training.synth.corpus import CorpusSettings, build_corpus
from inputs import shared_path

from cospeech_ros.timebase import FRAME_RATE

REPO = Path(__file__).resolve().parents[2]


def hands_moving(height: np.ndarray, sideways: np.ndarray) -> np.ndarray:
    poses = np.zeros((len(height), 11, 3))
    poses[:, :, 1] = 100.0
    for hand in HANDS:
        poses[:, hand, 0] = sideways
        poses[:, hand, 1] = 80.0 + height
    return poses.reshape(len(height), 33)


def test_a_sine_wave_hand_has_its_known_speed_range_and_share():
    t = np.arange(2000) / FRAME_RATE
    amplitude, hz = 10.0, 0.5
    figures = liveliness(hands_moving(np.zeros_like(t), amplitude * np.sin(2 * np.pi * hz * t)))
    # mean |d/dt A sin(wt)| = 4 A f
    assert figures['hand_speed_cm_s'] == pytest.approx(4 * amplitude * hz, rel=0.01)
    assert figures['hand_height_range_cm'] == 0 and figures['gesturing_share'] == 0
    raised = np.where((t % 10) < 3, 20.0, 0.0)        # raised 20 cm for 3 s of every 10
    figures = liveliness(hands_moving(raised, np.zeros_like(t)))
    assert figures['gesturing_share'] == pytest.approx(0.3, abs=0.01)
    assert figures['hand_height_range_cm'] == pytest.approx(20.0)


def test_speaker_normalisation_takes_out_the_voice_and_keeps_the_derivatives():
    rng = np.random.default_rng(0)
    features = rng.uniform(0.5, 1.5, (300, 6))
    features[::7, 3] = 0.0                            # unvoiced frames
    target = (1.2, 1.0)
    higher = features.copy()
    higher[features[:, 3] > 0, 3] += 0.4              # the same speech, a higher voice
    higher[:, 0] += 0.3                               # and louder
    a, b = speaker_normalised(features, target), speaker_normalised(higher, target)
    np.testing.assert_allclose(a, b)
    assert voiced_medians([a]) == pytest.approx(target)
    np.testing.assert_array_equal(a[::7, 3], 0.0)
    np.testing.assert_array_equal(a[:, [1, 2, 4, 5]], features[:, [1, 2, 4, 5]])


def test_the_bench_measures_every_speech_set(tmp_path):
    corpus = tmp_path / 'corpus'
    build_corpus(corpus, CorpusSettings(utterances=12, samples=2, seed=5), workers=2, progress=False)
    ds, _ = prepare_dataset(find_corpus_takes(corpus), progress=False, dev_fraction=0.0, test_fraction=0.3)
    ds.save(tmp_path / 'data.npz')
    beat = shared_path('data', 'beat_2_scott_0_1_1', '2_scott_0_1_1.wav')
    out = tmp_path / 'liveliness.json'
    result = subprocess.run([sys.executable, str(REPO / 'bench' / 'bench_liveliness.py'),
                             '--corpus', str(corpus),
                             '--dataset', str(tmp_path / 'data.npz'), '--beat', str(beat), '--normalise',
                             '--silence-gate', '15',
                             '--json', str(out)], capture_output=True, text=True, timeout=900)
    assert result.returncode == 0, result.stderr[-3000:]
    rows = json.loads(out.read_text())['rows']
    speech = {(r['input'], r['speech']) for r in rows}
    for inputs in ('as spoken', 'speaker-normalised', 'silence gate 15 dB'):
        assert {(inputs, s) for s in ('in-domain', 'unseen voices', 'human (BEAT)',
                                      'human, pauses silent')} <= speech
    assert {('truth', 'in-domain'), ('motion capture', 'human (BEAT)')} <= speech
    for r in rows:
        assert r['hand_speed_cm_s'] > 0 and 0 <= r['gesturing_share'] <= 1
    assert 'ratios to in-domain' in result.stdout and 'silent frames (energy feature 0' in result.stdout
    assert 'human: its aligned pauses are' in result.stdout
