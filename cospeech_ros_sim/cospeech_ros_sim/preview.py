"""Stick-figure preview video of generated poses, with the speech muxed in (ffmpeg)."""

from __future__ import annotations

from pathlib import Path

import numpy as np

from cospeech_ros.motion.skeleton import BONES, HIPS_POSITION_CM, as_joints
from cospeech_ros.timebase import FRAME_RATE
from cospeech_ros_sim.plotting import ffmpeg_video, pyplot


def draw_skeleton(ax, frame: np.ndarray, view: str = 'front', color='tab:blue', lw=2.0,
                  offset: float = 0.0):
    """Draw one (11, 3) cm pose on a matplotlib axis, front (mirror) or side view."""
    xi, sign = (0, -1.0) if view == 'front' else (2, -1.0)
    for a, b in BONES:
        ax.plot([offset + sign * frame[a, xi], offset + sign * frame[b, xi]],
                [frame[a, 1], frame[b, 1]], '-', color=color, lw=lw)
    ax.plot(offset + sign * frame[:, xi], frame[:, 1], 'o', color='tab:red', ms=lw + 1)


def render_preview(poses: np.ndarray, out: str | Path, wav: str | Path | None = None,
                   fps: float = FRAME_RATE, title: str = '', size_px: int = 480,
                   progress: bool = True) -> Path:
    """Front and side views of (T, 33) cm poses -> MP4 (H.264, audio AAC when wav is given)."""
    plt = pyplot()
    from tqdm import tqdm

    joints = as_joints(poses)
    out = Path(out)
    dpi = 100
    fig, axes = plt.subplots(1, 2, figsize=(2 * size_px / dpi, size_px / dpi), dpi=dpi)
    views = (('front', 0, 1, -1.0), ('side', 2, 1, -1.0))   # (name, x axis, y axis, x sign)
    lines, points = [], []
    lo = joints.reshape(-1, 3).min(0) - 10
    hi = joints.reshape(-1, 3).max(0) + 10
    for ax, (name, xi, yi, sign) in zip(axes, views):
        ax.set_title(f'{title} {name}'.strip())
        ax.set_aspect('equal')
        xs = sorted([sign * lo[xi], sign * hi[xi]])
        ax.set_xlim(*xs)
        ax.set_ylim(HIPS_POSITION_CM[1] - 10, hi[yi])
        ax.axis('off')
        lines.append([ax.plot([], [], '-', lw=3, color='tab:blue')[0] for _ in BONES])
        points.append(ax.plot([], [], 'o', ms=5, color='tab:red')[0])
    fig.tight_layout()
    options = (['-shortest'] if wav else []) + ['-vf', 'pad=ceil(iw/2)*2:ceil(ih/2)*2']
    with ffmpeg_video(out, fig, fps, wav, options) as add_frame:
        for frame in tqdm(joints, desc='preview', unit='frame', disable=not progress):
            for (_, xi, yi, sign), bone_lines, pts in zip(views, lines, points):
                for (a, b), line in zip(BONES, bone_lines):
                    line.set_data([sign * frame[a, xi], sign * frame[b, xi]],
                                  [frame[a, yi], frame[b, yi]])
                pts.set_data(sign * frame[:, xi], frame[:, yi])
            fig.canvas.draw()
            add_frame()
    return out
