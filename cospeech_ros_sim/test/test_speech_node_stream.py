"""speech_node with `gestures: stream`: each utterance streamed to prosody_node as it is spoken,
its sound played gesture_node's latency later. The same scenarios as test_speech_node.py."""

from __future__ import annotations

import pytest

pytest.importorskip('rclpy', reason='rclpy is not importable')

from test_speech_node import (
    start_pipeline,
    test_a_goal_plays_with_feedback_and_its_motion_lines_up_with_its_words,
    test_a_newer_goal_interrupts_and_a_lower_priority_one_is_rejected,
)

__all__ = ['test_a_goal_plays_with_feedback_and_its_motion_lines_up_with_its_words',
           'test_a_newer_goal_interrupts_and_a_lower_priority_one_is_rejected']


@pytest.fixture(scope='module')
def pipeline(tmp_path_factory):
    yield from start_pipeline(tmp_path_factory, 'stream')
