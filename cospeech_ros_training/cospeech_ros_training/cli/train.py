"""cospeech-train: Algorithm 2 (default), plain CGAN or the deterministic baseline."""

from __future__ import annotations

from cospeech_ros.cli.common import fail, input_file, output_folder, parser
from cospeech_ros_training.model.settings import VARIANTS, TrainConfig

EXAMPLES = """\
  cospeech-train data.npz -o runs/unrolled                       # Table 1 settings
  cospeech-train data.npz -o runs/cgan --variant cgan
  cospeech-train data.npz -o runs/baseline --variant deterministic
  cospeech-train data.npz -o runs/unrolled --variety-samples 6    # + variety loss (Social GAN)
  cospeech-train data.npz -o runs/unrolled --resume --iterations 3000   # continue a run
  torchrun --nproc-per-node 4 $(which cospeech-train) data.npz -o runs/unrolled  # 4 GPUs
  cospeech-train data.npz -o runs/cgan --variant cgan --variety-samples 6 \\
      --pretrain-iterations 300 --ema-decay 0.99 --snapshot-every 100 \\
      --keep-checkpoint 200                                     # then cospeech-select
  # the same run with another loss from iteration 200 on:
  cospeech-train data.npz -o runs/xcov --variant cgan --variety-samples 6 \\
      --pretrain-iterations 300 --ema-decay 0.99 --snapshot-every 100 \\
      --cross-covariance-weight 10 --branch-from runs/cgan/checkpoints/iteration-00200.pt
"""


def build_parser():
    defaults = TrainConfig()
    p = parser('cospeech-train', 'Train the co-speech gesture model on a prepared dataset; '
               'writes checkpoint.pt (every --checkpoint-every iterations), losses.csv, '
               'losses.png and the model bundle model.safetensors into the output folder.',
               EXAMPLES)
    p.add_argument('dataset', type=input_file, help='dataset file from cospeech-prepare')
    p.add_argument('-o', '--output', required=True, type=output_folder, help='output folder')
    p.add_argument('--variant', choices=VARIANTS, default=defaults.variant,
                   help='unrolled: Algorithm 2; cgan: no unrolling; deterministic: the L1 '
                        'baseline without noise')
    p.add_argument('--iterations', type=int, default=defaults.iterations,
                   help='G steps in all (warm start included)')
    p.add_argument('--batch-size', type=int, default=defaults.batch_size, help='takes per batch')
    p.add_argument('--lr-g', type=float, default=defaults.lr_g, help="G's Adam learning rate")
    p.add_argument('--lr-d', type=float, default=defaults.lr_d, help="D's Adam learning rate")
    p.add_argument('--unroll-steps', type=int, default=defaults.unroll_steps,
                   help="D steps unrolled per G step (Algorithm 2's K)")
    p.add_argument('--real-label', type=float, default=defaults.real_label,
                   help="D's target for real frames (< 1: one-sided label smoothing; not in the paper)")
    p.add_argument('--variety-samples', type=int, default=defaults.variety_samples,
                   help='noise draws per take for the variety loss (Social GAN, not in the '
                        'paper; 0 = off)')
    p.add_argument('--variety-weight', type=float, default=defaults.variety_weight,
                   help='weight of the variety loss (L1 of the closest draw) in G\'s loss')
    p.add_argument('--variety-relaxation', type=float, default=defaults.variety_relaxation,
                   help='relaxed winner-takes-all: the other draws\' L1 counts with eps / (K - 1) '
                        'and the closest with 1 - eps (not in the paper; 0 = the hard minimum)')
    p.add_argument('--variety-raised-cm', type=float, default=defaults.variety_raised_cm,
                   help='winners of the variety loss: the draws that raise the same hands as '
                        'the real motion (more than this many cm above rest), their mean L1 '
                        '(not in the paper; 0 = the closest draw)')
    p.add_argument('--variety-velocity-weight', type=float,
                   default=defaults.variety_velocity_weight,
                   help="weight of the L1 of the frame-to-frame motion beside the pose's in the "
                        'variety loss (not in the paper; 0 = off)')
    p.add_argument('--draw-mean-weight', type=float, default=defaults.draw_mean_weight,
                   help='weight of the L1 of the draws\' mean in G\'s loss (not in the paper; '
                        'needs --variety-samples >= 2)')
    p.add_argument('--cross-covariance-weight', type=float,
                   default=defaults.cross_covariance_weight,
                   help="weight of the L1 between each draw's speech-motion cross-covariance and "
                        "the real motion's, over the batch (not in the paper; needs "
                        '--variety-samples)')
    p.add_argument('--noise-chunk-frames', type=int, default=defaults.noise_chunk_frames,
                   help='training noise re-drawn every N frames (0 = one vector per take, the '
                        'paper); with the variety loss the closest draw is chosen per chunk')
    p.add_argument('--noise-pause-frames', type=int, default=defaults.noise_pause_frames,
                   help='a noise chunk also starts at each phrase onset after this many unvoiced '
                        'frames (0 = fixed chunks; select such a model with cospeech-select '
                        '--phrase-pauses)')
    p.add_argument('--pretrain-iterations', type=int, default=defaults.pretrain_iterations,
                   help='first N iterations: G alone on the variety loss (a warm start; not in '
                        'the paper; needs --variety-samples)')
    p.add_argument('--l1-warm-start', type=int, default=defaults.l1_warm_start_iterations,
                   help='the first N warm-start iterations with one draw per take (the L1 '
                        'objective): the speech learns to explain the motion first')
    p.add_argument('--l1-lr-g', type=float, default=defaults.l1_lr_g,
                   help="G's learning rate in those one-draw iterations (not in the paper; "
                        '0 = --lr-g)')
    p.add_argument('--ema-decay', type=float, default=defaults.ema_decay,
                   help="ship an exponential moving average of G's weights (e.g. 0.99; 0 = the "
                        'last iterate, the paper)')
    p.add_argument('--snapshot-every', type=int, default=defaults.snapshot_every,
                   help='write G to output/snapshots/ every N iterations, for cospeech-select')
    p.add_argument('--no-restore', action='store_true',
                   help="don't restore D after unrolling (what the authors' train.py does)")
    p.add_argument('--seed', type=int, default=defaults.seed,
                   help='seed of the weights, batches and noise')
    p.add_argument('--device', default=defaults.device, help='auto, cpu, cuda, cuda:1, ...')
    p.add_argument('--bf16', action='store_true', help='bfloat16 autocast')
    p.add_argument('--checkpoint-every', type=int, default=defaults.checkpoint_every,
                   help='write output/checkpoint.pt every N iterations')
    p.add_argument('--resume', action='store_true', help='continue from output/checkpoint.pt')
    p.add_argument('--branch-from', metavar='CHECKPOINT', type=input_file,
                   help="start from another run's checkpoint.pt (weights, optimisers, RNGs, "
                        'iteration, losses) and train on with these settings, e.g. a loss term '
                        'from that iteration on; the networks must match (a --resume of the '
                        'output folder comes first)')
    p.add_argument('--keep-checkpoint', type=int, action='append', default=[], metavar='N',
                   help='also keep the checkpoint of iteration N, as checkpoints/iteration-N.pt '
                        '(repeatable), to --branch-from later')
    p.add_argument('--no-progress', action='store_true', help='no progress bar')
    return p


def main(argv=None) -> None:
    args = build_parser().parse_args(argv)
    from cospeech_ros_training.model.train import distributed, init_distributed, shutdown_distributed

    init_distributed()
    try:
        bundle, trainer = train(args)
        if distributed()[0] == 0:
            print(f'{bundle}: {args.variant} model after {trainer.iteration} iterations '
                  f'(losses in {trainer.out_dir / "losses.csv"})')
    finally:
        shutdown_distributed()


def train(args):
    """The trained bundle's path and the trainer, or exit with the reason the settings fail."""
    from cospeech_ros_training.data.dataset import Dataset
    from cospeech_ros_training.model.train import Trainer

    try:
        config = TrainConfig(variant=args.variant, iterations=args.iterations,
                             batch_size=args.batch_size, lr_g=args.lr_g, lr_d=args.lr_d,
                             unroll_steps=args.unroll_steps, real_label=args.real_label,
                             variety_samples=args.variety_samples,
                             variety_weight=args.variety_weight,
                             variety_relaxation=args.variety_relaxation,
                             variety_raised_cm=args.variety_raised_cm,
                             variety_velocity_weight=args.variety_velocity_weight,
                             draw_mean_weight=args.draw_mean_weight,
                             cross_covariance_weight=args.cross_covariance_weight,
                             noise_chunk_frames=args.noise_chunk_frames,
                             noise_pause_frames=args.noise_pause_frames,
                             pretrain_iterations=args.pretrain_iterations,
                             l1_warm_start_iterations=args.l1_warm_start,
                             l1_lr_g=args.l1_lr_g,
                             ema_decay=args.ema_decay, snapshot_every=args.snapshot_every,
                             restore_discriminator=not args.no_restore, seed=args.seed,
                             device=args.device, bf16=args.bf16,
                             checkpoint_every=args.checkpoint_every)
        trainer = Trainer(Dataset.load(args.dataset), config, args.output,
                          progress=not args.no_progress)
        return trainer.run(resume=args.resume, branch=args.branch_from,
                           keep=tuple(args.keep_checkpoint)), trainer
    except ValueError as err:
        fail(str(err))


if __name__ == '__main__':
    main()
