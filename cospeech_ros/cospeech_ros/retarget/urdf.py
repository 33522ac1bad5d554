"""The URDF that draws a robot: its own beside its config, or the canonical chain generated from it.

NAO and Pepper ship their head and arm chain (robots/nao.urdf, robots/pepper.urdf); a user's
config may put `<name>.urdf` beside its YAML. Otherwise the URDF is generated from the config,
so the model RViz draws has exactly the joints and limits the retargeter and sim_arm_node use.
Its links: a torso at the hips, a head on a yaw-pitch neck, two arms (shoulder pitch, shoulder
roll, elbow yaw, elbow bend) pointing forward at all-zero angles.
"""

from __future__ import annotations

import xml.etree.ElementTree as ET
from pathlib import Path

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


def robot_description(robot: RobotConfig) -> str:
    """The robot's URDF: `<config>.urdf` beside its YAML if there is one, else `urdf_for(robot)`.

    Raises ValueError when there is neither (a config off the canonical chain without a URDF) or
    when the URDF lacks one of the config's joints.
    """
    own = Path(robot.path).with_suffix('.urdf') if robot.path else None
    if own is None or not own.is_file():
        return urdf_for(robot)
    text = own.read_text()
    names = {j.get('name') for j in ET.fromstring(text).iter('joint')}
    missing = [n for n in robot.joint_names if n not in names]
    if missing:
        raise ValueError(f'{own}: no joint {", ".join(missing)} of the {robot.name} config')
    return text


def urdf_for(robot: RobotConfig) -> str:
    """URDF text for a robot config that uses the canonical angles with sign +1, offset 0."""
    by_angle = {j.angle: j for j in robot.joints}
    for j in robot.joints:
        if j.sign != 1.0 or j.offset != 0.0:
            raise ValueError(f'{robot.name}: joint {j.name} is not on the canonical chain '
                             f'(sign {j.sign}, offset {j.offset}): put its URDF beside the config as '
                             f'{Path(robot.path).with_suffix(".urdf").name if robot.path else "<name>.urdf"}')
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

