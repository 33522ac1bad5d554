"""docs/evaluation.md from an evaluation's results: what the models score first, then how.

The page leads with one table of the shipped models against the benchmark's targets, each row
saying what its number means; the paper's tables and figures follow, and the description of the
benchmark and the recipe (`--method-file`) closes it. What was tried on the way is in
docs/notes.md, not here.
"""

from __future__ import annotations

from collections.abc import Callable
from dataclasses import dataclass
from pathlib import Path

from cospeech_ros_training.evaluation import metrics

TRUTH, BASELINE = 'Ground truth', 'Baseline (deterministic)'
TABLE3_BANDWIDTH = 'cross-validated (Table 3)'


@dataclass(frozen=True)
class Target:
    """A known-answer metric, what it says, and what a generator must reach on it."""

    key: str
    name: str
    meaning: str
    target: str
    met: Callable[[float, float, float], bool]        # (model, truth, baseline) -> met
    digits: int = 2


TARGETS = (
    Target('mode_total_variation', 'mode shares: TV to the truth',
           'how far its mix of right-hand, left-hand, two-hand and no-hand phrases is from the '
           "truth's (0: the same shares, 1: none in common)", '≤ 0.10',
           lambda model, truth, baseline: model <= 0.10),
    Target('apd_cm', 'variety: APD (cm)',
           'mean distance between the whole poses (11 joints) of two motions drawn for the same '
           'speech, per frame (0: always the same motion)', "within ±20 % of the truth's",
           lambda model, truth, baseline: abs(model - truth) <= 0.2 * truth, 1),
    Target('height_slope_cm_per_semitone', 'hand height on f0 (cm per semitone)',
           "how much higher the raised hands hold when the phrase's pitch is one semitone "
           'higher, within the same mode (a mode chosen by pitch does not count)',
           "≥ 0.6 × the truth's", lambda model, truth, baseline: model >= 0.6 * truth),
    Target('stroke_slope_cm_per_db', 'stroke size on intensity (cm per dB)',
           'how much larger a beat stroke is when its syllable is one dB louder',
           "≥ 0.5 × the truth's", lambda model, truth, baseline: model >= 0.5 * truth),
    Target('beat_consistency', 'beat consistency (0–1)',
           'how close to each loudness peak the hands pause (a speed minimum), 1: on every peak',
           "≥ the baseline's", lambda model, truth, baseline: model >= baseline),
)


def selected_models(result: dict) -> list[str]:
    """The GANs as selected on dev (the rows compared with the baseline), in their order."""
    return list(dict.fromkeys(c['model'] for c in result.get('versus_baseline', [])))


def summary(result: dict) -> tuple[list[str], list[list[str]]]:
    """The header and rows of the table the page leads with (Markdown cells).

    Columns: the metric, what it means, the target, the truth, each selected GAN, the baseline.
    A GAN's cell ends with ✓ where it meets the target and ✗ where it does not.
    """
    models = selected_models(result)
    header = ['', 'what it means', 'target', TRUTH, *models, BASELINE]
    table3 = {r['model']: r['log_likelihood'] for r in result['table3']}
    versus = {(c['model'], c['bandwidth']): c for c in result.get('versus_baseline', [])}

    def mark(ok: bool) -> str:
        return ' ✓' if ok else ' ✗'

    rows = [['Table 3 log-likelihood (nats per frame)',
             'how likely the real test motion is under a density fitted on the model\'s motion for '
             'the same speech (higher is better; the truth\'s row is in-sample)',
             "> the baseline's, pair by pair",
             f'{table3[TRUTH]:.0f}',
             *[f'{table3[m]:.0f}' + mark(versus[m, TABLE3_BANDWIDTH]['holds'] == 'yes') for m in models],
             f'{table3[BASELINE]:.0f}']]
    common = [h for h in metrics.SENSITIVITY_BANDWIDTHS if h >= 0.3]
    if models and all((m, f'h = {h:g} cm') in versus for m in models for h in common):
        rows.append([f'minus the baseline at h = {" / ".join(f"{h:g}" for h in common)} cm',
                     'the same likelihood with one kernel width for every model, per frame, '
                     'above the baseline\'s (each with a bootstrap over the test takes)',
                     '> 0 at each, pair by pair', '', *[
                         ' / '.join(f'{versus[m, f"h = {h:g} cm"]["difference"]:+.1f}' for h in common)
                         + mark(all(versus[m, f'h = {h:g} cm']['holds'] == 'yes' for h in common))
                         for m in models], ''])
    known = result.get('known_answer', {})
    if known and BASELINE in known:
        truth = next(iter(known.values()))['truth']
        for target in TARGETS:
            t = 0.0 if target.key == 'mode_total_variation' else truth[target.key]
            b = known_value(known[BASELINE], target.key)
            cells = [f'{known_value(known[m], target.key):.{target.digits}f}'
                     + mark(target.met(known_value(known[m], target.key), t, b)) if m in known else '–'
                     for m in models]
            rows.append([target.name, target.meaning, target.target, f'{t:.{target.digits}f}',
                         *cells, f'{b:.{target.digits}f}'])
    return header, rows


def known_value(entry: dict, key: str) -> float:
    """A known-answer figure of one model (its TV to the truth, or one of its own metrics)."""
    return entry['mode_total_variation'] if key == 'mode_total_variation' else entry['model'][key]


def table(header: list[str], rows: list[list[str]]) -> list[str]:
    return ['| ' + ' | '.join(header) + ' |', '|' + ' --- |' * len(header),
            *['| ' + ' | '.join(r) + ' |' for r in rows]]


def write_markdown(result: dict, path: str | Path, command: str, method: str = '') -> Path:
    """docs/evaluation.md: the summary, the paper's tables and figures, then `method`."""
    path = Path(path)
    s = result['settings']
    lines = ['# Evaluation', '',
             f'{result["test_takes"]} test takes ({result["test_frames"]} frames) the models never '
             f'saw; {s["runs"]} runs per row, seed {s["seed"]}; {result["seconds"]:.0f} s. '
             f'Regenerated by `make eval`: `{command}`. How the benchmark, the models and each '
             'metric are made: [the last section](#how-it-is-made); what was tried on the way: '
             '[notes.md](notes.md).', '',
             '## The models against the targets', '']
    lines += table(*summary(result))
    lines += ['', '✓ / ✗: the model meets the target or not. Ground truth: the recorded test '
              'motion (for the known-answer rows, the same detectors on the truth\'s draws). '
              'The GANs are as selected on dev (their snapshot and Algorithm 1 chunk length F); '
              'the proposed model is the unrolled CGAN, the package\'s default.', '']
    lines += ['## Table 3: KDE log-likelihood of the real test motion', '']
    lines += table(['model', 'log-likelihood', 'standard error', 'bandwidth'],
                   [[r['model'], f'{r["log_likelihood"]:.2f}', f'{r["standard_error"]:.2f}',
                     f'{r["bandwidth"]:.3g}'] for r in result['table3']])
    lines += ['', '\\* replicated noise (one vector per utterance); \\*\\* Algorithm 1 noise. '
              'Each row: a KDE fitted on that row\'s frames for the test speech, its bandwidth '
              'by 3-fold cross-validation on those frames in order (the authors\' '
              'calculate_kde.py), scored on the real test frames. Ground truth: fitted on the '
              'real frames themselves (in-sample, as the paper defines it). Oracle: fitted on '
              'the known answer\'s other draws for the same speech (truth/<ID>.npz samples '
              '1..K-1, one per run), what a perfect generator scores.', '']
    lines += ['### The paper\'s ordering, pair by pair', '']
    lines += table(['claim', 'difference per frame', '95 % interval', 'holds'],
                   [[f'{c["better"]} > {c["worse"]}', f'{c["difference"]:.1f}',
                     f'[{c["low"]:.1f}, {c["high"]:.1f}]', c['holds']] for c in result['ordering']])
    lines += ['', 'Mean log-likelihood per real frame of the first minus the second, on the same '
              'frames; the interval is a bootstrap over the test takes (whole takes resampled: '
              'frames of one take are not independent). "not decided": the interval contains 0.',
              '']
    if result.get('versus_baseline'):
        lines += ['### The GANs as selected against the baseline', '']
        lines += table(['model', 'bandwidth', 'difference per frame', '95 % interval', 'better'],
                       [[c['model'], c['bandwidth'], f'{c["difference"]:.1f}',
                         f'[{c["low"]:.1f}, {c["high"]:.1f}]', c['holds']]
                        for c in result['versus_baseline']])
        lines += ['', 'Each GAN with its snapshot and F chosen on dev, minus the baseline, per '
                  'real frame, with the same bootstrap ("yes": the interval is above 0).', '']
    bandwidths = metrics.SENSITIVITY_BANDWIDTHS
    lines += ['### The same with one bandwidth for every row', '',
              '| model | ' + ' | '.join(f'h = {h:g} cm' for h in bandwidths) + ' |',
              '| --- |' + ' --- |' * len(bandwidths)]
    lines += [f'| {r["model"]} | ' + ' | '.join(f'{r[metrics.fixed_bandwidth_key(h)]:.2f}'
                                                for h in bandwidths) + ' |'
              for r in result['table3']]
    lines += ['', 'Mean log-likelihood per real test frame under a KDE with that bandwidth, '
              'fitted on the same generated frames as above (mean of the same runs).', '',
              '## Fig. 2: velocity histograms', '', '![velocity](figures/velocity.png)', '',
              '| model | ' + ' | '.join(metrics.JOINT_GROUPS) + ' |',
              '| --- |' + ' --- |' * len(metrics.JOINT_GROUPS)]
    for label, d in result['velocity'].items():
        lines.append(f'| {label} | ' + ' | '.join(f'{d[g]:.3f}' for g in metrics.JOINT_GROUPS) + ' |')
    lines += ['', 'Hellinger distance of each model\'s speed histogram to the real one (0 = same).', '']
    if 'known_answer' in result:
        lines += ['## Known-answer metrics', '',
                  '| model | right | left | both | none | TV to truth | APD cm | height slope cm/st | '
                  'pooled over modes | stroke slope cm/dB | beat consistency |',
                  '| --- |' + ' --- |' * 10]
        first = next(iter(result['known_answer'].values()))
        rows = [(TRUTH, first['truth'], 0.0)]
        rows += [(label, k['model'], k['mode_total_variation'])
                 for label, k in result['known_answer'].items()]
        for label, m, tv in rows:
            s = m['mode_shares']
            lines.append(f'| {label} | {s["right"]:.2f} | {s["left"]:.2f} | {s["both"]:.2f} | '
                         f'{s["none"]:.2f} | {tv:.2f} | {m["apd_cm"]:.1f} | '
                         f'{m["height_slope_cm_per_semitone"]:.2f} | '
                         f'{m.get("pooled_height_slope_cm_per_semitone", float("nan")):.2f} | '
                         f'{m["stroke_slope_cm_per_db"]:.2f} | '
                         f'{m["beat_consistency"]:.2f} |')
        lines += ['', 'Mode shares: the share of the test phrases in which the right, the left, both '
                  'or no hands gesture (5 draws per utterance). The height slope is fitted '
                  'within each mode (one intercept per mode); pooled over the modes it also '
                  'counts a mode chosen by pitch, which the truth never does. '
                  f'Mode detector accuracy on the annotated truth: '
                  f'{first["detector_accuracy_on_truth"]:.1%}.', '']
    if 'score_by_mode' in result:
        by_mode = result['score_by_mode']
        kinds = list(by_mode['frames'])
        lines += ['### Where the Table 3 score is lost', '',
                  '| model | ' + ' | '.join(kinds) + ' |', '| --- |' + ' --- |' * len(kinds),
                  '| *share of the real frames* | ' + ' | '.join(
                      f'{by_mode["frames"][k]:.2f}' for k in kinds) + ' |']
        lines += [f'| {label} | ' + ' | '.join(f'{means[k]:.2f}' for k in kinds) + ' |'
                  for label, means in by_mode['rows'].items()]
        lines += ['', 'First row: the share of the real test frames in a pause or in a phrase of '
                  'that mode (as drawn for the recorded motion). Then, per row, the mean '
                  'log-likelihood of those frames (nats per frame, the Table 3 score restricted '
                  'to them): a kind far below the row\'s Table 3 score is a mode the model does '
                  'not cover.', '']
    for key, fig, title in (('probe_f0', 'fig8_f0.png', 'Fig. 8: f0'),
                            ('probe_intensity', 'fig9_intensity.png', 'Fig. 9: intensity')):
        if key in result:
            lines += [f'## {title}', '', f'![{key}](figures/{fig})', '']
    if 'probe_f0' in result:
        lines += ['## Fig. 6: the same utterance with 5 noise vectors', '',
                  '![noise](figures/fig6_noise.png)', '']
    if method:
        lines += ['## How it is made', '', method.strip(), '']
    path.write_text('\n'.join(lines) + '\n')
    return path
