"""The whole evaluation on a prepared dataset: Table 3, Fig. 2, known-answer metrics, probes.

`evaluate()` returns everything as plain data and writes CSVs and figures; evaluation/page.py
turns it into docs/evaluation.md.
"""

from __future__ import annotations

import csv
import itertools
import json
import time
from dataclasses import dataclass
from pathlib import Path

import numpy as np
from cospeech_ros_sim.plotting import pyplot
from tqdm import tqdm

from cospeech_ros.model.bundle import ModelBundle
from cospeech_ros.model.generate import generate_poses
from cospeech_ros_training.data.dataset import Dataset
from cospeech_ros_training.evaluation import metrics, probes
from cospeech_ros_training.evaluation.known_answer import frame_labels, known_answer_metrics, load_truth
from cospeech_ros_training.evaluation.settings import CHUNK_FRAMES, EvaluationSettings
from cospeech_ros_training.synth import gestures


@dataclass
class Row:
    """One Table 3 row: a model and how its noise is drawn (None = replicated, F = inf)."""

    label: str
    bundle: ModelBundle | None          # None = the ground truth (or the oracle)
    chunk_frames: int | None = None
    oracle: bool = False                # fitted on the truth's other draws (known answer)
    pause_frames: int | None = None     # chunks also start at phrase onsets (model/noise.py)


def phrase_label(name: str, bundle: ModelBundle) -> str:
    """The row of a GAN whose noise schedule, chosen on dev, follows the speech's phrases."""
    f = bundle.chunk_frames or '-'
    return f'{name} (F = {f}, phrases P = {bundle.pause_frames}) **'


ORACLE = 'Oracle (independent truth draws)'


def table_rows(models: dict[str, ModelBundle], chunk_frames=CHUNK_FRAMES,
               oracle: bool = False) -> list[Row]:
    """The paper's rows, for the models that are given (+ the oracle on a known answer)."""
    rows = [Row('Ground truth', None)]
    if oracle:
        rows.append(Row(ORACLE, None, oracle=True))
    if 'deterministic' in models:
        rows.append(Row('Baseline (deterministic)', models['deterministic']))
    if 'cgan' in models:
        rows.append(Row('CGAN *', models['cgan']))
        cgan = models['cgan']
        if cgan.pause_frames:                     # its phrase-aligned schedule chosen on dev
            rows.append(Row(phrase_label('CGAN', cgan), cgan, cgan.chunk_frames or None,
                            pause_frames=cgan.pause_frames))
        elif cgan.chunk_frames:                   # its F chosen on dev: Algorithm 1 on it too
            f = cgan.chunk_frames
            rows.append(Row(f'CGAN (F = {f}) **', cgan, f))
    if 'unrolled' in models:
        rows.append(Row('Unrolled-CGAN *', models['unrolled']))
        rows += [Row(f'Proposed (F = {f}) **', models['unrolled'], f) for f in chunk_frames]
        unrolled = models['unrolled']
        if unrolled.pause_frames:
            rows.append(Row(phrase_label('Proposed', unrolled), unrolled,
                            unrolled.chunk_frames or None, pause_frames=unrolled.pause_frames))
    return rows


def _generate(bundle: ModelBundle, features: list[np.ndarray], chunk_frames, seed: int,
              pause_frames: int | None = None):
    return [generate_poses(bundle, f, seed + 7919 * i, chunk_frames, pause_frames)
            for i, f in enumerate(features)]


def proposed_label(models: dict[str, ModelBundle]) -> str | None:
    """The row of the proposed model as it ships.

    The unrolled CGAN with the F chosen on dev (else 40).
    """
    if 'unrolled' not in models:
        return None
    if models['unrolled'].pause_frames:
        return phrase_label('Proposed', models['unrolled'])
    chosen = models['unrolled'].chunk_frames
    if chosen == 0:
        return 'Unrolled-CGAN *'
    return f'Proposed (F = {40 if chosen is None else chosen}) **'


def selected_labels(models: dict[str, ModelBundle]) -> list[str]:
    """The rows of the GANs as they ship (with the F chosen on dev)."""
    labels = []
    if 'cgan' in models and models['cgan'].pause_frames:
        labels.append(phrase_label('CGAN', models['cgan']))
    elif 'cgan' in models and models['cgan'].chunk_frames is not None:
        f = models['cgan'].chunk_frames
        labels.append(f'CGAN (F = {f}) **' if f else 'CGAN *')
    proposed = proposed_label(models)
    return labels + ([proposed] if proposed else [])


def evaluate(dataset: Dataset, models: dict[str, ModelBundle], out_dir: str | Path,
             corpus: str | Path | None = None, settings: EvaluationSettings | None = None,
             chunk_frames=CHUNK_FRAMES, progress: bool = True) -> dict:
    settings = settings or EvaluationSettings()
    out_dir = Path(out_dir)
    (out_dir / 'figures').mkdir(parents=True, exist_ok=True)
    start = time.time()
    test = dataset.indices('test')
    if not test:
        raise ValueError('the dataset has no test takes: prepare it with --test-fraction > 0')
    names = [dataset.names[i] for i in test]
    features = [dataset.features[i] for i in test]
    real = [dataset.poses[i] for i in test]
    real_frames = np.concatenate(real)
    result = {'test_takes': len(test), 'test_frames': len(real_frames), 'table3': [],
              'velocity': {}, 'settings': vars(settings) | {'chunk_frames': list(chunk_frames)}}
    takes = None
    if corpus is not None and (Path(corpus) / 'truth' / 'meta.json').is_file():
        takes = load_truth(corpus, names)
        if [t.name for t in takes] != names:
            takes = None           # not this dataset's corpus: no known answer
    chosen = models['unrolled'].chunk_frames if 'unrolled' in models else None
    if chosen and chosen not in chunk_frames:
        chunk_frames = (*chunk_frames, chosen)

    # Table 3: KDE fitted on generated frames, scored on the real test frames, 5 runs.
    generated_40, per_frame = {}, {}
    per_frame_fixed: dict[str, dict[float, np.ndarray]] = {}
    rows = table_rows(models, chunk_frames, oracle=takes is not None)
    for row in tqdm(rows, desc='Table 3', unit='row', disable=not progress):
        scores, fixed = [], {h: [] for h in metrics.SENSITIVITY_BANDWIDTHS}
        draws = len(takes[0].samples) - 1 if row.oracle else settings.runs
        for run in range(min(settings.runs, draws)):
            seed = settings.seed + 1000 * run
            if row.oracle:         # truth draw 1 + run of every test take (draw 0 is `real`)
                fit = np.concatenate([t.samples[1 + run, :len(r)] for t, r in zip(takes, real)])
            elif row.bundle is None:
                fit = real_frames
            else:
                seqs = _generate(row.bundle, features, row.chunk_frames, seed, row.pause_frames)
                fit = np.concatenate(seqs)
                if run == 0:
                    generated_40.setdefault(row.label, seqs)
            scores.append(metrics.kde_log_likelihood(fit, real_frames, len(test)))
            for h, values in fixed.items():
                values.append(metrics.kde_log_likelihood(fit, real_frames, len(test),
                                                         bandwidth=h).per_frame)
            if row.bundle is None and not row.oracle:
                break              # the ground-truth row: the real frames, no randomness
        per_frame[row.label] = np.mean([s.per_frame for s in scores], axis=0)
        per_frame_fixed[row.label] = {h: np.mean(v, axis=0) for h, v in fixed.items()}
        result['table3'].append({
            'model': row.label, 'log_likelihood': float(np.mean([s.mean for s in scores])),
            'standard_error': float(np.mean([s.standard_error for s in scores])),
            'bandwidth': float(np.median([s.bandwidth for s in scores])), 'runs': len(scores)}
            | {metrics.fixed_bandwidth_key(h): float(np.mean(v)) for h, v in fixed.items()})

    lengths = [len(r) for r in real]
    result['ordering'] = ordering_checks(result['table3'], per_frame, lengths, settings.seed)
    selected = selected_labels(models)
    if selected and 'Baseline (deterministic)' in per_frame:
        result['versus_baseline'] = [c for label in selected for c in versus_baseline(
            label, per_frame, per_frame_fixed, lengths, settings.seed)]

    # Fig. 2: velocity histograms, real vs proposed (F = 40) vs baseline, Hellinger distances.
    compared = {'Ground truth': real}
    for label in ('Proposed (F = 40) **', 'Baseline (deterministic)', 'CGAN *', 'Unrolled-CGAN *'):
        if label in generated_40:
            compared[label] = generated_40[label]
    result['velocity'] = velocity_figure(compared, out_dir / 'figures' / 'velocity.png',
                                         settings.histogram_bins)

    # Known-answer metrics (only for a synthetic corpus with truth/).
    if takes is not None:
        result['known_answer'] = {}
        by_name = {name: dataset.features[i] for name, i in zip(names, test)}
        for row in rows:
            if row.bundle is None or (row.chunk_frames not in (None, 40)
                                      and row.label not in selected):
                continue
            generated = {t.name: np.stack([generate_poses(row.bundle, by_name[t.name],
                                                          settings.seed + k, row.chunk_frames,
                                                          row.pause_frames)
                                           for k in range(settings.samples)]) for t in takes}
            result['known_answer'][row.label] = known_answer_metrics(takes, generated)
        labels = np.concatenate([frame_labels(t, len(r)) for t, r in zip(takes, real)])
        result['score_by_mode'] = score_by_label(per_frame, labels)

    # Figs. 6, 8, 9 for the proposed model (or the best model given).
    subject = models.get('unrolled') or models.get('cgan') or models.get('deterministic')
    if subject is not None:
        for kind, fig in (('f0', 'fig8_f0.png'), ('intensity', 'fig9_intensity.png')):
            res = probes.probe(subject, kind, settings.probe_seeds)
            probes.plot_probe(res, kind, out_dir / 'figures' / fig, f'{kind}: hand height and '
                              f'motion size ({settings.probe_seeds} noise seeds each)')
            result[f'probe_{kind}'] = {k: res[k] for k in ('levels', 'height', 'size')}
        probes.plot_noise_effect(subject, features[0], out_dir / 'figures' / 'fig6_noise.png',
                                 f'test take {names[0]} with 5 noise vectors')
    result['seconds'] = time.time() - start
    with (out_dir / 'table3.csv').open('w', newline='') as f:
        writer = csv.DictWriter(f, list(result['table3'][0]))
        writer.writeheader()
        writer.writerows(result['table3'])
    (out_dir / 'evaluation.json').write_text(json.dumps(result, indent=1))
    return result


def ordering_checks(table3: list[dict], per_frame: dict[str, np.ndarray], lengths: list[int],
                    seed: int) -> list[dict]:
    """The paper's ordering, pair by pair, each with a bootstrap interval over the test takes.

    Ground truth > proposed (its best F) > unrolled CGAN > plain CGAN > baseline, on the rows
    present.
    """
    score = {r['model']: r['log_likelihood'] for r in table3}
    proposed = [label for label in score if label.startswith('Proposed')]
    chain = ['Ground truth', max(proposed, key=score.get) if proposed else None,
             'Unrolled-CGAN *', 'CGAN *', 'Baseline (deterministic)']
    chain = [label for label in chain if label in per_frame]
    checks = []
    for better, worse in itertools.pairwise(chain):
        difference, low, high = metrics.paired_difference(per_frame[better], per_frame[worse],
                                                          lengths, seed)
        checks.append({'better': better, 'worse': worse, 'difference': difference,
                       'low': low, 'high': high,
                       'holds': 'yes' if low > 0 else 'no' if high < 0 else 'not decided'})
    return checks


def versus_baseline(shipped: str, per_frame: dict, per_frame_fixed: dict, lengths: list[int],
                    seed: int) -> list[dict]:
    """The shipped row minus the baseline: Table 3's protocol and each common bandwidth.

    Each with the paired bootstrap over the test takes.
    """
    baseline = 'Baseline (deterministic)'
    pairs = [('cross-validated (Table 3)', per_frame[shipped], per_frame[baseline])]
    pairs += [(f'h = {h:g} cm', per_frame_fixed[shipped][h], per_frame_fixed[baseline][h])
              for h in metrics.SENSITIVITY_BANDWIDTHS]
    out = []
    for bandwidth, a, b in pairs:
        difference, low, high = metrics.paired_difference(a, b, lengths, seed)
        out.append({'model': shipped, 'bandwidth': bandwidth, 'difference': difference,
                    'low': low, 'high': high,
                    'holds': 'yes' if low > 0 else 'no' if high < 0 else 'not decided'})
    return out


def score_by_label(per_frame: dict[str, np.ndarray], labels: np.ndarray) -> dict:
    """Each row's Table 3 score split by what the real frame is doing (its phrase's mode).

    Per kind, the mean log-likelihood of the real frames of that kind (NaN for a kind with none).

    Means, not shares of the row's sum: log-likelihoods are positive or negative, and a share of
    a sum that is near zero or changes sign between rows says nothing.
    """
    kinds = ['pause', *gestures.MODES]
    out = {'frames': {k: float(np.mean(labels == k)) for k in kinds}, 'rows': {}}
    for label, scores in per_frame.items():
        out['rows'][label] = {k: float(scores[labels == k].mean()) if np.any(labels == k)
                              else float('nan') for k in kinds}
    return out


def velocity_figure(sequences: dict[str, list[np.ndarray]], out: Path, bins: int) -> dict:
    plt = pyplot()

    fig, axes = plt.subplots(1, 4, figsize=(16, 3.6), dpi=90)
    distances = {}
    for ax, group in zip(axes, metrics.JOINT_GROUPS):
        speeds = {label: metrics.group_speeds(seqs, group) for label, seqs in sequences.items()}
        edges = np.linspace(0, np.percentile(speeds['Ground truth'], 99) * 1.5, bins + 1)
        for label, values in speeds.items():
            ax.hist(np.clip(values, 0, edges[-1]), edges, histtype='step', density=True, lw=1.5,
                    label=label)
            if label != 'Ground truth':
                distances.setdefault(label, {})[group] = metrics.hellinger(
                    speeds['Ground truth'], values, edges)
        ax.set_title(group)
        ax.set_xlabel('speed (cm/s)')
    axes[0].legend(fontsize=7)
    fig.tight_layout()
    fig.savefig(out)
    plt.close(fig)
    return distances
