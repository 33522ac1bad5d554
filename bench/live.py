"""The nodes as processes, fed one continuous audio stream the way a robot's microphone feeds them.

Shared by the soak (faster than real time) and the latency benchmark (real time): `speech` makes
the audio, `stream_through_nodes` starts prosody_node and gesture_node with the shipped YAML
(plus overrides), publishes the audio in chunks paced at `rate` times real time, and records
when every Prosody frame and trajectory arrived, the nodes' memory and CPU time.
"""

from __future__ import annotations

import json
import os
import subprocess
import sys
import tempfile
import threading
import time
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np

# the ROS isolation and node processes the tests use (cospeech_ros/test/ros_env.py)
sys.path.insert(0, str(Path(__file__).resolve().parents[1] / 'cospeech_ros' / 'test'))
from ros_env import NodeProcess, isolated_ros_env

SENTENCES = [('en-us', 'Hello! I am a robot, and I like to talk with my hands.'),
             ('en-gb', 'When the pitch of my voice goes up, my hands go a little higher.'),
             ('en-us', 'Speaking louder makes my gestures bigger, as people do.'),
             ('ja', 'こんにちは。私はロボットです。よろしくお願いします。'),
             ('ja', '今日はいい天気ですね。散歩に行きましょう。'),
             ('en-us', 'Well, that depends on what you mean by a long pause.'),
             ('en-gb', 'Let me think about it for a moment.'),
             ('ja', 'それはとても面白い話ですね。')]
RATE_HZ = 16000
NODES = ('prosody_node', 'gesture_node')


def speech(minutes: float, seed: int = 0) -> np.ndarray:
    """`minutes` of 16 kHz speech: the sentences in random order, two pitches, 0.3-3 s pauses."""
    from scipy.signal import resample_poly

    from cospeech_ros.features.audio import read_wav

    rng = np.random.default_rng(seed)
    clips = []
    with tempfile.TemporaryDirectory() as tmp:
        for i, (voice, text) in enumerate(SENTENCES):
            for pitch in (35, 65):
                path = Path(tmp) / f'{i}_{pitch}.wav'
                subprocess.run(['espeak-ng', '-v', voice, '-p', str(pitch), '-w', str(path), text],
                               check=True)
                audio = read_wav(path)
                clips.append(resample_poly(audio.samples, RATE_HZ, audio.sample_rate))
    parts, total = [], 0
    while total < minutes * 60 * RATE_HZ:
        clip = clips[rng.integers(len(clips))]
        pause = np.zeros(round(rng.uniform(0.3, 3.0) * RATE_HZ))
        parts += [clip, pause]
        total += len(clip) + len(pause)
    return np.concatenate(parts)[:round(minutes * 60 * RATE_HZ)]


def cpu_seconds(pid: int) -> float:
    """User + system CPU time of a process (Linux /proc; what `top` integrates)."""
    fields = Path(f'/proc/{pid}/stat').read_text().rsplit(')', 1)[1].split()
    return (int(fields[11]) + int(fields[12])) / os.sysconf('SC_CLK_TCK')


def write_json(path: str | None, data) -> None:
    """The benchmarks' --json output (nothing when no path is given)."""
    if path:
        Path(path).parent.mkdir(parents=True, exist_ok=True)
        Path(path).write_text(json.dumps(data, indent=1))


def percentiles(values_s) -> dict:
    values = np.asarray(values_s, dtype=float) * 1e3
    if not len(values):
        return {}
    return {f'p{q}_ms': round(float(np.percentile(values, q)), 1) for q in (50, 95, 99)} | \
        {'max_ms': round(float(values.max()), 1)}


@dataclass
class LiveRecord:
    """What one run saw; times are time.monotonic() seconds."""

    started: float = 0.0                 # first audio sample's capture time
    chunk: int = 0                       # samples per AudioChunk
    rate: float = 1.0
    processes_started: float = 0.0
    prosody: list = field(default_factory=list)        # (arrival, seq)
    trajectories: list = field(default_factory=list)   # (arrival, acceptable to the controller)
    sent: list = field(default_factory=list)           # (published, samples sent so far)
    memory: dict = field(default_factory=dict)         # node -> [(audio s, RSS MiB)]
    cpu: dict = field(default_factory=dict)            # node -> [(monotonic, CPU s)]
    alive: dict = field(default_factory=dict)
    wall_s: float = 0.0
    load: int = 0                        # CPU-bound processes that ran beside the nodes

    def capture_time(self, sample: int) -> float:
        """When the microphone captured `sample` (at rate 1 the chunk stamps are this clock)."""
        return self.started + sample / RATE_HZ / self.rate


def stream_through_nodes(samples: np.ndarray, log_dir: Path, rate: float = 1.0, chunk: int = 512,
                         gesture_args: tuple[str, ...] = (), prosody_args: tuple[str, ...] = (),
                         progress: str | None = None) -> LiveRecord:
    """Stream `samples` (16 kHz) through both nodes; `*_args` are 'name:=value' overrides."""
    import rclpy
    from rclpy.executors import SingleThreadedExecutor
    from rclpy.qos import qos_profile_sensor_data
    from tqdm import tqdm
    from trajectory_msgs.msg import JointTrajectory

    from cospeech_ros.retarget.robot import RobotConfig
    from cospeech_ros.ros.audio_stream import audio_chunks, publish_paced
    from cospeech_ros.ros.trajectory import rejection_reason
    from cospeech_ros_msgs.msg import AudioChunk, Prosody

    env = isolated_ros_env(log_dir)
    os.environ.update(env)
    robot = RobotConfig.load('sim')
    record = LiveRecord(chunk=chunk, rate=rate, processes_started=time.monotonic())
    args = {'prosody_node': tuple(prosody_args), 'gesture_node': tuple(gesture_args)}
    nodes = {name: NodeProcess(name, env, log_dir, sum((('-p', a) for a in args[name]), ()))
             for name in NODES}
    rclpy.init()
    node = rclpy.create_node('live_audio')
    lock = threading.Lock()
    node.create_subscription(Prosody, '/prosody',
                             lambda m: record.prosody.append((time.monotonic(), m.seq)), 1000)

    def on_trajectory(msg):
        arrival = time.monotonic()
        with lock:
            record.trajectories.append((arrival, rejection_reason(msg, robot.joint_names) is None))

    node.create_subscription(JointTrajectory, f'/{robot.controller}/joint_trajectory', on_trajectory, 1000)
    publisher = node.create_publisher(AudioChunk, '/robot_speech', qos_profile_sensor_data)
    executor = SingleThreadedExecutor()
    executor.add_node(node)
    threading.Thread(target=executor.spin, daemon=True).start()
    try:
        deadline = time.monotonic() + 60
        while (publisher.get_subscription_count() == 0 or not node.count_publishers(
                f'/{robot.controller}/joint_trajectory')) and time.monotonic() < deadline:
            time.sleep(0.05)
        time.sleep(1.0)                  # let the reliable trajectory subscription match
        record.memory = {name: [] for name in nodes}
        record.cpu = {name: [] for name in nodes}
        stamp0 = time.time_ns()
        record.started = time.monotonic()
        every = max(1, round(5 * RATE_HZ / chunk))               # bookkeeping every 5 s of audio

        def publish(msg):
            publisher.publish(msg)
            k = len(record.sent)
            sent = min((k + 1) * chunk, len(samples))
            record.sent.append((time.monotonic(), sent))
            if k % every == 0:
                for name, process in nodes.items():
                    record.memory[name].append((sent / RATE_HZ, process.rss_mb()))
                    record.cpu[name].append((time.monotonic(), cpu_seconds(process.proc.pid)))

        chunks = tqdm(audio_chunks(samples, RATE_HZ, stamp0, chunk), desc=progress, unit='chunk',
                      total=-(-len(samples) // chunk), disable=progress is None, mininterval=5.0)
        publish_paced(publish, chunks, RATE_HZ, rate, started=record.started)
        for name, process in nodes.items():
            record.cpu[name].append((time.monotonic(), cpu_seconds(process.proc.pid)))
        # The last hops and the flush: wait until trajectories stop coming (a node that fell
        # behind, e.g. on a loaded machine, is still working off its queue), at least 3 s.
        drain_end, last_count, quiet_since = time.monotonic() + 60, -1, time.monotonic()
        while time.monotonic() < drain_end:
            time.sleep(0.25)
            with lock:
                count = len(record.trajectories)
            if count != last_count:
                last_count, quiet_since = count, time.monotonic()
            elif time.monotonic() - quiet_since >= 3.0:
                break
        record.wall_s = time.monotonic() - record.started
    finally:
        executor.shutdown()
        record.alive = {name: p.alive for name, p in nodes.items()}
        for process in nodes.values():
            process.stop()
        node.destroy_node()
        rclpy.try_shutdown()
    return record


def cpu_percent(record: LiveRecord, name: str, after_s: float = 10.0) -> float:
    """CPU % of one core over the run, after `after_s` of warm-up."""
    series = record.cpu[name]
    warm = [(t, c) for t, c in series if t - record.started >= after_s] or series
    (t0, c0), (t1, c1) = warm[0], series[-1]
    return round(100 * (c1 - c0) / max(t1 - t0, 1e-9), 2)
