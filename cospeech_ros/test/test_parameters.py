"""nodes/parameters.py is the one declaration: the nodes, config/gesture.yaml and docs/ros.md follow it."""

from __future__ import annotations

from pathlib import Path

import pytest
import yaml

from cospeech_ros.launch_description import default_params_file
from cospeech_ros.nodes import parameters

REPO = Path(__file__).resolve().parents[2]


def test_docs_hold_every_table_as_written_from_the_declarations():
    text = (REPO / 'docs' / 'ros.md').read_text()
    for name in parameters.NODES:
        assert parameters.markdown(name) in text, (
            f'docs/ros.md: the {name} table differs: rewrite it with '
            f'scripts/env.sh python -m cospeech_ros.nodes.parameters docs/ros.md')


@pytest.mark.parametrize('name', sorted(parameters.NODES))
def test_the_shipped_yaml_sets_every_parameter_to_its_declared_default(name):
    config = yaml.safe_load(default_params_file().read_text())[name]['ros__parameters']
    declared = {p.name: p.default for p in parameters.NODES[name]}
    assert set(config) == set(declared), f'{name}: {set(config) ^ set(declared)} in one of the two only'
    for key, value in config.items():
        assert value == declared[key] and type(value) is type(declared[key]), (name, key, value)


@pytest.mark.parametrize('name', sorted(parameters.NODES))
def test_every_declaration_is_complete(name):
    for p in parameters.NODES[name]:
        assert len(p.description) > 15, p.name
        if p.low is not None:
            assert p.low <= p.default <= p.high, p.name
        if p.choices:
            assert p.default in p.choices, p.name


def test_the_nodes_declare_exactly_these_with_their_ranges(tmp_path):
    """Each node's declared parameters, as `ros2 param describe` sees them, are the table's
    (naoqi_bridge_node needs naoqi_bridge_msgs built; cospeech_ros_sim's nodes: their own tests)."""
    pytest.importorskip('rclpy', reason='rclpy is not importable: run the tests through make test')
    from declared_parameters import assert_declares_its_table, rclpy_in

    from cospeech_ros.nodes.gesture_node import GestureNode
    from cospeech_ros.nodes.lifecycle_manager import LifecycleManager
    from cospeech_ros.nodes.prosody_node import ProsodyNode
    from cospeech_ros.nodes.speech_node import SpeechNode

    with rclpy_in(tmp_path):
        for cls in (ProsodyNode, GestureNode, SpeechNode, LifecycleManager):
            node = cls()
            assert_declares_its_table(node)
            node.destroy_node()
        with pytest.raises(ValueError, match='utterance_output must be one of topic, action'):
            parameters.check_choices(
                GestureNode(cli_args=['--ros-args', '-p', 'utterance_output:=service']), 'gesture_node')
