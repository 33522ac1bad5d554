"""Objective metrics of the field (definitions in docs/evaluation.md).

KDE log-likelihood (the paper's Table 3), velocity histograms with Hellinger distances (Fig. 2),
average pairwise distance (diversity), beat consistency, jerk.
"""

from __future__ import annotations

from dataclasses import dataclass, field

import numpy as np
import scipy.signal
import scipy.stats
from sklearn.model_selection import GridSearchCV
from sklearn.neighbors import KernelDensity

from cospeech_ros.motion.skeleton import JOINT_NAMES, as_joints
from cospeech_ros.timebase import FRAME_RATE

BANDWIDTHS = np.logspace(-1, 1, 20)
# Table 3 again with one bandwidth for every row (cm): the cross-validated bandwidth differs from
# row to row, and a switch of it can move a score more than the motion does; one common
# bandwidth per column compares the motions under the same estimator, at several scales.
SENSITIVITY_BANDWIDTHS = (0.1, 0.3, 1.0, 3.0)


def fixed_bandwidth_key(bandwidth: float) -> str:
    """The key of a Table 3 row's score at one common bandwidth (cm)."""
    return f'log_likelihood_at_{bandwidth:g}cm'


JOINT_GROUPS = {
    'all joints': list(range(len(JOINT_NAMES))),
    'shoulders': [JOINT_NAMES.index('LeftArm'), JOINT_NAMES.index('RightArm')],
    'elbows': [JOINT_NAMES.index('LeftForeArm'), JOINT_NAMES.index('RightForeArm')],
    'hands': [JOINT_NAMES.index('LeftHand'), JOINT_NAMES.index('RightHand')],
}


@dataclass(frozen=True)
class KdeScore:
    mean: float          # mean log-likelihood per real frame
    standard_error: float  # std of the per-frame scores / sqrt(number of test sequences)
    bandwidth: float
    per_frame: np.ndarray = field(repr=False, compare=False)   # every scored frame's


def kde_log_likelihood(fit_frames: np.ndarray, score_frames: np.ndarray, sequences: int,
                       bandwidth: float | None = None) -> KdeScore:
    """KDE log-likelihood of `score_frames` under a density fitted on `fit_frames`.

    Gaussian kernel, bandwidth by 3-fold CV over logspace(-1, 1, 20) on the frames in their
    order: the authors' calculate_kde.py. Its folds are contiguous blocks of whole takes, so a
    bandwidth is judged on motion it has not seen; shuffled, every frame's neighbours 50 ms away
    sit in the other folds and the search picks the narrowest kernel. A given `bandwidth` skips
    the search (to compare two outputs under the same estimator).
    """
    if bandwidth is None:
        grid = GridSearchCV(KernelDensity(), {'bandwidth': BANDWIDTHS}, cv=3)
        grid.fit(fit_frames)
        kde = grid.best_estimator_
    else:
        kde = KernelDensity(bandwidth=bandwidth).fit(fit_frames)
    scores = kde.score_samples(score_frames)
    return KdeScore(float(np.mean(scores)), float(np.std(scores) / np.sqrt(sequences)),
                    float(kde.bandwidth), scores)


def paired_difference(a: np.ndarray, b: np.ndarray, lengths: list[int], seed: int = 0,
                      confidence: float = 0.95) -> tuple[float, float, float]:
    """Mean per-frame score of A minus B on the same frames, and a bootstrap interval.

    `lengths` cuts the frames into their test sequences, which are resampled whole: frames of
    one take are far from independent, so a per-frame interval would be much too narrow.
    Returns (difference, low, high); the interval is NaN for a single sequence.
    """
    if len(a) != len(b) or len(a) != sum(lengths):
        raise ValueError(f'scores of {len(a)} and {len(b)} frames for sequences of '
                         f'{sum(lengths)} frames')
    sums = np.array([d.sum() for d in np.split(a - b, np.cumsum(lengths)[:-1])])
    frames = np.asarray(lengths, dtype=float)
    difference = float(sums.sum() / frames.sum())
    if len(sums) < 2:
        return difference, float('nan'), float('nan')
    interval = scipy.stats.bootstrap(
        (sums, frames), lambda s, n: s.sum() / n.sum(), paired=True, vectorized=False,
        confidence_level=confidence, n_resamples=2000, random_state=seed).confidence_interval
    return difference, float(interval.low), float(interval.high)


def joint_speeds(poses: np.ndarray) -> np.ndarray:
    """(T, 33) cm -> (T-1, 11) speed of every joint in cm/s."""
    joints = as_joints(poses)
    return np.linalg.norm(np.diff(joints, axis=0), axis=-1) * FRAME_RATE


def group_speeds(sequences: list[np.ndarray], group: str) -> np.ndarray:
    """Per-frame speed of a joint group (mean over its joints), pooled over sequences."""
    idx = JOINT_GROUPS[group]
    return np.concatenate([joint_speeds(s)[:, idx].mean(axis=1) for s in sequences if len(s) > 1])


def hellinger(a: np.ndarray, b: np.ndarray, bins: np.ndarray) -> float:
    """Hellinger distance between the histograms of two samples on common bins (0 = same)."""
    p, _ = np.histogram(np.clip(a, bins[0], bins[-1]), bins)
    q, _ = np.histogram(np.clip(b, bins[0], bins[-1]), bins)
    p = p / max(p.sum(), 1)
    q = q / max(q.sum(), 1)
    return float(np.sqrt(max(0.0, 1.0 - np.sum(np.sqrt(p * q)))))


def average_pairwise_distance(samples: np.ndarray) -> float:
    """APD of K samples (K, T, 33) of the same speech, in cm.

    The mean over pairs of samples of the mean per-frame Euclidean distance of the 33-dim poses.
    """
    k = len(samples)
    if k < 2:
        return 0.0
    total, pairs = 0.0, 0
    for i in range(k):
        for j in range(i + 1, k):
            total += float(np.mean(np.linalg.norm(samples[i] - samples[j], axis=-1)))
            pairs += 1
    return total / pairs


def motion_beats(poses: np.ndarray, group: str = 'hands') -> np.ndarray:
    """Times (s) of local minima of the group's speed (moments of stillness between moves)."""
    speed = np.concatenate([[0.0], np.mean(joint_speeds(poses)[:, JOINT_GROUPS[group]], axis=1)])
    minima, _ = scipy.signal.find_peaks(-speed, prominence=max(1e-6, 0.1 * speed.std()))
    return minima / FRAME_RATE


def beat_consistency(audio_beats: np.ndarray, motion_beat_times: np.ndarray,
                     sigma: float = 0.1) -> float:
    """Mean over audio beats of exp(-min_m (a - m)^2 / (2 sigma^2))."""
    if not len(audio_beats):
        return float('nan')
    if not len(motion_beat_times):
        return 0.0
    d = np.min(np.abs(audio_beats[:, None] - motion_beat_times[None, :]), axis=1)
    return float(np.mean(np.exp(-(d**2) / (2 * sigma**2))))


def jerk(poses: np.ndarray) -> float:
    """Mean norm of the third difference of joint positions x fps^3 (cm/s^3)."""
    joints = as_joints(poses)
    if len(joints) < 4:
        return 0.0
    return float(np.mean(np.linalg.norm(np.diff(joints, 3, axis=0), axis=-1)) * FRAME_RATE**3)
