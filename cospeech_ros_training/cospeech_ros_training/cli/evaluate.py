"""cospeech-evaluate: the paper's evaluation (+ known-answer metrics) on a prepared dataset."""

from __future__ import annotations

import shlex
import sys

from cospeech_ros.cli.common import fail, input_file, input_folder, output_folder, parser
from cospeech_ros_training.evaluation.settings import CHUNK_FRAMES, EvaluationSettings

EXAMPLES = """\
  cospeech-evaluate data.npz -o docs/ --corpus corpus/ \\
      --deterministic runs/det/model.safetensors --cgan runs/cgan/model.safetensors \\
      --unrolled runs/unrolled/model.safetensors
  cospeech-evaluate beat.npz -o eval/ --unrolled my.safetensors      # a real corpus: no truth
"""


def build_parser():
    p = parser('cospeech-evaluate', 'Table 3 (KDE log-likelihood), Fig. 2 (velocity histograms '
               'and Hellinger distances), Figs. 6, 8, 9 (noise, f0, intensity), and, for a '
               'synthetic corpus, the known-answer metrics; writes evaluation.md, table3.csv, '
               'evaluation.json and figures/ into the output folder.', EXAMPLES)
    p.add_argument('dataset', type=input_file,
                   help='dataset from cospeech-prepare (its test split is used)')
    p.add_argument('-o', '--output', required=True, type=output_folder,
                   help='output folder (e.g. docs/)')
    p.add_argument('--corpus', type=input_folder,
                   help='the cospeech-synth-corpus folder, for known-answer metrics')
    p.add_argument('--deterministic', type=input_file, help='bundle of the deterministic baseline')
    p.add_argument('--cgan', type=input_file, help='bundle of the plain CGAN')
    p.add_argument('--unrolled', type=input_file,
                   help='bundle of the unrolled CGAN (the proposed model)')
    p.add_argument('--chunk-frames', type=int, nargs='+', default=list(CHUNK_FRAMES),
                   help="Algorithm 1's noise chunk lengths F to evaluate the GANs at (frames)")
    defaults = EvaluationSettings()
    p.add_argument('--runs', type=int, default=defaults.runs,
                   help='KDE calculations averaged per row (the paper: five)')
    p.add_argument('--samples', type=int, default=defaults.samples,
                   help='motions drawn per test utterance for the known-answer metrics')
    p.add_argument('--seed', type=int, default=defaults.seed, help='noise seed')
    p.add_argument('--method-file', type=input_file,
                   help='Markdown describing the benchmark and the models, the last section of '
                   'evaluation.md')
    p.add_argument('--no-progress', action='store_true', help='no progress bar')
    return p


def main(argv=None) -> None:
    args = build_parser().parse_args(argv)
    from cospeech_ros.model.bundle import BundleError, load_bundle
    from cospeech_ros_training.data.dataset import Dataset
    from cospeech_ros_training.evaluation.page import write_markdown
    from cospeech_ros_training.evaluation.report import evaluate

    try:
        models = {k: load_bundle(getattr(args, k)) for k in ('deterministic', 'cgan', 'unrolled')
                  if getattr(args, k)}
        dataset = Dataset.load(args.dataset)
        settings = EvaluationSettings(runs=args.runs, samples=args.samples, seed=args.seed)
        result = evaluate(dataset, models, args.output, args.corpus, settings,
                          tuple(args.chunk_frames), progress=not args.no_progress)
    except (BundleError, ValueError) as err:
        fail(str(err))
    command = 'cospeech-evaluate ' + ' '.join(shlex.quote(a) for a in (argv or sys.argv[1:]))
    method = open(args.method_file).read() if args.method_file else ''
    path = write_markdown(result, f'{args.output}/evaluation.md', command, method)
    for row in result['table3']:
        print(f'{row["model"]:<28} {row["log_likelihood"]:10.2f}  +- {row["standard_error"]:.2f}')
    print(f'{path}: written in {result["seconds"]:.0f} s')


if __name__ == '__main__':
    main()
