"""The synthetic speaker: a skeleton in the authors' corpus layout, and arm IK to drive it.

Same joint names, topology, channel layout (6 channels per joint, Zrotation Xrotation
Yrotation) and frame rate (24 fps) as the authors' corpus, so cospeech-prepare reads it with the
`takeuchi` map and the authors' frame-rate rule; the bone lengths are our own, adult-sized.
"""

from __future__ import annotations

import numpy as np
from scipy.spatial.transform import Rotation

from cospeech_ros_training.motion.bvh import BvhJoint, write_bvh

FPS = 24.0
FRAME_TIME = 1.0 / FPS
_POS = ('Xposition', 'Yposition', 'Zposition')
_ROT = ('Zrotation', 'Xrotation', 'Yrotation')
_FINGERS = ('Thumb', 'Index', 'Middle', 'Ring', 'Pinky')


def _tree() -> list[tuple[str, str | None, tuple[float, float, float]]]:
    """(name, parent, offset cm) in BVH order; '<parent>/End' are End Sites."""
    t = [('Hips', None, (0, 95, 0)), ('Spine', 'Hips', (0, 10, 0)), ('Spine1', 'Spine', (0, 22, 0)),
         ('Neck', 'Spine1', (0, 14, -1)), ('Head', 'Neck', (0, 9, 1.5)),
         ('Head/End', 'Head', (0, 16, 0))]
    for side, sx in (('Left', -1), ('Right', 1)):
        t += [(f'{side}Shoulder', 'Spine1', (sx * 3, 12, 0)),
              (f'{side}Arm', f'{side}Shoulder', (sx * 15, 0, 0)),
              (f'{side}ForeArm', f'{side}Arm', (sx * 28, 0, 0)),
              (f'{side}Hand', f'{side}ForeArm', (sx * 25, 0, 0))]
        for k, finger in enumerate(_FINGERS):
            base = (sx * (3 if finger == 'Thumb' else 8), 0, -3 + 1.5 * k)
            parent = f'{side}Hand'
            for j in range(1, 4):
                name = f'{side}Hand{finger}{j}'
                t.append((name, parent, base if j == 1 else (sx * 3, 0, 0)))
                parent = name
            t.append((f'{parent}/End', parent, (sx * 2.5, 0, 0)))
    for side, sx in (('Left', -1), ('Right', 1)):
        t += [(f'{side}UpLeg', 'Hips', (sx * 9, -5, 0)), (f'{side}Leg', f'{side}UpLeg', (0, -43, 0)),
              (f'{side}Foot', f'{side}Leg', (0, -42, 0)), (f'{side}ToeBase', f'{side}Foot', (0, -6, -13)),
              (f'{side}ToeBase/End', f'{side}ToeBase', (0, 0, -5))]
    return t


def synthetic_joints() -> list[BvhJoint]:
    joints, index, start = [], {}, 0
    for name, parent, offset in _tree():
        channels = () if name.endswith('/End') else _POS + _ROT
        joints.append(BvhJoint(name, index[parent] if parent else -1, np.array(offset, float),
                               channels, start))
        index[name] = len(joints) - 1
        start += len(channels)
    return joints


def _rotation_between(a: np.ndarray, b: np.ndarray) -> Rotation:
    """Per-frame minimal rotations taking unit vectors a (3,) to b (T, 3)."""
    axis = np.cross(a, b)
    sin = np.linalg.norm(axis, axis=1)
    cos = b @ a
    angle = np.arctan2(sin, cos)
    axis = np.where(sin[:, None] > 1e-9, axis / np.maximum(sin, 1e-12)[:, None], [0.0, 0.0, 1.0])
    return Rotation.from_rotvec(axis * angle[:, None])


def arm_ik(shoulder: np.ndarray, hand: np.ndarray, upper: float, fore: float, side: str,
           parent: Rotation) -> tuple[np.ndarray, np.ndarray]:
    """Local rotations (ZXY degrees) of <side>Arm and <side>ForeArm that put the wrist at `hand`.

    shoulder, hand: (T, 3) global positions; parent: global rotation of <side>Shoulder. The
    elbow swings down and slightly back and out (a natural pose); unreachable targets are pulled
    onto the reachable shell.
    """
    sx = -1.0 if side == 'Left' else 1.0
    rest_dir = np.array([sx, 0.0, 0.0])
    to_hand = hand - shoulder
    dist = np.clip(np.linalg.norm(to_hand, axis=1), abs(upper - fore) + 1.0, upper + fore - 0.5)
    n = to_hand / np.linalg.norm(to_hand, axis=1, keepdims=True)
    along = (upper**2 - fore**2 + dist**2) / (2 * dist)
    radius = np.sqrt(np.maximum(upper**2 - along**2, 0.0))
    pole = np.array([sx * 0.15, -1.0, 0.3])
    pole = pole - (n @ pole)[:, None] * n
    pole /= np.linalg.norm(pole, axis=1, keepdims=True)
    elbow = shoulder + along[:, None] * n + radius[:, None] * pole
    wrist = shoulder + dist[:, None] * n
    u = (elbow - shoulder) / upper
    f = (wrist - elbow) / fore
    # Upper arm: rest direction -> u, then twist so the elbow hinge is perpendicular to (u, f).
    swing = _rotation_between(rest_dir, u)
    hinge_rest = np.array([0.0, sx, 0.0])           # rest_dir x forward: the forearm bends to -z
    hinge_now = swing.apply(hinge_rest)
    want = np.cross(u, f)
    norm = np.linalg.norm(want, axis=1, keepdims=True)
    want = np.where(norm > 1e-6, want / np.maximum(norm, 1e-12), hinge_now)
    twist_angle = np.arctan2(np.einsum('ij,ij->i', np.cross(hinge_now, want), u),
                             np.einsum('ij,ij->i', hinge_now, want))
    upper_global = Rotation.from_rotvec(u * twist_angle[:, None]) * swing
    bend = np.arccos(np.clip(np.einsum('ij,ij->i', u, f), -1.0, 1.0))
    fore_local = Rotation.from_rotvec(hinge_rest[None, :] * bend[:, None])
    upper_local = parent.inv() * upper_global
    return (upper_local.as_euler('ZXY', degrees=True), fore_local.as_euler('ZXY', degrees=True))


def write_motion(path, joints: list[BvhJoint], local: dict[str, np.ndarray], frames: int) -> None:
    """BVH with the given local ZXY rotations (degrees) per joint name; others at rest."""
    width = sum(len(j.channels) for j in joints)
    motion = np.zeros((frames, width))
    for joint in joints:
        if not joint.channels:
            continue
        motion[:, joint.channel_start:joint.channel_start + 3] = joint.offset
        if joint.name in local:
            motion[:, joint.channel_start + 3:joint.channel_start + 6] = local[joint.name]
    write_bvh(path, joints, motion, FRAME_TIME)
