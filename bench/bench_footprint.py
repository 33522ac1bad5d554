"""Start-up, import time, memory and the GenerateGesture service's response time.

* import time of each node's module (`python -c 'import ...'`, median of `--repeats`);
* start-up: a microphone (this process) already publishes speech at real time when both nodes
  are started as processes with the shipped YAML; times from the processes' start to the audio
  subscription matching, the first Prosody frame and the first trajectory (median of
  `--repeats` cold starts);
* resident memory of each node after start-up;
* GenerateGesture for a 10 s utterance (publish = false), after `--warmup` calls: median and
  p95 of the round trip seen by a client in another process.

    scripts/env.sh python bench/bench_footprint.py
    scripts/env.sh python bench/bench_footprint.py --repeats 1 --calls 3 --json out.json
"""

from __future__ import annotations

import argparse
import json
import os
import statistics
import subprocess
import sys
import tempfile
import threading
import time
from pathlib import Path

import numpy as np
from live import NODES, RATE_HZ, speech, write_json
from ros_env import NodeProcess, isolated_ros_env

MODULES = {'prosody_node': 'cospeech_ros.nodes.prosody_node',
           'gesture_node': 'cospeech_ros.nodes.gesture_node'}
CHUNK = 512


def import_seconds(module: str) -> float:
    code = f'import time; t = time.perf_counter(); import {module}; print(time.perf_counter() - t)'
    out = subprocess.run([sys.executable, '-c', code], check=True, capture_output=True, text=True)
    return float(out.stdout.strip().splitlines()[-1])


class Microphone:
    """Publishes `samples` on /audio at real time from a thread (looping) between start and stop."""

    def __init__(self, node, samples: np.ndarray) -> None:
        from rclpy.qos import qos_profile_sensor_data

        from cospeech_ros_msgs.msg import AudioChunk

        self.publisher = node.create_publisher(AudioChunk, '/robot_speech', qos_profile_sensor_data)
        self.samples = samples
        self.running, self.thread = False, None

    def start(self) -> None:
        self.running = True
        self.thread = threading.Thread(target=self.run, daemon=True)
        self.thread.start()

    def run(self) -> None:
        from cospeech_ros.ros.audio_stream import audio_chunks, publish_paced

        chunks = audio_chunks(self.samples, RATE_HZ, time.time_ns(), CHUNK, loop=True)
        publish_paced(self.publisher.publish, chunks, RATE_HZ, keep_going=lambda: self.running)

    def stop(self) -> None:
        self.running = False
        if self.thread is not None:
            self.thread.join()


def cold_start(node, microphone: Microphone, events: dict, env: dict, log_dir: Path,
               calls: int, warmup: int) -> dict:
    from cospeech_ros.features.audio import encode_pcm
    from cospeech_ros_msgs.msg import AudioChunk
    from cospeech_ros_msgs.srv import GenerateGesture

    events.clear()
    microphone.start()
    started = time.monotonic()
    nodes = {name: NodeProcess(name, env, log_dir) for name in NODES}
    result = {}
    try:
        deadline = started + 60
        while 'first_trajectory' not in events and time.monotonic() < deadline:
            if 'audio_subscribed' not in events and microphone.publisher.get_subscription_count():
                events['audio_subscribed'] = time.monotonic()
            time.sleep(0.005)
        result = {f'{k}_s': round(v - started, 3) for k, v in events.items()}
        time.sleep(1.0)
        result['rss_mb'] = {name: round(p.rss_mb(), 1) for name, p in nodes.items()}
        microphone.stop()
        if calls:
            client = node.create_client(GenerateGesture, '/gesture_node/generate_gesture')
            client.wait_for_service(timeout_sec=30)
            request = GenerateGesture.Request(seed=0, publish=False)
            request.audio = AudioChunk(sample_rate=RATE_HZ, channels=1, encoding='S16LE',
                                       data=encode_pcm(microphone.samples[:10 * RATE_HZ], 'S16LE'))
            times = []
            for k in range(warmup + calls):
                t = time.perf_counter()
                response = client.call(request, timeout_sec=30)
                if response is None or not response.success:
                    raise RuntimeError(f'GenerateGesture failed: {response and response.message}')
                if k >= warmup:
                    times.append(time.perf_counter() - t)
            result['generate_gesture_10s'] = {
                'median_ms': round(1e3 * statistics.median(times), 1),
                'p95_ms': round(1e3 * float(np.percentile(times, 95)), 1), 'calls': calls,
                'frames': len(response.frames)}
    finally:
        microphone.stop()
        for process in nodes.values():
            process.stop()
    return result


def main(argv=None) -> dict:
    p = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    p.add_argument('--repeats', type=int, default=3)
    p.add_argument('--calls', type=int, default=20)
    p.add_argument('--warmup', type=int, default=3)
    p.add_argument('--json', help='also write the results here')
    args = p.parse_args(argv)
    result = {'import_s': {name: round(statistics.median(import_seconds(m) for _ in range(args.repeats)), 3)
                           for name, m in MODULES.items()}}
    import rclpy
    from rclpy.executors import SingleThreadedExecutor
    from trajectory_msgs.msg import JointTrajectory

    from cospeech_ros.retarget.robot import RobotConfig
    from cospeech_ros_msgs.msg import Prosody

    samples = speech(0.5)
    starts = []
    with tempfile.TemporaryDirectory() as logs:
        env = isolated_ros_env(logs)
        os.environ.update(env)
        rclpy.init()
        node = rclpy.create_node('footprint')
        events = {}
        node.create_subscription(Prosody, '/prosody',
                                 lambda m: events.setdefault('first_prosody', time.monotonic()), 10)
        node.create_subscription(JointTrajectory, f'/{RobotConfig.load("sim").controller}/joint_trajectory',
                                 lambda m: events.setdefault('first_trajectory', time.monotonic()), 10)
        microphone = Microphone(node, samples)
        executor = SingleThreadedExecutor()
        executor.add_node(node)
        threading.Thread(target=executor.spin, daemon=True).start()
        try:
            for k in range(args.repeats):
                last = k == args.repeats - 1
                starts.append(cold_start(node, microphone, events, env, Path(logs),
                                         args.calls if last else 0, args.warmup))
        finally:
            executor.shutdown()
            node.destroy_node()
            rclpy.try_shutdown()
    keys = ('audio_subscribed_s', 'first_prosody_s', 'first_trajectory_s')
    result['startup_s'] = {k: round(statistics.median(s[k] for s in starts), 3)
                           for k in keys if all(k in s for s in starts)}
    result['startup_runs'] = starts
    result['rss_mb_after_startup'] = starts[-1].get('rss_mb', {})
    result['generate_gesture_10s'] = starts[-1].get('generate_gesture_10s')
    print(json.dumps({k: v for k, v in result.items() if k != 'startup_runs'}, indent=1))
    write_json(args.json, result)
    return result


if __name__ == '__main__':
    main()
