"""Metrics on cases with known answers, the synthetic corpus, and the evaluation end to end."""

from __future__ import annotations

import json
import subprocess
import sys
from pathlib import Path

import numpy as np
import pytest
from cospeech_ros_training.data.dataset import Dataset
from cospeech_ros_training.data.prepare import find_corpus_takes, prepare_dataset
from cospeech_ros_training.evaluation import metrics, selection
from cospeech_ros_training.evaluation.known_answer import (
    _phrase_rows,
    detect_modes,
    frame_labels,
    known_answer_metrics,
    load_truth,
    slope,
    within_mode_slope,
)
from cospeech_ros_training.evaluation.page import TABLE3_BANDWIDTH, summary, write_markdown
from cospeech_ros_training.evaluation.probes import hand_height_and_size, tone
from cospeech_ros_training.evaluation.report import (
    EvaluationSettings,
    evaluate,
    proposed_label,
)
from cospeech_ros_training.model.train import TrainConfig, Trainer
from cospeech_ros_training.motion.bvh import read_bvh
from cospeech_ros_training.motion.joint_maps import bvh_to_poses
from cospeech_ros_training.synth import gestures
from cospeech_ros_training.synth.corpus import CorpusSettings, build_corpus
from sklearn.model_selection import GridSearchCV, KFold
from sklearn.neighbors import KernelDensity

from cospeech_ros.features.prosody import extract_prosody
from cospeech_ros.model.bundle import load_bundle
from cospeech_ros.model.generate import load_model
from cospeech_ros.motion.skeleton import BONES, JOINT_NAMES, bone_lengths

REPO = Path(__file__).resolve().parents[2]


@pytest.fixture(scope='module')
def synth(tmp_path_factory):
    root = tmp_path_factory.mktemp('synth')
    build_corpus(root, CorpusSettings(utterances=10, samples=3, seed=4), workers=2, progress=False)
    return root


def test_kde_scores_its_own_data_above_a_shifted_copy():
    rng = np.random.default_rng(0)
    data = rng.normal(size=(300, 33))
    own = metrics.kde_log_likelihood(data, data, sequences=10)
    shifted = metrics.kde_log_likelihood(data + 3.0, data, sequences=10)
    assert own.mean > shifted.mean
    assert own.standard_error > 0 and 0.1 <= own.bandwidth <= 10


def _takes_of_smooth_motion(rng, takes=6, frames=60, dims=3):
    """Random walks: like motion, a frame is close to its neighbours, a take far from another."""
    return np.concatenate([np.cumsum(rng.normal(0, 0.3, size=(frames, dims)), axis=0)
                           + rng.normal(0, 5, size=dims) for _ in range(takes)])


def test_kde_bandwidth_is_the_authors_contiguous_three_fold_search():
    rng = np.random.default_rng(5)
    fit, real = _takes_of_smooth_motion(rng), _takes_of_smooth_motion(rng)
    score = metrics.kde_log_likelihood(fit, real, sequences=6)
    # calculate_kde.py, as the authors call it, on the same arrays
    grid = GridSearchCV(KernelDensity(), {'bandwidth': np.logspace(-1, 1, 20)}, cv=3).fit(fit)
    assert score.bandwidth == grid.best_params_['bandwidth']
    assert np.isclose(score.mean, grid.best_estimator_.score_samples(real).mean())
    # and by hand: three contiguous folds in frame order, the bandwidth of the best mean
    # held-out log-likelihood
    folds = np.array_split(np.arange(len(fit)), 3)
    held_out = [np.mean([KernelDensity(bandwidth=h).fit(np.delete(fit, f, 0)).score(fit[f])
                         for f in folds]) for h in np.logspace(-1, 1, 20)]
    assert score.bandwidth == np.logspace(-1, 1, 20)[int(np.argmax(held_out))]
    # shuffled folds (the old protocol) judge a kernel on the neighbours of its own frames and
    # pick a narrower one
    shuffled = GridSearchCV(KernelDensity(), {'bandwidth': np.logspace(-1, 1, 20)},
                            cv=KFold(3, shuffle=True, random_state=0)).fit(fit)
    assert shuffled.best_params_['bandwidth'] < score.bandwidth


def test_kde_with_a_given_bandwidth_is_a_gaussian_mixture_on_the_fitted_frames():
    rng = np.random.default_rng(1)
    fit, score = rng.normal(size=(50, 2)), rng.normal(size=(5, 2))
    h = 0.7
    # log mean over fitted frames of an isotropic Gaussian of std h, by hand
    d2 = ((score[:, None, :] - fit[None]) ** 2).sum(-1)
    expected = np.log(np.mean(np.exp(-d2 / (2 * h * h)), axis=1) / (2 * np.pi * h * h))
    kde = metrics.kde_log_likelihood(fit, score, sequences=5, bandwidth=h)
    assert kde.bandwidth == h
    assert np.isclose(kde.mean, expected.mean())


def test_paired_difference_finds_a_real_gap_and_not_a_take_noise_one():
    rng = np.random.default_rng(2)
    lengths = [int(n) for n in rng.integers(50, 150, size=15)]
    take_effect = np.repeat(rng.normal(0, 5, size=15), lengths)   # what one take does to both
    b = rng.normal(-10, 3, size=sum(lengths)) + take_effect
    a = b + 2.0 + rng.normal(0, 1, size=len(b))
    difference, low, high = metrics.paired_difference(a, b, lengths)
    assert np.isclose(difference, np.mean(a - b))
    assert 0 < low < 2.0 < high
    # a gap that is one take's noise, not the model's: zero on average, the interval says so
    noise = np.repeat(rng.normal(0, 5, size=15), lengths)
    _, low, high = metrics.paired_difference(b + noise - noise.mean(), b, lengths)
    assert low < 0 < high
    with pytest.raises(ValueError, match='frames'):
        metrics.paired_difference(a, b[:-1], lengths)
    one_take = metrics.paired_difference(a[:50], b[:50], [50])
    assert np.isclose(one_take[0], np.mean(a[:50] - b[:50])) and np.isnan(one_take[1:]).all()


def test_velocity_apd_bc_and_jerk_on_known_cases():
    t = np.arange(100) / 20
    still = np.zeros((100, 33))
    moving = still.copy()
    moving[:, 0] = 20 * t                         # one joint at 20 cm/s
    speeds = metrics.joint_speeds(moving)
    np.testing.assert_allclose(speeds[:, 0], 20.0)
    assert np.all(speeds[:, 1:] == 0)
    bins = np.linspace(0, 5, 11)     # the group mean speed is 20 / 11 cm/s
    a = metrics.group_speeds([moving], 'all joints')
    assert metrics.hellinger(a, a, bins) == 0.0
    assert metrics.hellinger(a, metrics.group_speeds([still], 'all joints'), bins) == pytest.approx(1.0)
    samples = np.stack([moving] * 4)
    assert metrics.average_pairwise_distance(samples) == 0.0
    assert metrics.average_pairwise_distance(np.stack([still, still + 1.0])) == pytest.approx(np.sqrt(33))
    beats = np.array([1.0, 2.0, 3.0])
    assert metrics.beat_consistency(beats, beats) == 1.0
    assert metrics.beat_consistency(beats, beats + 0.5) < 1e-5
    assert metrics.jerk(moving) == pytest.approx(0.0, abs=1e-6)


def test_synthetic_corpus_reads_like_a_real_corpus(synth):
    takes = find_corpus_takes(synth)
    assert len(takes) == 10 and takes[0].name == '20'
    meta = json.loads((synth / 'truth' / 'meta.json').read_text())
    assert meta['settings']['samples'] == 3
    languages = {u['utterance']['language'] for u in meta['utterances']}
    assert languages == {'en', 'ja'}
    bvh = read_bvh(synth / 'motion' / 'gesture20.bvh')
    assert len([j for j in bvh.joints if j.channels]) == 51 and bvh.header_frame_time == 0.0416667
    poses = bvh_to_poses(bvh)
    samples = np.load(synth / 'truth' / '20.npz')['samples']
    np.testing.assert_allclose(poses, samples[0][:len(poses)], atol=1e-4)
    assert not np.allclose(samples[0], samples[1])          # independent draws
    arm = [i for i, (a, _) in enumerate(BONES) if 'Arm' in JOINT_NAMES[a]]
    lengths = bone_lengths(samples)[..., arm]
    np.testing.assert_allclose(lengths, np.broadcast_to(lengths[0, 0], lengths.shape), atol=1e-3)


def test_corpus_is_seeded_and_deterministic(synth, tmp_path):
    again = build_corpus(tmp_path, CorpusSettings(utterances=2, samples=3, seed=4), workers=1,
                         progress=False)
    for take in ('20', '21'):
        np.testing.assert_array_equal(np.load(again / 'truth' / f'{take}.npz')['samples'],
                                      np.load(synth / 'truth' / f'{take}.npz')['samples'])
        assert (again / 'motion' / f'gesture{take}.bvh').read_bytes() == \
            (synth / 'motion' / f'gesture{take}.bvh').read_bytes()


def test_truth_follows_the_stated_model(synth):
    meta = json.loads((synth / 'truth' / 'meta.json').read_text())
    takes = load_truth(synth, [u['take'] for u in meta['utterances']])
    modes = [m for t in takes for s in t.modes for m in s]
    assert set(modes) <= set(gestures.MODES) and len(set(modes)) >= 3
    # the detector recovers the drawn modes from the poses
    hits = [d == a for t in takes for s, drawn in zip(t.samples, t.modes)
            for d, a in zip(detect_modes(s, t.phrases), drawn)]
    assert np.mean(hits) > 0.9
    # hands are at rest at the start and the end of every utterance
    for t in takes:
        for s in t.samples:
            for hand in ('right', 'left'):
                j = JOINT_NAMES.index(f'{hand.capitalize()}Hand')
                rest = gestures.REST[hand]
                assert np.linalg.norm(s[0, 3 * j:3 * j + 3] - rest) < 4
                assert np.linalg.norm(s[-1, 3 * j:3 * j + 3] - rest) < 4


def test_frame_labels_follow_the_drawn_phrases(synth):
    meta = json.loads((synth / 'truth' / 'meta.json').read_text())
    take = load_truth(synth, [meta['utterances'][0]['take']])[0]
    labels = frame_labels(take, take.samples.shape[1])
    for phrase, mode in zip(take.phrases, take.modes[0]):
        middle = int((phrase['start'] + phrase['end']) / 2 / 0.05)
        assert labels[middle] == mode
    assert labels[-1] == 'pause' and labels[0] == 'pause'     # silence before and after speech


def test_known_answer_metrics_detect_a_single_mode_model(synth):
    meta = json.loads((synth / 'truth' / 'meta.json').read_text())
    takes = load_truth(synth, [u['take'] for u in meta['utterances']])
    # a "model" that always answers with the truth's first draw: one mode per phrase, APD 0
    single = {t.name: np.repeat(t.samples[:1], 3, axis=0) for t in takes}
    m = known_answer_metrics(takes, single)
    assert m['model']['apd_cm'] == 0.0 and m['truth']['apd_cm'] > 5
    # a model that never gestures covers exactly one mode
    rest = {t.name: np.repeat(t.samples[:, :1], t.samples.shape[1], axis=1) for t in takes}
    m = known_answer_metrics(takes, rest)
    assert m['model']['mode_shares']['none'] == 1.0
    assert m['mode_total_variation'] > 0.5
    assert m['detector_accuracy_on_truth'] > 0.9


def test_the_height_slope_on_f0_is_fitted_within_each_mode():
    """A mode chosen by f0 with a fixed height per mode has a pooled slope and none within the
    modes; heights that follow f0 alike in every mode, at other heights per mode, have that slope
    within them whatever the pooled one."""
    semitones = np.linspace(-6, 6, 13)
    by_f0 = [(x, 90.0 if x > 0 else 80.0, 'right' if x > 0 else 'both') for x in semitones]
    assert slope([(x, y) for x, y, _ in by_f0]) > 0.8
    assert within_mode_slope(by_f0) == pytest.approx(0.0, abs=1e-12)
    follows = [(x, 80.0 + 10 * (k % 2) + 1.2 * x, ('both', 'right')[k % 2])
               for k, x in enumerate(semitones)]
    assert within_mode_slope(follows) == pytest.approx(1.2)
    assert np.isnan(within_mode_slope(follows[:2])) and np.isnan(within_mode_slope([]))


def test_the_truths_raised_hands_follow_f0_within_every_mode(synth):
    """The benchmark's teacher: the truth's within-mode slope is its hold height's 1.2 cm per
    semitone (the hold key's +-2 cm jitter and the median over a phrase's frames aside)."""
    meta = json.loads((synth / 'truth' / 'meta.json').read_text())
    takes = load_truth(synth, [u['take'] for u in meta['utterances']])
    truth = known_answer_metrics(takes, {t.name: t.samples for t in takes})['truth']
    assert truth['height_slope_cm_per_semitone'] == pytest.approx(
        gestures.HEIGHT_CM_PER_SEMITONE, abs=0.3)
    assert np.isfinite(truth['pooled_height_slope_cm_per_semitone'])
    # its strokes: 6 cm at 65 dB and more above, 0.8 of it downward, minus the hold's jitter
    assert 3.0 < truth['stroke_size_cm'] < 12.0
    held = {t.name: np.repeat(t.samples[:, 40:41], t.samples.shape[1], axis=1) for t in takes}
    assert known_answer_metrics(takes, held)['model']['stroke_size_cm'] < 0.5


def test_probe_tones_have_the_stated_prosody():
    for db in (40, 60, 75, 90):
        frames = extract_prosody(tone(150, db))
        assert abs(np.percentile(frames.intensity, 95) - db) < 3, db
    frames = extract_prosody(tone(200, 70))
    assert abs(np.median(frames.f0[frames.voiced]) - 200) < 3
    poses = np.zeros((10, 33))
    assert hand_height_and_size(poses) == (0.0, 0.0)


def test_synth_prepare_train_generate_evaluate_end_to_end(synth, tmp_path):
    ds, skipped = prepare_dataset(find_corpus_takes(synth), dev_fraction=0.0, test_fraction=0.4,
                                  progress=False)
    assert not skipped and len(ds.indices('test')) >= 2     # an interval over test takes
    path = tmp_path / 'data.npz'
    ds.save(path)
    models = {}
    for variant in ('deterministic', 'cgan', 'unrolled'):
        trainer = Trainer(Dataset.load(path), TrainConfig(variant=variant, iterations=2,
                                                          batch_size=4, unroll_steps=1),
                          tmp_path / variant, progress=False)
        models[variant] = load_bundle(trainer.run())
    result = evaluate(Dataset.load(path), models, tmp_path / 'eval', synth,
                      EvaluationSettings(runs=2, samples=2, probe_seeds=2), chunk_frames=(20, 40),
                      progress=False)
    labels = [r['model'] for r in result['table3']]
    assert labels == ['Ground truth', 'Oracle (independent truth draws)',
                      'Baseline (deterministic)', 'CGAN *', 'Unrolled-CGAN *',
                      'Proposed (F = 20) **', 'Proposed (F = 40) **']
    truth = result['table3'][0]['log_likelihood']
    assert all(np.isfinite(r['log_likelihood']) for r in result['table3'])
    assert all(truth > r['log_likelihood'] for r in result['table3'][1:])   # barely trained models
    test_set = Dataset.load(path)
    real = np.concatenate([test_set.poses[i] for i in test_set.indices('test')])
    for h in metrics.SENSITIVITY_BANDWIDTHS:     # the truth row: real frames scored on themselves
        expected = metrics.kde_log_likelihood(real, real, sequences=1, bandwidth=h).mean
        assert np.isclose(result['table3'][0][metrics.fixed_bandwidth_key(h)], expected)
        assert all(np.isfinite(r[metrics.fixed_bandwidth_key(h)]) for r in result['table3'])
    # the oracle: fitted on the truth's draws 1 and 2 of every test take, in turn
    test_set_names = [test_set.names[i] for i in test_set.indices('test')]
    draws = {t.name: t.samples for t in load_truth(synth, test_set_names)}
    oracle = result['table3'][1]
    assert oracle['runs'] == 2
    for h in metrics.SENSITIVITY_BANDWIDTHS:
        expected = np.mean([metrics.kde_log_likelihood(
            np.concatenate([draws[n][k, :len(test_set.poses[i])]
                            for n, i in zip(test_set_names, test_set.indices('test'))]),
            real, sequences=1, bandwidth=h).mean for k in (1, 2)])
        assert np.isclose(oracle[metrics.fixed_bandwidth_key(h)], expected)
    assert result['table3'][0][metrics.fixed_bandwidth_key(0.1)] > oracle[metrics.fixed_bandwidth_key(0.1)]
    # the shipped row (no F chosen: 40) against the baseline, at Table 3's and each bandwidth
    assert [(c['model'], c['bandwidth']) for c in result['versus_baseline']] == [
        ('Proposed (F = 40) **', 'cross-validated (Table 3)')] + [
        ('Proposed (F = 40) **', f'h = {h:g} cm') for h in metrics.SENSITIVITY_BANDWIDTHS]
    score = {r['model']: r['log_likelihood'] for r in result['table3']}
    for c in result['versus_baseline'][1:]:
        h = float(c['bandwidth'].split()[2])
        column = {r['model']: r[metrics.fixed_bandwidth_key(h)] for r in result['table3']}
        assert np.isclose(c['difference'], column['Proposed (F = 40) **']
                          - column['Baseline (deterministic)'])
    best_proposed = max(['Proposed (F = 20) **', 'Proposed (F = 40) **'], key=score.get)
    assert [(c['better'], c['worse']) for c in result['ordering']] == [
        ('Ground truth', best_proposed), (best_proposed, 'Unrolled-CGAN *'),
        ('Unrolled-CGAN *', 'CGAN *'), ('CGAN *', 'Baseline (deterministic)')]
    for check in result['ordering']:
        assert np.isclose(check['difference'], score[check['better']] - score[check['worse']])
        assert check['low'] <= check['difference'] <= check['high']
    assert result['ordering'][0]['holds'] == 'yes'          # the truth beats barely trained models
    assert set(result['known_answer']) == {'Baseline (deterministic)', 'CGAN *', 'Unrolled-CGAN *',
                                           'Proposed (F = 40) **'}
    assert result['known_answer']['Baseline (deterministic)']['model']['apd_cm'] == 0.0
    by_mode = result['score_by_mode']
    assert np.isclose(sum(by_mode['frames'].values()), 1.0) and by_mode['frames']['pause'] > 0
    assert set(by_mode['rows']) == set(labels)
    # the kinds' means, weighted by their frame shares, are the row's Table 3 score
    table3 = {r['model']: r['log_likelihood'] for r in result['table3']}
    for label, means in by_mode['rows'].items():
        weighted = sum(by_mode['frames'][k] * m for k, m in means.items() if by_mode['frames'][k])
        assert np.isclose(weighted, table3[label]), (label, weighted, table3[label])
    for fig in ('velocity.png', 'fig6_noise.png', 'fig8_f0.png', 'fig9_intensity.png'):
        assert (tmp_path / 'eval' / 'figures' / fig).stat().st_size > 5000
    md = write_markdown(result, tmp_path / 'eval' / 'evaluation.md', 'cospeech-evaluate ...',
                        '**Speech.** how the corpus is made')
    text = md.read_text()
    assert 'Table 3' in text and 'Proposed (F = 40)' in text and 'Known-answer' in text
    # the results lead, the method closes the page
    assert text.index('## The models against the targets') < text.index('## Table 3') \
        < text.index('## How it is made') < text.index('**Speech.** how the corpus is made')


def test_the_page_leads_with_the_shipped_models_against_the_targets():
    """docs/evaluation.md's first table, from docs/evaluation.json, checked cell by cell."""
    result = json.loads((Path(__file__).resolve().parents[2] / 'docs' / 'evaluation.json').read_text())
    header, rows = summary(result)
    cgan, gan = header[4:6]            # the two GANs as make model selected them, then the baseline
    assert header[3] == 'Ground truth' and header[6:] == ['Baseline (deterministic)']
    assert cgan.startswith('CGAN') and gan.startswith(('Proposed', 'Unrolled-CGAN'))
    # the page evaluates the shipped default: its row is the default's noise schedule
    default = load_model('default')
    if default.meta['training']['variant'] == 'unrolled':
        assert proposed_label({'unrolled': default}) == gan
    by_name = {r[0]: r for r in rows}
    table3 = {r['model']: r['log_likelihood'] for r in result['table3']}
    versus = {c['model']: c['holds'] for c in result['versus_baseline']
              if c['bandwidth'] == TABLE3_BANDWIDTH}
    mark = {'yes': ' ✓'}
    assert by_name['Table 3 log-likelihood (nats per frame)'][3:] == [
        f'{table3["Ground truth"]:.0f}', f'{table3[cgan]:.0f}' + mark.get(versus[cgan], ' ✗'),
        f'{table3[gan]:.0f}' + mark.get(versus[gan], ' ✗'), f'{table3["Baseline (deterministic)"]:.0f}']
    known = result['known_answer']
    truth = known[gan]['truth']
    proposed = known[gan]
    baseline = known['Baseline (deterministic)']['model']
    expected = {
        'mode shares: TV to the truth': proposed['mode_total_variation'] <= 0.10,
        'variety: APD (cm)': 0.8 * truth['apd_cm'] <= proposed['model']['apd_cm'] <= 1.2 * truth['apd_cm'],
        'hand height on f0 (cm per semitone)':
            proposed['model']['height_slope_cm_per_semitone'] >= 0.6 * truth['height_slope_cm_per_semitone'],
        'stroke size on intensity (cm per dB)':
            proposed['model']['stroke_slope_cm_per_db'] >= 0.5 * truth['stroke_slope_cm_per_db'],
        'beat consistency (0–1)': proposed['model']['beat_consistency'] >= baseline['beat_consistency'],
    }
    for name, met in expected.items():
        assert by_name[name][5].endswith('✓' if met else '✗'), name
    assert by_name['variety: APD (cm)'][3] == f'{truth["apd_cm"]:.1f}'
    assert by_name['variety: APD (cm)'][6] == f'{baseline["apd_cm"]:.1f}'
    # every row explains its number
    assert all(len(r[1]) > 30 for r in rows)


def test_score_by_label_is_each_kinds_mean_whatever_the_sign():
    from cospeech_ros_training.evaluation.report import score_by_label

    labels = np.array(['pause', 'right', 'right', 'both', 'none', 'left', 'pause', 'both'])
    scores = np.array([2.0, -1.0, -3.0, 1.0, 0.5, -0.5, 1.0, 0.0])    # they sum to zero
    out = score_by_label({'model': scores}, labels)
    assert out['frames'] == {'pause': 0.25, 'right': 0.25, 'left': 0.125, 'both': 0.25, 'none': 0.125}
    assert out['rows']['model'] == {'pause': 1.5, 'right': -2.0, 'left': -0.5, 'both': 0.5, 'none': 0.5}
    empty = score_by_label({'model': scores[:2]}, labels[:2])['rows']['model']
    assert empty['right'] == -1.0 and np.isnan(empty['left'])


def test_choose_takes_the_best_dev_kde_among_those_with_the_truths_mode_shares():
    def candidate(label, score, tv):
        return selection.Candidate(label, label, 40, {h: score for h in
                                                      selection.REPORTED_BANDWIDTHS_CM}, tv)

    best_kde_wrong_modes = candidate('a', -10.0, 0.3)
    good = candidate('b', -20.0, 0.05)
    worse = candidate('c', -30.0, 0.08)
    assert selection.choose([best_kde_wrong_modes, good, worse]) is good
    assert selection.choose([best_kde_wrong_modes, candidate('d', -50.0, 0.2)]).label == 'd'
    assert selection.choose([candidate('e', -5.0, None), good]).label == 'e'   # no truth
    # none within 0.10: those within 0.05 of the lowest TV compete on the KDE
    assert selection.choose([candidate('x', -10.0, 0.22), candidate('y', -5.0, 0.25),
                             candidate('z', -1.0, 0.40)]).label == 'y'


def test_selection_reads_dev_only_and_writes_the_choice_with_its_chunk_length(synth, tmp_path,
                                                                              capsys):
    ds, _ = prepare_dataset(find_corpus_takes(synth), dev_fraction=0.3, test_fraction=0.3,
                            progress=False)
    assert ds.indices('dev') and ds.indices('test')
    ds.save(tmp_path / 'data.npz')
    trainer = Trainer(Dataset.load(tmp_path / 'data.npz'),
                      TrainConfig(variant='cgan', iterations=2, batch_size=4, snapshot_every=1,
                                  ema_decay=0.5), tmp_path / 'run', progress=False)
    trainer.run()
    assert len(trainer.snapshots()) == 2

    def select(dataset_path):
        return selection.select_snapshot(Dataset.load(dataset_path), trainer.snapshots(), synth,
                                         schedules=((None, None), (20, None), (None, 5)),
                                         runs=1).as_dict()

    chosen = select(tmp_path / 'data.npz')
    assert len(chosen['candidates']) == 6 and chosen['dev_takes'] == [
        ds.names[i] for i in ds.indices('dev')]
    assert all(c['mode_tv'] is not None for c in chosen['candidates'])
    # the hand-height slope on f0 is reported beside them, the truth's own on dev too
    assert all(c['f0_slope'] is not None for c in chosen['candidates'])
    truth = load_truth(synth, chosen['dev_takes'])
    own = known_answer_metrics(truth, {t.name: t.samples for t in truth})['truth']
    assert chosen['truth_f0_slope'] == pytest.approx(own['height_slope_cm_per_semitone'])
    # and the mode shares behind each TV, the spread of the raised hands' heights beside the slope
    assert chosen['truth_mode_shares'] == pytest.approx(own['mode_shares'])
    heights = [h for t in truth for k in range(len(t.samples))
               for _, h, _ in _phrase_rows(t.samples[k, :len(t.prosody)], t)[0]]
    assert chosen['truth_raised_height_sd_cm'] == pytest.approx(np.std(heights)) and heights
    # the strokes' mean size beside them: the truth's beats are centimetres deep
    strokes = [size for t in truth for k in range(len(t.samples))
               for _, size in _phrase_rows(t.samples[k, :len(t.prosody)], t)[1]]
    assert chosen['truth_stroke_size_cm'] == pytest.approx(np.mean(strokes))
    assert np.mean(strokes) > 1.0
    for c in chosen['candidates']:
        assert c['stroke_size_cm'] is not None
        assert sum(c['mode_shares'].values()) == pytest.approx(1.0)
        truth_shares = chosen['truth_mode_shares']
        assert c['mode_tv'] == pytest.approx(0.5 * sum(abs(v - truth_shares[m])
                                                       for m, v in c['mode_shares'].items()))
        assert c['raised_height_sd_cm'] >= 0 or np.isnan(c['raised_height_sd_cm'])
    # another test split (motion and speech replaced) cannot change the selection or its numbers
    rng = np.random.default_rng(0)
    other = Dataset.load(tmp_path / 'data.npz')
    for i in other.indices('test'):
        other.poses[i] = rng.normal(size=other.poses[i].shape) * 30
        other.features[i] = rng.normal(size=other.features[i].shape)
    other.save(tmp_path / 'other_test.npz')
    assert select(tmp_path / 'other_test.npz') == chosen
    # another dev split does change the numbers (the selection measures dev)
    for i in other.indices('dev'):
        other.poses[i] = other.poses[i] + 5.0
    other.save(tmp_path / 'other_dev.npz')
    assert select(tmp_path / 'other_dev.npz')['candidates'] != chosen['candidates']
    # the CLI: the chosen bundle carries its F; the evidence beside it
    from cospeech_ros_training.cli.select import main as select_main
    select_main([str(tmp_path / 'run'), '--dataset', str(tmp_path / 'data.npz'), '--corpus',
                 str(synth), '-o', str(tmp_path / 'chosen.safetensors'), '--runs', '1',
                 '--phrase-pauses', '5'])
    evidence = json.loads((tmp_path / 'selection.json').read_text())
    # every F with fixed chunks and with chunks at pauses of 5 frames, for each snapshot
    assert [(c['chunk_frames'], c['pause_frames']) for c in evidence['candidates']] == 2 * [
        *((f, None) for f in selection.CHUNK_FRAMES), *((f, 5) for f in selection.CHUNK_FRAMES)]
    printed = capsys.readouterr().out
    assert '/'.join(f'{v:.2f}' for v in evidence['truth_mode_shares'].values()) in printed
    assert '/'.join(f'{v:.2f}' for v in evidence['chosen']['mode_shares'].values()) in printed
    assert f'stroke size {evidence["truth_stroke_size_cm"]:.2f} cm' in printed
    bundle = load_bundle(tmp_path / 'chosen.safetensors')
    assert bundle.chunk_frames == (evidence['chosen']['chunk_frames'] or 0)
    assert bundle.pause_frames == (evidence['chosen']['pause_frames'] or 0)
    assert bundle.meta['generation']['snapshot'] == Path(evidence['chosen']['path']).name
    # beside it, never chosen: the last iterate without the weight average, at the chosen F
    (last,) = evidence['references']
    assert last['label'] == 'last iterate 2, no EMA'
    assert last['chunk_frames'] == evidence['chosen']['chunk_frames']
    assert last['pause_frames'] == evidence['chosen']['pause_frames']
    np.testing.assert_array_equal(load_bundle(last['path']).generator.o_fc[0],
                                  trainer.G.state_dict()['o_fc.weight'].numpy().T)


def test_the_noise_schedule_bench_measures_fixed_and_phrase_aligned_chunks(synth, tmp_path):
    ds, _ = prepare_dataset(find_corpus_takes(synth), dev_fraction=0.3, test_fraction=0.3,
                            progress=False)
    ds.save(tmp_path / 'data.npz')
    out = tmp_path / 'schedules.json'
    result = subprocess.run([sys.executable, str(REPO / 'bench' / 'bench_noise_schedules.py'),
                             '--corpus', str(synth), '--dataset', str(tmp_path / 'data.npz'),
                             '--pauses', '5', '--runs', '1', '--json', str(out)],
                            capture_output=True, text=True, timeout=600)
    assert result.returncode == 0, result.stderr[-3000:]
    rows = json.loads(out.read_text())
    assert [(r['chunk_frames'], r['pause_frames']) for r in rows] == [
        *((f, None) for f in selection.CHUNK_FRAMES), *((f, 5) for f in selection.CHUNK_FRAMES)]
    assert all(np.isfinite(list(r['kde'].values())).all() and 0 <= r['mode_tv'] <= 1 for r in rows)
    # pauses change the noise, so the motion and its figures, unless no take pauses at all
    assert len({r['kde']['1'] for r in rows}) > len(selection.CHUNK_FRAMES)
    assert ' 60/P5 ' in result.stdout and 'the truth on dev' in result.stdout


def test_the_snapshots_of_several_seeds_compete_as_one_pool(synth, tmp_path):
    ds, _ = prepare_dataset(find_corpus_takes(synth), dev_fraction=0.3, test_fraction=0.3,
                            progress=False)
    ds.save(tmp_path / 'data.npz')
    runs = [tmp_path / f'seed{seed}' for seed in (0, 1)]
    for seed, run in enumerate(runs):
        Trainer(Dataset.load(tmp_path / 'data.npz'),
                TrainConfig(variant='cgan', iterations=2, batch_size=4, snapshot_every=1,
                            ema_decay=0.5, pretrain_iterations=1, variety_samples=2,
                            seed=seed),
                run, progress=False).run()
    from cospeech_ros_training.cli.select import main as select_main

    def select(*folders, output):
        (tmp_path / output).mkdir()
        select_main([*map(str, folders), '--dataset', str(tmp_path / 'data.npz'), '--corpus',
                     str(synth), '-o', str(tmp_path / output / 'chosen.safetensors'),
                     '--runs', '1'])
        return json.loads((tmp_path / output / 'selection.json').read_text())

    alone = [select(run, output=f'alone{i}') for i, run in enumerate(runs)]
    pool = select(*runs, output='pool')
    # each seed's snapshots measured as on their own (the warm start's are not candidates)
    # and labelled with their run; the choice is the criterion's over all of them
    assert [c['label'] for c in pool['candidates']][::6] == ['seed0/iteration-00002',
                                                            'seed1/iteration-00002']
    unlabel = [{**c, 'label': c['label'].split('/')[1]} for c in pool['candidates']]
    assert unlabel == alone[0]['candidates'] + alone[1]['candidates']
    best = selection.choose([selection.Candidate(c['label'], c['path'], c['chunk_frames'],
                                                 {float(h): v for h, v in c['kde'].items()},
                                                 c['mode_tv']) for c in pool['candidates']])
    assert (pool['chosen']['label'], pool['chosen']['chunk_frames']) == (best.label,
                                                                         best.chunk_frames)
    chosen_seed = int(pool['chosen']['label'].split('/')[0].removeprefix('seed'))
    assert load_bundle(tmp_path / 'pool' / 'chosen.safetensors').meta['training']['seed'] == chosen_seed
    # the references of both runs, each named after its run
    assert {r['label'] for r in pool['references']} == {
        f'seed{s}/{what}' for s in (0, 1) for what in ('end of the warm start',
                                                         'last iterate 2, no EMA')}
    with pytest.raises(SystemExit):
        select(runs[0], runs[0], output='same')      # two runs of one name: a clear error


def test_warm_start_snapshots_are_reported_beside_the_choice_and_never_chosen(synth, tmp_path):
    ds, _ = prepare_dataset(find_corpus_takes(synth), dev_fraction=0.3, test_fraction=0.3,
                            progress=False)
    ds.save(tmp_path / 'data.npz')
    Trainer(Dataset.load(tmp_path / 'data.npz'),
            TrainConfig(variant='cgan', iterations=4, batch_size=4, snapshot_every=1,
                        ema_decay=0.5, pretrain_iterations=3, l1_warm_start_iterations=1,
                        variety_samples=2), tmp_path / 'run', progress=False).run(keep=(3,))
    from cospeech_ros_training.cli.select import main as select_main
    select_main([str(tmp_path / 'run'), '--dataset', str(tmp_path / 'data.npz'), '--corpus',
                 str(synth), '-o', str(tmp_path / 'chosen.safetensors'), '--runs', '1',
                 '--warm-start'])
    evidence = json.loads((tmp_path / 'selection.json').read_text())
    assert {c['label'] for c in evidence['candidates']} == {'iteration-00004'}
    references = {r['label']: r for r in evidence['references']}
    assert set(references) == {'warm start 1', 'warm start 2', 'end of the warm start',
                               'last iterate 4, no EMA'}
    assert Path(references['warm start 1']['path']).name == 'iteration-00001.safetensors'
    assert all(r['chunk_frames'] == evidence['chosen']['chunk_frames'] and
               r['f0_slope'] is not None for r in references.values())

    # a run branched from that warm start (as make model's GANs are) reports the same warm start
    Trainer(Dataset.load(tmp_path / 'data.npz'),
            TrainConfig(variant='unrolled', iterations=4, batch_size=4, snapshot_every=1,
                        ema_decay=0.5, pretrain_iterations=3, l1_warm_start_iterations=1,
                        variety_samples=2, unroll_steps=1), tmp_path / 'branch', progress=False
            ).run(branch=tmp_path / 'run' / 'checkpoints' / 'iteration-00003.pt')
    select_main([str(tmp_path / 'branch'), '--dataset', str(tmp_path / 'data.npz'), '--corpus',
                 str(synth), '-o', str(tmp_path / 'branch' / 'chosen.safetensors'), '--runs',
                 '1', '--warm-start'])
    evidence = json.loads((tmp_path / 'branch' / 'selection.json').read_text())
    assert {c['label'] for c in evidence['candidates']} == {'iteration-00004'}
    branched = {r['label']: r for r in evidence['references']}
    assert set(branched) == set(references)
    assert Path(branched['end of the warm start']['path']).parent.parent == tmp_path / 'run'

    # a warm start continued by a branch with more of it ends where that branch does
    config = dict(batch_size=4, snapshot_every=1, ema_decay=0.5, l1_warm_start_iterations=1,
                  variety_samples=2)
    Trainer(Dataset.load(tmp_path / 'data.npz'),
            TrainConfig(variant='cgan', iterations=5, pretrain_iterations=5, **config),
            tmp_path / 'longer', progress=False
            ).run(branch=tmp_path / 'run' / 'checkpoints' / 'iteration-00003.pt', keep=(5,))
    Trainer(Dataset.load(tmp_path / 'data.npz'),
            TrainConfig(variant='cgan', iterations=6, pretrain_iterations=5, **config),
            tmp_path / 'after', progress=False
            ).run(branch=tmp_path / 'longer' / 'checkpoints' / 'iteration-00005.pt')
    select_main([str(tmp_path / 'after'), '--dataset', str(tmp_path / 'data.npz'), '--corpus',
                 str(synth), '-o', str(tmp_path / 'after' / 'chosen.safetensors'), '--runs',
                 '1', '--warm-start'])
    evidence = json.loads((tmp_path / 'after' / 'selection.json').read_text())
    longer = {r['label']: Path(r['path']) for r in evidence['references']}
    assert set(longer) == {'warm start 1', 'warm start 2', 'warm start 3', 'warm start 4',
                           'end of the warm start', 'last iterate 6, no EMA'}
    assert longer['end of the warm start'] == (tmp_path / 'longer' / 'snapshots'
                                               / 'iteration-00005.safetensors')
    assert longer['warm start 3'].parent.parent == tmp_path / 'run'
