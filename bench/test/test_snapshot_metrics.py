"""bench/snapshot_metrics.py measures every snapshot of a run on dev as cospeech-select does."""

import json
import sys
from pathlib import Path

sys.path.insert(0, str(Path(__file__).resolve().parents[1]))

import numpy as np
import pytest
import snapshot_metrics
from cospeech_ros_training.data.prepare import find_corpus_takes, prepare_dataset
from cospeech_ros_training.evaluation.known_answer import known_answer_metrics, load_truth
from cospeech_ros_training.model.train import TrainConfig, Trainer
from cospeech_ros_training.synth.corpus import CorpusSettings, build_corpus

from cospeech_ros.model.bundle import load_bundle
from cospeech_ros.model.generate import generate_poses


def test_a_row_per_snapshot_with_the_known_answer_figures_of_its_draws(tmp_path, capsys):
    corpus = tmp_path / 'corpus'
    build_corpus(corpus, CorpusSettings(utterances=8, samples=3, seed=4), workers=2, progress=False)
    ds, _ = prepare_dataset(find_corpus_takes(corpus), dev_fraction=0.3, test_fraction=0.2,
                            progress=False)
    ds.save(tmp_path / 'data.npz')
    config = TrainConfig(variant='cgan', iterations=2, batch_size=4, snapshot_every=1,
                         pretrain_iterations=1, variety_samples=2, ema_decay=0.5)
    trainer = Trainer(ds, config, tmp_path / 'run', progress=False)
    trainer.run()
    rows = snapshot_metrics.main([str(tmp_path / 'run'), '--dataset', str(tmp_path / 'data.npz'),
                                  '--corpus', str(corpus), '--plot', str(tmp_path / 'plot.png'),
                                  '--json', str(tmp_path / 'rows.json'), '--no-progress'])
    assert [(r['iteration'], r['warm_start']) for r in rows] == [(1, True), (2, False)]
    # the figures are those of the dev draws DevJudge takes (seed k for draw k, one vector per
    # phrase at P = 5), recomputed here from the bundles
    names = [ds.names[i] for i in ds.indices('dev')]
    truth = load_truth(corpus, names)
    features = {ds.names[i]: ds.features[i] for i in ds.indices('dev')}
    for row, snapshot in zip(rows, trainer.snapshots()):
        bundle = load_bundle(snapshot)
        draws = {t.name: np.stack([generate_poses(bundle, features[t.name], k, None, 5)
                                   for k in range(5)]) for t in truth}
        known = known_answer_metrics(truth, draws)
        assert row['stroke_size_cm'] == pytest.approx(known['model']['stroke_size_cm'])
        assert row['stroke_slope_cm_per_db'] == pytest.approx(known['model']['stroke_slope_cm_per_db'],
                                                              nan_ok=True)
        assert row['f0_slope'] == pytest.approx(known['model']['height_slope_cm_per_semitone'], nan_ok=True)
        assert row['mode_tv'] == pytest.approx(known['mode_total_variation'])
    saved = json.loads((tmp_path / 'rows.json').read_text())['references']
    assert saved['truth']['stroke_size_cm'] == pytest.approx(known['truth']['stroke_size_cm'])
    assert saved['truth']['stroke_size_cm'] > 0
    # the L1 optimum's: one motion per take, each frame the median of the truth's draws
    median = known_answer_metrics(truth, {t.name: np.median(t.samples, axis=0)[None] for t in truth})
    assert saved['truth median']['stroke_size_cm'] == pytest.approx(median['model']['stroke_size_cm'])
    printed = capsys.readouterr().out.splitlines()
    assert f'{saved["truth"]["stroke_size_cm"]:9.2f}' in printed[-3]
    assert f'{saved["truth median"]["stroke_size_cm"]:9.2f}' in printed[-2]
    assert (tmp_path / 'plot.png').read_bytes()[:8] == b'\x89PNG\r\n\x1a\n'


def test_a_run_without_snapshots_says_how_to_get_them(tmp_path):
    (tmp_path / 'run').mkdir()
    with pytest.raises(SystemExit, match='--snapshot-every'):
        snapshot_metrics.measure([tmp_path / 'run'], tmp_path / 'missing.npz', tmp_path, None, 5)
