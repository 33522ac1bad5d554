"""The nodes as separate processes with the shipped YAML, as a robot runs them, fed by bags.

prosody_node, gesture_node (the shipped model) and sim_arm_node run as their installed
executables; this test process replays bags into /robot_speech and listens to everything that comes
out (pipeline_checks.py holds the assertions, shared with the launch_testing version).
"""

from __future__ import annotations

import subprocess
import sys
import threading
import time

import numpy as np
import pytest

rclpy = pytest.importorskip('rclpy', reason='rclpy is not importable: run the tests through make test')

from inputs import espeak, shared_path  # noqa: E402
from node_processes import running_pipeline  # noqa: E402
from pipeline_checks import ROBOT, check_all, check_trajectories, play_and_collect  # noqa: E402
from waiting import trajectories_ended_at, wait_until  # noqa: E402

from cospeech_ros.features.audio import Audio, encode_pcm, read_wav  # noqa: E402
from cospeech_ros.features.prosody import extract_prosody  # noqa: E402
from cospeech_ros.ros.bag import write_audio_bag  # noqa: E402
from cospeech_ros.ros.stamps import time_msg, to_ns, to_seconds  # noqa: E402
from cospeech_ros.ros.trajectory import rejection_reason  # noqa: E402
from cospeech_ros_msgs.msg import AudioChunk  # noqa: E402
from cospeech_ros_msgs.srv import GenerateGesture  # noqa: E402

START_NS = 1_750_000_000 * 1_000_000_000       # the bags' audio clock (a past date, as recorded)
CHUNK_S = 0.02


def speech_with_pauses(tmp, parts: list[Audio], pause_s: float) -> Audio:
    rate = parts[0].sample_rate
    silence = np.zeros(round(pause_s * rate))
    samples = np.concatenate([x for p in parts for x in (p.samples, silence)][:-1])
    return Audio(samples, rate)


@pytest.fixture(scope='module')
def utterances(tmp_path_factory) -> dict[str, Audio]:
    tmp = tmp_path_factory.mktemp('utterances')
    say = lambda name, text, **kw: read_wav(espeak(tmp / f'{name}.wav', text, **kw))  # noqa: E731
    return {
        'english': say('en', 'Hello! I am a robot, and when I speak my arms move with my voice.'),
        'japanese_long_pauses': speech_with_pauses(tmp, [
            say('ja1', 'こんにちは。私はロボットです。', voice='ja'),
            say('ja2', '今日はいい天気ですね。', voice='ja')], pause_s=2.5),
        'very_short': say('short', 'Hi!'),
    }


@pytest.fixture(scope='module')
def pipeline(tmp_path_factory):
    tmp = tmp_path_factory.mktemp('pipeline')
    with running_pipeline(tmp, 'integration_test') as (node, log, nodes):
        yield node, log, nodes, tmp


def replay(pipeline, name: str, audio: Audio, chunk_s: float = CHUNK_S):
    node, log, nodes, tmp = pipeline
    bag = tmp / f'{name}_bag'
    if not bag.exists():
        write_audio_bag(audio, bag, chunk_s=chunk_s, start_ns=START_NS)
    try:
        run = play_and_collect(node, log, bag)
    except AssertionError as missing:
        raise AssertionError(f'{missing}\n' + '\n'.join(
            f'--- {p.name} ({"running" if p.alive else "exited"}), the end of its log:\n'
            f'{p.output()[-1500:]}' for p in nodes.values())) from None
    for process in nodes.values():
        assert process.alive, f'{process.name} exited:\n{process.output()}'
    return run


def test_the_nodes_run_without_the_training_packages(pipeline):
    """The pipeline fixture's nodes cannot import torch (node_processes.running_pipeline)."""
    _, _, nodes, tmp = pipeline
    env = nodes['gesture_node'].env
    blocked = subprocess.run([sys.executable, '-c', 'import torch'], env=env, capture_output=True,
                             text=True)
    assert blocked.returncode == 1 and 'runtime profile' in blocked.stderr
    run = replay(pipeline, 'runtime', read_wav(espeak(tmp / 'runtime.wav', 'Hello, I run on NumPy.')))
    check_trajectories(run)
    assert all('Traceback' not in p.output() for p in nodes.values())


@pytest.mark.parametrize('name', ['english', 'japanese_long_pauses', 'very_short'])
def test_replayed_speech_end_to_end(pipeline, utterances, name):
    audio = utterances[name]
    run = replay(pipeline, name, audio)
    check_all(run, len(extract_prosody(audio)), START_NS, CHUNK_S)


def test_real_speech_from_beat(pipeline):
    full = read_wav(shared_path('data', 'beat_2_scott_0_1_1', '2_scott_0_1_1.wav'))
    audio = Audio(full.samples[:20 * full.sample_rate], full.sample_rate)   # its first 20 s
    run = replay(pipeline, 'beat', audio, chunk_s=0.1)
    check_all(run, len(extract_prosody(audio)), START_NS, 0.1)


def test_prosody_node_restarted_mid_stream(pipeline, utterances):
    node, log, nodes, tmp = pipeline
    audio = utterances['japanese_long_pauses']
    bag = tmp / 'restart_bag'
    write_audio_bag(audio, bag, chunk_s=CHUNK_S, start_ns=START_NS)

    def restart_after_a_second_of_prosody():
        deadline = time.monotonic() + 30
        while len(log.snapshot()['prosody']) < 20 and time.monotonic() < deadline:
            time.sleep(0.02)
        nodes['prosody_node'].restart()

    log.clear()
    restarter = threading.Thread(target=restart_after_a_second_of_prosody)
    restarter.start()
    run = play_and_collect(node, log, bag)
    restarter.join()
    assert all(p.alive for p in nodes.values())
    # a stream's frames share one start: stamp - (seq + 0.5) * 50 ms (the first chunk's stamp)
    starts = {to_ns(m.header.stamp) - (m.seq * 2 + 1) * 25_000_000 for _, m in run.got['prosody']}
    assert len(starts) >= 2, 'no new Prosody stream after the restart'
    # what docs/ros.md promises here: a new stream and nothing invalid at the arm (the restart
    # makes gesture_node replan from the measured joints; tracking is the other tests' claim)
    check_trajectories(run, tracking=False)
    last = np.array(run.got['trajectory'][-1][1].points[-1].positions)
    np.testing.assert_allclose(last, ROBOT.rest, atol=1e-3)
    assert 'Traceback' not in nodes['prosody_node'].output() + nodes['gesture_node'].output()


def test_generate_gesture_at_a_future_stamp(pipeline, utterances):
    node, log, _, _ = pipeline
    audio = utterances['english']
    client = node.create_client(GenerateGesture, '/gesture_node/generate_gesture')
    assert client.wait_for_service(timeout_sec=20)
    request = GenerateGesture.Request(seed=1, chunk_frames=40, publish=True)
    request.audio = AudioChunk(sample_rate=audio.sample_rate, channels=1, encoding='S16LE',
                               data=encode_pcm(audio.samples, 'S16LE'))
    start_ns = node.get_clock().now().nanoseconds + 1_500_000_000
    request.start_stamp = time_msg(start_ns)
    log.clear()
    response = client.call(request, timeout_sec=30)
    assert response.success, response.message
    assert len(response.frames) == len(extract_prosody(audio))
    assert to_ns(response.frames[0].header.stamp) == start_ns + 25_000_000
    # judged on the joint states' own stamps: the arm holds where it is until the utterance
    # starts, plays it, and glides back to rest
    sent = response.trajectory
    ends_ns = to_ns(sent.header.stamp) + round(to_seconds(sent.points[-1].time_from_start) * 1e9)
    wait_until(lambda: any(to_ns(m.header.stamp) > ends_ns for _, m in log.snapshot()['joints']), 30,
               'joint states past the end of the requested gesture')
    got = log.snapshot()
    # (frame 0 plays at the centre of its audio, start + 25 ms: the arm leaves a frame before)
    early = [np.array(m.position) for _, m in got['joints'] if to_ns(m.header.stamp) < start_ns - 25_000_000]
    published = [m for _, m in got['trajectory'] if m.header.stamp == sent.header.stamp]
    assert published and len(published[0].points) == len(sent.points)
    assert rejection_reason(published[0], ROBOT.joint_names) is None
    assert early and np.abs(np.array(early) - ROBOT.rest).max() <= 1e-3, \
        'the arm moved before the utterance started'
    later = np.array([m.position for _, m in got['joints']])
    assert np.abs(later - ROBOT.rest).max() > 0.02, 'the arm did not play the utterance'
    status = log.arm_status()
    assert status['rejected'] == '0' and status['limit_violations'] == '0'
    # after it the arm glides to rest: let that finish, so the next test starts from quiet
    wait_until(lambda: quiet_at_rest(log), 20, 'the arm back at rest after the utterance')


def quiet_at_rest(log) -> bool:
    """The last trajectory ends at rest and none came for 1.5 s."""
    return trajectories_ended_at(log.snapshot()['trajectory'], ROBOT.rest, 1.5)


def test_generate_gesture_mid_gesture_starts_where_the_arm_is(pipeline, utterances):
    """GenerateGesture with publish while the arm is gesturing: planned from where the
    controller is, so sim_arm_node, which counts the join to each new first point, sees no
    rush; and the stream takes over again after it."""
    node, log, _, _ = pipeline
    client = node.create_client(GenerateGesture, '/gesture_node/generate_gesture')
    assert client.wait_for_service(timeout_sec=20)
    audio = utterances['very_short']
    request = GenerateGesture.Request(seed=2, chunk_frames=40, publish=True)
    request.audio = AudioChunk(sample_rate=audio.sample_rate, channels=1, encoding='S16LE',
                               data=encode_pcm(audio.samples, 'S16LE'))
    result = {}

    def call_while_gesturing():
        begun = time.monotonic()
        moving = lambda: [t for t, m in log.snapshot()['trajectory'] if t > begun + 1.5 and  # noqa: E731
                          np.abs(np.array(m.points[0].positions) - ROBOT.rest).max() > 0.1]
        wait_until(moving, 30, 'the arm gesturing to the speech')
        result['response'] = client.call(request, timeout_sec=30)

    caller = threading.Thread(target=call_while_gesturing, daemon=True)
    caller.start()
    run = replay(pipeline, 'english_mid_gesture', utterances['english'])
    caller.join(40)
    response = result.get('response')
    assert response is not None and response.success, response
    wanted = np.array([p.positions for p in response.trajectory.points])
    arrivals = [t for t, m in run.got['trajectory'] if len(m.points) == len(wanted) and
                np.allclose([p.positions for p in m.points], wanted)]
    assert arrivals, 'the utterance did not reach the arm'
    # while it plays the stream leaves the arm to it, and it takes over after its last frame
    plays = (to_ns(response.frames[-1].header.stamp) - to_ns(response.trajectory.header.stamp)) / 1e9
    during = [t for t, _ in run.got['trajectory'] if arrivals[0] < t < arrivals[0] + plays - 0.2]
    assert not during, f'{len(during)} streamed trajectories cut into the utterance'
    assert any(t > arrivals[0] + plays for t, _ in run.got['trajectory'])
    check_trajectories(run, tracking=False)      # none rejected, zero limit violations, joins included
