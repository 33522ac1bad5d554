"""Bad input and faults against the nodes running as processes: each cause is logged once (with
what to do), the node keeps running, and nothing invalid reaches the arm."""

from __future__ import annotations

import random
import subprocess
import sys
import threading
import time

import numpy as np
import pytest

rclpy = pytest.importorskip('rclpy', reason='rclpy is not importable: run the tests through make test')

from inputs import espeak  # noqa: E402
from node_processes import running_pipeline  # noqa: E402
from pipeline_checks import (  # noqa: E402
    ROBOT,
    check_trajectories,
    play_and_collect,
    wait_for_arm_status,
    wait_for_audio_matched,
    wait_for_status,
)
from rcl_interfaces.srv import SetParameters  # noqa: E402
from rclpy.parameter import Parameter  # noqa: E402
from rclpy.qos import qos_profile_sensor_data  # noqa: E402
from ros_env import NodeProcess, executable, isolated_ros_env  # noqa: E402
from trajectory_msgs.msg import JointTrajectory  # noqa: E402
from waiting import logged_once, settled, steady_publishing, wait_until  # noqa: E402

from cospeech_ros.features.audio import read_wav  # noqa: E402
from cospeech_ros.launch_description import default_params_file  # noqa: E402
from cospeech_ros.nodes.prosody_node import IDLE_FLUSH_S  # noqa: E402
from cospeech_ros.ros.audio_stream import audio_chunks, publish_paced  # noqa: E402
from cospeech_ros.ros.bag import write_audio_bag  # noqa: E402
from cospeech_ros.ros.node_tools import OncePerCause  # noqa: E402
from cospeech_ros.ros.stamps import time_msg  # noqa: E402
from cospeech_ros.ros.trajectory import rejection_reason  # noqa: E402
from cospeech_ros_msgs.msg import AudioChunk, Prosody  # noqa: E402

REPEAT = 10          # every bad input is sent this many times; its cause must be logged once


class Rig:
    def __init__(self, node, log, nodes, tmp) -> None:
        self.node, self.log, self.nodes, self.tmp = node, log, nodes, tmp
        self.audio = node.create_publisher(AudioChunk, '/robot_speech', qos_profile_sensor_data)
        self.prosody = node.create_publisher(Prosody, '/prosody', 50)
        self.stamp_ns = time.time_ns()
        self.log_start: dict[str, int] = {}

    def send_audio(self, samples, rate=16000, encoding='S16LE', channels=1, chunk_s=0.02,
                   stamp_ns=None, data=None) -> None:
        """Chunks of `samples` ((n,) or (n, channels)) at real time, stamped consecutively."""
        self.stamp_ns = stamp_ns if stamp_ns is not None else self.stamp_ns
        clock_rate = rate or 16000             # a rate of 0 is the bad input, not the audio clock
        chunks = audio_chunks(samples, clock_rate, self.stamp_ns, max(1, round(chunk_s * clock_rate)),
                              encoding if data is None else 'F32LE')

        def publish(msg):
            msg.sample_rate, msg.encoding = rate, encoding
            if data is not None:
                msg.data = data
            self.audio.publish(msg)

        # real time, but a long chunk every 50 ms at most
        with steady_publishing():
            publish_paced(publish, chunks, clock_rate, rate=max(1.0, chunk_s / 0.05))
        self.stamp_ns += round(len(samples) * 1e9 / clock_rate)

    def set_parameter(self, node_name: str, name: str, value):
        client = self.node.create_client(SetParameters, f'/{node_name}/set_parameters')
        assert client.wait_for_service(timeout_sec=10)
        request = SetParameters.Request(parameters=[Parameter(name, value=value).to_parameter_msg()])
        result = client.call(request, timeout_sec=10).results[0]
        self.node.destroy_client(client)
        return result

    def start_test(self) -> None:
        self.log_start = {name: len(process.output()) for name, process in self.nodes.items()}

    def logged(self, node_name: str, text: str) -> int:
        """How often `text` is in what the node logged during this test, once it is there and
        the log is quiet (a cause logged in an earlier test may rightly be logged again here,
        after it cleared)."""
        start = self.log_start.get(node_name, 0)
        return logged_once(lambda: self.nodes[node_name].output()[start:], text)

    def alive(self) -> None:
        for process in self.nodes.values():
            assert process.alive, f'{process.name} exited:\n{process.output()[-3000:]}'


@pytest.fixture(scope='module')
def rig(tmp_path_factory):
    tmp = tmp_path_factory.mktemp('faults')
    with running_pipeline(tmp, 'faults_test') as (node, log, nodes):
        rig = Rig(node, log, nodes, tmp)
        wait_until(rig.audio.get_subscription_count, 30, 'prosody_node subscribed to /robot_speech')
        wait_for_audio_matched(node)
        yield rig
        rig.alive()


@pytest.fixture(autouse=True)
def log_from_here(request):
    """Each test judges only what the nodes logged while it ran."""
    if 'rig' in request.fixturenames:
        request.getfixturevalue('rig').start_test()


@pytest.fixture(scope='module')
def speech(tmp_path_factory):
    return read_wav(espeak(tmp_path_factory.mktemp('faults_speech') / 's.wav',
                           'Testing the pipeline with something to say.'))


def frames_after(rig, action) -> list:
    """The Prosody frames that `action` produces, once they stop coming (the flush included)."""
    rig.log.clear()
    action()
    started = time.monotonic()
    frames = lambda: len(rig.log.snapshot()['prosody'])  # noqa: E731
    # a long chunk is analysed as a whole before anything comes out
    wait_until(frames, 30, 'the first Prosody frame')
    # quiet for longer than prosody_node waits before it flushes a stream whose audio stopped,
    # so the flush belongs to this action and not to the next one
    count = settled(frames, IDLE_FLUSH_S + 0.5, 60, 'Prosody frames')
    print(f'{count} frames in {time.monotonic() - started:.1f} s')
    return [m for _, m in rig.log.snapshot()['prosody']]


@pytest.mark.parametrize('case, message', [
    ('nan', 'NaN or Inf'), ('inf', 'NaN or Inf'), ('encoding', 'unknown encoding'),
    ('empty', 'ignoring empty audio chunks'), ('odd_bytes', 'not a whole number of'),
    ('zero_rate', 'sample_rate must be > 0'),
])
def test_unusable_audio_is_dropped_with_one_message(rig, case, message):
    noise = np.random.default_rng(0).uniform(-0.5, 0.5, 320)
    for _ in range(REPEAT):
        if case in ('nan', 'inf'):
            bad = noise.copy()
            bad[5] = np.nan if case == 'nan' else np.inf
            rig.send_audio(bad, encoding='F32LE')
        elif case == 'encoding':
            rig.send_audio(noise, encoding='MP3', data=b'\x00' * 640)
        elif case == 'empty':
            rig.send_audio(noise, data=b'')
        elif case == 'odd_bytes':
            rig.send_audio(noise, data=b'\x00' * 641)
        else:
            rig.send_audio(noise, rate=0, data=b'\x00' * 640)
    # logged once; NaN and Inf are one cause, so the Inf case, right after the NaN one (within
    # OncePerCause's quiet spell), may add nothing new to the log
    assert logged_once(rig.nodes['prosody_node'].output, message) >= 1
    start = rig.log_start['prosody_node']
    during = settled(lambda: rig.nodes['prosody_node'].output()[start:].count(message), 0.5, 15,
                     'the log')
    assert during == 1 or (case == 'inf' and during == 0), during
    rig.alive()


def test_audio_praat_cannot_analyse_is_reported_again_when_it_recurs(rig, speech):
    # 2 s at 100 Hz: every analysis window is long enough, but Praat cannot compute its pitch;
    # all-zero features would read as silence, so the stream ends with the reason instead
    bad = np.random.default_rng(1).normal(0, 0.1, 200)
    cause = 'Praat could not compute the pitch'
    for _ in range(3):
        rig.send_audio(bad, rate=100, chunk_s=0.5)
    assert rig.logged('prosody_node', cause) == 1
    frames = frames_after(rig, lambda: rig.send_audio(speech.samples, speech.sample_rate))
    assert frames, 'no Prosody after the failure'
    time.sleep(OncePerCause(None).quiet_s)                # good audio, then a quiet spell
    rig.send_audio(bad, rate=100, chunk_s=0.5)            # it comes back: logged again
    wait_until(lambda: rig.nodes['prosody_node'].output().count(cause) == 2, 20,
               'the cause logged again when it recurs')
    rig.alive()


def test_a_cause_is_logged_again_only_after_it_cleared_and_stayed_quiet(monkeypatch):
    import cospeech_ros.ros.node_tools as node_tools

    clock = [100.0]
    monkeypatch.setattr(node_tools.time, 'monotonic', lambda: clock[0])
    logged = []
    once = OncePerCause(type('Logger', (), {'warning': lambda self, m: logged.append(m)})(), quiet_s=5.0)
    for _ in range(10):                  # bad and good frames alternating: one message
        once.warn('nan', 'NaN frames')
        once.clear('nan')
        clock[0] += 0.05
    clock[0] += 1.0
    once.warn('nan', 'NaN frames')       # back within the quiet spell: still the same problem
    assert len(logged) == 1 and 'nan' in once.active
    once.clear('nan')
    clock[0] += 6.0
    once.clear('nan')                    # good for longer than quiet_s: it has cleared
    assert 'nan' not in once.active
    once.warn('nan', 'NaN frames')
    assert len(logged) == 2 and 'again' in logged[1]
    clock[0] += 6.0
    once.warn('nan', 'NaN frames')       # never cleared: no new message, however long ago
    assert len(logged) == 2 and once.counts['nan'] == 13


@pytest.mark.parametrize('rate, channels', [(8000, 1), (48000, 1), (16000, 2)])
def test_other_rates_and_stereo_give_prosody(rig, speech, rate, channels):
    from scipy.signal import resample_poly

    mono = resample_poly(speech.samples, rate, speech.sample_rate)
    samples = np.column_stack([mono, 0.5 * mono]) if channels == 2 else mono
    frames = frames_after(rig, lambda: rig.send_audio(samples, rate=rate, channels=channels))
    expected = len(mono) / rate / 0.05
    assert expected - 3 <= len(frames) <= expected + 1
    assert sum(f.voiced for f in frames) > len(frames) / 3
    assert all(np.isfinite(f.features).all() for f in frames)
    rig.alive()


def test_a_ten_second_chunk_and_full_scale_clipping(rig, speech):
    long = np.tile(speech.samples, int(np.ceil(10 * speech.sample_rate / len(speech.samples))))
    long = long[:10 * speech.sample_rate]
    frames = frames_after(rig, lambda: rig.send_audio(long, rate=speech.sample_rate, chunk_s=10.0))
    assert 195 <= len(frames) <= 200 and all(np.isfinite(f.features).all() for f in frames)
    clipped = np.clip(speech.samples * 50, -1, 1)
    frames = frames_after(rig, lambda: rig.send_audio(clipped, rate=speech.sample_rate))
    assert len(frames) > 20 and all(np.isfinite(f.features).all() for f in frames)
    rig.alive()


def test_stamp_jumps_back_and_a_3_second_gap_start_new_streams(rig, speech):
    half = len(speech.samples) // 2
    rig.log.clear()
    for _ in range(3):
        rig.send_audio(speech.samples[:half], rate=speech.sample_rate)
        rig.send_audio(speech.samples[half:], rate=speech.sample_rate,
                       stamp_ns=rig.stamp_ns - 1_000_000_000)          # back by a second
    for _ in range(3):
        rig.send_audio(speech.samples[:half], rate=speech.sample_rate)
        rig.send_audio(speech.samples[half:], rate=speech.sample_rate,
                       stamp_ns=rig.stamp_ns + 3_000_000_000)          # a 3 s gap
    assert rig.logged('prosody_node', 'audio stamp jump back of') == 1
    assert rig.logged('prosody_node', 'audio gap of 3.000 s') == 1
    starts = lambda: [m.seq for _, m in rig.log.snapshot()['prosody']].count(0)  # noqa: E731
    wait_until(lambda: starts() >= 6, 15, 'every jump starting a stream at seq 0')
    rig.alive()


def test_an_empty_chunk_marked_end_of_stream_ends_the_stream_without_a_warning(rig, speech):
    """A source that learns of its end only after its last audio sends the mark alone."""
    def speak_twice():
        rig.send_audio(speech.samples, speech.sample_rate)
        mark = AudioChunk(end_of_stream=True)                 # no audio, no format: the mark only
        mark.header.stamp = time_msg(rig.stamp_ns)
        rig.audio.publish(mark)
        rig.send_audio(speech.samples, speech.sample_rate)   # its stamps go on where the first's end

    # an earlier test's stream ended (its stamps would go on into ours)
    wait_for_status(rig.node, 'prosody_node', lambda v: v['streaming'] == 'False',
                    "prosody_node's earlier stream ended")
    frames = frames_after(rig, speak_twice)
    starts = [i for i, f in enumerate(frames) if f.seq == 0]
    assert len(starts) == 2, f'streams started at frames {starts}: the mark did not end the first'
    assert [i for i, f in enumerate(frames) if f.end_of_stream] == [starts[1] - 1, len(frames) - 1]
    logged = rig.nodes['prosody_node'].output()[rig.log_start['prosody_node']:]
    assert 'empty audio' not in logged and 'sample_rate' not in logged, logged[-2000:]
    rig.alive()


def test_out_of_order_prosody_is_dropped_with_one_message(rig):
    # (A wrong feature count cannot cross the wire: Prosody.features is float32[6]; the node's
    # own check for it is tested in-process in test_nodes.py.)
    def frame(seq):
        msg = Prosody(seq=seq, f0=120.0, intensity=60.0, voiced=True)
        msg.features = np.full(6, 0.1, dtype=np.float32)
        msg.header.stamp.sec = 10
        return msg

    rig.log.clear()
    for seq in range(40):
        rig.prosody.publish(frame(seq))
        if seq % 4 == 3:
            rig.prosody.publish(frame(seq - 2))
        time.sleep(0.01)
    assert rig.logged('gesture_node', 'dropping out-of-order Prosody') == 1
    trajectories = wait_until(lambda: [m for _, m in rig.log.snapshot()['trajectory']], 10,
                              'a trajectory from the in-order frames')
    assert all(rejection_reason(t, ROBOT.joint_names) is None for t in trajectories)
    rig.alive()


@pytest.mark.parametrize('node_name, name, value, reason', [
    ('prosody_node', 'lookahead', 10.0, 'lookahead'),
    ('prosody_node', 'hop_frames', 0, 'hop_frames'),
    ('gesture_node', 'rest_after', -1.0, 'rest_after'),
    ('gesture_node', 'model', '/elsewhere.safetensors', 'read-only'),
])
def test_invalid_parameters_are_refused_with_the_reason(rig, node_name, name, value, reason):
    result = rig.set_parameter(node_name, name, value)
    assert not result.successful and reason in result.reason, result.reason
    rig.alive()


def test_parameters_changed_at_run_time_take_effect(rig, speech):
    assert rig.set_parameter('gesture_node', 'transition', 0.3).successful
    assert rig.set_parameter('prosody_node', 'lookahead', 0.2).successful
    frames = frames_after(rig, lambda: rig.send_audio(speech.samples, rate=speech.sample_rate))
    assert len(frames) > 20
    assert rig.set_parameter('prosody_node', 'lookahead', 0.1).successful
    assert rig.set_parameter('gesture_node', 'transition', 0.6).successful


def test_an_invalid_parameter_at_startup_is_a_clear_fatal_error(tmp_path):
    env = isolated_ros_env(tmp_path)
    result = subprocess.run([str(executable('prosody_node')), '--ros-args', '--params-file',
                             str(default_params_file()), '-p', 'lookahead:=10.0'],
                            env=env, capture_output=True, text=True, timeout=60)
    assert result.returncode == 1
    assert 'cannot start' in result.stderr and 'lookahead' in result.stderr
    assert 'Traceback' not in result.stderr


SPIN_NODE_CHILD = """
import sys, rclpy
from rclpy.node import Node
from cospeech_ros.ros.node_tools import spin_node

class Failing(Node):
    # raises RuntimeError from a callback, after shutting the context down as rclpy's SIGINT
    # handler does (argv[1] == 'signal') or with the context still up (a real error)
    def __init__(self):
        super().__init__('failing')
        self.create_timer(0.05, self.fail)

    def fail(self):
        if sys.argv[1] == 'signal':
            rclpy.shutdown()
        raise RuntimeError('Unable to convert call argument')

spin_node(Failing, None, 'failing')
"""


@pytest.mark.parametrize(('case', 'clean'), [('signal', True), ('error', False)])
def test_spin_node_tells_a_signal_inside_rclpy_from_a_real_error(tmp_path, case, clean):
    """A call into a context shut down under it surfaces from rclpy's C++ as RuntimeError;
    after the context shut down it is a clean exit, with the context up a real error."""
    result = subprocess.run([sys.executable, '-c', SPIN_NODE_CHILD, case], env=isolated_ros_env(tmp_path),
                            capture_output=True, text=True, timeout=60)
    if clean:
        assert result.returncode == 0 and 'Traceback' not in result.stderr, result.stderr
    else:
        assert result.returncode == 1 and 'Unable to convert call argument' in result.stderr


def gesture_status(rig) -> dict[str, str]:
    """gesture_node's latest diagnostics (it publishes them once a second)."""
    return wait_for_status(rig.node, 'gesture_node', lambda values: True, 'diagnostics from gesture_node', 10)


def test_the_arm_rejecting_trajectories(rig, speech, tmp_path):
    before = wait_for_arm_status(rig.log)
    desyncs = int(gesture_status(rig).get('count desync', 0))
    assert rig.set_parameter('sim_arm_node', 'active', False).successful
    # gesture_node gestures while the controller refuses everything: the arm stays at rest
    rig.send_audio(speech.samples, rate=speech.sample_rate)
    invalid = JointTrajectory(joint_names=['not_a_joint'])
    publisher = rig.node.create_publisher(JointTrajectory, f'/{ROBOT.controller}/joint_trajectory',
                                          2 * REPEAT)
    # (a new publisher's first messages are lost until it has matched the arm's subscription,
    # besides this node's own log)
    wait_until(lambda: publisher.get_subscription_count() >= 2, 10, "the arm's subscription matched")
    for _ in range(REPEAT):
        publisher.publish(invalid)
        time.sleep(0.02)
    assert rig.set_parameter('sim_arm_node', 'active', True).successful
    for _ in range(REPEAT):
        publisher.publish(invalid)
        time.sleep(0.02)
    rig.node.destroy_publisher(publisher)
    wait_until(lambda: int(wait_for_arm_status(rig.log)['rejected']) - int(before['rejected'])
               > 2 * REPEAT, 10, 'the arm counting every refused trajectory')
    assert rig.logged('sim_arm_node', 'the controller is not active') == 1
    assert rig.logged('sim_arm_node', "unknown joints ['not_a_joint']") == 1
    # gesture_node replanned from the measured joints: logged (now, or in an earlier test whose
    # burst of frames the arm could not follow, less than OncePerCause's quiet spell ago)
    assert int(gesture_status(rig)['count desync']) > desyncs
    assert 'going on from its measured position' in rig.nodes['gesture_node'].output()
    # the controller comes back mid-speech, with the arm where it stayed (rest) and gesture_node's
    # plan somewhere in a gesture: the first trajectory it accepts starts near the arm, not on
    # the plan (a rush), README's bound: velocity x lead_time + resync_threshold
    settled(lambda: len(rig.log.snapshot()['trajectory']), 2.0, 30, 'trajectories of the earlier speech')
    assert rig.set_parameter('sim_arm_node', 'active', False).successful
    speaking = threading.Thread(target=rig.send_audio, args=(speech.samples,),
                                kwargs={'rate': speech.sample_rate})
    speaking.start()
    begun = time.monotonic()
    wait_until(lambda: sum(t > begun for t, _ in rig.log.snapshot()['trajectory']) >= 10, 30,
               'gesture_node gesturing while the controller refuses')
    assert rig.set_parameter('sim_arm_node', 'active', True).successful
    back = time.monotonic()
    speaking.join(60)
    got = rig.log.snapshot()
    arrived, first = next((t, m) for t, m in got['trajectory'] if t > back)
    arm = np.array([m.position for t, m in got['joints'] if t <= arrived][-1])
    np.testing.assert_allclose(arm, ROBOT.rest, atol=1e-3)      # it did not move while refusing
    reach = ROBOT.limits.velocity * 0.15 + 0.1       # lead_time, resync_threshold (config/gesture.yaml)
    assert np.all(np.abs(np.array(first.points[0].positions) - arm) <= reach)
    # and the pipeline works again
    settled(lambda: len(rig.log.snapshot()['trajectory']), 2.0, 30, 'trajectories of that speech')
    bag = tmp_path / 'after_faults'
    write_audio_bag(read_wav(espeak(tmp_path / 'ok.wav', 'And everything works again.')), bag)
    run = play_and_collect(rig.node, rig.log, bag)
    check_trajectories(run, tracking=False)     # (the arm's worst error includes the faults')
    rig.alive()


def test_speech_node_ends_cleanly_on_every_sigint(tmp_path):
    """speech_node spins its action on threads of its own; they are joined before the process
    exits, and a signal while it starts (the node built, the executor not yet) ends it as
    cleanly, so a SIGINT never aborts it ('terminate called without an active exception', exit
    -6, which made `ros2 launch` exit 1)."""
    env = isolated_ros_env(tmp_path)
    delays = random.Random(7).choices(range(0, 40, 2), k=20)
    for k in range(20):
        (tmp_path / f'{k}').mkdir()
        node = NodeProcess('speech_node', env, tmp_path / f'{k}', ('-p', 'playback:=null'))
        wait_until(lambda node=node: 'speech_node: espeak-ng' in node.output(), 30, 'speech_node up')
        # the node logs that line at the end of its constructor: within a few ms of it the
        # signal lands while the executor is being built (seen once in CI)
        time.sleep(delays[k] / 1000)
        code = node.stop()
        assert code == 0 and 'Traceback' not in node.output() and 'terminate' not in node.output(), \
            f'run {k}: exit {code}\n{node.output()[-2000:]}'
