"""Source skeleton -> the model's 11 joints, by joint names, units and axes.

Built-in maps live in maps/*.yaml (the authors' corpus, BEAT/ZeroEGGS); a user map is a YAML
file of the same form. `bvh_to_poses` is the one way a BVH becomes model poses.
"""

from __future__ import annotations

from dataclasses import dataclass
from pathlib import Path

import numpy as np
import yaml

from cospeech_ros.motion.skeleton import HIPS_POSITION_CM, JOINT_NAMES
from cospeech_ros.timebase import FRAME_RATE
from cospeech_ros_training.motion.bvh import (
    Bvh,
    BvhError,
    authors_frame_rule,
    forward_kinematics,
    local_quaternions,
    resample_quaternions,
)

MAPS_DIR = Path(__file__).parent / 'maps'


@dataclass(frozen=True)
class JointMap:
    name: str
    joints: dict[str, str]          # model joint -> source joint (End Sites as '<parent>/End')
    units_to_cm: float
    axes: np.ndarray                # (3, 3) source axes -> canonical axes
    frame_rate_rule: str            # 'authors' or 'resample'
    aliases: tuple[str, ...] = ()

    @staticmethod
    def from_yaml(path: str | Path) -> JointMap:
        path = Path(path)
        try:
            spec = yaml.safe_load(path.read_text())
        except (OSError, yaml.YAMLError) as err:
            raise ValueError(f'{path}: cannot read joint map ({err})') from err
        try:
            joints = {str(k): str(v) for k, v in spec['joints'].items()}
            axes = np.array(spec.get('axes', np.eye(3)), dtype=float)
            jm = JointMap(str(spec['name']), joints, float(spec.get('units_to_cm', 1.0)), axes,
                          str(spec.get('frame_rate_rule', 'resample')),
                          tuple(spec.get('aliases', ())))
        except (KeyError, TypeError, AttributeError, ValueError) as err:
            raise ValueError(f'{path}: joint map needs name and joints ({err})') from err
        missing = [j for j in JOINT_NAMES if j not in jm.joints]
        if missing:
            raise ValueError(f'{path}: joint map lacks model joints {missing}')
        if jm.axes.shape != (3, 3) or not np.allclose(jm.axes @ jm.axes.T, np.eye(3)):
            raise ValueError(f'{path}: axes must be a 3x3 rotation/reflection matrix')
        if jm.frame_rate_rule not in ('authors', 'resample'):
            raise ValueError(f'{path}: frame_rate_rule must be authors or resample')
        return jm

    def matches(self, bvh: Bvh) -> bool:
        return set(self.joints.values()) <= set(bvh.names)


def builtin_maps() -> dict[str, JointMap]:
    maps = {}
    for path in sorted(MAPS_DIR.glob('*.yaml')):
        jm = JointMap.from_yaml(path)
        for key in (jm.name, *jm.aliases):
            maps[key] = jm
    return maps


def resolve_map(bvh: Bvh, spec: str | None = None) -> JointMap:
    """A built-in map by name, a YAML path, or (spec None) the first built-in map that fits."""
    maps = builtin_maps()
    if spec:
        jm = maps.get(spec) or (JointMap.from_yaml(spec) if Path(spec).is_file() else None)
        if jm is None:
            raise BvhError(f'unknown joint map {spec!r}: use one of {sorted(maps)} or a YAML file')
        if not jm.matches(bvh):
            missing = sorted(set(jm.joints.values()) - set(bvh.names))
            raise BvhError(f'{bvh.path}: joint map {jm.name!r} needs joints missing here: {missing}')
        return jm
    for key, jm in maps.items():
        if key == jm.name and jm.matches(bvh):
            return jm
    raise BvhError(f'{bvh.path}: no built-in joint map fits this skeleton '
                   f'({len(bvh.joints)} joints, e.g. {bvh.names[:6]}); write a YAML map '
                   f'(see docs/pipeline.md) and pass it with --joint-map')


def bvh_to_poses(bvh: Bvh, joint_map: JointMap | None = None,
                 target_fps: float = FRAME_RATE) -> np.ndarray:
    """(T, 33) canonical poses in cm at target_fps: FK, joint selection, units, axes, rate."""
    jm = joint_map or resolve_map(bvh)
    idx = [bvh.index(jm.joints[j]) for j in JOINT_NAMES]
    authors_rule = jm.frame_rate_rule == 'authors' and bvh.frame_time == bvh.header_frame_time
    if authors_rule and authors_frame_rule(bvh.motion[:1], bvh.header_frame_time) is not None:
        positions = authors_frame_rule(forward_kinematics(bvh, (0.0, 0.0, 0.0)), bvh.header_frame_time)
    else:
        quats = resample_quaternions(local_quaternions(bvh), bvh.fps, target_fps)
        positions = forward_kinematics(bvh, (0.0, 0.0, 0.0), quats)
    joints = positions[:, idx] * jm.units_to_cm @ jm.axes.T + HIPS_POSITION_CM
    return joints.reshape(len(joints), -1)
