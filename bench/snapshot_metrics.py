"""How a training's known-answer figures change over its iterations: every snapshot of one or more
runs (warm start included) measured on the dev split as cospeech-select measures its candidates,
a row per snapshot (KDE at 1 cm, mode TV, APD, hand height on f0, the beat strokes' size and
their slope on intensity), and a plot of them over the iterations. Beside them, the truth's own
figures and those of the truth's per-frame median over its draws: the motion that the one-draw
L1 objective of the warm start's first phase is minimised by (the median of a few draws
estimates it), so a snapshot short of it is short of its own objective's optimum.

    scripts/env.sh python bench/snapshot_metrics.py out/model/runs/warm_start out/model/runs/unrolled \\
        --dataset out/model/data.npz --corpus out/model/corpus --plot out/snapshots.png

Each snapshot is measured with one noise schedule, `--phrase-pauses` (make model trains with one
noise vector per phrase, P = 5; 0 = Algorithm 1's fixed chunks of `--chunk-frames`).
"""

from __future__ import annotations

import argparse
import json
from pathlib import Path

import numpy as np
from cospeech_ros_training.cli.select import snapshot_trainings
from cospeech_ros_training.data.dataset import Dataset
from cospeech_ros_training.evaluation.known_answer import sample_metrics
from cospeech_ros_training.evaluation.selection import BANDWIDTH_CM, DevJudge
from tqdm import tqdm

from cospeech_ros.model.bundle import load_bundle

REFERENCE_KEYS = {'apd_cm': 'apd_cm', 'f0_slope': 'height_slope_cm_per_semitone',
                  'stroke_size_cm': 'stroke_size_cm', 'stroke_slope_cm_per_db': 'stroke_slope_cm_per_db'}


def measure(runs: list[Path], dataset: Path, corpus: Path, chunk_frames: int | None,
            pause_frames: int | None, kde_runs: int = 1, progress: bool = True) -> tuple[list, dict]:
    """A row per snapshot of each run (its run, iteration, phase and figures), and the
    references' figures: {'truth': ..., 'truth median': ...}."""
    jobs = [(Path(run).name, path, training) for run in runs
            for path, training in snapshot_trainings(Path(run))]
    if not jobs:
        raise SystemExit(f'no snapshots in {[str(r) for r in runs]}: train with --snapshot-every N')
    judge = DevJudge(Dataset.load(dataset), corpus, kde_runs)
    if judge.truth is None:
        raise SystemExit(f'{corpus} has no truth/meta.json: these figures need a cospeech-synth-corpus')
    rows = []
    for run, path, training in tqdm(jobs, desc='snapshots', unit='snapshot', disable=not progress):
        c = judge.measure(load_bundle(path), path.stem, chunk_frames, pause_frames)
        done = training.get('iterations_done', 0)
        rows.append({'run': run, 'iteration': done,
                     'warm_start': done <= training.get('pretrain_iterations', 0),
                     'kde_1cm': c.kde[BANDWIDTH_CM], 'mode_tv': c.mode_tv, 'apd_cm': c.apd_cm,
                     'f0_slope': c.f0_slope, 'stroke_size_cm': c.stroke_size_cm,
                     'stroke_slope_cm_per_db': c.stroke_slope})
    median = sample_metrics(judge.truth, {t.name: np.median(t.samples, axis=0)[None]
                                          for t in judge.truth})
    references = {label: {key: figures[source] for key, source in REFERENCE_KEYS.items()}
                  for label, figures in (('truth', judge.truth_metrics), ('truth median', median))}
    references['truth median']['apd_cm'] = float('nan')      # one motion per take: no pairs
    return rows, references


REFERENCE_LABELS = {'truth': 'the truth on dev', 'truth median': "the truth's per-frame median"}


def print_rows(rows: list[dict], references: dict) -> None:
    print(f'{"run":<20} {"iteration":>9} {"KDE 1 cm":>9} {"mode TV":>8} {"APD cm":>7} '
          f'{"f0 slope":>8} {"stroke cm":>9} {"stroke cm/dB":>12}')
    for r in rows:
        phase = ' (warm start)' if r['warm_start'] else ''
        print(f'{r["run"]:<20} {r["iteration"]:>9} {r["kde_1cm"]:9.1f} {r["mode_tv"]:8.3f} '
              f'{r["apd_cm"]:7.1f} {r["f0_slope"]:8.2f} {r["stroke_size_cm"]:9.2f} '
              f'{r["stroke_slope_cm_per_db"]:12.3f}{phase}')
    for label, r in references.items():
        print(f'{REFERENCE_LABELS[label]:<49} {r["apd_cm"]:7.1f} {r["f0_slope"]:8.2f} '
              f'{r["stroke_size_cm"]:9.2f} {r["stroke_slope_cm_per_db"]:12.3f}')


def plot(rows: list[dict], references: dict, path: Path) -> None:
    import matplotlib
    matplotlib.use('Agg')
    import matplotlib.pyplot as plt

    shown = ('stroke_size_cm', 'f0_slope', 'apd_cm', 'mode_tv')
    fig, axes = plt.subplots(1, len(shown), figsize=(4 * len(shown), 3.2))
    for ax, key in zip(axes, shown):
        for run in dict.fromkeys(r['run'] for r in rows):
            mine = [r for r in rows if r['run'] == run]
            ax.plot([r['iteration'] for r in mine], [r[key] for r in mine], marker='.', label=run)
        for (label, r), style in zip(references.items(), ('--', ':')):
            if key in r:
                ax.axhline(r[key], color='k', linestyle=style, linewidth=1, label=label)
        ax.set_xlabel('iteration')
        ax.set_title(key)
    axes[0].legend(fontsize=8)
    fig.tight_layout()
    path.parent.mkdir(parents=True, exist_ok=True)
    fig.savefig(path, dpi=100)
    plt.close(fig)


def main(argv=None) -> list[dict]:
    p = argparse.ArgumentParser(description=__doc__.split('\n\n')[0])
    p.add_argument('run', nargs='+', type=Path, help='cospeech-train output folders (snapshots/)')
    p.add_argument('--dataset', required=True, type=Path, help='the dataset the runs trained on')
    p.add_argument('--corpus', required=True, type=Path, help='its cospeech-synth-corpus folder')
    p.add_argument('--phrase-pauses', type=int, default=5, metavar='P',
                   help='noise chunks start at phrase onsets after pauses of P frames (0: fixed chunks)')
    p.add_argument('--chunk-frames', type=int, default=0, metavar='F',
                   help='at most F frames a chunk (0: one vector per phrase, or per take with P = 0)')
    p.add_argument('--kde-runs', type=int, default=1, help='draws per dev take for the KDE')
    p.add_argument('--plot', type=Path, help='write the figures over the iterations (PNG)')
    p.add_argument('--json', type=Path, help='write the rows and the references as JSON')
    p.add_argument('--no-progress', action='store_true')
    args = p.parse_args(argv)
    rows, references = measure(args.run, args.dataset, args.corpus, args.chunk_frames or None,
                               args.phrase_pauses or None, args.kde_runs, not args.no_progress)
    print_rows(rows, references)
    if args.plot:
        plot(rows, references, args.plot)
        print(f'plot: {args.plot}')
    if args.json:
        args.json.write_text(json.dumps({'rows': rows, 'references': references}, indent=1))
    return rows


if __name__ == '__main__':
    main()
