"""A figure of prosody tracks against time (cospeech-features --plot)."""

from __future__ import annotations

from pathlib import Path

import numpy as np

from cospeech_ros.features.prosody import FEATURE_NAMES, ProsodyFrames
from cospeech_ros.timebase import FRAME_PERIOD
from cospeech_ros_sim.plotting import pyplot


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
