"""The transforms of a robot's links from its URDF and joint positions: robot_state_publisher's job.

robot_state_publisher is C++ and not among the ROS wheels on PyPI, and the URDF libraries on PyPI
(yourdfpy, urchin) load meshes with trimesh and lxml that nothing here needs; a kinematic tree of
revolute, continuous, prismatic and fixed joints is a few lines of NumPy and SciPy. The tests hold
it to yourdfpy's forward kinematics.
"""

from __future__ import annotations

import xml.etree.ElementTree as ET
from dataclasses import dataclass

import numpy as np
from scipy.spatial.transform import Rotation

MOVING = ('revolute', 'continuous', 'prismatic')


@dataclass(frozen=True)
class Joint:
    name: str
    kind: str                      # revolute, continuous, prismatic, fixed
    parent: str
    child: str
    xyz: np.ndarray                # origin translation in the parent link (m)
    rotation: Rotation             # origin rotation (URDF rpy: fixed-axis roll, pitch, yaw)
    axis: np.ndarray               # unit axis in the joint frame


@dataclass(frozen=True)
class Transform:
    """One edge of the tree: the child link's pose in its parent's frame."""

    parent: str
    child: str
    translation: np.ndarray        # (3,) m
    quaternion: np.ndarray         # (4,) x, y, z, w


@dataclass(frozen=True)
class Visual:
    """A link's primitive visual (box, cylinder, sphere), in the link's frame; meshes are not read."""

    link: str
    shape: str                     # box, cylinder, sphere
    xyz: np.ndarray
    quaternion: np.ndarray         # x, y, z, w
    size: np.ndarray               # box: x y z; cylinder: diameter diameter length (along z)
    rgba: tuple[float, float, float, float]


def _floats(text: str | None, default: str) -> np.ndarray:
    return np.array([float(v) for v in (text or default).split()])


class RobotModel:
    """A URDF's kinematic tree: static transforms once, moving ones per joint state."""

    def __init__(self, urdf: str) -> None:
        try:
            root = ET.fromstring(urdf)
        except ET.ParseError as err:
            raise ValueError(f'the robot description is not valid XML: {err}') from err
        if root.tag != 'robot':
            raise ValueError(f'the robot description is not a URDF (its root is <{root.tag}>)')
        self.name = root.get('name', '')
        self.joints: list[Joint] = []
        for element in root.findall('joint'):
            origin = element.find('origin')
            axis = _floats(element.find('axis').get('xyz') if element.find('axis') is not None else None,
                           '1 0 0')
            if np.linalg.norm(axis) == 0:
                raise ValueError(f'joint {element.get("name")}: zero axis')
            self.joints.append(Joint(
                name=element.get('name'), kind=element.get('type'),
                parent=element.find('parent').get('link'), child=element.find('child').get('link'),
                xyz=_floats(origin.get('xyz') if origin is not None else None, '0 0 0'),
                rotation=Rotation.from_euler('xyz', _floats(origin.get('rpy') if origin is not None
                                                            else None, '0 0 0')),
                axis=axis / np.linalg.norm(axis)))
        children = {j.child for j in self.joints}
        roots = {j.parent for j in self.joints} - children
        links = {link.get('name') for link in root.findall('link')}
        if len(roots) > 1 or (not self.joints and len(links) != 1):
            raise ValueError(f'the URDF {self.name!r} is not one tree: roots {sorted(roots)}')
        self.root = roots.pop() if roots else next(iter(links))
        self.visuals = [v for link in root.findall('link') for v in _visuals(link)]
        self.meshes = sorted({link.get('name') for link in root.findall('link')
                              if link.find('visual/geometry/mesh') is not None})
        self.moving = [j for j in self.joints if j.kind in MOVING]
        self.fixed = [j for j in self.joints if j.kind not in MOVING]

    def static_transforms(self) -> list[Transform]:
        """The fixed joints' transforms (robot_state_publisher's /tf_static)."""
        return [self._transform(j, 0.0) for j in self.fixed]

    def moving_transforms(self, positions: dict[str, float]) -> list[Transform]:
        """The moving joints' transforms for `positions` ({joint: rad or m}; missing ones at 0)."""
        return [self._transform(j, float(positions.get(j.name, 0.0))) for j in self.moving]

    def link_poses(self, positions: dict[str, float]) -> dict[str, tuple[np.ndarray, Rotation]]:
        """Every link's pose in the root link's frame: (origin m, rotation), for the joint positions."""
        edges = {t.child: t for t in self.static_transforms() + self.moving_transforms(positions)}
        placed = {self.root: (np.zeros(3), Rotation.identity())}

        def place(link):
            if link not in placed:
                edge = edges[link]
                origin, rotation = place(edge.parent)
                placed[link] = (origin + rotation.apply(edge.translation),
                                rotation * Rotation.from_quat(edge.quaternion))
            return placed[link]

        return {link: place(link) for link in [self.root, *edges]}

    def link_positions(self, positions: dict[str, float]) -> dict[str, np.ndarray]:
        """Every link's origin in the root link's frame (m), for the joint positions."""
        return {link: origin for link, (origin, _) in self.link_poses(positions).items()}

    @staticmethod
    def _transform(joint: Joint, q: float) -> Transform:
        rotation, translation = joint.rotation, joint.xyz
        if joint.kind in ('revolute', 'continuous'):
            rotation = rotation * Rotation.from_rotvec(joint.axis * q)
        elif joint.kind == 'prismatic':
            translation = translation + joint.rotation.apply(joint.axis * q)
        return Transform(joint.parent, joint.child, translation, rotation.as_quat())


def _origin(element) -> tuple[np.ndarray, Rotation]:
    origin = element.find('origin') if element is not None else None
    return (_floats(origin.get('xyz') if origin is not None else None, '0 0 0'),
            Rotation.from_euler('xyz', _floats(origin.get('rpy') if origin is not None else None, '0 0 0')))


def _visuals(link) -> list[Visual]:
    found = []
    for visual in link.findall('visual'):
        geometry = visual.find('geometry')
        shape = next((g for g in geometry if g.tag in ('box', 'cylinder', 'sphere')), None) \
            if geometry is not None else None
        if shape is None:
            continue
        if shape.tag == 'box':
            size = _floats(shape.get('size'), '0 0 0')
        elif shape.tag == 'cylinder':
            d = 2 * float(shape.get('radius', 0))
            size = np.array([d, d, float(shape.get('length', 0))])
        else:
            size = np.full(3, 2 * float(shape.get('radius', 0)))
        color = visual.find('material/color')
        rgba = tuple(_floats(color.get('rgba') if color is not None else None, '0.7 0.7 0.75 1'))
        xyz, rotation = _origin(visual)
        found.append(Visual(link.get('name'), shape.tag, xyz, rotation.as_quat(), size, rgba))
    return found
