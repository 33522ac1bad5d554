"""What the noise, f0 and intensity do to the motion (the paper's Figs. 6, 8 and 9).

Probe inputs are 5 s tones with a syllable-like 2 Hz envelope (so that intensity has peaks to
beat on): a fixed f0 at varying loudness, or a fixed loudness at varying f0.
"""

from __future__ import annotations

from pathlib import Path

import numpy as np
from cospeech_ros_sim.plotting import pyplot
from cospeech_ros_sim.preview import draw_skeleton

from cospeech_ros.features.audio import Audio
from cospeech_ros.features.prosody import extract_prosody
from cospeech_ros.model.bundle import ModelBundle
from cospeech_ros.model.generate import generate_poses
from cospeech_ros.motion.skeleton import JOINT_NAMES, as_joints

F0_LEVELS_HZ = (100, 150, 200, 250)
INTENSITY_LEVELS_DB = (40, 60, 75, 90)
THUMBNAIL_FRAMES = (1, 15, 30, 45, 60, 75, 90, 105)   # as the paper's figures
_HANDS = [JOINT_NAMES.index('LeftHand'), JOINT_NAMES.index('RightHand')]


def tone(f0: float, db: float, seconds: float = 5.0, rate: int = 16000) -> Audio:
    """A tone whose envelope peaks at `db` (Praat's dB re 20 uPa, samples read as pascals)."""
    t = np.arange(int(seconds * rate)) / rate
    amplitude = min(1.0, np.sqrt(2) * 2e-5 * 10 ** (db / 20))
    envelope = 0.5 * (1 - np.cos(2 * np.pi * 2.0 * t))
    return Audio(amplitude * envelope * np.sin(2 * np.pi * f0 * t), rate)


def hand_height_and_size(poses: np.ndarray) -> tuple[float, float]:
    """Mean height of the higher hand (cm) and motion size: the hands' positional spread (cm)."""
    hands = as_joints(poses)[:, _HANDS]
    height = float(np.mean(hands[..., 1].max(axis=1)))
    size = float(np.mean(np.linalg.norm(hands.std(axis=0), axis=-1)))
    return height, size


def probe(bundle: ModelBundle, kind: str, seeds: int = 10, chunk_frames: int | None = 40) -> dict:
    """Height and size against f0 (kind='f0', at 70 dB) or intensity (kind='intensity', 150 Hz)."""
    levels = F0_LEVELS_HZ if kind == 'f0' else INTENSITY_LEVELS_DB
    out = {'levels': list(levels), 'height': [], 'size': [], 'example': []}
    for level in levels:
        audio = tone(level, 70.0) if kind == 'f0' else tone(150.0, level)
        features = extract_prosody(audio).features
        runs = [generate_poses(bundle, features, seed, chunk_frames, None) for seed in range(seeds)]
        hs = np.array([hand_height_and_size(p) for p in runs])
        out['height'].append((float(hs[:, 0].mean()), float(hs[:, 0].std())))
        out['size'].append((float(hs[:, 1].mean()), float(hs[:, 1].std())))
        out['example'].append(runs[0])
    return out


def plot_probe(result: dict, kind: str, out: str | Path, title: str) -> Path:
    plt = pyplot()

    unit = 'Hz' if kind == 'f0' else 'dB'
    fig = plt.figure(figsize=(12, 7), dpi=90)
    grid = fig.add_gridspec(len(result['levels']) + 1, 2, height_ratios=[2.2] + [1] * len(result['levels']))
    for col, key in enumerate(('height', 'size')):
        ax = fig.add_subplot(grid[0, col])
        mean, std = np.array(result[key]).T
        ax.errorbar(result['levels'], mean, yerr=std, marker='o', capsize=4)
        ax.set_xlabel(f'{"f0" if kind == "f0" else "intensity"} ({unit})')
        ax.set_ylabel('hand height (cm)' if key == 'height' else 'motion size (cm)')
        ax.grid(alpha=0.3)
    for row, (level, poses) in enumerate(zip(result['levels'], result['example']), start=1):
        ax = fig.add_subplot(grid[row, :])
        joints = as_joints(poses)
        for k, frame in enumerate(THUMBNAIL_FRAMES):
            if frame < len(joints):
                draw_skeleton(ax, joints[frame], offset=70.0 * k, lw=1.2)
        ax.set_ylabel(f'{level} {unit}', rotation=0, ha='right', va='center')
        ax.set_xticks([])
        ax.set_yticks([])
        ax.set_aspect('equal')
    fig.suptitle(title)
    fig.tight_layout()
    fig.savefig(out)
    plt.close(fig)
    return Path(out)


def plot_noise_effect(bundle: ModelBundle, features: np.ndarray, out: str | Path, title: str,
                      vectors: int = 5) -> Path:
    """The same utterance with `vectors` replicated noise vectors (the paper's Fig. 6)."""
    plt = pyplot()

    step = max(1, len(features) // 8)
    frames = list(range(0, len(features), step))[:8]
    fig, axes = plt.subplots(vectors, 1, figsize=(12, 1.6 * vectors), dpi=90)
    for row, ax in enumerate(np.atleast_1d(axes)):
        joints = as_joints(generate_poses(bundle, features, seed=row, chunk_frames=None, pause_frames=None))
        for k, frame in enumerate(frames):
            draw_skeleton(ax, joints[frame], offset=70.0 * k, lw=1.2)
        ax.set_ylabel(f'noise {row + 1}', rotation=0, ha='right', va='center')
        ax.set_xticks([])
        ax.set_yticks([])
        ax.set_aspect('equal')
    axes[-1].set_xlabel('time (frames ' + ', '.join(str(f) for f in frames) + ')')
    fig.suptitle(title)
    fig.tight_layout()
    fig.savefig(out)
    plt.close(fig)
    return Path(out)
