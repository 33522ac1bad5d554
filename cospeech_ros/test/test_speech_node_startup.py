"""speech_node at startup, as a dialogue manager meets it: a Say goal sent as soon as the action
server is up, while prosody_node and gesture_node are still starting, plays with its gestures
from the first word; once the startup wait is over, a goal without a gesture pipeline plays at
once and says in its result that it had no gestures."""

from __future__ import annotations

import json
import os
import threading
import time

import pytest

rclpy = pytest.importorskip('rclpy', reason='rclpy is not importable')

from ros_env import NodeProcess, isolated_ros_env, tear_down  # noqa: E402
from waiting import wait_until  # noqa: E402

from cospeech_ros.speech.playout import SPEECH_LATENCY  # noqa: E402
from cospeech_ros.speech.sync import word_offsets  # noqa: E402

STARTUP_WAIT = 25.0      # s: gesture_node's model load on a busy CI machine fits well within it


@pytest.fixture()
def graph(tmp_path):
    """A dialogue manager's node with a Say client, and `start(name, *args)` for the nodes."""
    from rclpy.action import ActionClient
    from rclpy.executors import MultiThreadedExecutor

    from cospeech_ros.ros.stamps import to_ns
    from cospeech_ros_msgs.action import Say
    from cospeech_ros_msgs.msg import SkeletonFrame

    env = isolated_ros_env(tmp_path)
    os.environ.update(env)
    nodes = []
    rclpy.init()
    node = rclpy.create_node('dialogue_manager')
    skeleton = []
    node.create_subscription(SkeletonFrame, '/skeleton', lambda m: skeleton.append(
        (to_ns(m.header.stamp), to_ns(m.audio_stamp))), 1000)
    client = ActionClient(node, Say, '/skill/say')
    executor = MultiThreadedExecutor(num_threads=2)
    executor.add_node(node)
    threading.Thread(target=executor.spin, daemon=True).start()

    def start(name: str, *args: str) -> NodeProcess:
        nodes.append(NodeProcess(name, env, tmp_path, args))
        return nodes[-1]

    try:
        yield {'client': client, 'Say': Say, 'skeleton': skeleton, 'speech_dir': tmp_path / 'speech',
               'start': start}
    finally:
        tear_down(executor, node, nodes)


def speech_node(graph, startup_wait: float) -> NodeProcess:
    node = graph['start']('speech_node', '-p', f'wav_folder:={graph["speech_dir"]}',
                          '-p', f'startup_wait:={startup_wait}')
    assert graph['client'].wait_for_server(timeout_sec=60), node.output()[-3000:]
    return node


def say(graph, text: str):
    future = graph['client'].send_goal_async(graph['Say'].Goal(text=text))
    wait_until(future.done, 10, 'the goal was answered')
    handle = future.result()
    assert handle.accepted
    return handle.get_result_async()


def test_a_goal_sent_before_the_gesture_pipeline_is_up_plays_with_its_gestures(graph):
    speech_node(graph, STARTUP_WAIT)
    result = say(graph, 'Hello! I have just woken up, and my arms move as I speak.')
    # the pipeline comes up after the goal was accepted, as `ros2 launch` starts it beside
    # speech_node (gesture_node loads its model for some seconds)
    graph['start']('prosody_node')
    graph['start']('gesture_node', '-p', f'latency:={SPEECH_LATENCY}')
    wait_until(result.done, STARTUP_WAIT + 30, 'the result came')
    done = result.result().result
    assert done.error_code == graph['Say'].Result.ROS_ENOERR and not done.error_msg, done.error_msg
    record = json.loads(next(graph['speech_dir'].glob('utterance-*.json')).read_text())
    words = [w[0] for w in record['words']]
    moved = [o.word for o in word_offsets(record, list(graph['skeleton']))]
    # every word has its motion, the first ones too (they were lost to the model's load)
    assert moved[:2] == words[:2] and len(moved) >= len(words) - 1, (moved, words)


def test_without_a_gesture_pipeline_a_goal_plays_at_once_and_says_so(graph):
    node = speech_node(graph, 1.0)
    time.sleep(1.5)                                  # past the startup wait
    asked = time.monotonic()
    result = say(graph, 'Nobody moves my arms.')
    wait_until(result.done, 30, 'the result came')
    done = result.result().result
    assert done.error_code == graph['Say'].Result.ROS_ENOERR
    assert done.error_msg.startswith('played without gestures') and \
        'prosody_node' in done.error_msg and 'gesture_node' in done.error_msg, done.error_msg
    # it waited for nothing: the speech's own length, and the synthesis
    assert time.monotonic() - asked < done.total_seconds + 5.0
    assert node.output().count('speech plays without gestures') == 1
