"""The soak runs on a few seconds of speech and reports well-formed figures (no timing asserts)."""

import sys
from pathlib import Path

import pytest

sys.path.insert(0, str(Path(__file__).resolve().parents[1]))
pytest.importorskip('rclpy', reason='rclpy is not importable: run the tests through make test')

import soak


def test_soak_streams_through_both_nodes_and_reports(tmp_path):
    out = tmp_path / 'soak.json'
    summary = soak.main(['--minutes', '0.15', '--rate', '2', '--json', str(out)])
    assert out.is_file()
    assert summary['nodes_alive_at_end'] == {'prosody_node': True, 'gesture_node': True}
    assert summary['prosody_frames_received'] > 0 and summary['trajectories'] > 0
    assert summary['trajectories_invalid'] == 0
    # one continuous stream: every frame once (a best-effort chunk may be lost at the start)
    assert summary['prosody_stream_restarts'] == 0 and summary['prosody_frames_duplicated'] == 0
    assert summary['prosody_frames_expected'] - 4 <= summary['prosody_frames_received'] \
        <= summary['prosody_frames_expected']
    for key in ('latency_audio_to_prosody', 'latency_prosody_to_trajectory'):
        assert set(summary[key]) == {'p50_ms', 'p95_ms', 'p99_ms', 'max_ms'}
    assert set(summary['memory']) == {'prosody_node', 'gesture_node'}
