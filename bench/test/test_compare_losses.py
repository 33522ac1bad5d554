"""The loss-curve comparison reads two loss CSVs and reports per-window statistics."""

import sys
from pathlib import Path

sys.path.insert(0, str(Path(__file__).resolve().parents[1]))

import compare_losses


def test_identical_runs_compare_as_equal(tmp_path, capsys):
    csv = tmp_path / 'a.csv'
    rows = ['iteration,d_real,d_fake,g_loss,seconds'] + [
        f'{i},{0.5 + 0.01 * (i % 3)},{0.6},{0.7 + 0.02 * (i % 2)},1.0' for i in range(1, 51)]
    csv.write_text('\n'.join(rows) + '\n')
    result = compare_losses.main([str(csv), str(csv), '--window', '25'])
    assert len(result) == 6 and all(r['z'] == 0 for r in result)
    assert 'median s/iteration: 1.00 vs 1.00' in capsys.readouterr().out
