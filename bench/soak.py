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
import sys
import tempfile
from pathlib import Path

import numpy as np
from live import RATE_HZ, percentiles, speech, stream_through_nodes, write_json

CHUNK = 1600                            # 100 ms


def run(samples: np.ndarray, rate: float, log_dir: Path) -> dict:
    record = stream_through_nodes(samples, log_dir, rate, CHUNK, progress=f'soak at {rate}x')
    sent = [(t, n / RATE_HZ) for t, n in record.sent]
    return {'prosody': record.prosody, 'trajectories': record.trajectories, 'sent': sent,
            'memory': record.memory, 'alive': record.alive, 'wall_s': record.wall_s}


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
    write_json(args.json, summary)
    return summary


if __name__ == '__main__':
    sys.exit(0 if main() else 1)
