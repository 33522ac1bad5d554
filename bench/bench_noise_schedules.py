"""What the noise schedule does to a trained model: Algorithm 1's fixed chunks against chunks
that start at the speech's pauses (model/noise.py), measured on the dev split as cospeech-select
measures its candidates (KDE at 0.3 / 1 / 3 cm, and on the benchmark mode TV, APD, f0 slope),
with the truth's own figures beside them.

    scripts/env.sh python bench/bench_noise_schedules.py --corpus out/model/corpus --dataset D.npz
    scripts/env.sh python bench/bench_noise_schedules.py --dataset D.npz --model M --pauses 4 5 8
"""

from __future__ import annotations

import argparse
import json
from pathlib import Path

from cospeech_ros_training.cli.select import shares_text
from cospeech_ros_training.data.dataset import Dataset
from cospeech_ros_training.evaluation.selection import CHUNK_FRAMES, REPORTED_BANDWIDTHS_CM, DevJudge
from tqdm import tqdm

from cospeech_ros.model.generate import load_model


def main(argv=None) -> None:
    p = argparse.ArgumentParser(description=__doc__.split('\n\n')[0])
    p.add_argument('--corpus', type=Path, help='the cospeech-synth-corpus folder (known-answer figures)')
    p.add_argument('--dataset', required=True, type=Path, help='the dataset with a dev split')
    p.add_argument('--model', default='', help='bundle (default: the shipped model)')
    p.add_argument('--pauses', type=int, nargs='+', default=[5], help='pause lengths P (frames)')
    p.add_argument('--runs', type=int, default=3, help='draws per dev take for the KDE')
    p.add_argument('--json', type=Path, help='also write the rows here')
    args = p.parse_args(argv)
    bundle = load_model(args.model or None)
    judge = DevJudge(Dataset.load(args.dataset), args.corpus, args.runs)
    schedules = [(f, None) for f in CHUNK_FRAMES] + [(f, q) for q in args.pauses for f in CHUNK_FRAMES]
    rows = [judge.measure(bundle, bundle.description, f, q)
            for f, q in tqdm(schedules, desc='schedules', unit='schedule')]
    print(f'{bundle.path}: {bundle.description}; dev takes {len(judge.names)}')
    print(f'{"F/P":>7} ' + ' '.join(f'{f"KDE {h:g} cm":>11}' for h in REPORTED_BANDWIDTHS_CM)
          + f' {"mode TV":>8} {"r/l/b/none":>19} {"APD cm":>7} {"f0 slope":>8}')
    for c in rows:
        known = '' if c.mode_tv is None else (f' {c.mode_tv:8.3f} {shares_text(c.mode_shares):>19} '
                                              f'{c.apd_cm:7.1f} {c.f0_slope:8.2f}')
        print(f'{c.schedule:>7} ' + ' '.join(f'{c.kde[h]:11.1f}' for h in REPORTED_BANDWIDTHS_CM) + known)
    truth = judge.truth_metrics
    if truth:
        print(f'the truth on dev: mode shares {shares_text(truth["mode_shares"])}, f0 slope '
              f'{truth["height_slope_cm_per_semitone"]:.2f} cm/semitone')
    if args.json:
        args.json.write_text(json.dumps([{'chunk_frames': c.chunk_frames, 'pause_frames': c.pause_frames,
                                          'kde': {f'{h:g}': v for h, v in c.kde.items()},
                                          'mode_tv': c.mode_tv, 'apd_cm': c.apd_cm,
                                          'f0_slope': c.f0_slope} for c in rows], indent=1))


if __name__ == '__main__':
    main()
