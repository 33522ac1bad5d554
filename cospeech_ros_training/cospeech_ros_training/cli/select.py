"""cospeech-select: the training snapshot and Algorithm 1 chunk length to ship, chosen on dev."""

from __future__ import annotations

import json
from pathlib import Path

from cospeech_ros.cli.common import fail, input_file, input_folder, output_file, parser
from cospeech_ros.model.bundle import BundleError, copy_with_meta, load_bundle, read_meta

EXAMPLES = """\
  cospeech-select runs/unrolled --dataset data.npz --corpus corpus/ \\
      --baseline runs/deterministic/model.safetensors -o runs/unrolled/selected.safetensors
  cospeech-select runs/cgan/seed0 runs/cgan/seed1 runs/cgan/seed2 --dataset data.npz \\
      --corpus corpus/ -o runs/cgan/selected.safetensors   # the seeds' snapshots pooled
  cospeech-select runs/mine --dataset beat.npz -o mine.safetensors   # a real corpus: KDE only
  cospeech-select runs/cgan/seed0 --dataset data.npz --corpus corpus/ --warm-start \\
      -o runs/cgan/seed0/selected.safetensors   # + the warm start's snapshots, as references
"""


def snapshot_trainings(run: Path) -> list[tuple[Path, dict]]:
    """The run's snapshots, oldest first, each with its header's training section.

    A run branched from another's checkpoint (cospeech-train --branch-from; make model's GANs
    share one warm start) also gets that run's snapshots up to the branch point, so its warm
    start is reported as a straight run's is.
    """
    from cospeech_ros_training.model.train import snapshot_paths

    own = [(path, read_meta(path).get('training', {})) for path in snapshot_paths(run)]
    branch = own[0][1].get('branched_from') if own else None
    if not branch:
        return own
    checkpoint = Path(branch['checkpoint'])
    origin = checkpoint.parent.parent if checkpoint.parent.name == 'checkpoints' else checkpoint.parent
    if not origin.is_dir() or origin.resolve() == Path(run).resolve():
        return own
    before = [(path, training) for path, training in snapshot_trainings(origin)
              if training.get('iterations_done', 0) <= branch['iteration']]
    return before + own


def references(run: Path, snapshots: list[tuple[Path, dict]],
               warm_start: bool = False) -> dict[str, Path]:
    """What the choice is compared with, as bundles (written into the run's folder).

    The warm start's end (with `warm_start`, every warm-start snapshot) and, for a run with the
    weight average, its last iterate (G itself, from the checkpoint).
    """
    import torch

    from cospeech_ros.model.bundle import build_meta, save_bundle
    from cospeech_ros_training.model.networks import Generator

    out = {}
    # the warm start's end is the last snapshot at its run's pretrain_iterations: a warm start
    # continued by a branch with more of them ends where the branch does, not where it began
    ends = [p for p, t in snapshots if t.get('iterations_done') == t.get('pretrain_iterations')]
    end = ends[-1] if ends else None
    if warm_start:
        out |= {f'warm start {t["iterations_done"]}': p for p, t in snapshots
                if t.get('iterations_done', 0) <= t.get('pretrain_iterations', 0) and p != end}
    if end is not None:
        out['end of the warm start'] = end
    checkpoint = run / 'checkpoint.pt'
    if snapshots and checkpoint.is_file():
        state = torch.load(checkpoint, map_location='cpu', weights_only=True)
        if state['config'].get('ema_decay') and state.get('G_ema'):
            template = load_bundle(snapshots[-1][0])
            m = template.meta['model']
            G = Generator(m['speech_size'], m['noise_size'], m['pose_size'], m['hidden_size'])
            G.load_state_dict(state['G'])
            path = run / 'last-iterate.safetensors'
            training = template.meta['training'] | {'iterations_done': state['iteration'],
                                                    'weights': 'last'}
            save_bundle(path, G, template.speech_scaler, template.pose_scaler,
                        build_meta(template.kind, G, training, template.meta['provenance'],
                                   template.bone_lengths))
            out[f'last iterate {state["iteration"]}, no EMA'] = path
    return out


def adversarial_snapshots(snapshots: list[tuple[Path, dict]]) -> list[Path]:
    """The snapshots after the warm start (those are the GAN's; before, no D trained)."""
    return [p for p, t in snapshots if t.get('iterations_done', 0) > t.get('pretrain_iterations', 0)]


def shares_text(shares: dict[str, float] | None) -> str:
    """Mode shares in MODES order (right/left/both/none), two decimals each."""
    return '' if shares is None else '/'.join(f'{v:.2f}' for v in shares.values())


def print_table(result) -> None:
    """The evidence of a cospeech_ros_training.evaluation.selection.Selection, one row each."""
    from cospeech_ros_training.evaluation import selection

    hs = selection.REPORTED_BANDWIDTHS_CM
    print(f'{"candidate":<34} {"F":>6} ' + ' '.join(f'{f"KDE {h:g} cm":>11}' for h in hs)
          + f' {"mode TV":>8} {"r/l/b/none":>19} {"APD cm":>7} {"f0 slope":>8} {"height sd":>9}'
          + f' {"stroke cm":>9}')
    rows = result.candidates + ([result.baseline] if result.baseline else []) + result.references
    for c in rows:
        mark = ' <- chosen' if c is result.chosen else ''
        tv = '' if c.mode_tv is None else f'{c.mode_tv:.3f}'
        apd = '' if c.apd_cm is None else f'{c.apd_cm:.1f}'
        f0 = '' if c.f0_slope is None else f'{c.f0_slope:.2f}'
        sd = '' if c.raised_height_sd_cm is None else f'{c.raised_height_sd_cm:.1f}'
        stroke = '' if c.stroke_size_cm is None else f'{c.stroke_size_cm:.2f}'
        print(f'{c.label:<34} {c.schedule:>6} ' + ' '.join(f'{c.kde[h]:11.1f}' for h in hs)
              + f' {tv:>8} {shares_text(c.mode_shares):>19} {apd:>7} {f0:>8} {sd:>9} {stroke:>9}{mark}')
    truth = result.truth_metrics
    if truth:
        print(f'the truth on dev: mode shares {shares_text(truth["mode_shares"])}, f0 slope '
              f'{truth["height_slope_cm_per_semitone"]:.2f} cm/semitone, raised-hand height sd '
              f'{truth["raised_height_sd_cm"]:.1f} cm, stroke size {truth["stroke_size_cm"]:.2f} cm '
              f'(reported, not criteria)')


def build_parser():
    p = parser('cospeech-select', 'Measure every snapshot of a training run (cospeech-train '
               '--snapshot-every) with every Algorithm 1 chunk length on the dev split, choose '
               'one by the criterion in docs/evaluation.md, and write it as a bundle that '
               'carries its chunk length, with selection.json (the evidence) beside it.',
               EXAMPLES)
    p.add_argument('run', nargs='+', type=input_folder,
                   help='cospeech-train output folders (their snapshots/ are read); several (e.g. '
                        'seeds) compete as one pool')
    p.add_argument('--dataset', required=True, type=input_file,
                   help='the dataset the run was trained on')
    p.add_argument('--corpus', type=input_folder,
                   help='the cospeech-synth-corpus folder: mode shares on dev too')
    p.add_argument('--baseline', type=input_file,
                   help='a bundle to measure the same way (e.g. the deterministic baseline)')
    p.add_argument('-o', '--output', required=True, type=output_file('.safetensors'),
                   help='the chosen bundle to write (.safetensors)')
    p.add_argument('--runs', type=int, default=3, help='draws per dev take for the KDE')
    p.add_argument('--phrase-pauses', type=int, metavar='P',
                   help='also measure noise chunks that start at phrase onsets after pauses of P '
                        'frames (5 = 250 ms), at every F')
    p.add_argument('--warm-start', action='store_true',
                   help="also measure every snapshot of the warm start (reported with the "
                        "chosen F, never chosen): e.g. how the f0 slope changes in it")
    return p


def main(argv=None) -> None:
    args = build_parser().parse_args(argv)
    if args.phrase_pauses is not None and args.phrase_pauses < 1:
        fail('--phrase-pauses must be >= 1 frame')
    from tqdm import tqdm

    from cospeech_ros_training.data.dataset import Dataset
    from cospeech_ros_training.evaluation import selection

    try:
        snapshots, compared = [], {}
        pooled = len(args.run) > 1
        if len({Path(run).name for run in args.run}) < len(args.run):
            raise ValueError('the runs of a pool label their snapshots by folder name: give '
                             'folders with different names (e.g. seed0 seed1)')
        for run in map(Path, args.run):
            trainings = snapshot_trainings(run)
            found = adversarial_snapshots(trainings)
            if not found:
                raise ValueError(f'{run}/snapshots/ holds no snapshot after the warm start: '
                                 f'train with --snapshot-every N')
            snapshots += found
            compared |= {(selection.pooled_label(run.name, label) if pooled else label): path
                         for label, path in references(run, trainings, args.warm_start).items()}
        result = selection.select_snapshot(
            Dataset.load(args.dataset), snapshots, args.corpus, args.baseline,
            selection.noise_schedules(args.phrase_pauses), runs=args.runs,
            progress=lambda jobs: tqdm(jobs, desc='dev', unit='candidate'), references=compared)
        chosen = result.chosen
        copy_with_meta(chosen.path, args.output, generation={
            'chunk_frames': chosen.chunk_frames or 0, 'pause_frames': chosen.pause_frames or 0,
            'selected_on': 'dev',
            'snapshot': Path(chosen.path).name, 'criterion': result.as_dict()['criterion']})
    except (BundleError, ValueError) as err:
        fail(str(err))
    evidence = Path(args.output).with_name('selection.json')
    evidence.write_text(json.dumps(result.as_dict(), indent=1))
    print_table(result)
    verdict = {True: 'beats the baseline on dev at every bandwidth',
               False: 'does NOT beat the baseline on dev at every bandwidth', None: ''}
    pauses = f' per phrase (P = {chosen.pause_frames})' if chosen.pause_frames else ''
    print(f'{args.output}: {chosen.label}, F = {chosen.chunk_frames or "one vector"}{pauses} '
          f'{verdict[result.beats_baseline]} (evidence: {evidence})')


if __name__ == '__main__':
    main()
