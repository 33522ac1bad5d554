"""One description of the nodes, parameters and remappings, for launch files and bringup.

Launch files (launch/*.launch.py) turn it into launch_ros Node actions on a ROS install; the
in-process bringup (cospeech-bringup) composes the same nodes from the same YAML where
`ros2 launch` does not exist. Tests import it to check both.
"""

from __future__ import annotations

from dataclasses import dataclass, field
from pathlib import Path

PACKAGE = 'cospeech_ros'


def default_params_file() -> Path:
    """config/gesture.yaml of the installed package (or of the source tree)."""
    try:
        from ament_index_python.packages import get_package_share_directory

        return Path(get_package_share_directory(PACKAGE)) / 'config' / 'gesture.yaml'
    except (ImportError, LookupError, ValueError):
        return Path(__file__).resolve().parents[1] / 'config' / 'gesture.yaml'


@dataclass(frozen=True)
class NodeSpec:
    executable: str         # console script, also the node name
    parameters: dict = field(default_factory=dict)     # overrides on top of the YAML
    remappings: tuple[tuple[str, str], ...] = ()


def node_specs(robot: str = 'sim', controller: str = '', model: str = '',
               use_sim_arm: bool = False, audio_topic: str = 'audio') -> list[NodeSpec]:
    overrides = {'robot': robot, 'controller': controller}
    specs = [NodeSpec('prosody_node', remappings=(('audio', audio_topic),)),
             NodeSpec('gesture_node', dict(overrides, model=model))]
    if use_sim_arm:
        specs.append(NodeSpec('sim_arm_node', dict(overrides)))
    return specs
