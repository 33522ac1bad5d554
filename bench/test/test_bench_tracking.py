"""The tracking benchmark runs every sentence through the session and reports each model."""

import sys
from pathlib import Path

sys.path.insert(0, str(Path(__file__).resolve().parents[1]))
sys.path.insert(0, str(Path(__file__).resolve().parents[2] / 'cospeech_ros_sim' / 'test'))

import bench_tracking
from pipeline_checks import TRACKING_ERROR_BOUND


def test_tracking_benchmark_reports_each_model_within_the_live_bound(tmp_path, capsys):
    results = bench_tracking.main(['--model', 'default', 'baseline', '--delivery-ms', '5',
                                   '--json', str(tmp_path / 't.json')])
    table = capsys.readouterr().out.strip().splitlines()
    assert len(table) == 4 and table[0].startswith('| model')
    for figures in results.values():
        assert figures['runs'] == len(bench_tracking.UTTERANCES)
        assert 0 < figures['mean_worst_rad'] <= figures['worst_rad'] < TRACKING_ERROR_BOUND
    assert (tmp_path / 't.json').is_file()
