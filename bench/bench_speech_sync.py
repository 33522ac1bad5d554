"""How well speech and gestures line up, and how fast a barge-in stops them.

Runs `cospeech-say` (the nodes as processes, speech_node playing to WAV files with the time of
every block) on a few sentences, then again with each next sentence sent 1.5 s into the one
playing, and prints the per-word |offset| between a word's sound and the motion generated from
it (target: p95 <= 40 ms), and the delays from a barge-in to the end of the old sound and to
gesture_node's glide (target: <= 100 ms).

    scripts/env.sh python bench/bench_speech_sync.py [--latency 0.7]
"""

from __future__ import annotations

import argparse
import json
import subprocess
import tempfile
from pathlib import Path

SENTENCES = [
    'Hello! I am a robot, and my arms move with the rhythm of my voice when I speak.',
    'Today we will talk about the weather, the news, and what you would like to do this afternoon.',
    'That is a very good question. Let me think about it for a moment before I answer.',
    'When my pitch goes up, my hands go a little higher, and when I speak louder they move more.',
    'Thank you for listening to me. Have a wonderful day, and see you again soon!',
]


def say(out: Path, latency: float | None, interrupt: float | None) -> dict:
    command = ['cospeech-say', *SENTENCES, '-o', str(out)]
    if latency is not None:
        command += ['--latency', str(latency)]
    if interrupt:
        command += ['--interrupt-after', str(interrupt)]
    done = subprocess.run(command, capture_output=True, text=True)
    if done.returncode:
        raise SystemExit(f'{" ".join(command[:2])}... failed:\n{done.stderr[-3000:]}')
    return json.loads((out / 'summary.json').read_text())


def main() -> None:
    p = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    p.add_argument('--latency', type=float, help="gesture_node's latency (default: the YAML's)")
    args = p.parse_args()
    with tempfile.TemporaryDirectory() as tmp:
        whole = say(Path(tmp) / 'whole', args.latency, None)
        barge = say(Path(tmp) / 'barge', args.latency, 1.5)
    w = whole['all_words']
    print('| sentences | words | abs offset p50 / p95 / max ms | mean offset ms |')
    print('| --- | --- | --- | --- |')
    print(f"| {len(whole['sentences'])} | {w['words']} | {w['abs_p50_ms']} / {w['abs_p95_ms']} / "
          f"{w['abs_max_ms']} | {w['mean_ms']} |")
    print()
    delays = barge['barge_ins']
    sound = [d['sound_ms'] for d in delays if d['sound_ms'] is not None]
    motion = [d['motion_ms'] for d in delays if d['motion_ms'] is not None]
    print('| barge-ins | new goal -> end of the old sound ms (max) | '
          'new goal -> glide trajectory ms (max) |')
    print('| --- | --- | --- |')
    print(f'| {len(delays)} | {", ".join(map(str, sound))} ({max(sound)}) | '
          f'{", ".join(map(str, motion))} ({max(motion)}) |')


if __name__ == '__main__':
    main()
