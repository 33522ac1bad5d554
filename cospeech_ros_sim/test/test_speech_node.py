"""speech_node end to end, with the nodes as processes and rclpy's ActionClient as a dialogue
manager: a Say goal plays with feedback and its motion lines up with its words; cancel stops it
and the arm glides to rest; a newer utterance interrupts (barge-in), a lower priority is
rejected; text on /say is spoken too. Here with `gestures: utterance` (the default: each
utterance's gestures generated whole before its sound starts); test_speech_node_stream.py runs
the streamed way."""

from __future__ import annotations

import json
import os
import threading
import time

import numpy as np
import pytest

rclpy = pytest.importorskip('rclpy', reason='rclpy is not importable')

from ros_env import NodeProcess, isolated_ros_env, tear_down  # noqa: E402
from waiting import trajectories_ended_at, wait_until  # noqa: E402

from cospeech_ros.retarget.robot import RobotConfig  # noqa: E402
from cospeech_ros.ros.node_tools import LATENCY_QOS  # noqa: E402
from cospeech_ros.speech.playout import SPEECH_LATENCY  # noqa: E402
from cospeech_ros.speech.sync import word_offsets  # noqa: E402

SENTENCE = 'Hello! I am a robot, and my arms move with the rhythm of my voice when I speak.'


@pytest.fixture(scope='module')
def pipeline(tmp_path_factory):
    yield from start_pipeline(tmp_path_factory, 'utterance')


def start_pipeline(tmp_path_factory, gestures: str):
    """The four nodes as processes and a dialogue manager's node; yields what the tests use."""
    from rclpy.action import ActionClient
    from rclpy.executors import MultiThreadedExecutor
    from sensor_msgs.msg import JointState
    from std_msgs.msg import Float64, String
    from trajectory_msgs.msg import JointTrajectory

    from cospeech_ros.ros.stamps import to_ns
    from cospeech_ros_msgs.action import Say
    from cospeech_ros_msgs.msg import AudioChunk, SkeletonFrame

    logs = tmp_path_factory.mktemp('speech_node')
    env = isolated_ros_env(logs)
    os.environ.update(env)
    speech_dir = logs / 'speech'
    # gesture_node's latency as launch speech:=true sets it
    nodes = [NodeProcess('prosody_node', env, logs),
             NodeProcess('gesture_node', env, logs, ('-p', f'latency:={SPEECH_LATENCY}')),
             NodeProcess('sim_arm_node', env, logs),
             NodeProcess('speech_node', env, logs, ('-p', f'wav_folder:={speech_dir}',
                                                    '-p', f'gestures:={gestures}'))]
    rclpy.init()
    node = rclpy.create_node('dialogue_manager')
    got = {'skeleton': [], 'joints': [], 'trajectory': [], 'chunks': []}
    node.create_subscription(AudioChunk, '/robot_speech', lambda m: got['chunks'].append(
        (to_ns(m.header.stamp), m.end_of_stream)), 1000)        # reliable, as speech_node publishes
    node.create_subscription(SkeletonFrame, '/skeleton', lambda m: got['skeleton'].append(
        (to_ns(m.header.stamp), to_ns(m.audio_stamp))), 1000)
    node.create_subscription(JointState, '/joint_states', lambda m: got['joints'].append(
        (time.monotonic(), list(m.position))), 1000)
    node.create_subscription(JointTrajectory, '/upper_body_controller/joint_trajectory',
                             lambda m: got['trajectory'].append((time.monotonic(), m)), 1000)
    say_pub = node.create_publisher(String, '/say', 10)
    client = ActionClient(node, Say, '/skill/say')
    executor = MultiThreadedExecutor(num_threads=2)
    executor.add_node(node)
    threading.Thread(target=executor.spin, daemon=True).start()
    latency = []
    node.create_subscription(Float64, '/gesture_node/latency', lambda m: latency.append(m.data), LATENCY_QOS)
    try:
        assert client.wait_for_server(timeout_sec=60), nodes[3].output()[-3000:]
        wait_until(lambda: got['joints'], 30, 'sim_arm_node publishes joint states')
        # gesture_node loads its model after speech_node is up: a goal sent before it subscribes
        # to /prosody plays its first seconds without motion (CI saw 7 words of 16 lost)
        wait_until(lambda: latency, 60, 'gesture_node publishes its latency')
        pipeline = {'client': client, 'Say': Say, 'got': got, 'speech_dir': speech_dir, 'say': say_pub,
                    'nodes': nodes, 'gestures': gestures}
        warm_up(pipeline)
        yield pipeline
    finally:
        tear_down(executor, node, nodes)


def warm_up(pipeline) -> None:
    """Short utterances through the whole graph, until one's motion reaches this node.

    A goal is sent again if it is not answered: wait_for_server sees the server from the
    client's side, and a goal response sent before the server's side has matched the client is
    lost (a full test run saw it once). An utterance is spoken again if no motion came of it:
    speech_node may not have discovered gesture_node's service yet (it then speaks without
    gestures and says so; a full run under load saw it). Once one utterance moved the arm,
    every side knows the others for the tests."""
    for attempt in range(3):
        try:
            handle, _ = send(pipeline, text='Hello there.')
        except AssertionError:
            if attempt == 2:
                raise
            continue
        assert handle.accepted and result_of(handle).error_code == pipeline['Say'].Result.ROS_ENOERR
        try:
            wait_until(lambda: any(audio for _, audio in pipeline['got']['skeleton']), 10,
                       "the warm-up utterance's motion on /skeleton")
            break
        except AssertionError:
            if attempt == 2:
                raise
    at_rest(pipeline, 10)


def send(pipeline, **goal):
    Say = pipeline['Say']
    feedback = []
    future = pipeline['client'].send_goal_async(
        Say.Goal(**goal), feedback_callback=lambda f: feedback.append(f.feedback))
    wait_until(future.done, 10, 'the goal was answered')
    return future.result(), feedback


def playing_for(feedback, seconds: float) -> None:
    """Until the goal's feedback says `seconds` of its sound have played (mid-utterance)."""
    wait_until(lambda: feedback and feedback[-1].played_seconds >= seconds, 30,
               f'feedback of {seconds} s played')


def result_of(handle, timeout=60):
    future = handle.get_result_async()
    wait_until(future.done, timeout, 'the result came')
    return future.result().result


def records(pipeline):
    return [json.loads(p.read_text()) for p in sorted(pipeline['speech_dir'].glob('utterance-*.json'))]


def at_rest(pipeline, within: float) -> None:
    rest = RobotConfig.load('sim').rest
    wait_until(lambda: trajectories_ended_at(list(pipeline['got']['trajectory']), rest, 1.0), within,
               'the last trajectory brought the arm to rest')


def test_a_goal_plays_with_feedback_and_its_motion_lines_up_with_its_words(pipeline):
    Say = pipeline['Say']
    handle, feedback = send(pipeline, text=SENTENCE)
    assert handle.accepted
    result = result_of(handle)
    assert result.error_code == Say.Result.ROS_ENOERR, result.error_msg
    assert result.played_seconds == pytest.approx(result.total_seconds) and result.total_seconds > 3
    assert feedback and feedback[-1].total_seconds == pytest.approx(result.total_seconds)
    played = [f.played_seconds for f in feedback]
    assert played == sorted(played) and {'robot', 'rhythm'} & {f.word for f in feedback}
    record = records(pipeline)[-1]
    assert record['outcome'] == 'completed' and [w[0] for w in record['words']][:2] == ['Hello', 'I']
    marks = [end for stamp, end in pipeline['got']['chunks'] if stamp >= record['stamp_ns']]
    if pipeline['gestures'] == 'stream':
        # its last chunk, and only that one, ends the stream (prosody_node and gesture_node
        # flush it at once)
        assert len(marks) == -(-record['total_samples'] // round(0.02 * record['sample_rate']))
        assert marks == [False] * (len(marks) - 1) + [True]
    else:
        assert marks == [], 'the gestures were made for the whole utterance: nothing to stream'
    offsets = word_offsets(record, pipeline['got']['skeleton'])
    assert len(offsets) >= len(record['words']) - 1
    # in sync: the typical word's gesture within half a frame of its sound (as soon as possible
    # it would trail by most of the latency); a word late on a busy machine is the benchmark's
    # to count (bench/bench_under_load.py), not a test's
    assert np.median([abs(o.offset_s) for o in offsets]) < 0.025, [(o.word, o.offset_s) for o in offsets]
    at_rest(pipeline, 10)


def test_cancel_stops_the_sound_and_glides_the_arm_to_rest(pipeline):
    Say = pipeline['Say']
    handle, feedback = send(pipeline, text=SENTENCE)
    playing_for(feedback, 1.0)
    cancelled = time.monotonic()
    handle.cancel_goal_async()
    result = result_of(handle)
    assert result.error_code == Say.Result.ROS_ECANCELED
    assert 0.5 < result.played_seconds < result.total_seconds - 1.0
    assert records(pipeline)[-1]['outcome'] == 'stopped'
    # gesture_node answered the stop with a trajectory (the glide), then the arm rests
    wait_until(lambda: any(t > cancelled for t, _ in pipeline['got']['trajectory']), 5, 'a glide')
    at_rest(pipeline, 10)


def test_a_newer_goal_interrupts_and_a_lower_priority_one_is_rejected(pipeline):
    Say = pipeline['Say']
    first, feedback = send(pipeline, text=SENTENCE)
    playing_for(feedback, 0.5)
    low, _ = send(pipeline, text='Not now.', priority=Say.Goal.LOWEST_PRIORITY)
    assert not low.accepted
    second, _ = send(pipeline, text='Wait, one more thing.')
    assert second.accepted
    assert result_of(first).error_code == Say.Result.ROS_EINTR
    assert result_of(second).error_code == Say.Result.ROS_ENOERR
    last = records(pipeline)[-2:]
    assert [r['outcome'] for r in last] == ['stopped', 'completed']
    # the interrupted utterance's sound ends before the new one's begins
    assert last[0]['played'][-1][1] < last[1]['played'][0][1]
    if pipeline['gestures'] == 'stream':
        # its stream ended with the mark alone, so the new one is a stream of its own, not a
        # gap in it (nor was any stream of this module ended by a gap: each ended with its mark)
        marks = [(stamp, end) for stamp, end in pipeline['got']['chunks']
                 if last[0]['stamp_ns'] <= stamp < last[1]['stamp_ns']]
        assert marks[-1][1] and not any(end for _, end in marks[:-1])
        assert 'audio gap' not in pipeline['nodes'][0].output()
    else:
        # the new one's gestures play with its words, from where the glide had taken the arm
        offsets = word_offsets(last[1], pipeline['got']['skeleton'])
        assert offsets and np.median([abs(o.offset_s) for o in offsets]) < 0.025
    at_rest(pipeline, 10)


def test_text_on_the_say_topic_is_spoken(pipeline):
    from std_msgs.msg import String

    before = len(records(pipeline))
    pipeline['say'].publish(String(data='Good morning.'))
    wait_until(lambda: len(records(pipeline)) > before, 20, 'the utterance was played')
    assert records(pipeline)[-1]['outcome'] == 'completed'
