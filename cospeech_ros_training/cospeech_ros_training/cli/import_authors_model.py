"""cospeech-import-authors-model: the authors' released generator + their corpus -> a bundle."""

from __future__ import annotations

from pathlib import Path

from cospeech_ros.cli.common import fail, input_file, input_folder, output_file, parser

EXAMPLES = """\
  cospeech-import-authors-model --corpus takeuchi/ --checkpoint unroll_1000.pt -o takeuchi.safetensors
  cospeech-import-authors-model --corpus takeuchi/ --dataset takeuchi.npz \\
      --checkpoint unroll_1000.pt -o takeuchi.safetensors     # reuse cospeech-prepare --split authors
"""


def build_parser():
    p = parser('cospeech-import-authors-model',
               "Rebuild the min-max scalers of the authors' released generator from their corpus "
               '(train split of their rule: IDs 20-1091) and write generator + scalers as a model '
               'bundle that gesture_node and every tool load. The checkpoint and the corpus are '
               'never copied anywhere else.', EXAMPLES)
    p.add_argument('--corpus', required=True, type=input_folder,
                   help="the authors' corpus: speech/audio<ID>.wav, motion/gesture<ID>.bvh")
    p.add_argument('--checkpoint', required=True, type=input_file,
                   help='their generator state_dict (unroll_1000.pt)')
    p.add_argument('-o', '--output', required=True, type=output_file('.safetensors'),
                   help='bundle to write (.safetensors)')
    p.add_argument('--dataset', type=input_file, help='a dataset already prepared from --corpus with '
                   '`cospeech-prepare --split authors` (skips the feature extraction)')
    p.add_argument('--no-progress', action='store_true', help='no progress bar')
    return p


def main(argv=None) -> None:
    args = build_parser().parse_args(argv)
    from cospeech_ros.timebase import FRAME_RATE
    from cospeech_ros_training.data.authors import authors_takes, corpus_file_count, split_rule, summary
    from cospeech_ros_training.data.dataset import Dataset
    from cospeech_ros_training.data.prepare import prepare_dataset
    from cospeech_ros_training.model.authors import import_authors_model, load_authors_checkpoint

    try:
        load_authors_checkpoint(args.checkpoint)          # refuse a wrong file before the long part
        takes, report = authors_takes(args.corpus)
        for line in summary(report):
            print(line)
        if args.dataset:
            dataset = Dataset.load(args.dataset)
            if dataset.provenance.get('settings', {}).get('split_rule') != 'authors':
                fail(f'{args.dataset} was not prepared with --split authors')
        else:
            if not takes:
                fail(f'{args.corpus}: no takes in the authors\' layout')
            dataset, skipped = prepare_dataset(takes, split_rule=split_rule, split_name='authors',
                                               progress=not args.no_progress)
            for s in skipped:
                print(f'  skipped {s.name}: {s.reason}')
        provenance = import_authors_model(dataset, args.checkpoint, args.output,
                                          corpus_file_count(args.corpus), report)
    except (ValueError, OSError) as err:
        fail(str(err))
    print(f'{args.output}: the authors\' generator with scalers from {provenance["takes"]["train"]} '
          f'train takes ({provenance["train_frames"] / FRAME_RATE / 60:.1f} min); '
          f'checkpoint sha256 {provenance["checkpoint_sha256"][:16]}...')
    print(f'use it: gesture_node model:={Path(args.output).resolve()}  or  '
          f'cospeech-generate speech.wav -o poses.npy --model {args.output}')


if __name__ == '__main__':
    main()
