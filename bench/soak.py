"""Soak: half an hour of speech through prosody_node and gesture_node, faster than real time.

The nodes run as processes with the shipped YAML; this process streams one continuous audio
stream (espeak-ng sentences in English and Japanese with pauses of 0.3-3 s, repeated to the
requested length) into /audio in 100 ms chunks at `--rate` times real time, and reports:

* memory: resident size of each node after warm-up and at the end (growth = end - warm-up);
* Prosody frames dropped (seq numbers missing), duplicated, stream restarts, versus the frames
  the audio holds;
* latency percentiles: audio chunk published -> the Prosody frames it completes arrive; Prosody
  frame arrives -> the trajectory of its hop arrives;
* trajectories that joint_trajectory_controller would reject (must be 0).

    scripts/env.sh python bench/soak.py                     # 30 min of audio at 4x: ~8 min
    scripts/env.sh python bench/soak.py --minutes 2 --json out/soak.json
"""

from __future__ import annotations

import argparse
import json
import os
import subprocess
import sys
import tempfile
import threading
import time
from pathlib import Path

import numpy as np

SENTENCES = [('en-us', 'Hello! I am a robot, and I like to talk with my hands.'),
             ('en-gb', 'When the pitch of my voice goes up, my hands go a little higher.'),
             ('en-us', 'Speaking louder makes my gestures bigger, as people do.'),
             ('ja', 'こんにちは。私はロボットです。よろしくお願いします。'),
             ('ja', '今日はいい天気ですね。散歩に行きましょう。'),
             ('en-us', 'Well, that depends on what you mean by a long pause.'),
             ('en-gb', 'Let me think about it for a moment.'),
             ('ja', 'それはとても面白い話ですね。')]
RATE_HZ = 16000
CHUNK_S = 0.1


def speech(minutes: float, seed: int = 0) -> np.ndarray:
    """`minutes` of 16 kHz speech: the sentences in random order, voices and pauses."""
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


def percentiles(values) -> dict:
    values = np.asarray(values) * 1e3
    if not len(values):
        return {}
    return {f'p{q}_ms': round(float(np.percentile(values, q)), 1) for q in (50, 95, 99)} | \
        {'max_ms': round(float(values.max()), 1)}


def run(samples: np.ndarray, rate: float, log_dir: Path) -> dict:
    import rclpy
    from rclpy.executors import SingleThreadedExecutor
    from rclpy.qos import qos_profile_sensor_data
    from tqdm import tqdm
    from trajectory_msgs.msg import JointTrajectory

    from cospeech_ros.features.audio import encode_pcm
    from cospeech_ros.retarget.robot import RobotConfig
    from cospeech_ros.ros.processes import NodeProcess
    from cospeech_ros.ros.trajectory import rejection_reason
    from cospeech_ros_msgs.msg import AudioChunk, Prosody

    env = dict(os.environ, ROS_AUTOMATIC_DISCOVERY_RANGE='LOCALHOST', ROS_LOG_DIR=str(log_dir),
               ROS_DOMAIN_ID=str(100 + os.getpid() % 100))
    os.environ.update(env)
    robot = RobotConfig.load('sim')
    nodes = {name: NodeProcess(name, env, log_dir) for name in ('prosody_node', 'gesture_node')}
    rclpy.init()
    node = rclpy.create_node('soak')
    lock = threading.Lock()
    prosody, trajectories = [], []
    node.create_subscription(Prosody, '/prosody', lambda m: prosody.append((time.monotonic(), m.seq)), 1000)

    def on_trajectory(msg):
        with lock:
            trajectories.append((time.monotonic(), rejection_reason(msg, robot.joint_names) is None))

    node.create_subscription(JointTrajectory, f'/{robot.controller}/joint_trajectory', on_trajectory, 1000)
    publisher = node.create_publisher(AudioChunk, '/audio', qos_profile_sensor_data)
    executor = SingleThreadedExecutor()
    executor.add_node(node)
    threading.Thread(target=executor.spin, daemon=True).start()
    deadline = time.monotonic() + 60
    while (publisher.get_subscription_count() == 0 or not node.count_publishers(
            f'/{robot.controller}/joint_trajectory')) and time.monotonic() < deadline:
        time.sleep(0.1)
    time.sleep(1.0)
    step = round(CHUNK_S * RATE_HZ)
    sent = []                           # (monotonic time published, audio seconds up to then)
    memory = {name: [] for name in nodes}
    stamp0 = time.time_ns()
    started = time.monotonic()
    for k, i in enumerate(tqdm(range(0, len(samples), step), desc=f'soak at {rate}x', unit='chunk')):
        msg = AudioChunk(sample_rate=RATE_HZ, channels=1, encoding='S16LE',
                         data=encode_pcm(samples[i:i + step], 'S16LE'))
        msg.header.stamp.sec, msg.header.stamp.nanosec = divmod(stamp0 + round(i / RATE_HZ * 1e9), 10**9)
        publisher.publish(msg)
        sent.append((time.monotonic(), (i + step) / RATE_HZ))
        if k % 50 == 0:
            for name, process in nodes.items():
                memory[name].append((sent[-1][1], process.rss_mb()))
        delay = started + (i + step) / RATE_HZ / rate - time.monotonic()
        if delay > 0:
            time.sleep(delay)
    time.sleep(3.0)
    executor.shutdown()
    alive = {name: p.alive for name, p in nodes.items()}
    for process in nodes.values():
        process.stop()
    node.destroy_node()
    rclpy.try_shutdown()
    return {'prosody': prosody, 'trajectories': trajectories, 'sent': sent, 'memory': memory,
            'alive': alive, 'wall_s': time.monotonic() - started}


def summarise(result: dict, seconds: float, rate: float, lookahead: float = 0.1) -> dict:
    arrivals = np.array([t for t, _ in result['prosody']])
    seqs = np.array([s for _, s in result['prosody']], dtype=np.int64)
    restarts = int(np.sum(np.diff(seqs) < 0)) if len(seqs) else 0
    unique = len(np.unique(seqs))
    from cospeech_ros.features.prosody import SAMPLES_PER_FRAME, sample_times

    expected = len(sample_times(seconds)) // SAMPLES_PER_FRAME      # the authors' frame count
    # audio up to the end of frame k plus the lookahead completes it: when was that published?
    sent_t = np.array([t for t, _ in result['sent']])
    sent_audio = np.array([a for _, a in result['sent']])
    needed = np.minimum((seqs + 1) * 0.05 + lookahead, sent_audio[-1])
    completed = sent_t[np.searchsorted(sent_audio, needed - 1e-9)]
    prosody_latency = arrivals - completed
    traj_t = np.array([t for t, _ in result['trajectories']])
    before = np.searchsorted(arrivals, traj_t) - 1
    gesture_latency = traj_t[before >= 0] - arrivals[before[before >= 0]]
    memory = {}
    for name, series in result['memory'].items():
        warm = [mb for audio_s, mb in series if audio_s >= 60] or [mb for _, mb in series]
        memory[name] = {'rss_after_warmup_mb': round(warm[0], 1), 'rss_end_mb': round(series[-1][1], 1),
                        'growth_mb': round(series[-1][1] - warm[0], 1)}
    return {
        'audio_minutes': round(seconds / 60, 2), 'rate': rate, 'wall_seconds': round(result['wall_s'], 1),
        'nodes_alive_at_end': result['alive'],
        'prosody_frames_expected': expected, 'prosody_frames_received': len(seqs),
        'prosody_frames_dropped': int(seqs.max() + 1 - unique) if len(seqs) else expected,
        'prosody_frames_duplicated': int(len(seqs) - unique), 'prosody_stream_restarts': restarts,
        'trajectories': len(traj_t), 'trajectories_invalid': sum(not ok for _, ok in result['trajectories']),
        'latency_audio_to_prosody': percentiles(prosody_latency),
        'latency_prosody_to_trajectory': percentiles(gesture_latency),
        'memory': memory,
    }


def main(argv=None) -> dict:
    p = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    p.add_argument('--minutes', type=float, default=30.0, help='minutes of audio')
    p.add_argument('--rate', type=float, default=4.0, help='times real time')
    p.add_argument('--json', help='also write the summary here')
    args = p.parse_args(argv)
    samples = speech(args.minutes)
    with tempfile.TemporaryDirectory() as logs:
        result = run(samples, args.rate, Path(logs))
    summary = summarise(result, len(samples) / RATE_HZ, args.rate)
    print(json.dumps(summary, indent=1))
    if args.json:
        Path(args.json).parent.mkdir(parents=True, exist_ok=True)
        Path(args.json).write_text(json.dumps(summary, indent=1))
    return summary


if __name__ == '__main__':
    sys.exit(0 if main() else 1)
