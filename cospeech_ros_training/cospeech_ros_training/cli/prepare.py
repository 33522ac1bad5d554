"""cospeech-prepare: a corpus folder or manifest -> one dataset file."""

from __future__ import annotations

from pathlib import Path

from cospeech_ros.cli.common import fail, input_path, output_file, parser

EXAMPLES = """\
  cospeech-prepare corpus/ -o data.npz                     # corpus/speech/*.wav + corpus/motion/*.bvh
  cospeech-prepare beat.csv -o beat.npz --joint-map beat   # manifest: wav,bvh[,fps][,name]
  cospeech-prepare corpus/ -o data.npz --fps 15            # the motion's true frame rate
  cospeech-prepare takeuchi/ -o takeuchi.npz --split authors   # the authors' corpus and split
"""


def build_parser():
    p = parser('cospeech-prepare', 'Extract features and 11-joint poses of every take, align '
               'them, split by take into train/dev/test and fit min-max scalers on train.',
               EXAMPLES)
    p.add_argument('source', type=input_path,
                   help='corpus folder (speech/, motion/) or manifest (.csv/.yaml)')
    p.add_argument('-o', '--output', required=True, type=output_file('.npz'),
                   help='dataset file (.npz)')
    p.add_argument('--joint-map', help='built-in map (takeuchi, beat, zeroeggs) or a YAML '
                   'file; default: the first built-in map that fits each file')
    p.add_argument('--fps', type=float, help='true motion frame rate for every take (overrides '
                   'BVH headers; a manifest fps column wins)')
    p.add_argument('--split', choices=['hash', 'authors'], default='hash',
                   help="hash: by a hash of each take's name (--dev/--test-fraction); authors: "
                   "the authors' rule on their layout (audio<ID>.wav, gesture<ID>.bvh): IDs "
                   "20-1091 train, even 1092-1182 test, odd 1093-1181 dev")
    p.add_argument('--dev-fraction', type=float, default=0.05,
                   help='share of the takes in the dev split (--split hash)')
    p.add_argument('--test-fraction', type=float, default=0.1,
                   help='share of the takes in the test split (--split hash)')
    p.add_argument('--no-progress', action='store_true', help='no progress bar')
    return p


def main(argv=None) -> None:
    args = build_parser().parse_args(argv)
    from cospeech_ros.timebase import FRAME_RATE
    from cospeech_ros_training.data.authors import authors_takes, split_rule, summary
    from cospeech_ros_training.data.prepare import find_corpus_takes, prepare_dataset, read_manifest

    source = Path(args.source)
    try:
        rule = None
        if args.split == 'authors':
            takes, report = authors_takes(source)
            for line in summary(report):
                print(line)
            rule = split_rule
        else:
            takes = find_corpus_takes(source) if source.is_dir() else read_manifest(source)
        if not takes:
            fail(f'{source}: no takes found')
        dataset, skipped = prepare_dataset(takes, args.joint_map, args.fps, args.dev_fraction,
                                           args.test_fraction, split_rule=rule,
                                           progress=not args.no_progress, split_name=args.split)
    except (ValueError, OSError) as err:
        fail(str(err))
    dataset.save(args.output)
    counts = {s: len(dataset.indices(s)) for s in ('train', 'dev', 'test')}
    frames = sum(len(f) for f in dataset.features)
    print(f'{args.output}: {len(dataset.names)} takes ({frames / FRAME_RATE / 60:.1f} min at '
          f'{FRAME_RATE:g} fps), '
          f'split {counts}, {len(skipped)} skipped')
    for s in skipped:
        print(f'  skipped {s.name}: {s.reason}')


if __name__ == '__main__':
    main()
