"""matplotlib for figures and videos written to files: the backend chosen in one place, ffmpeg."""

from __future__ import annotations

import shutil
import subprocess
from contextlib import contextmanager
from pathlib import Path


def pyplot():
    """matplotlib.pyplot on the Agg backend, imported on first use (the runtime has no matplotlib)."""
    import matplotlib

    matplotlib.use('Agg')
    import matplotlib.pyplot as plt

    return plt


@contextmanager
def ffmpeg_video(path: str | Path, fig, fps: float, wav: str | Path | None = None, options=()):
    """An H.264 MP4 at `path` made of `fig`'s frames: yields add_frame(), which appends its canvas.

    `wav` is muxed in as AAC; `options`: more of ffmpeg's output options. The figure is closed at
    the end; a failed ffmpeg raises RuntimeError.
    """
    import numpy as np

    ffmpeg = shutil.which('ffmpeg')
    if ffmpeg is None:
        raise RuntimeError('ffmpeg not found: install it (sudo apt-get install ffmpeg) or run make demo')
    width, height = fig.canvas.get_width_height()
    cmd = [ffmpeg, '-y', '-loglevel', 'error', '-f', 'rawvideo', '-pix_fmt', 'rgba',
           '-s', f'{width}x{height}', '-r', f'{fps:g}', '-i', '-']
    if wav:
        cmd += ['-i', str(wav), '-c:a', 'aac']
    cmd += [*options, '-c:v', 'libx264', '-pix_fmt', 'yuv420p', str(path)]
    proc = subprocess.Popen(cmd, stdin=subprocess.PIPE)
    try:
        yield lambda: proc.stdin.write(np.asarray(fig.canvas.buffer_rgba()).tobytes())
    finally:
        proc.stdin.close()
        code = proc.wait()
        pyplot().close(fig)
    if code != 0:
        raise RuntimeError(f'ffmpeg failed with exit code {code} writing {path}')
