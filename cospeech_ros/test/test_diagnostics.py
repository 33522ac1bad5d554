"""config/diagnostics.yaml: diagnostic_aggregator's analyzers group every node's status."""

from __future__ import annotations

import pytest
import yaml

from cospeech_ros.launch_description import default_params_file

REPORTING = ('prosody_node', 'gesture_node', 'speech_node', 'sim_arm_node', 'naoqi_bridge_node')


def analyzers() -> dict:
    config = yaml.safe_load((default_params_file().parent / 'diagnostics.yaml').read_text())
    return {k: v for k, v in config['analyzers']['ros__parameters'].items() if isinstance(v, dict)}


@pytest.mark.parametrize('namespace', ['', 'robot1/'])
@pytest.mark.parametrize('node', REPORTING)
def test_the_aggregator_groups_every_node_once_in_any_namespace(node, namespace):
    name = namespace + node
    matched = [key for key, a in analyzers().items() if any(part in name for part in a['contains'])]
    assert len(matched) == 1, (name, matched)
    assert all(a['type'] == 'diagnostic_aggregator/GenericAnalyzer' for a in analyzers().values())

