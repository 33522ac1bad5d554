"""Streaming vs offline prosody: agreement and real-time factor per recording and setting.

    python bench/bench_streaming_prosody.py                 # espeak-ng speech + ../shared when present
    python bench/bench_streaming_prosody.py my.wav --lookahead 0.05 0.1 0.2

Prints one Markdown row per (recording, lookahead): voicing agreement, share of voiced frames
with f0 within 1 semitone, intensity error (mean, 95th percentile), real-time factor of the
streamer fed 20 ms chunks (CPU seconds per second of audio, one thread).
"""

from __future__ import annotations

import argparse
import subprocess
import tempfile
import time
from pathlib import Path

from threadpoolctl import threadpool_limits

from cospeech_ros.features.audio import read_wav
from cospeech_ros.features.compare import agreement
from cospeech_ros.features.prosody import ProsodyFrames, extract_prosody
from cospeech_ros.features.streaming import DEFAULT_LOOKAHEAD, StreamingProsodyExtractor

SHARED = Path(__file__).resolve().parents[2] / 'shared'
TEXT = ('Good morning. Today I would like to tell you a little about how robots learn to move '
        'their hands while they talk, and why it matters.')
TEXT_JA = 'おはようございます。今日はロボットの身振りについて話します。'


def recordings(extra: list[str]) -> list[Path]:
    paths = [Path(p) for p in extra]
    if not extra:
        tmp = Path(tempfile.mkdtemp())
        for voice in ('en-us', 'ja'):
            out = tmp / f'espeak_{voice}.wav'
            text = TEXT if voice == 'en-us' else TEXT_JA
            subprocess.run(['espeak-ng', '-v', voice, '-w', str(out), text], check=True)
            paths.append(out)
        paths += sorted((SHARED / 'reference' / 'prosody').glob('*.wav'))
        paths += sorted((SHARED / 'data').glob('*/*.wav'))
    return paths


def stream(audio, chunk_s: float, lookahead: float) -> tuple[ProsodyFrames, float]:
    extractor = StreamingProsodyExtractor(audio.sample_rate, lookahead=lookahead)
    step = max(1, int(chunk_s * audio.sample_rate))
    start = time.process_time()
    frames = extractor.stream(audio.samples, step)
    return frames, (time.process_time() - start) / audio.duration


def main(argv=None) -> list[dict]:
    p = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    p.add_argument('wavs', nargs='*')
    p.add_argument('--lookahead', type=float, nargs='+', default=[DEFAULT_LOOKAHEAD])
    p.add_argument('--chunk-ms', type=float, default=20.0)
    args = p.parse_args(argv)
    threadpool_limits(1)
    rows = []
    print('| recording | s | lookahead s | voicing | f0 within 1 st | intensity MAE dB | p95 dB | RTF |')
    print('| --- | --- | --- | --- | --- | --- | --- | --- |')
    for path in recordings(args.wavs):
        audio = read_wav(path)
        offline = extract_prosody(audio)
        for lookahead in args.lookahead:
            frames, rtf = stream(audio, args.chunk_ms / 1000, lookahead)
            a = agreement(frames, offline) | {'recording': path.name, 'seconds': audio.duration,
                                              'lookahead': lookahead, 'rtf': rtf}
            rows.append(a)
            print(f'| {path.name} | {audio.duration:.1f} | {lookahead:g} | {a["voicing"]:.1%} | '
                  f'{a["f0_within_1st"]:.1%} | {a["intensity_mae_db"]:.3f} | '
                  f'{a["intensity_p95_db"]:.2f} | {rtf:.3f} |')
    return rows


if __name__ == '__main__':
    main()
