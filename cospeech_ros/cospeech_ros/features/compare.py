"""How closely two prosody tracks agree (streaming vs offline), and a plot to look at them."""

from __future__ import annotations

from pathlib import Path

import numpy as np

from cospeech_ros.features.prosody import FEATURE_NAMES, ProsodyFrames
from cospeech_ros.plotting import pyplot
from cospeech_ros.timebase import FRAME_PERIOD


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


def plot_prosody(out: str | Path, frames: ProsodyFrames, reference: ProsodyFrames | None = None,
                 title: str = '', labels: tuple[str, str] = ('streaming', 'offline')) -> Path:
    """f0, intensity and the six features against time; `reference` drawn underneath."""
    plt = pyplot()

    t = (np.arange(len(frames)) + 0.5) * FRAME_PERIOD
    fig, axes = plt.subplots(4, 2, figsize=(12, 9), dpi=90, sharex=True)
    panels = [('f0 (Hz, 0 = unvoiced)', lambda f: f.f0), ('intensity (dB)', lambda f: f.intensity)]
    panels += [(name, lambda f, i=i: f.features[:, i]) for i, name in enumerate(FEATURE_NAMES)]
    for ax, (name, get) in zip(axes.T.reshape(-1), panels):
        if reference is not None:
            ax.plot(t, get(reference), color='0.6', lw=3, label=labels[1])
        ax.plot(t, get(frames), color='tab:blue', lw=1, label=labels[0] if reference is not None
                else None)
        ax.set_title(name, fontsize=9)
        ax.grid(alpha=0.3)
    axes[0, 0].legend(fontsize=8) if reference is not None else None
    for ax in axes[-1]:
        ax.set_xlabel('time (s)')
    fig.suptitle(title)
    fig.tight_layout()
    out = Path(out)
    fig.savefig(out)
    plt.close(fig)
    return out
