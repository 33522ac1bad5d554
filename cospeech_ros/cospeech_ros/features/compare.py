"""How closely two prosody tracks agree (streaming vs offline); cospeech_ros_sim.prosody_plot draws them."""

from __future__ import annotations

import numpy as np

from cospeech_ros.features.prosody import FEATURE_NAMES, ProsodyFrames


def column_errors(stream: ProsodyFrames, offline: ProsodyFrames) -> dict[str, dict[str, float]]:
    """Per model input, frame by frame: |stream - offline| relative to the column's scale.

    Mean and 95th percentile of the error over the offline column's standard deviation on this
    recording, and the two columns' correlation.
    """
    out = {}
    for k, name in enumerate(FEATURE_NAMES):
        a, b = stream.features[:, k], offline.features[:, k]
        scale = float(b.std()) or 1.0
        error = np.abs(a - b) / scale
        out[name] = {'mae_rel': float(error.mean()), 'p95_rel': float(np.percentile(error, 95)),
                     'corr': float(np.corrcoef(a, b)[0, 1]) if a.std() and b.std() else float(np.all(a == b))}
    return out


def agreement(stream: ProsodyFrames, offline: ProsodyFrames) -> dict:
    """Voicing agreement, f0 error (semitones) on frames voiced in both, intensity/energy error."""
    if len(stream) != len(offline):
        raise ValueError(f'{len(stream)} vs {len(offline)} frames: not the same audio')
    both = (stream.f0 > 0) & (offline.f0 > 0)
    semitones = np.abs(12 * np.log2(stream.f0[both] / offline.f0[both]))
    intensity_error = np.abs(stream.intensity - offline.intensity)
    return {
        'frames': len(stream),
        'voicing': float(np.mean(stream.voiced == offline.voiced)) if len(stream) else 1.0,
        'f0_within_1st': float(np.mean(semitones < 1.0)) if both.any() else 1.0,
        'f0_median_st': float(np.median(semitones)) if both.any() else 0.0,
        'intensity_mae_db': float(intensity_error.mean()) if len(stream) else 0.0,
        'intensity_p95_db': float(np.percentile(intensity_error, 95)) if len(stream) else 0.0,
        'energy_mae': float(np.mean(np.abs(stream.features[:, 0] - offline.features[:, 0])))
        if len(stream) else 0.0,
    }

