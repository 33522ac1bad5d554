"""cospeech-synth-corpus: the synthetic co-speech benchmark with a known answer."""

from __future__ import annotations

from cospeech_ros.cli.common import fail, output_folder, parser
from cospeech_ros_training.synth.settings import CorpusSettings

EXAMPLES = """\
  cospeech-synth-corpus corpus/                      # the default: about 25 minutes
  cospeech-synth-corpus tiny/ --utterances 12 --samples 3 --seed 1
  cospeech-prepare corpus/ -o data.npz               # then read it like a real corpus
"""


def build_parser():
    defaults = CorpusSettings()
    p = parser('cospeech-synth-corpus', 'Synthesise speech with espeak-ng (English and Japanese '
               'voices, varied pitch, speed, loudness and pauses) and gesture it with a '
               'stochastic procedural model driven by its prosody (docs/evaluation.md). Writes '
               "speech/audio<ID>.wav and motion/gesture<ID>.bvh in the authors' layout, and "
               'truth/ with K independent motions per utterance and their annotations.', EXAMPLES)
    p.add_argument('output', type=output_folder, help='corpus folder (created)')
    p.add_argument('--utterances', type=int, default=defaults.utterances,
                   help='how many sentences to synthesise')
    p.add_argument('--samples', type=int, default=defaults.samples,
                   help='ground-truth motions drawn per utterance (K)')
    p.add_argument('--seed', type=int, default=defaults.seed,
                   help='seed of the sentences, voices and gestures')
    p.add_argument('--workers', type=int, help='processes (default: up to 2)')
    p.add_argument('--no-progress', action='store_true', help='no progress bar')
    return p


def main(argv=None) -> None:
    args = build_parser().parse_args(argv)
    if args.utterances < 1 or args.samples < 1:
        fail('--utterances and --samples must be >= 1')
    from cospeech_ros_training.synth.corpus import build_corpus

    try:
        root = build_corpus(args.output, CorpusSettings(args.utterances, args.samples, args.seed),
                            workers=args.workers, progress=not args.no_progress)
    except (RuntimeError, OSError) as err:
        fail(str(err))
    import json

    meta = json.loads((root / 'truth' / 'meta.json').read_text())
    print(f'{root}: {args.utterances} utterances, {meta["minutes"]:.1f} minutes of speech, '
          f'{args.samples} ground-truth motions each')


if __name__ == '__main__':
    main()
