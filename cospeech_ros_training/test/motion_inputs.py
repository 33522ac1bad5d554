"""The lab's test inputs: small BVH skeletons in the authors' naming and smooth motion for them."""

from __future__ import annotations

import numpy as np
from cospeech_ros_training.motion.bvh import BvhJoint
from scipy.spatial.transform import Rotation


def upper_body_joints(order: str = 'ZXY', six_channels: bool = True) -> list[BvhJoint]:
    """A small skeleton in the authors' naming (Spine1, Head End Site), cm, y up."""
    rot = tuple(f'{a}rotation' for a in order)
    pos = ('Xposition', 'Yposition', 'Zposition')
    spec = [('Hips', -1, (0, 60, 0)), ('Spine', 0, (0, 5, 0)), ('Spine1', 1, (0, 12, 0)),
            ('Neck', 2, (0, 12, -1)), ('Head', 3, (0, 8, 1)), ('Head/End', 4, (0, 7.5, 0)),
            ('LeftShoulder', 2, (-2.3, 10.5, 0.3)), ('LeftArm', 6, (-7.1, 0, 0)),
            ('LeftForeArm', 7, (-15.3, 0, 0)), ('LeftHand', 8, (-12, 0, 0)),
            ('LeftHand/End', 9, (-5, 0, 0)),
            ('RightShoulder', 2, (2.3, 10.5, 0.3)), ('RightArm', 11, (7.1, 0, 0)),
            ('RightForeArm', 12, (15.3, 0, 0)), ('RightHand', 13, (12, 0, 0)),
            ('RightHand/End', 14, (5, 0, 0))]
    joints, start = [], 0
    for name, parent, offset in spec:
        channels = () if name.endswith('/End') else (
            pos + rot if (six_channels or parent < 0) else rot)
        joints.append(BvhJoint(name, parent, np.array(offset, float), channels, start))
        start += len(channels)
    return joints


def smooth_motion(joints: list[BvhJoint], frames: int, fps: float, seed: int = 0,
                  order: str = 'ZXY') -> np.ndarray:
    """Smooth random rotations (degrees, in `order`) for every joint with channels."""
    rng = np.random.default_rng(seed)
    t = np.arange(frames) / fps
    cols = []
    for joint in joints:
        for channel in joint.channels:
            if channel.endswith('position'):
                cols.append(np.full(frames, rng.normal(0, 5)))
            else:
                freq, phase, amp = rng.uniform(0.2, 1.0), rng.uniform(0, 6.28), rng.uniform(5, 30)
                cols.append(amp * np.sin(2 * np.pi * freq * t + phase))
    motion = np.column_stack(cols)
    return motion


def same_rotations_in_order(motion: np.ndarray, joints_from, joints_to) -> np.ndarray:
    """Re-express every joint's rotation channels of `motion` in `joints_to`'s channel order."""
    out = np.zeros((len(motion), sum(len(j.channels) for j in joints_to)))
    for a, b in zip(joints_from, joints_to):
        rot_a = [i for i, c in enumerate(a.channels) if c.endswith('rotation')]
        rot_b = [i for i, c in enumerate(b.channels) if c.endswith('rotation')]
        if not rot_a:
            continue
        seq_a = ''.join(a.channels[i][0] for i in rot_a)
        seq_b = ''.join(b.channels[i][0] for i in rot_b)
        r = Rotation.from_euler(seq_a, motion[:, [a.channel_start + i for i in rot_a]], degrees=True)
        out[:, [b.channel_start + i for i in rot_b]] = r.as_euler(seq_b, degrees=True)
    return out
