"""How well speech and gestures line up, and how fast a barge-in stops them.

Runs `cospeech-say` (the nodes as processes, speech_node playing to WAV files with the time of
every block) on a few sentences, then again with each next sentence sent 1.5 s into the one
playing, and prints the per-word |offset| between a word's sound and the motion generated from
it (target: p95 <= 40 ms), and the delays from a barge-in to the end of the old sound and to
gesture_node's glide (target: <= 100 ms). `make bench` puts its tables in docs/performance.md.

    scripts/env.sh python bench/bench_speech_sync.py [--gestures stream --latency 0.8] [--json out.json]
"""

from __future__ import annotations

import argparse
import json
import subprocess
import tempfile
from pathlib import Path

from cospeech_ros.speech.playout import SPEECH_LATENCY

SENTENCES = [
    'Hello! I am a robot, and my arms move with the rhythm of my voice when I speak.',
    'Today we will talk about the weather, the news, and what you would like to do this afternoon.',
    'That is a very good question. Let me think about it for a moment before I answer.',
    'When my pitch goes up, my hands go a little higher, and when I speak louder they move more.',
    'Thank you for listening to me. Have a wonderful day, and see you again soon!',
]
INTERRUPT_AFTER_S = 1.5


def say(out: Path, sentences: list[str], gestures: str, latency: float | None,
        interrupt: float | None) -> dict:
    command = ['cospeech-say', *sentences, '-o', str(out), '--gestures', gestures]
    if latency is not None:
        command += ['--latency', str(latency)]
    if interrupt:
        command += ['--interrupt-after', str(interrupt)]
    done = subprocess.run(command, capture_output=True, text=True)
    if done.returncode:
        raise SystemExit(f'{" ".join(command[:2])}... failed:\n{done.stderr[-3000:]}')
    return json.loads((out / 'summary.json').read_text())


def section(result: dict) -> list[str]:
    """The Markdown of docs/performance.md's section from this benchmark's result."""
    w = result['offsets']
    sound = [d['sound_ms'] for d in result['barge_ins'] if d['sound_ms'] is not None]
    motion = [d['motion_ms'] for d in result['barge_ins'] if d['motion_ms'] is not None]
    return ['## Speech and gestures in sync', '',
            '`bench/bench_speech_sync.py`: `cospeech-say` with the nodes in one process, speech_node\'s '
            f'`gestures: {result["gestures"]}`'
            + (f' (gesture_node\'s `latency` {result["latency_s"]} s)'
               if result['gestures'] == 'stream' else '')
            + ', speech_node playing to WAV files with the ROS time of '
            f'every 20 ms block, {result["sentences"]} sentences through the Say action; then the same, '
            f'each next one sent {result["interrupt_after_s"]} s into the one playing (barge-in). A '
            "word's offset is the time its motion plays (the SkeletonFrame of the audio frame holding "
            "its onset, espeak-ng's word timing) minus the time its first sample was played; positive: "
            'the gesture lags. A barge-in is timed from the new goal to the end of the old sound\'s last '
            "20 ms block, and to gesture_node's glide to rest (the first trajectory after it that ends at "
            'rest). Targets: '
            '|offset| p95 <= 40 ms, barge-in <= 100 ms.', '',
            '| sentences | words | abs offset p50 / p95 / max ms | mean offset ms |',
            '| --- | --- | --- | --- |',
            f'| {result["sentences"]} | {w["words"]} | {w["abs_p50_ms"]} / {w["abs_p95_ms"]} / '
            f'{w["abs_max_ms"]} | {w["mean_ms"]} |', '',
            '| barge-ins | new goal -> end of the old sound ms (max) | '
            'new goal -> glide trajectory ms (max) |',
            '| --- | --- | --- |',
            f'| {len(result["barge_ins"])} | {", ".join(map(str, sound))} ({max(sound, default=None)}) | '
            f'{", ".join(map(str, motion))} ({max(motion, default=None)}) |', '']


def main(argv=None) -> dict:
    p = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    p.add_argument('--gestures', choices=('utterance', 'stream'), default='utterance',
                   help="speech_node's gestures (cospeech-say --gestures)")
    p.add_argument('--latency', type=float, default=SPEECH_LATENCY,
                   help="gesture_node's latency with --gestures stream (speech:=true's)")
    p.add_argument('--sentences', type=int, default=len(SENTENCES), help='how many of the five')
    p.add_argument('--json', help='write the result here (make bench: out/bench/speech_sync.json)')
    args = p.parse_args(argv)
    sentences = SENTENCES[:args.sentences]
    with tempfile.TemporaryDirectory() as tmp:
        whole = say(Path(tmp) / 'whole', sentences, args.gestures, args.latency, None)
        barge = say(Path(tmp) / 'barge', sentences, args.gestures, args.latency, INTERRUPT_AFTER_S)
    result = {'gestures': args.gestures, 'latency_s': args.latency, 'sentences': len(sentences),
              'interrupt_after_s': INTERRUPT_AFTER_S, 'offsets': whole['all_words'],
              'barge_ins': barge['barge_ins']}
    print('\n'.join(section(result)))
    if args.json:
        Path(args.json).write_text(json.dumps(result, indent=1))
    return result


if __name__ == '__main__':
    main()
