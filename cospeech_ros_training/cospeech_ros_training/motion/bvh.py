"""BVH reading and vectorised forward kinematics.

Written here rather than taken from a library: the maintained BVH packages on PyPI either do FK
frame by frame in Python, or assume one channel order, or drop End Sites; this reader keeps
any channel order per joint, 3- or 6-channel joints, End Sites and any frame time, checks the
header against the data, and does FK for all frames at once (one numpy step per joint).
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field
from fractions import Fraction
from pathlib import Path

import numpy as np
import scipy.signal
from scipy.spatial.transform import Rotation

from cospeech_ros.timebase import FRAME_RATE

_ROTATION_CHANNELS = {'Xrotation': 'X', 'Yrotation': 'Y', 'Zrotation': 'Z'}
_POSITION_CHANNELS = ('Xposition', 'Yposition', 'Zposition')


class BvhError(ValueError):
    """A BVH file that cannot be used; the message names the file and the problem."""


@dataclass(frozen=True)
class BvhJoint:
    name: str               # End Sites are named '<parent>/End'
    parent: int             # index into Bvh.joints, -1 for the root
    offset: np.ndarray      # (3,)
    channels: tuple[str, ...]
    channel_start: int      # first column of this joint in Bvh.motion

    @property
    def is_end_site(self) -> bool:
        return not self.channels and self.name.endswith('/End')


@dataclass
class Bvh:
    joints: list[BvhJoint]
    motion: np.ndarray      # (frames, channels) as in the file
    frame_time: float       # seconds per row actually used (the header's unless overridden)
    header_frame_time: float
    header_frames: int
    path: str = ''
    warnings: list[str] = field(default_factory=list)

    @property
    def fps(self) -> float:
        return 1.0 / self.frame_time

    @property
    def header_consistent(self) -> bool:
        return self.header_frames == len(self.motion)

    def index(self, name: str) -> int:
        for i, joint in enumerate(self.joints):
            if joint.name == name:
                return i
        raise KeyError(name)

    @property
    def names(self) -> list[str]:
        return [j.name for j in self.joints]


def read_bvh(path: str | Path, fps: float | None = None) -> Bvh:
    """Parse a BVH file. `fps` overrides the header's frame time (e.g. a wrong header)."""
    path = Path(path)
    try:
        tokens = path.read_text(errors='replace').split()
    except OSError as err:
        raise BvhError(f'{path}: cannot read ({err})') from err
    try:
        bvh = _parse(tokens, str(path))
    except (IndexError, ValueError) as err:
        if isinstance(err, BvhError):
            raise
        raise BvhError(f'{path}: malformed BVH ({err})') from err
    rows = len(bvh.motion)
    if not bvh.header_consistent:
        declared = bvh.header_frames * bvh.header_frame_time
        suggestion = rows / declared if declared > 0 else float('nan')
        bvh.warnings.append(
            f'{path}: header declares {bvh.header_frames} frames at '
            f'{1 / bvh.header_frame_time:.4g} fps ({declared:.2f} s) but the file holds {rows} '
            f'rows; if they span the same take, the true rate is about {suggestion:.3g} fps: '
            f'give it explicitly (fps in the manifest, or --fps)')
    if fps is not None:
        if not fps > 0:
            raise BvhError(f'{path}: fps must be > 0, got {fps}')
        bvh.frame_time = 1.0 / fps
    return bvh


def _parse(tokens: list[str], path: str) -> Bvh:
    if not tokens or tokens[0] != 'HIERARCHY':
        raise BvhError(f'{path}: not a BVH file (no HIERARCHY)')
    joints: list[BvhJoint] = []
    stack: list[int] = []
    pos, n_channels = 1, 0
    pending: tuple[str, int] | None = None
    while tokens[pos] != 'MOTION':
        tok = tokens[pos]
        if tok in ('ROOT', 'JOINT'):
            pending = (tokens[pos + 1], stack[-1] if stack else -1)
            pos += 2
        elif tok == 'End':
            pending = (joints[stack[-1]].name + '/End', stack[-1])
            pos += 2
        elif tok == '{':
            if pending is None:
                raise BvhError(f'{path}: unexpected "{{" at token {pos}')
            name, parent = pending
            offset = np.zeros(3)
            channels: tuple[str, ...] = ()
            pos += 1
            if tokens[pos] == 'OFFSET':
                offset = np.array([float(t) for t in tokens[pos + 1:pos + 4]])
                pos += 4
            if tokens[pos] == 'CHANNELS':
                count = int(tokens[pos + 1])
                channels = tuple(tokens[pos + 2:pos + 2 + count])
                unknown = set(channels) - set(_ROTATION_CHANNELS) - set(_POSITION_CHANNELS)
                if unknown:
                    raise BvhError(f'{path}: joint {name}: unknown channels {sorted(unknown)}')
                pos += 2 + count
            joints.append(BvhJoint(name, parent, offset, channels, n_channels))
            n_channels += len(channels)
            stack.append(len(joints) - 1)
            pending = None
        elif tok == '}':
            stack.pop()
            pos += 1
        else:
            raise BvhError(f'{path}: unexpected token {tok!r} in HIERARCHY')
    if stack:
        raise BvhError(f'{path}: unbalanced braces in HIERARCHY')
    if tokens[pos + 1] != 'Frames:' or tokens[pos + 3:pos + 5] != ['Frame', 'Time:']:
        raise BvhError(f'{path}: expected "Frames:" and "Frame Time:" after MOTION')
    header_frames = int(tokens[pos + 2])
    frame_time = float(tokens[pos + 5])
    if not frame_time > 0:
        raise BvhError(f'{path}: Frame Time must be > 0, got {frame_time}')
    values = np.array(tokens[pos + 6:], dtype=np.float64)
    if n_channels == 0 or len(values) % n_channels:
        raise BvhError(f'{path}: {len(values)} motion values is not a whole number of frames of '
                       f'{n_channels} channels (truncated file?)')
    motion = values.reshape(-1, n_channels)
    if not np.all(np.isfinite(motion)):
        raise BvhError(f'{path}: motion contains NaN or Inf')
    return Bvh(joints, motion, frame_time, frame_time, header_frames, path)


def local_quaternions(bvh: Bvh) -> np.ndarray:
    """(frames, joints, 4) rotation of each joint in its parent's frame (x, y, z, w)."""
    n = len(bvh.motion)
    out = np.zeros((n, len(bvh.joints), 4))
    out[..., 3] = 1.0
    for j, joint in enumerate(bvh.joints):
        cols = [i for i, c in enumerate(joint.channels) if c in _ROTATION_CHANNELS]
        if not cols:
            continue
        axes = ''.join(_ROTATION_CHANNELS[joint.channels[i]] for i in cols)
        angles = bvh.motion[:, [joint.channel_start + i for i in cols]]
        # Upper-case axes = intrinsic rotations: R = R_first * R_second * R_third, the BVH rule.
        out[:, j] = Rotation.from_euler(axes, angles, degrees=True).as_quat()
    return out


def resample_quaternions(quats: np.ndarray, fps: float, target_fps: float = FRAME_RATE) -> np.ndarray:
    """Anti-aliased resampling of (frames, joints, 4) rotations along time.

    Rotations, not positions, are resampled so that bone lengths stay exact: each joint's
    quaternion track is made sign-continuous, low-pass resampled, and renormalised.
    """
    q = quats.copy()
    flips = np.sign(np.sum(q[1:] * q[:-1], axis=-1))
    flips[flips == 0] = 1
    q[1:] *= np.cumprod(flips, axis=0)[..., None]
    q = resample(q, fps, target_fps)
    return q / np.linalg.norm(q, axis=-1, keepdims=True)


def forward_kinematics(bvh: Bvh, root_position=(0.0, 60.0, 0.0),
                       quaternions: np.ndarray | None = None) -> np.ndarray:
    """(frames, joints, 3) global joint positions, rotation only.

    As the authors' FK: position channels are discarded (bone vectors are the OFFSETs), the root
    is held at `root_position` and its rotation is applied to everything below it.
    `quaternions` (frames, joints, 4) replaces the file's rotations (e.g. resampled ones).
    """
    quats = local_quaternions(bvh) if quaternions is None else quaternions
    n, count = quats.shape[:2]
    rotations = Rotation.from_quat(quats.reshape(-1, 4)).as_matrix().reshape(n, count, 3, 3)
    positions = np.zeros((n, count, 3))
    global_rot = np.zeros_like(rotations)
    for j, joint in enumerate(bvh.joints):
        if joint.parent < 0:
            positions[:, j] = root_position
            global_rot[:, j] = rotations[:, j]
        else:
            parent_rot = global_rot[:, joint.parent]
            positions[:, j] = positions[:, joint.parent] + parent_rot @ joint.offset
            global_rot[:, j] = parent_rot @ rotations[:, j]
    return positions


def authors_frame_rule(frames: np.ndarray, header_frame_time: float) -> np.ndarray | None:
    """The authors' 20 fps rule: at 24 fps drop frames 0, 6, 12, ...; at 100 fps keep every 5th.

    Returns None for any other frame time (the rule does not apply).
    """
    if math.isclose(header_frame_time, 0.0416667, abs_tol=5e-8):
        return np.delete(frames, np.s_[::6], axis=0)
    if math.isclose(header_frame_time, 0.01, abs_tol=5e-8):
        return frames[::5]
    return None


def resample(frames: np.ndarray, fps: float, target_fps: float = FRAME_RATE) -> np.ndarray:
    """Polyphase resampling along axis 0 with an anti-aliasing filter (line-padded edges)."""
    ratio = Fraction(target_fps / fps).limit_denominator(1000)
    if ratio == 1:
        return frames.copy()
    if len(frames) < 2:
        raise BvhError(f'cannot resample {len(frames)} frame(s) from {fps:g} fps')
    out = scipy.signal.resample_poly(frames, ratio.numerator, ratio.denominator, axis=0,
                                     padtype='line')
    expected = math.ceil(len(frames) * ratio)
    return out[:expected]


def write_bvh(path: str | Path, joints: list[BvhJoint], motion: np.ndarray,
              frame_time: float) -> None:
    """Write joints (parents before children, End Sites as '<parent>/End') and motion rows."""
    motion = np.asarray(motion, dtype=np.float64)
    width = sum(len(j.channels) for j in joints)
    if motion.ndim != 2 or motion.shape[1] != width:
        raise BvhError(f'motion must be (frames, {width}), got {motion.shape}')
    children: dict[int, list[int]] = {}
    for i, joint in enumerate(joints):
        children.setdefault(joint.parent, []).append(i)
    lines = ['HIERARCHY']

    def emit(i: int, depth: int) -> None:
        joint, pad = joints[i], '\t' * depth
        if joint.is_end_site:
            lines.append(f'{pad}End Site')
        else:
            lines.append(f'{pad}{"ROOT" if joint.parent < 0 else "JOINT"} {joint.name}')
        lines.append(pad + '{')
        lines.append(f'{pad}\tOFFSET ' + ' '.join(f'{v:.6f}' for v in joint.offset))
        if joint.channels:
            lines.append(f'{pad}\tCHANNELS {len(joint.channels)} ' + ' '.join(joint.channels))
        for child in children.get(i, []):
            emit(child, depth + 1)
        lines.append(pad + '}')

    for root in children.get(-1, []):
        emit(root, 0)
    lines += ['MOTION', f'Frames: {len(motion)}', f'Frame Time: {frame_time:.7f}']
    lines += [' '.join(f'{v:.6f}' for v in row) for row in motion]
    Path(path).write_text('\n'.join(lines) + '\n')
