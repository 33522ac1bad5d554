"""How lively a motion is, on any skeleton: hand speed, hand-height range, gesturing share.

Measured the same way on generated motion, on the benchmark's truth and on human motion capture,
so a model's liveliness on speech it was not trained on (other voices, a human) can be set beside
its liveliness on its own test speech and beside the people's. Every figure is over both hands
and needs no rest pose: a hand's resting level is the 10th percentile of its height in the take.

`speaker_normalised` is an input lever for voices outside the training set: the utterance's
pitch and energy features shifted (in their log domain, unvoiced frames left at 0) so that their
medians over voiced frames equal the training speech's. The derivatives do not change.

The silence gate (cospeech_ros.features.silence_gate, which the nodes and cospeech-generate
offer) is one for recordings with a noise floor: the benchmark's synthetic speech is digitally
silent between phrases (energy feature 0, under 20 dB), a microphone's never is (a person's
pauses sit some 30 dB under the speech, still above 20 dB).
"""

from __future__ import annotations

import numpy as np

from cospeech_ros.features.prosody import ENERGY, PITCH
from cospeech_ros.motion.skeleton import as_joints
from cospeech_ros.timebase import FRAME_RATE
from cospeech_ros_training.evaluation.known_answer import HANDS as HAND_BY_SIDE
from cospeech_ros_training.evaluation.known_answer import RAISED_ABOVE_REST_CM

HANDS = list(HAND_BY_SIDE.values())


def liveliness(poses: np.ndarray) -> dict[str, float]:
    """The three figures of (T, 33) cm poses at 20 fps.

    Mean hand speed (cm/s), hand-height range (cm, 5th to 95th percentile, the wider hand),
    gesturing share (the frames with a hand 8 cm or more above its resting level).
    """
    hands = as_joints(np.asarray(poses, dtype=float))[:, HANDS]          # (T, 2, 3)
    speed = np.linalg.norm(np.diff(hands, axis=0), axis=-1) * FRAME_RATE
    height = hands[:, :, 1]
    rest = np.percentile(height, 10, axis=0)
    low, high = np.percentile(height, [5, 95], axis=0)
    return {'hand_speed_cm_s': float(speed.mean()) if len(speed) else 0.0,
            'hand_height_range_cm': float((high - low).max()),
            'gesturing_share': float(np.mean(np.any(height >= rest + RAISED_ABOVE_REST_CM, axis=1)))}


def mean_liveliness(takes: list[np.ndarray]) -> dict[str, float]:
    """The frame-weighted mean of each figure over takes."""
    weights = np.array([len(t) for t in takes], dtype=float)
    figures = [liveliness(t) for t in takes]
    return {k: float(np.average([f[k] for f in figures], weights=weights)) for k in figures[0]}


def voiced_medians(features: list[np.ndarray]) -> tuple[float, float]:
    """(pitch, energy) feature medians over the voiced frames (pitch > 0) of `features`."""
    rows = np.concatenate(features)
    voiced = rows[:, PITCH] > 0
    return float(np.median(rows[voiced, PITCH])), float(np.median(rows[voiced, ENERGY]))


def speaker_normalised(features: np.ndarray, target: tuple[float, float]) -> np.ndarray:
    """`features` (T, 6) with voiced pitch and energy shifted to the `target` medians."""
    out = np.array(features, dtype=float)
    voiced = out[:, PITCH] > 0
    if not voiced.any():
        return out
    pitch, energy = voiced_medians([out])
    out[voiced, PITCH] = np.maximum(out[voiced, PITCH] + target[0] - pitch, 0.0)
    out[:, ENERGY] = np.maximum(out[:, ENERGY] + target[1] - energy, 0.0)
    return out
