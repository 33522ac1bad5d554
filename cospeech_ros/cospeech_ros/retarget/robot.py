"""Robot configurations (robots/*.yaml or a user file) and the retargeter that uses them."""

from __future__ import annotations

import dataclasses
from dataclasses import dataclass
from pathlib import Path

import numpy as np
import yaml

from cospeech_ros.motion.skeleton import to_rep103_metres
from cospeech_ros.retarget.kinematics import ANGLES, skeleton_angles
from cospeech_ros.retarget.limits import JointLimits, RateLimiter
from cospeech_ros.timebase import FRAME_PERIOD

ROBOTS_DIR = Path(__file__).parent / 'robots'
_FIELDS = ('angle', 'lower', 'upper', 'velocity', 'acceleration', 'rest')


@dataclass(frozen=True)
class RobotJoint:
    name: str
    angle: str          # which canonical angle drives it (kinematics.ANGLES)
    sign: float         # robot angle = offset + sign * canonical angle
    offset: float
    lower: float        # rad
    upper: float
    velocity: float     # rad/s, the limit enforced (at or below the hardware's)
    acceleration: float  # rad/s^2
    rest: float         # rad
    hardware_velocity: float = 0.0  # rad/s, the motor's maximum (0 = unknown: `velocity`)

    @property
    def max_velocity(self) -> float:
        return self.hardware_velocity or self.velocity


@dataclass(frozen=True)
class RobotConfig:
    name: str
    description: str
    joints: tuple[RobotJoint, ...]
    controller: str = 'joint_trajectory_controller'
    base_frame: str = 'base_link'
    path: str = ''
    elbow_tilt: float = 0.0   # rad, the elbow frame's fixed pitch in the upper arm (kinematics.py)

    @property
    def joint_names(self) -> list[str]:
        return [j.name for j in self.joints]

    @property
    def rest(self) -> np.ndarray:
        return np.array([j.rest for j in self.joints])

    @property
    def limits(self) -> JointLimits:
        return JointLimits(*(np.array([getattr(j, f) for j in self.joints])
                             for f in ('lower', 'upper', 'velocity', 'acceleration')))

    @property
    def head_joints(self) -> list[str]:
        return [j.name for j in self.joints if j.angle.startswith('head_')]

    def with_acceleration_scale(self, scale: float) -> RobotConfig:
        """The same robot with `scale` x each joint's acceleration limit (0 < scale <= 1)."""
        if not 0 < scale <= 1:
            raise ValueError(f'acceleration scale must be in (0, 1], got {scale}')
        joints = tuple(dataclasses.replace(j, acceleration=j.acceleration * scale) for j in self.joints)
        return dataclasses.replace(self, joints=joints)

    def without_head(self) -> RobotConfig:
        """The same robot with its head joints left out (e.g. a gaze system owns the head)."""
        joints = tuple(j for j in self.joints if not j.angle.startswith('head_'))
        return dataclasses.replace(self, joints=joints, description=f'{self.description} (arms only)')

    @staticmethod
    def load(spec: str | Path) -> RobotConfig:
        """A built-in robot by name (sim, nao, pepper) or a YAML file."""
        path = Path(spec)
        if not path.suffix:
            path = ROBOTS_DIR / f'{spec}.yaml'
        if not path.is_file():
            known = sorted(p.stem for p in ROBOTS_DIR.glob('*.yaml'))
            raise ValueError(f'robot config {spec!r} not found: use one of {known} or a YAML file')
        try:
            raw = yaml.safe_load(path.read_text())
            joints = []
            for name, j in raw['joints'].items():
                missing = [f for f in _FIELDS if f not in j]
                if missing:
                    raise ValueError(f'joint {name} lacks {missing}')
                if j['angle'] not in ANGLES:
                    raise ValueError(f'joint {name}: angle {j["angle"]!r} is not one of {ANGLES}')
                joint = RobotJoint(str(name), j['angle'], float(j.get('sign', 1.0)),
                                   float(j.get('offset', 0.0)), *(float(j[f]) for f in _FIELDS[1:]),
                                   float(j.get('hardware_velocity', 0.0)))
                if joint.hardware_velocity and joint.hardware_velocity < joint.velocity:
                    raise ValueError(f'joint {name}: velocity {joint.velocity} above its '
                                     f'hardware_velocity {joint.hardware_velocity}')
                if not joint.lower <= joint.rest <= joint.upper:
                    raise ValueError(f'joint {name}: rest {joint.rest} outside [{joint.lower}, '
                                     f'{joint.upper}]')
                if joint.velocity <= 0 or joint.acceleration <= 0:
                    raise ValueError(f'joint {name}: velocity and acceleration limits must be > 0')
                joints.append(joint)
            return RobotConfig(str(raw['name']), str(raw.get('description', '')), tuple(joints),
                               str(raw.get('controller', 'joint_trajectory_controller')),
                               str(raw.get('base_frame', 'base_link')), str(path),
                               float(raw.get('elbow_tilt', 0.0)))
        except (yaml.YAMLError, KeyError, TypeError, AttributeError) as err:
            raise ValueError(f'{path}: not a valid robot config ({err!r})') from err
        except ValueError as err:
            raise ValueError(f'{path}: {err}') from err


class Retargeter:
    """Skeleton poses (cm, the model's frame) -> robot joint positions within the limits.

    Stateful across calls (the rate limiter remembers the last command), so a stream of
    windows gives one continuous, limit-respecting trajectory. `activity` in [0, 1] per frame
    blends between the robot's rest pose (0) and the retargeted gesture (1).
    """

    def __init__(self, robot: RobotConfig, dt: float = FRAME_PERIOD) -> None:
        self.robot = robot
        self.dt = dt
        self.limiter = RateLimiter(robot.limits, dt, robot.rest)
        self._sign = np.array([j.sign for j in robot.joints])
        self._offset = np.array([j.offset for j in robot.joints])

    def targets(self, poses: np.ndarray) -> np.ndarray:
        """(T, 33) cm -> (T, n) robot angles before limits."""
        angles = skeleton_angles(to_rep103_metres(np.asarray(poses, dtype=np.float64)),
                                 self.robot.elbow_tilt)
        canonical = np.column_stack([angles[j.angle] for j in self.robot.joints])
        out = self._offset + self._sign * canonical
        return np.angle(np.exp(1j * out))            # wrap to (-pi, pi]

    def goals(self, poses: np.ndarray, activity: np.ndarray | float = 1.0) -> np.ndarray:
        """(T, n) joint targets before the limits: rest blended with the retargeted poses."""
        goal = self.targets(poses)
        weight = np.broadcast_to(np.asarray(activity, dtype=np.float64), (len(goal),))[:, None]
        return self.robot.rest + np.clip(weight, 0, 1) * (goal - self.robot.rest)

    def retarget(self, poses: np.ndarray, activity: np.ndarray | float = 1.0) -> np.ndarray:
        return self.limiter.follow(self.goals(poses, activity))
