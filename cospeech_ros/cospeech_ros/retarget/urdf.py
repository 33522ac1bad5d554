"""A URDF of the canonical chain for a robot config (the simulated body shown in RViz).

Generated from the config, so the model RViz draws has exactly the joints and limits the
retargeter and sim_arm_node use. Links: a torso at the hips, a head on a yaw-pitch neck, two
arms (shoulder pitch, shoulder roll, elbow yaw, elbow bend) pointing forward at all-zero angles,
and forward kinematics for the demo video.
"""

from __future__ import annotations

import numpy as np
from scipy.spatial.transform import Rotation

from cospeech_ros.retarget.robot import RobotConfig

# Geometry of the simulated body (m), in the torso frame at the hips (x forward, y left, z up).
SHOULDER = {'left': (0.0, 0.18, 0.42), 'right': (0.0, -0.18, 0.42)}
NECK = (0.0, 0.0, 0.48)
UPPER_ARM, FOREARM, HEAD = 0.28, 0.25, 0.2
_AXES = {'shoulder_pitch': 'y', 'shoulder_roll': 'z', 'elbow_yaw': 'x', 'elbow_bend': 'z',
         'head_yaw': 'z', 'head_pitch': 'y'}
_VECTORS = {'x': '1 0 0', 'y': '0 1 0', 'z': '0 0 1'}


def _joint(name, parent, child, xyz, axis, lower, upper, velocity):
    return (f'  <joint name="{name}" type="revolute">\n    <parent link="{parent}"/>\n'
            f'    <child link="{child}"/>\n    <origin xyz="{xyz}" rpy="0 0 0"/>\n'
            f'    <axis xyz="{axis}"/>\n'
            f'    <limit lower="{lower}" upper="{upper}" velocity="{velocity}" effort="10"/>\n  </joint>\n')


def _cylinder(xyz, rpy, radius, length):
    return (f'    <visual>\n      <origin xyz="{xyz}" rpy="{rpy}"/>\n'
            f'      <geometry><cylinder radius="{radius}" length="{length}"/></geometry>\n'
            f'      <material name="grey"><color rgba="0.7 0.7 0.75 1"/></material>\n    </visual>\n')


def _link(name, length=0.0, along='x', radius=0.03, shoulders=False):
    if not length:
        return f'  <link name="{name}"/>\n'
    offset = {'x': f'{length / 2} 0 0', 'z': f'0 0 {length / 2}'}[along]
    rpy = {'x': '0 1.5708 0', 'z': '0 0 0'}[along]
    visuals = _cylinder(offset, rpy, radius, length)
    if shoulders:       # the bar between the shoulder joints, along y
        span = SHOULDER['left'][1] - SHOULDER['right'][1]
        visuals += _cylinder(f'0 0 {SHOULDER["left"][2]}', '1.5708 0 0', 0.035, span)
    return f'  <link name="{name}">\n{visuals}  </link>\n'


def urdf_for(robot: RobotConfig) -> str:
    """URDF text for a robot config that uses the canonical angles with sign +1, offset 0."""
    by_angle = {j.angle: j for j in robot.joints}
    for j in robot.joints:
        if j.sign != 1.0 or j.offset != 0.0:
            raise ValueError(f'{robot.name}: joint {j.name} is not on the canonical chain '
                             f'(sign {j.sign}, offset {j.offset}); use the robot\'s own URDF')
    base = robot.base_frame
    out = ['<?xml version="1.0"?>\n', f'<robot name="cospeech_{robot.name}">\n',
           _link(base, 0.42, 'z', 0.08, shoulders=True)]
    chains = [('head', NECK, [('head_yaw', 0.0), ('head_pitch', HEAD)])]
    chains += [(side, SHOULDER[side], [(f'{side}_shoulder_pitch', 0.0), (f'{side}_shoulder_roll', UPPER_ARM),
                                       (f'{side}_elbow_yaw', 0.0), (f'{side}_elbow_bend', FOREARM)])
               for side in ('left', 'right')]
    for name, origin, joints in chains:
        parent, xyz = base, ' '.join(str(v) for v in origin)
        for k, (angle, length) in enumerate(joints):
            j = by_angle[angle]
            child = f'{angle}_link'
            axis = _VECTORS[_AXES[angle.split('_', 1)[1] if angle.startswith(('left', 'right')) else angle]]
            if angle == 'left_elbow_bend':
                axis = '0 0 -1'        # the left forearm bends toward -y
            out.append(_link(child, length, 'z' if name == 'head' else 'x'))
            out.append(_joint(j.name, parent, child, xyz, axis, j.lower, j.upper, j.velocity))
            parent = child
            previous_length = joints[k][1]
            xyz = f'0 0 {previous_length}' if name == 'head' else f'{previous_length} 0 0'
    out.append('</robot>\n')
    return ''.join(out)


def arm_points(robot: RobotConfig, positions: np.ndarray) -> dict[str, np.ndarray]:
    """Forward kinematics of the simulated body, in the torso frame (m).

    (T, n) joint positions -> points (T, 3) of the shoulders, elbows, wrists and the head top.
    """
    positions = np.atleast_2d(positions)
    q = {j.angle: positions[:, i] for i, j in enumerate(robot.joints)}
    x = np.array([1.0, 0.0, 0.0])
    out = {}
    for side, mirror in (('left', -1.0), ('right', 1.0)):
        upper = Rotation.from_euler('YZ', np.column_stack([q[f'{side}_shoulder_pitch'],
                                                           q[f'{side}_shoulder_roll']]))
        elbow = Rotation.from_euler('XZ', np.column_stack([q[f'{side}_elbow_yaw'],
                                                           mirror * q[f'{side}_elbow_bend']]))
        shoulder = np.broadcast_to(SHOULDER[side], (len(positions), 3))
        out[f'{side}_shoulder'] = shoulder
        out[f'{side}_elbow'] = shoulder + UPPER_ARM * upper.apply(x)
        out[f'{side}_wrist'] = out[f'{side}_elbow'] + FOREARM * (upper * elbow).apply(x)
    head = Rotation.from_euler('ZY', np.column_stack([q['head_yaw'], q['head_pitch']]))
    out['neck'] = np.broadcast_to(NECK, (len(positions), 3))
    out['head'] = out['neck'] + HEAD * head.apply([0.0, 0.0, 1.0])
    return out
