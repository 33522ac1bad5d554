"""prosody_node, gesture_node and speech_node as managed nodes, run as processes.

Each transition is driven through the nodes' lifecycle services, as `ros2 lifecycle set` drives
them: a configure that fails on a missing model or voice, activate -> trajectories, deactivate
in the middle of a gesture -> one glide to rest within the limits and then silence, activate
again -> gestures again; and lifecycle_manager bringing the nodes up, or ending its run with
status 1 and the node's reason.
"""

from __future__ import annotations

import contextlib
import os
import threading
import time

import numpy as np
import pytest

rclpy = pytest.importorskip('rclpy', reason='rclpy is not importable: run the tests through make test')

from diagnostic_msgs.msg import DiagnosticArray, DiagnosticStatus  # noqa: E402
from inputs import espeak  # noqa: E402
from lifecycle_msgs.msg import Transition  # noqa: E402
from lifecycle_msgs.srv import ChangeState, GetState  # noqa: E402
from limit_oracle import audit  # noqa: E402
from node_processes import spinning_test_node  # noqa: E402
from pipeline_checks import MOVED, ROBOT, TopicLog, wait_for_status  # noqa: E402
from ros_env import NodeProcess, isolated_ros_env  # noqa: E402
from std_msgs.msg import String  # noqa: E402
from waiting import wait_until  # noqa: E402

from cospeech_ros.features.audio import read_wav  # noqa: E402
from cospeech_ros.ros.bag import BagPlayer, write_audio_bag  # noqa: E402
from cospeech_ros.ros.stamps import to_seconds  # noqa: E402
from cospeech_ros_msgs.msg import AudioChunk  # noqa: E402

TRANSITIONS = {'configure': Transition.TRANSITION_CONFIGURE, 'activate': Transition.TRANSITION_ACTIVATE,
               'deactivate': Transition.TRANSITION_DEACTIVATE, 'cleanup': Transition.TRANSITION_CLEANUP,
               'shutdown': Transition.TRANSITION_INACTIVE_SHUTDOWN}
TEXT = ('Hello! I am a robot, and when I speak my arms move with my voice. Every sentence I say '
        'brings its own gestures, and they end when I stop.')


class Lifecycle:
    """`ros2 lifecycle get` and `set` from the test node."""

    def __init__(self, node) -> None:
        self.node = node

    def _call(self, kind, service: str, request, timeout: float = 30.0):
        client = self.node.create_client(kind, service)
        try:
            assert client.wait_for_service(timeout), f'no {service}'
            future = client.call_async(request)
            wait_until(future.done, timeout, f'an answer from {service}')
            return future.result()
        finally:
            self.node.destroy_client(client)

    def get(self, name: str) -> str:
        return self._call(GetState, f'/{name}/get_state', GetState.Request()).current_state.label

    def set(self, name: str, transition: str) -> bool:
        request = ChangeState.Request(transition=Transition(id=TRANSITIONS[transition]))
        return self._call(ChangeState, f'/{name}/change_state', request).success


@contextlib.contextmanager
def graph(tmp_path, test_node: str):
    saved = dict(os.environ)
    env = isolated_ros_env(tmp_path)
    os.environ.update(env)
    processes = []
    try:
        with spinning_test_node(test_node) as node:
            def start(name, *args, managed=True):
                processes.append(NodeProcess(name, env, tmp_path, tuple(args), managed=managed))
                return processes[-1]
            yield node, start
    finally:
        for process in processes:
            process.stop()
        os.environ.clear()
        os.environ.update(saved)


def moving(msg) -> bool:
    return np.abs(np.array(msg.points[-1].positions) - ROBOT.rest).max() > MOVED


def speech_bag(tmp_path, name: str):
    wav = espeak(tmp_path / f'{name}.wav', TEXT)
    bag = tmp_path / f'{name}_bag'
    write_audio_bag(read_wav(wav), bag, start_ns=time.time_ns())
    return bag


def play_in_background(node, bag) -> threading.Thread:
    player = BagPlayer(node, bag)
    assert player.wait_for_subscribers(20), 'nothing subscribes to /robot_speech'

    def run():
        try:
            player.play()
        finally:
            player.close()
    thread = threading.Thread(target=run, daemon=True)
    thread.start()
    return thread


def test_each_transition_of_prosody_node_and_gesture_node(tmp_path):
    with graph(tmp_path, 'lifecycle_test') as (node, start):
        start('prosody_node')
        gesture = start('gesture_node')
        start('sim_arm_node', managed=False)
        lifecycle = Lifecycle(node)
        log = TopicLog(node)
        for name in ('prosody_node', 'gesture_node'):
            assert lifecycle.get(name) == 'unconfigured'
        status = wait_for_status(node, 'gesture_node', lambda v: True, 'a status while unconfigured')
        assert status['lifecycle_state'] == 'unconfigured'
        for transition in ('configure', 'activate'):
            for name in ('prosody_node', 'gesture_node'):
                assert lifecycle.set(name, transition), f'{name}: {transition}'
        assert [lifecycle.get(n) for n in ('prosody_node', 'gesture_node')] == ['active', 'active']
        log.wait_for_publishers()

        # speech; gesture_node deactivated once the arm gestures
        player = play_in_background(node, speech_bag(tmp_path, 'first'))
        wait_until(lambda: any(moving(m) for _, m in log.snapshot()['trajectory']), 20,
                   'a trajectory that gestures')
        time.sleep(0.5)
        deactivated = time.monotonic()
        assert lifecycle.set('gesture_node', 'deactivate')
        answered = time.monotonic()          # the glide was published before the answer
        assert lifecycle.get('gesture_node') == 'inactive'
        assert 'deactivated: sent the arm to rest' in gesture.output()
        player.join(30)
        time.sleep(1.5)
        got = log.snapshot()
        late = [m for t, m in got['trajectory'] if t > answered + 0.3]
        assert not late, f'{len(late)} trajectories after deactivate: it did not stop'
        assert any(t > deactivated for t, _ in got['trajectory']), 'no glide to rest'
        last = got['trajectory'][-1][1]
        np.testing.assert_allclose(last.points[-1].positions, ROBOT.rest, atol=1e-3)
        joints = [(to_seconds(m.header.stamp), m) for _, m in got['joints']]
        oracle, _ = audit(ROBOT, log.delivered_trajectories(), joints)
        assert not oracle.found, f'the glide to rest breaks the limits: {oracle.found[:3]}'
        glide_end = deactivated + to_seconds(last.points[-1].time_from_start) + 0.5
        wait_until(lambda: any(t > glide_end for t, _ in log.snapshot()['joints']), 10,
                   'joint states after the glide')
        assert len(log.snapshot()['trajectory']) == len(got['trajectory']), 'trajectories while inactive'

        # active again: gestures again
        log.clear()
        assert lifecycle.set('gesture_node', 'activate')
        play_in_background(node, speech_bag(tmp_path, 'second')).join(30)
        wait_until(lambda: any(moving(m) for _, m in log.snapshot()['trajectory']), 10,
                   'gestures after activating again')

        # prosody_node deactivated mid-speech: its stream ends (the last frame marked), then nothing
        log.clear()
        player = play_in_background(node, speech_bag(tmp_path, 'third'))
        wait_until(lambda: len(log.snapshot()['prosody']) > 20, 20, 'Prosody streaming')
        assert lifecycle.set('prosody_node', 'deactivate')
        answered = time.monotonic()
        player.join(30)
        frames = log.snapshot()['prosody']
        assert frames[-1][1].end_of_stream, 'the stream in progress did not end marked'
        assert not [m for t, m in frames if t > answered + 0.3], 'Prosody after deactivate'
        assert lifecycle.set('prosody_node', 'activate')

        # cleanup and shutdown, as a ROS user ends a managed node
        for transition, state in (('deactivate', 'inactive'), ('cleanup', 'unconfigured')):
            assert lifecycle.set('gesture_node', transition) and lifecycle.get('gesture_node') == state
        assert lifecycle.set('gesture_node', 'configure') and lifecycle.get('gesture_node') == 'inactive'
        assert lifecycle.set('gesture_node', 'shutdown') and lifecycle.get('gesture_node') == 'finalized'
        assert 'Traceback' not in gesture.output()


def test_configure_fails_with_the_reason_on_a_missing_model_or_voice(tmp_path):
    with graph(tmp_path, 'lifecycle_failure_test') as (node, start):
        start('gesture_node', '-p', f'model:={tmp_path / "missing.safetensors"}')
        speech = start('speech_node', '-p', 'voice:=xx-no-such-voice')
        lifecycle = Lifecycle(node)
        arrays = []
        node.create_subscription(DiagnosticArray, '/diagnostics', arrays.append, 50)
        for name in ('gesture_node', 'speech_node'):
            assert not lifecycle.set(name, 'configure')
            assert lifecycle.get(name) == 'unconfigured'
        wait_until(lambda: {s.name for a in list(arrays) for s in a.status if s.message != 'unconfigured'}
                   >= {'gesture_node', 'speech_node'}, 10, 'both failures on /diagnostics')
        messages = {s.name: (s.level, s.message) for a in list(arrays) for s in a.status
                    if s.message != 'unconfigured'}
        level, message = messages['gesture_node']
        assert level == DiagnosticStatus.ERROR and 'configure failed' in message
        assert 'not found' in message
        level, message = messages['speech_node']
        assert level == DiagnosticStatus.ERROR and 'xx-no-such-voice' in message
        assert speech.alive and 'Traceback' not in speech.output()


def test_speech_node_deactivated_mid_utterance_stops_speaking(tmp_path):
    with graph(tmp_path, 'lifecycle_speech_test') as (node, start):
        speech = start('speech_node', '-p', 'playback:=null', '-p', 'gestures:=stream', '-p', 'latency:=0.3')
        lifecycle = Lifecycle(node)
        assert lifecycle.set('speech_node', 'configure') and lifecycle.set('speech_node', 'activate')
        chunks = []
        node.create_subscription(AudioChunk, '/robot_speech', lambda m: chunks.append(time.monotonic()), 500)
        say = node.create_publisher(String, '/say', 10)
        wait_until(lambda: say.get_subscription_count() > 0, 20, 'speech_node subscribed to /say')
        say.publish(String(data=TEXT))
        wait_until(lambda: len(chunks) > 50, 20, 'speech streamed (one second of it)')
        deactivated = time.monotonic()
        assert lifecycle.set('speech_node', 'deactivate')
        time.sleep(1.5)
        late = [t for t in chunks if t > deactivated + 0.3]
        assert not late, f'{len(late)} chunks after deactivate'
        assert 'stopped: deactivated' in speech.output()
        say.publish(String(data='Nobody hears this.'))
        time.sleep(1.5)
        assert not [t for t in chunks if t > deactivated + 0.3], 'an inactive speech_node spoke'


def test_lifecycle_manager_brings_them_up_or_ends_with_the_reason(tmp_path):
    with graph(tmp_path, 'lifecycle_manager_test') as (node, start):
        nodes = ('prosody_node', 'gesture_node', 'speech_node')
        for name in nodes:
            start(name)
        manager = start('lifecycle_manager', '-p', f'node_names:=[{", ".join(nodes)}]', managed=False)
        lifecycle = Lifecycle(node)
        wait_until(lambda: 'every managed node is active' in manager.output(), 60, 'the nodes active')
        assert [lifecycle.get(n) for n in nodes] == ['active'] * 3
        assert manager.alive
    failing = tmp_path / 'failing'
    failing.mkdir()
    with graph(failing, 'lifecycle_manager_failure_test') as (node, start):
        start('prosody_node')
        start('gesture_node', '-p', f'model:={failing / "missing.safetensors"}')
        manager = start('lifecycle_manager', managed=False)
        wait_until(lambda: not manager.alive, 60, 'the manager ending')
        assert manager.proc.returncode == 1
        out = manager.output()
        assert 'gesture_node: configure failed: ' in out and 'not found' in out, out
        assert 'Traceback' not in out
