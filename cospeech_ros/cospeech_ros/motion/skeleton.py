"""The authors' 11-joint upper-body skeleton (33 values per frame, cm).

Canonical frame (the authors' corpus): y up, the character faces -z, its left is -x; the hips
are fixed at (0, 60, 0) cm (root translation dropped, root rotation kept). For ROS the same
points are given in metres in a REP 103 torso frame at the hips: x forward, y left, z up.
"""

from __future__ import annotations

import numpy as np

JOINT_NAMES = (
    'Spine', 'Spine1', 'Neck', 'Head', 'HeadEnd',
    'LeftArm', 'LeftForeArm', 'LeftHand',
    'RightArm', 'RightForeArm', 'RightHand',
)
JOINT_COUNT = len(JOINT_NAMES)
POSE_SIZE = 3 * JOINT_COUNT
HIPS_POSITION_CM = np.array([0.0, 60.0, 0.0])

# Bones for drawing, as (parent, child) joint indices; the hips are not one of the 11 joints.
BONES = tuple((JOINT_NAMES.index(a), JOINT_NAMES.index(b)) for a, b in (
    ('Spine', 'Spine1'), ('Spine1', 'Neck'), ('Neck', 'Head'), ('Head', 'HeadEnd'),
    ('Spine1', 'LeftArm'), ('LeftArm', 'LeftForeArm'), ('LeftForeArm', 'LeftHand'),
    ('Spine1', 'RightArm'), ('RightArm', 'RightForeArm'), ('RightForeArm', 'RightHand'),
))

# canonical (x, y, z) -> REP 103 (forward, left, up): forward = -z, left = -x, up = y
_TO_REP103 = np.array([[0.0, 0.0, -1.0], [-1.0, 0.0, 0.0], [0.0, 1.0, 0.0]])


def as_joints(poses: np.ndarray) -> np.ndarray:
    """(T, 33) -> (T, 11, 3), checking the size."""
    poses = np.asarray(poses)
    if poses.shape[-1] != POSE_SIZE:
        raise ValueError(f'expected {POSE_SIZE} values per frame (11 joints x 3), '
                         f'got {poses.shape[-1]}')
    return poses.reshape(*poses.shape[:-1], JOINT_COUNT, 3)


def to_rep103_metres(poses: np.ndarray) -> np.ndarray:
    """Canonical cm poses (..., 33) -> (..., 11, 3) metres in the REP 103 hips frame."""
    joints = as_joints(poses) - HIPS_POSITION_CM
    return joints @ _TO_REP103.T / 100.0


def bone_lengths(poses: np.ndarray) -> np.ndarray:
    """(..., 33) -> (..., 10) bone lengths in the input's units."""
    joints = as_joints(poses)
    parents, children = np.array(BONES).T
    return np.linalg.norm(joints[..., children, :] - joints[..., parents, :], axis=-1)


def rigid_bones(poses: np.ndarray, lengths: np.ndarray) -> np.ndarray:
    """(..., 33) poses with every bone at its length in `lengths` (10, BONES order), same units.

    Each bone keeps the direction the generator gave it; its child moves along that direction to
    the bone's length from where its parent now is, so a limb keeps its shape and the generator's
    stretch of one bone does not carry into the next. The root (Spine) stays where it is. The
    generator predicts free points, so its bones stretch from frame to frame; people notice that,
    a robot does not (retargeting reads the limbs' directions). A zero-length bone keeps its offset.
    """
    joints = as_joints(np.asarray(poses, dtype=float))
    out = joints.copy()
    for (parent, child), length in zip(BONES, np.asarray(lengths, dtype=float)):
        bone = joints[..., child, :] - joints[..., parent, :]
        norm = np.linalg.norm(bone, axis=-1, keepdims=True)
        scale = np.divide(length, norm, out=np.ones_like(norm), where=norm > 1e-9)
        out[..., child, :] = out[..., parent, :] + bone * scale
    return out.reshape(np.shape(poses))
