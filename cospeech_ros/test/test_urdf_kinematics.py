"""The NAO and Pepper configs against the robots' own URDFs, through a kinematics library.

A skeleton whose arms point along random directions is retargeted with the project's code
(Retargeter.targets: kinematics.py and retarget/robots/<robot>.yaml); the joint angles are then
put through the forward kinematics of the robot's URDF (ros-naoqi's nao_description V5 and
pepper_description 1.0, head and arm chain, shipped as retarget/robots/<robot>.urdf), computed by
yourdfpy, and the robot's upper arm (the x axis of LBicep/RBicep) and forearm (of
LForeArm/RForeArm) must point where the skeleton's do. Nothing of the project's own forward map
is used on the way back.
"""

from __future__ import annotations

import numpy as np
import pytest

from cospeech_ros.motion.skeleton import _TO_REP103, HIPS_POSITION_CM, JOINT_NAMES
from cospeech_ros.retarget.robot import ROBOTS_DIR, Retargeter, RobotConfig

yourdfpy = pytest.importorskip('yourdfpy', reason='yourdfpy is a test dependency (requirements/test.txt)')

J = {n: i for i, n in enumerate(JOINT_NAMES)}
TOLERANCE_DEG = 0.01


def random_unit(rng, n: int) -> np.ndarray:
    v = rng.normal(size=(n, 3))
    return v / np.linalg.norm(v, axis=1, keepdims=True)


def skeleton(directions: dict[str, tuple[np.ndarray, np.ndarray]]) -> np.ndarray:
    """(T, 33) model-frame cm poses, upright chest, arms along the given REP 103 directions."""
    t = len(directions['left'][0])
    rep = np.zeros((t, 11, 3))
    rep[:, J['Spine']] = [0, 0, 0.05]
    rep[:, J['Spine1']] = [0, 0, 0.30]
    rep[:, J['Neck']] = [0, 0, 0.45]
    rep[:, J['Head']] = [0, 0, 0.53]
    rep[:, J['HeadEnd']] = [0, 0, 0.65]
    for side, y in (('left', 0.18), ('right', -0.18)):
        cap = side.capitalize()
        upper, fore = directions[side]
        rep[:, J[f'{cap}Arm']] = [0, y, 0.42]
        rep[:, J[f'{cap}ForeArm']] = rep[:, J[f'{cap}Arm']] + 0.28 * upper
        rep[:, J[f'{cap}Hand']] = rep[:, J[f'{cap}ForeArm']] + 0.25 * fore
    return (rep * 100 @ _TO_REP103 + HIPS_POSITION_CM).reshape(t, 33)   # to the model's frame


def angle_deg(a: np.ndarray, b: np.ndarray) -> float:
    return float(np.degrees(np.arccos(np.clip(a @ b / np.linalg.norm(a) / np.linalg.norm(b), -1, 1))))


@pytest.mark.parametrize('name', ['nao', 'pepper'])
def test_the_robot_arms_point_where_the_skeleton_arms_do(name):
    robot = RobotConfig.load(name)
    model = yourdfpy.URDF.load(str(ROBOTS_DIR / f'{name}.urdf'), load_meshes=False,
                               build_collision_scene_graph=False, load_collision_meshes=False)
    rng = np.random.default_rng(0)
    n = 40000
    directions = {side: (random_unit(rng, n), random_unit(rng, n)) for side in ('left', 'right')}
    targets = Retargeter(robot).targets(skeleton(directions))
    lim = robot.limits
    # poses the robot can take (inside every joint's range) with a bent elbow (a straight arm
    # leaves the elbow yaw undefined, and the retargeter holds it)
    bent = np.all(np.abs(targets[:, [robot.joint_names.index(f'{c}ElbowRoll') for c in 'LR']]) > 0.3, axis=1)
    reachable = np.all((targets >= lim.lower) & (targets <= lim.upper), axis=1) & bent
    frames = np.flatnonzero(reachable)
    assert len(frames) >= 100, len(frames)
    worst = 0.0
    for t in frames[:300]:
        model.update_cfg(dict(zip(robot.joint_names, targets[t])))
        for side, cap in (('left', 'L'), ('right', 'R')):
            upper, fore = directions[side]
            robot_upper = model.get_transform(f'{cap}Bicep', 'torso')[:3, 0]
            robot_fore = model.get_transform(f'{cap}ForeArm', 'torso')[:3, 0]
            worst = max(worst, angle_deg(robot_upper, upper[t]), angle_deg(robot_fore, fore[t]))
    assert worst < TOLERANCE_DEG, f'{name}: arm directions differ by up to {worst:.3f} degrees'


def test_the_configs_limits_are_the_urdfs():
    for name in ('nao', 'pepper'):
        robot = RobotConfig.load(name)
        model = yourdfpy.URDF.load(str(ROBOTS_DIR / f'{name}.urdf'), load_meshes=False,
                                   build_collision_scene_graph=False, load_collision_meshes=False)
        for joint in robot.joints:
            limit = model.joint_map[joint.name].limit
            assert (joint.lower, joint.upper) == pytest.approx((limit.lower, limit.upper), abs=1e-5)
            assert joint.hardware_velocity == pytest.approx(limit.velocity, abs=1e-4)
            assert joint.velocity <= limit.velocity
