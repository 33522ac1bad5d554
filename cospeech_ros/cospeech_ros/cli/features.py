"""cospeech-features: the six prosodic features of a WAV, offline or through the streamer."""

from __future__ import annotations

from pathlib import Path

import numpy as np

from cospeech_ros.cli.common import desktop_module, fail, input_file, output_file, parser, save_table
from cospeech_ros.features.audio import AudioFormatError, read_wav
from cospeech_ros.features.compare import agreement
from cospeech_ros.features.prosody import FEATURE_NAMES, extract_prosody
from cospeech_ros.features.streaming import (
    DEFAULT_CONTEXT,
    DEFAULT_HOP_FRAMES,
    DEFAULT_LOOKAHEAD,
    StreamingProsodyExtractor,
)
from cospeech_ros.timebase import FRAME_RATE

EXAMPLES = """\
  cospeech-features speech.wav -o features.npy
  cospeech-features speech.wav -o features.csv --raw          # + f0_hz, intensity_db, voiced
  cospeech-features speech.wav -o stream.csv --streaming --chunk-ms 20 --lookahead 0.1
  cospeech-features speech.wav -o stream.csv --streaming --plot compare.png   # vs offline
"""


def build_parser():
    p = parser('cospeech-features', 'Prosodic features (20 fps) of a WAV file: energy, '
               'd_energy, dd_energy, pitch, d_pitch, dd_pitch (the authors\' definition).',
               EXAMPLES)
    p.add_argument('wav', type=input_file,
                   help='input WAV (any rate, channels, 16/32-bit int or float)')
    p.add_argument('-o', '--output', required=True, type=output_file('.npy', '.csv'),
                   help='output: .npy (frames x features) or .csv with a header row')
    p.add_argument('--raw', action='store_true',
                   help='append raw f0 (Hz), intensity (dB) and voiced columns')
    p.add_argument('--streaming', action='store_true', help='use the streaming extractor')
    p.add_argument('--chunk-ms', type=float, default=20.0, help='streaming chunk size (ms)')
    p.add_argument('--lookahead', type=float, default=DEFAULT_LOOKAHEAD,
                   help='streaming lookahead beyond a frame (s)')
    p.add_argument('--context', type=float, default=DEFAULT_CONTEXT,
                   help='streaming past context (s)')
    p.add_argument('--plot', type=output_file('.png'),
                   help='PNG of f0, intensity and features over time; with --streaming also the '
                        'offline result and their agreement')
    p.add_argument('--hop-frames', type=int, default=DEFAULT_HOP_FRAMES,
                   help='streaming frames per analysis')
    return p


def main(argv=None) -> None:
    args = build_parser().parse_args(argv)
    plot_prosody = desktop_module('prosody_plot', '--plot').plot_prosody if args.plot else None
    try:
        audio = read_wav(args.wav)
        if args.streaming:
            extractor = StreamingProsodyExtractor(audio.sample_rate, args.lookahead, args.context,
                                                  args.hop_frames)
            frames = extractor.stream(audio.samples, round(args.chunk_ms / 1000 * audio.sample_rate))
        else:
            frames = extract_prosody(audio)
    except (AudioFormatError, ValueError) as err:
        fail(str(err))
    table, header = frames.features, list(FEATURE_NAMES)
    if args.raw:
        table = np.column_stack([table, frames.f0, frames.intensity, frames.voiced])
        header += ['f0_hz', 'intensity_db', 'voiced']
    save_table(args.output, table, header)
    if args.plot:
        reference = extract_prosody(audio) if args.streaming else None
        plot_prosody(args.plot, frames, reference, title=Path(args.wav).name)
        if reference is not None:
            a = agreement(frames, reference)
            print(f'streaming vs offline: voicing agreement {a["voicing"]:.1%}, f0 within 1 '
                  f'semitone on {a["f0_within_1st"]:.1%} of voiced frames, intensity error '
                  f'{a["intensity_mae_db"]:.2f} dB mean / {a["intensity_p95_db"]:.2f} dB p95')
    print(f'{args.output}: {len(frames)} frames ({len(frames) / FRAME_RATE:.2f} s at '
          f'{FRAME_RATE:g} fps) from '
          f'{audio.duration:.2f} s of audio, '
          f'{"streaming" if args.streaming else "offline"}')


if __name__ == '__main__':
    main()
