"""cospeech-generate: WAV -> 20 fps upper-body positions (cm), optionally a preview video."""

from __future__ import annotations

from pathlib import Path

import numpy as np

from cospeech_ros.cli.common import desktop_module, fail, input_file, output_file, parser, save_table
from cospeech_ros.features.audio import AudioFormatError, read_wav
from cospeech_ros.model.bundle import BundleError
from cospeech_ros.model.generate import (
    MODEL_CHUNK_FRAMES,
    chunk_frames_for,
    generate_from_audio,
    load_model,
    pause_frames_for,
)
from cospeech_ros.motion.skeleton import JOINT_NAMES
from cospeech_ros.timebase import FRAME_RATE

EXAMPLES = """\
  cospeech-generate speech.wav -o poses.npy --model runs/unrolled/model.safetensors
  cospeech-generate speech.wav -o poses.csv --seed 3 --chunk-frames 40
  cospeech-generate speech.wav -o poses.npy --samples 5 --preview preview.mp4
  cospeech-generate speech.wav -o poses.npy --replicated        # one noise vector (F = inf)
"""


def build_parser():
    p = parser('cospeech-generate', 'Generate co-speech gestures for a WAV: positions of the '
               "11 upper-body joints in cm (the authors' frame: y up, hips at (0, 60, 0)), "
               '20 fps. .npy holds (T, 33), or (N, T, 33) with --samples N; .csv one file '
               'per sample.', EXAMPLES)
    p.add_argument('wav', type=input_file, help='the speech (WAV, any rate and channels)')
    p.add_argument('-o', '--output', required=True, type=output_file('.npy', '.csv'),
                   help='.npy, or .csv (one file per sample: OUT.0.csv, OUT.1.csv, ...)')
    p.add_argument('--model', help='model bundle (.safetensors), or a shipped one: default (the '
                                   'stochastic CGAN) or baseline (deterministic)')
    p.add_argument('--seed', type=int, default=0, help='noise seed (sample k uses seed + k)')
    p.add_argument('--chunk-frames', type=int, default=MODEL_CHUNK_FRAMES,
                   help="noise chunk length F of Algorithm 1 (frames); -1 = the model's own "
                        '(chosen on dev; 40 for a bundle without one)')
    p.add_argument('--pause-frames', type=int, default=MODEL_CHUNK_FRAMES,
                   help='noise chunks also start at each phrase onset after a pause of this many '
                        "unvoiced frames (5 = 250 ms); -1 = the model's own, 0 = fixed chunks only")
    p.add_argument('--silence-gate', type=float, default=0.0, metavar='DB',
                   help='unvoiced frames more than DB under the voiced median intensity read as '
                        'silence, for speech with a noise floor (a microphone, a recording); 0 = off')
    p.add_argument('--replicated', action='store_true',
                   help='one noise vector for the whole utterance (F = infinity)')
    p.add_argument('--samples', type=int, default=1, help='how many motions to draw')
    p.add_argument('--preview', type=output_file('.mp4'),
                   help='also write a stick-figure MP4 with the audio (sample 0)')
    return p


def main(argv=None) -> None:
    args = build_parser().parse_args(argv)
    if args.samples < 1 or args.chunk_frames == 0 or args.chunk_frames < -1 or args.pause_frames < -1 \
            or not 0 <= args.silence_gate < float('inf'):
        fail('--samples must be >= 1, --chunk-frames -1 or >= 1 (--replicated for one vector), '
             '--pause-frames -1, 0 or more and --silence-gate 0 (off) or more dB')
    render_preview = desktop_module('preview', '--preview').render_preview if args.preview else None
    try:
        bundle = load_model(args.model)
        audio = read_wav(args.wav)
        poses = generate_from_audio(bundle, audio, args.seed,
                                    None if args.replicated else
                                    chunk_frames_for(bundle, args.chunk_frames), args.samples,
                                    pause_frames_for(bundle, args.pause_frames),
                                    args.silence_gate or None)
    except (BundleError, AudioFormatError, ValueError) as err:
        fail(str(err))
    header = [f'{j}_{a}' for j in JOINT_NAMES for a in 'xyz']
    if args.output.endswith('.csv'):
        outputs = [args.output] if args.samples == 1 else [
            str(Path(args.output).with_suffix(f'.{k}.csv')) for k in range(args.samples)]
        for path, sample in zip(outputs, poses):
            save_table(path, sample, header)
    else:
        save_table(args.output, poses[0] if args.samples == 1 else poses, header)
        outputs = [args.output]
    print(f'{", ".join(outputs)}: {args.samples} x {poses.shape[1]} frames '
          f'({poses.shape[1] / FRAME_RATE:.2f} s) from {bundle.path}')
    if args.preview:
        render_preview(bundle.rigid(poses[0]), args.preview, wav=args.wav, title=Path(args.wav).stem)
        print(f'{args.preview}: preview video')
    if not np.all(np.isfinite(poses)):
        fail('the model produced non-finite positions; the bundle is probably broken')


if __name__ == '__main__':
    main()
