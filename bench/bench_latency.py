"""End-to-end streaming latency at real time: audio captured -> trajectory published.

prosody_node and gesture_node run as processes with the shipped YAML (and one override of the
gesture lookahead per setting); this process plays a microphone: continuous espeak-ng speech
(English and Japanese, 0.3-3 s pauses) published in 512-sample chunks (32 ms, audio_common's
size) at real time, each stamped with the capture time of its first sample.

For every chunk, latency = publication of the first trajectory whose final points include the
20 fps frame holding the chunk's first sample - the chunk's stamp. gesture_node publishes one
trajectory per hop, in order (checked), so the j-th trajectory of the stream is the one that
makes frames [j * hop, (j + 1) * hop) final. The latency splits into

* the algorithmic part: when the last audio sample that trajectory depends on was captured
  (the frame's end, the prosody lookahead and hop, the gesture lookahead and hop), plus the
  wait for the chunk carrying it; no computer can beat it at these settings;
* the overhead: analysis, generation, retargeting and DDS transport on this machine.

Also reports each node's CPU % of one core and resident memory over the run, and keeps in the
JSON every hop's publication and algorithmic time and every Prosody frame's arrival and the
time its audio was delivered (`hops`, `prosody_frames`, seconds from the first sample), so a
stall shows where it happened: Prosody frames late too = prosody_node (or the bench) stalled,
only trajectories late = gesture_node.

`--load N` runs N CPU-bound processes beside the nodes for the whole run (a robot's other
software); `--hop-frames N` sets both nodes' hop_frames (the shipped YAML has 2).

    scripts/env.sh python bench/bench_latency.py                        # 4 settings x 10 min
    scripts/env.sh python bench/bench_latency.py --minutes 0.3 --lookahead-frames 6 --json out.json
    scripts/env.sh python bench/bench_latency.py --minutes 2 --lookahead-frames 6 --load 1
"""

from __future__ import annotations

import argparse
import contextlib
import subprocess
import sys
import tempfile
from pathlib import Path

import numpy as np
import report
from live import NODES, RATE_HZ, cpu_percent, percentiles, speech, stream_through_nodes, write_json

from cospeech_ros.timebase import FRAME_PERIOD

DEFAULT_LOOKAHEAD_FRAMES = 6
SETTINGS = (2, DEFAULT_LOOKAHEAD_FRAMES, 10, 20)       # gesture lookahead in 20 fps frames


def node_defaults() -> dict:
    """The shipped YAML's values for the parameters that set the latency."""
    import yaml

    from cospeech_ros.launch_description import default_params_file

    params = yaml.safe_load(Path(default_params_file()).read_text())
    prosody = params['prosody_node']['ros__parameters']
    gesture = params['gesture_node']['ros__parameters']
    return {'prosody_lookahead_s': prosody['lookahead'], 'prosody_hop': prosody['hop_frames'],
            'gesture_hop': gesture['hop_frames'], 'lookahead_frames': gesture['lookahead_frames']}


def prosody_delivered(record, seqs: np.ndarray, settings: dict) -> np.ndarray:
    """When the last audio sample Prosody frame `seqs` depends on was delivered."""
    hop_p, la_p = settings['prosody_hop'], settings['prosody_lookahead_s']
    block_end = (seqs // hop_p + 1) * hop_p                     # the prosody hop publishing it
    needed = np.ceil((block_end * FRAME_PERIOD + la_p) * RATE_HZ - 1e-6)      # samples
    delivered = np.ceil(needed / record.chunk) * record.chunk             # chunk carrying it
    return np.array([record.capture_time(n) for n in delivered])


def algorithmic_times(record, frames: np.ndarray, settings: dict) -> np.ndarray:
    """When the last audio sample the trajectory finalising `frames` needs was delivered."""
    hop_g, la_g = settings['gesture_hop'], settings['lookahead_frames']
    trigger = (frames // hop_g + 1) * hop_g + la_g - 1          # the Prosody frame that runs the hop
    return prosody_delivered(record, trigger, settings)


def summarise(record, settings: dict, samples: int) -> dict:
    traj = np.array([t for t, _ in record.trajectories])
    hop = settings['gesture_hop']
    chunk_starts = np.arange(0, samples, record.chunk)
    frames = chunk_starts // round(FRAME_PERIOD * RATE_HZ)
    total_frames = samples // round(FRAME_PERIOD * RATE_HZ)
    expected_hops = max(0, (total_frames - settings['lookahead_frames']) // hop)
    # only chunks whose trajectory comes from a full-lookahead hop (not the end-of-stream flush)
    covered = (frames // hop < min(expected_hops, len(traj)))
    frames, chunk_starts = frames[covered], chunk_starts[covered]
    published = traj[frames // hop]
    stamps = np.array([record.capture_time(i) for i in chunk_starts])
    algorithmic = algorithmic_times(record, frames, settings)
    seqs = np.array([s for _, s in record.prosody])
    lookahead_s = settings['prosody_lookahead_s'] + settings['lookahead_frames'] * FRAME_PERIOD
    latency = published - stamps
    hop_frames = np.arange(min(expected_hops, len(traj))) * hop
    hop_algorithmic = algorithmic_times(record, hop_frames, settings) - record.started
    prosody_arrival = np.array([t for t, _ in record.prosody]) - record.started
    prosody_needed = prosody_delivered(record, seqs, settings) - record.started if len(seqs) else seqs
    return {
        'settings': settings, 'audio_minutes': round(samples / RATE_HZ / 60, 2),
        'chunk_samples': record.chunk,
        'lookahead_s': round(lookahead_s, 3),
        'nodes_alive_at_end': record.alive,
        'prosody_stream_restarts': int(np.sum(np.diff(seqs) < 0)) if len(seqs) else 0,
        'trajectories': len(traj), 'hops_expected': int(expected_hops),
        'trajectories_invalid': sum(not ok for _, ok in record.trajectories),
        'chunks_measured': len(latency),
        'latency': percentiles(latency),
        'algorithmic_latency': percentiles(algorithmic - stamps),
        'overhead': percentiles(published - algorithmic),
        'prosody_overhead': percentiles(prosody_arrival - prosody_needed),
        'hops_lost': max(0, int(expected_hops) - len(traj)),
        'load_processes': record.load,
        'cpu_percent_of_one_core': {name: cpu_percent(record, name) for name in NODES},
        'rss_mb_end': {name: round(record.memory[name][-1][1], 1) for name in NODES},
        # per hop: (published, algorithmic) s from the first sample; per Prosody frame:
        # (seq, arrived, delivered) — the raw material to locate a stall
        'hops': [[round(float(a), 4), round(float(b), 4)]
                 for a, b in zip(traj[:len(hop_frames)] - record.started, hop_algorithmic)],
        'prosody_frames': [[int(q), round(float(a), 4), round(float(n), 4)]
                           for q, a, n in zip(seqs, prosody_arrival, prosody_needed)],
    }


def stall_report(row: dict, worst: int = 3) -> str:
    """Where a run was late: its latest hops and Prosody frames, with their times."""
    hops = sorted(row['hops'], key=lambda h: h[1] - h[0])[:worst]
    frames = sorted(row['prosody_frames'], key=lambda f: f[2] - f[1])[:worst]
    return ('latest trajectories (s from the first sample: published, overhead ms): ' +
            ', '.join(f'{p:.2f} {1e3 * (p - a):.0f}' for p, a in hops) +
            '; latest Prosody frames (seq, arrived, late by ms): ' +
            ', '.join(f'{q} {t:.2f} {1e3 * (t - n):.0f}' for q, t, n in frames))


@contextlib.contextmanager
def cpu_load(processes: int):
    """`processes` busy loops (a robot's other software) for the duration of the block."""
    hogs = [subprocess.Popen([sys.executable, '-c', 'while True: pass']) for _ in range(processes)]
    try:
        yield
    finally:
        for hog in hogs:
            hog.kill()
            hog.wait()


def main(argv=None) -> list[dict]:
    p = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    p.add_argument('--minutes', type=float, default=10.0, help='minutes of speech per setting')
    p.add_argument('--lookahead-frames', type=int, nargs='+', default=list(SETTINGS),
                   help="gesture_node's lookahead_frames settings to measure")
    p.add_argument('--hop-frames', type=int, help="both nodes' hop_frames (default: the YAML's)")
    p.add_argument('--load', type=int, default=0, help='CPU-bound processes running beside the nodes')
    p.add_argument('--json', help='also write the results here')
    args = p.parse_args(argv)
    samples = speech(args.minutes)
    results = []
    defaults = node_defaults()
    for frames in args.lookahead_frames:
        settings = defaults | {'lookahead_frames': frames}
        gesture_args, prosody_args = [f'lookahead_frames:={frames}'], []
        if args.hop_frames:
            settings |= {'gesture_hop': args.hop_frames, 'prosody_hop': args.hop_frames}
            gesture_args.append(f'hop_frames:={args.hop_frames}')
            prosody_args.append(f'hop_frames:={args.hop_frames}')
        with tempfile.TemporaryDirectory() as logs, cpu_load(args.load):
            record = stream_through_nodes(samples, Path(logs), 1.0, 512, gesture_args=tuple(gesture_args),
                                          prosody_args=tuple(prosody_args),
                                          progress=f'lookahead {frames} frames')
            record.load = args.load
        is_default = settings == defaults and not args.load
        results.append(summarise(record, settings, len(samples)) | {'is_default': is_default})
        r = results[-1]
        if r['trajectories'] < r['hops_expected']:
            print(f'warning: {r["trajectories"]} trajectories for {r["hops_expected"]} hops: the '
                  f'latencies of the missing ones are not counted; {stall_report(r)}', file=sys.stderr)
    print('\n'.join(report.latency_section(results)))
    write_json(args.json, results)
    return results


if __name__ == '__main__':
    main()
