"""features/silence_gate.py: which frames it silences, causally, and what it leaves alone."""

from __future__ import annotations

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from cospeech_ros.features.prosody import ENERGY, PITCH, intensity_db
from cospeech_ros.features.silence_gate import WINDOW_FRAMES, SilenceGate, silence_gated


def energy(db: float) -> float:
    return np.log(db) - 3.0            # the authors' energy feature


def recording(rng: np.random.Generator) -> np.ndarray:
    """Voiced speech at 70 dB, a pause at a 40 dB noise floor, an unvoiced consonant at 62 dB."""
    features = rng.uniform(0.5, 1.5, (200, 6))
    features[:, ENERGY] = energy(70.0)
    features[100:140, PITCH] = 0.0
    features[100:140, ENERGY] = energy(40.0)
    features[140:150, PITCH] = 0.0
    features[140:150, ENERGY] = energy(62.0)
    return features


def test_a_recordings_pauses_read_as_silence_and_its_speech_stays():
    features = recording(np.random.default_rng(1))
    gated = silence_gated(features, 15.0)
    np.testing.assert_array_equal(gated[100:140, ENERGY], 0.0)
    np.testing.assert_array_equal(gated[140:], features[140:])          # 8 dB under: speech
    np.testing.assert_array_equal(gated[:100], features[:100])
    np.testing.assert_array_equal(np.delete(gated, ENERGY, axis=1), np.delete(features, ENERGY, axis=1))
    np.testing.assert_array_equal(silence_gated(features, 35.0), features)  # the floor is 30 dB under
    np.testing.assert_array_equal(silence_gated(features, None), features)  # off


def test_nothing_is_gated_before_the_first_voiced_frame_or_without_voice():
    features = recording(np.random.default_rng(2))
    np.testing.assert_array_equal(silence_gated(features[100:140], 15.0), features[100:140])
    quiet_start = np.concatenate([features[100:110], features])
    np.testing.assert_array_equal(silence_gated(quiet_start, 15.0)[:10], features[100:110])


def test_voiced_frames_are_never_gated_and_the_level_follows_a_gain_change():
    loud = np.tile([energy(80.0), 0, 0, 1.0, 0, 0], (WINDOW_FRAMES, 1))
    soft = np.tile([energy(60.0), 0, 0, 1.0, 0, 0], (WINDOW_FRAMES, 1))
    pause = np.tile([energy(45.0), 0, 0, 0.0, 0, 0], (5, 1))
    gate = SilenceGate(10.0)
    np.testing.assert_array_equal(gate.apply(loud), loud)
    np.testing.assert_array_equal(gate.apply(soft), soft)      # 20 dB quieter, still speech
    assert gate.voiced_median_db == pytest.approx(60.0)        # the loud minute left the window
    np.testing.assert_array_equal(gate.apply(pause)[:, ENERGY], 0.0)


@settings(max_examples=40, deadline=None)
@given(cuts=st.lists(st.integers(0, 200), max_size=6), seed=st.integers(0, 2**16),
       below=st.floats(1.0, 40.0))
def test_in_pieces_it_gates_exactly_as_at_once(cuts, seed, below):
    rng = np.random.default_rng(seed)
    features = recording(rng)
    features[:, ENERGY] = energy(rng.uniform(25.0, 80.0, len(features)))
    features[rng.random(len(features)) < 0.3, PITCH] = 0.0
    gate = SilenceGate(below)
    pieces = np.split(features, sorted(cuts))
    np.testing.assert_array_equal(np.concatenate([gate.apply(p) for p in pieces]),
                                  silence_gated(features, below))


def test_the_median_is_the_voiced_frames_so_far():
    rng = np.random.default_rng(3)
    features = recording(rng)
    features[:, ENERGY] = energy(rng.uniform(50.0, 80.0, len(features)))
    gate = SilenceGate(10.0)
    gate.apply(features[:77])
    voiced = features[:77, PITCH] > 0
    assert gate.voiced_median_db == pytest.approx(np.median(intensity_db(features[:77])[voiced]))


@pytest.mark.parametrize('below', [0.0, -3.0, float('nan'), float('inf')])
def test_a_gate_level_that_cannot_work_is_refused(below):
    with pytest.raises(ValueError, match='silence gate'):
        SilenceGate(below)
