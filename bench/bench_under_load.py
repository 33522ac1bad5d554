"""Timing and the joint limits while other processes compete for the CPU, as on a robot.

For each load (CPU-bound `python3 -c "while True: pass"` processes per core at nice 0, the way a
robot's vision, speech recognition and navigation keep its cores busy), two paths through the
nodes, each run as processes with the shipped YAML:

* speech: speech_node (`gestures: utterance`) says the sentences through the Say action, one
  of them about 10 s long. Per word, its motion minus its sound (speech/sync.py); how much the
  offset grows over an utterance (mean of the last three words minus the first three); the
  first sound after the goal was sent.
* live: a microphone-like stream (the latency benchmark's speech, 512-sample chunks stamped
  with their capture time) into prosody_node and gesture_node (`latency` 0): how long after its
  audio each pose plays (SkeletonFrame stamp minus audio stamp, p50 / p99), hops late and frames
  skipped.

In both, every trajectory goes through ros/watch.PipelineWatch: limit violations and expired
trajectories counted by retarget/audit.py from the controller's state when each message reached
this process (not the planning or playback code), the simulated controller's rejections,
gesture_node's hops not sent; and each node's CPU (% of one core, from /proc).

    scripts/env.sh python bench/bench_under_load.py                  # loads 0, 1 and 2 per core
    scripts/env.sh python bench/bench_under_load.py --loads 2 --live-seconds 30 --json out.json
"""

from __future__ import annotations

import argparse
import json
import multiprocessing
import os
import sys
import tempfile
import threading
import time
from pathlib import Path

import numpy as np

sys.path.insert(0, str(Path(__file__).resolve().parent))
from bench_speech_sync import SENTENCES
from live import RATE_HZ, cpu_seconds, speech, write_json
from ros_env import NodeProcess, isolated_ros_env

LONG = ('Before we begin, let me tell you a little about myself. I am a social robot, I like to talk '
        'with people, and when I speak, my arms move with the rhythm and the melody of my voice.')
TARGETS = {'offset_p95_ms': {0: 40.0, 1: 40.0, 2: 80.0}, 'first_sound_ms_long_idle': 300.0}


def spin() -> None:
    while True:
        pass


class Load:
    """`per_core` CPU-bound processes per core, for as long as the `with` block runs."""

    def __init__(self, per_core: int) -> None:
        self.count = per_core * os.cpu_count()

    def __enter__(self):
        self.procs = [multiprocessing.Process(target=spin, daemon=True) for _ in range(self.count)]
        for p in self.procs:
            p.start()
        return self

    def __exit__(self, *exc) -> None:
        for p in self.procs:
            p.terminate()
        for p in self.procs:
            p.join()


class Graph:
    """Node processes plus this process's rclpy node, a PipelineWatch and the skeleton frames."""

    def __init__(self, logs: Path, nodes: dict[str, tuple[str, ...]]) -> None:
        import rclpy
        from rclpy.executors import MultiThreadedExecutor

        from cospeech_ros.retarget.robot import RobotConfig
        from cospeech_ros.ros.stamps import to_ns
        from cospeech_ros.ros.watch import PipelineWatch
        from cospeech_ros_msgs.msg import SkeletonFrame

        logs.mkdir(parents=True, exist_ok=True)
        env = isolated_ros_env(logs)
        os.environ.update(env)
        self.processes = {name: NodeProcess(name, env, logs, sum((('-p', a) for a in args), ()))
                          for name, args in nodes.items()}
        rclpy.init()
        self.node = rclpy.create_node('bench_under_load')
        self.watch = PipelineWatch(self.node, RobotConfig.load('sim'))
        self.skeleton: list[tuple[int, int]] = []
        self.node.create_subscription(SkeletonFrame, '/skeleton', lambda m: self.skeleton.append(
            (to_ns(m.header.stamp), to_ns(m.audio_stamp))), 1000)
        self.executor = MultiThreadedExecutor(num_threads=2)
        self.executor.add_node(self.node)
        threading.Thread(target=self.executor.spin, daemon=True).start()

    def now_ns(self) -> int:
        return self.node.get_clock().now().nanoseconds

    def wait(self, condition, timeout: float, what: str) -> None:
        end = time.monotonic() + timeout
        while not condition():
            if time.monotonic() > end:
                logs = {n: p.output()[-1500:] for n, p in self.processes.items()}
                raise SystemExit(f'bench_under_load: {what} did not happen within {timeout} s; logs: {logs}')
            time.sleep(0.05)

    def cpu(self) -> dict[str, float]:
        return {name: cpu_seconds(p.proc.pid) for name, p in self.processes.items()}

    def close(self) -> None:
        import rclpy

        self.executor.shutdown()
        self.node.destroy_node()
        rclpy.try_shutdown()
        for process in self.processes.values():
            process.stop()


def cpu_percent(before: dict, after: dict, seconds: float) -> dict[str, float]:
    return {name: round(100 * (after[name] - before[name]) / seconds, 1) for name in before}


def speech_path(logs: Path, sentences: list[str]) -> dict:
    from rclpy.action import ActionClient

    from cospeech_ros.ros.stamps import to_ns
    from cospeech_ros.speech.sync import offset_summary, word_offsets
    from cospeech_ros_msgs.action import Say
    from cospeech_ros_msgs.srv import GenerateGesture

    wavs = logs / 'speech'
    graph = Graph(logs, {'prosody_node': (), 'gesture_node': (), 'sim_arm_node': (),
                         'speech_node': (f'wav_folder:={wavs}', 'gestures:=utterance')})
    try:
        client = ActionClient(graph.node, Say, '/skill/say')
        generate = graph.node.create_client(GenerateGesture, '/gesture_node/generate_gesture')
        graph.wait(lambda: client.server_is_ready() and generate.service_is_ready(), 90,
                   'speech_node and gesture_node coming up')

        def say(text: str) -> tuple[dict, float]:
            asked = graph.now_ns()
            goal = client.send_goal_async(Say.Goal(text=text))
            graph.wait(goal.done, 30, 'the Say goal answered')
            result = goal.result().get_result_async()
            graph.wait(result.done, 120, 'the Say result')
            r = result.result().result
            started = to_ns(r.started)
            return {'error_code': r.error_code, 'total_seconds': round(r.total_seconds, 2),
                    'first_sound_ms': round((started - asked) / 1e6, 1) if started else None}

        say('Hello there.')                                    # warm-up: every import and cache
        time.sleep(2.0)
        graph.watch.audit.violations.clear()
        cpu0, t0 = graph.cpu(), time.monotonic()
        said = [say(text) for text in sentences]
        time.sleep(2.5)                                        # the glide to rest, the diagnostics
        cpu = cpu_percent(cpu0, graph.cpu(), time.monotonic() - t0)
        pipeline = graph.watch.summary()
        records = [json.loads(p.read_text()) for p in sorted(wavs.glob('utterance-*.json'))][1:]
        everything, drift = [], []
        for record in records:
            offsets = [o.offset_s * 1e3 for o in word_offsets(record, graph.skeleton)]
            everything += offsets
            if len(offsets) >= 6:
                drift.append(round(float(np.mean(offsets[-3:]) - np.mean(offsets[:3])), 1))
    finally:
        graph.close()
    values = np.array(everything)
    words = {'words': len(values), 'abs_p50_ms': round(float(np.percentile(np.abs(values), 50)), 1),
             'abs_p95_ms': round(float(np.percentile(np.abs(values), 95)), 1),
             'abs_max_ms': round(float(np.abs(values).max()), 1), 'mean_ms': round(float(values.mean()), 1)} \
        if len(values) else offset_summary([])
    long = max(said, key=lambda s: s['total_seconds'])
    return {'sentences': said, 'words': words, 'drift_ms': drift,
            'first_sound_ms': {'median': round(float(np.median([s['first_sound_ms'] for s in said])), 1),
                               'long_sentence': long['first_sound_ms'],
                               'long_seconds': long['total_seconds']},
            'failed': sum(s['error_code'] != 0 for s in said), 'cpu_percent': cpu, 'pipeline': pipeline}


def live_path(logs: Path, seconds: float) -> dict:
    from rclpy.qos import qos_profile_sensor_data

    from cospeech_ros.ros.audio_stream import audio_chunks, publish_paced
    from cospeech_ros_msgs.msg import AudioChunk

    samples = speech(seconds / 60)
    graph = Graph(logs, {'prosody_node': (), 'gesture_node': (), 'sim_arm_node': ()})
    try:
        publisher = graph.node.create_publisher(AudioChunk, '/robot_speech', qos_profile_sensor_data)
        graph.wait(lambda: publisher.get_subscription_count() and graph.watch.statuses.get('gesture_node'),
                   90, 'prosody_node and gesture_node coming up')
        time.sleep(1.0)
        cpu0, t0 = graph.cpu(), time.monotonic()
        publish_paced(publisher.publish, audio_chunks(samples, RATE_HZ, graph.now_ns(), 512), RATE_HZ)
        time.sleep(3.0)
        cpu = cpu_percent(cpu0, graph.cpu(), time.monotonic() - t0)
        pipeline = graph.watch.summary()
        status = dict(graph.watch.statuses.get('gesture_node', {}))
    finally:
        graph.close()
    delays = np.array([play - audio for play, audio in graph.skeleton if audio > 0]) / 1e6
    return {'audio_seconds': round(len(samples) / RATE_HZ, 1), 'frames': len(delays),
            'motion_latency_ms': {f'p{q}': round(float(np.percentile(delays, q)), 1) for q in (50, 99)}
            if len(delays) else {}, 'latency_in_effect_s': float(status.get('latency_s', 'nan')),
            'cpu_percent': cpu, 'pipeline': pipeline}


def section(result: dict) -> list[str]:
    """The Markdown of docs/performance.md's section from this benchmark's result."""
    rows = result['loads']
    cores = result['cpus']
    out = ['## Under load', '',
           f'`bench/bench_under_load.py`: the nodes as processes with the shipped YAML, beside 0, 1 and '
           f'2 CPU-bound processes per core (`python3 -c "while True: pass"`, nice 0; {cores} cores). '
           f'*Speech*: speech_node says {result["sentences"]} sentences through the Say action (the '
           f'longest {rows[0]["speech"]["first_sound_ms"]["long_seconds"]} s), each utterance\'s gestures '
           'generated whole before its sound starts; per word, its motion minus its sound; *drift*: '
           'the most an utterance\'s last three words are further off than its first three; *first '
           f'sound*: after the goal was sent. *Live*: {rows[0]["live"]["audio_seconds"]} s of '
           'microphone-like speech into prosody_node and gesture_node (`latency` 0): how long after '
           'its audio each pose plays. *Violations*, *expired*: every trajectory checked by '
           '`retarget/audit.py` from the controller\'s state when it reached the benchmark\'s process '
           '(not the planning code); *refused*: the simulated controller\'s rejections; *late / '
           'skipped / unsent*: gesture_node\'s hops behind their schedule, frames skipped for it, '
           'trajectories planned too late to be sent. Targets: 0 violations and 0 refused at every '
           'load; speech |offset| p95 <= 40 ms at 0 and 1 per core and <= 80 ms at 2, no drift; first '
           'sound <= 300 ms for the long sentence at idle.', '',
           '| per core | speech: abs offset p50 / p95 / max ms | drift ms (worst) | first sound ms: '
           'median / long | live: motion latency p50 / p99 ms | violations / expired / refused '
           '(speech; live) | late / skipped / unsent (speech; live) | CPU % of a core: prosody / '
           'gesture / speech |', '| --- | --- | --- | --- | --- | --- | --- | --- |']
    for r in rows:
        s, live = r['speech'], r['live']
        w = s['words']
        worst = max(s['drift_ms'], key=abs, default=None)

        def counts(p):
            c, g = p['controller'] or {}, p['gesture_node']
            return (f'{p["limit_violations"]} / {p["expired_trajectories"]} / {c.get("rejected", 0)}',
                    f'{g["late_hops"]} / {g["skipped_frames"]} / {g["not_sent"]}')
        (sv, sl), (lv, ll) = counts(s['pipeline']), counts(live['pipeline'])
        ml = live['motion_latency_ms']
        cpu = s['cpu_percent']
        out.append(f'| {r["per_core"]} | {w.get("abs_p50_ms")} / {w.get("abs_p95_ms")} / '
                   f'{w.get("abs_max_ms")} '
                   f'| {worst} | {s["first_sound_ms"]["median"]} / {s["first_sound_ms"]["long_sentence"]} '
                   f'| {ml.get("p50")} / {ml.get("p99")} | {sv}; {lv} | {sl}; {ll} | '
                   f'{live["cpu_percent"]["prosody_node"]} / {live["cpu_percent"]["gesture_node"]} / '
                   f'{cpu["speech_node"]} |')
    return [*out, '']


def main(argv=None) -> dict:
    p = argparse.ArgumentParser(description=__doc__.split('\n\n')[0], epilog=__doc__.split('\n\n', 1)[1],
                                formatter_class=argparse.RawDescriptionHelpFormatter)
    p.add_argument('--loads', type=int, nargs='+', default=[0, 1, 2],
                   help='CPU-bound processes per core, one run each')
    p.add_argument('--live-seconds', type=float, default=60.0, help='audio streamed on the live path')
    p.add_argument('--sentences', type=int, default=len(SENTENCES),
                   help='how many of the five short sentences before the long one')
    p.add_argument('--json', help='write the result here (make bench: out/bench/under_load.json)')
    args = p.parse_args(argv)
    sentences = [*SENTENCES[:args.sentences], LONG]
    rows = []
    for per_core in args.loads:
        with tempfile.TemporaryDirectory() as tmp, Load(per_core):
            print(f'{per_core} CPU-bound processes per core: the speech path ...', flush=True)
            speech_result = speech_path(Path(tmp) / 'speech', sentences)
            print(f'{per_core} per core: the live path ({args.live_seconds:.0f} s of audio) ...', flush=True)
            live_result = live_path(Path(tmp) / 'live', args.live_seconds)
        rows.append({'per_core': per_core, 'speech': speech_result, 'live': live_result})
    result = {'cpus': os.cpu_count(), 'sentences': len(sentences), 'targets': TARGETS, 'loads': rows}
    print('\n'.join(section(result)))
    write_json(args.json, result)
    return result


if __name__ == '__main__':
    main()
