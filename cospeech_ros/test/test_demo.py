"""cospeech-demo end to end on a short utterance: video, plot, summary and a readable bag."""

from __future__ import annotations

import json
import subprocess
import sys

import pytest

pytest.importorskip('rclpy', reason='rclpy is not importable: run the tests through make test')

from inputs import espeak
from ros_env import isolated_ros_env
from rosbags.highlevel import AnyReader
from test_nodes import random_bundle


def test_demo_leaves_what_a_person_wants_to_look_at(tmp_path):
    wav = espeak(tmp_path / 'hi.wav', 'Hello there, I am moving my arms while I talk.')
    model = random_bundle(tmp_path / 'm.safetensors')
    out = tmp_path / 'demo'
    result = subprocess.run([sys.executable, '-m', 'cospeech_ros.cli.demo', '-o', str(out), '--wav', str(wav),
                             '--model', str(model), '--realtime', '2'], env=isolated_ros_env(tmp_path),
                            capture_output=True, text=True, timeout=240)
    assert result.returncode == 0, result.stderr[-3000:]
    summary = json.loads((out / 'summary.json').read_text())
    assert summary['prosody_frames'] > 40 and summary['trajectories_accepted'] > 5
    assert summary['trajectories_rejected'] == 0 and summary['limit_violations'] == 0
    assert (out / 'joints.png').stat().st_size > 10_000
    probe = subprocess.run(['ffprobe', '-v', 'error', '-show_entries', 'stream=codec_type', '-of',
                            'csv=p=0', str(out / 'demo.mp4')], capture_output=True, text=True)
    assert probe.stdout.split() == ['video', 'audio']
    metadata = (out / 'bag' / 'metadata.yaml').read_text()
    assert 'version: 9' in metadata and 'storage_identifier: mcap' in metadata
    with AnyReader([out / 'bag']) as reader:
        counts = {c.topic: c.msgcount for c in reader.connections}
        assert counts['/robot_speech'] > 50 and counts['/prosody'] == summary['prosody_frames']
        assert counts['/upper_body_controller/joint_trajectory'] >= summary['trajectories_accepted']
        prosody = next(c for c in reader.connections if c.topic == '/prosody')
        for _, _, raw in reader.messages(connections=[prosody]):
            msg = reader.deserialize(raw, prosody.msgtype)
            assert msg.seq == 0 and len(msg.features) == 6
            break
