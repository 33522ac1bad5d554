"""The loss-curve comparison reads two loss CSVs and reports per-window statistics."""

import statistics
import sys
from pathlib import Path

sys.path.insert(0, str(Path(__file__).resolve().parents[1]))

import compare_losses
import numpy as np
import pytest


def write_losses(path, d_real, d_fake, g_loss, seconds):
    table = np.column_stack([np.arange(1, len(d_real) + 1), d_real, d_fake, g_loss, seconds])
    rows = ['iteration,d_real,d_fake,g_loss,seconds'] + [','.join(map(repr, map(float, r))) for r in table]
    path.write_text('\n'.join(rows) + '\n')


def test_windows_means_and_z_against_an_independent_computation(tmp_path, capsys):
    rng = np.random.default_rng(0)
    a = {k: rng.normal(0.7, 0.05, 50) for k in ('d_real', 'd_fake', 'g_loss')}
    b = {k: rng.normal(0.7, 0.1, 45) for k in ('d_real', 'd_fake', 'g_loss')}   # shorter, noisier
    b['g_loss'][25:] += 0.3                                  # the second window's generator loss rises
    write_losses(tmp_path / 'a.csv', *a.values(), np.full(50, 1.0))
    write_losses(tmp_path / 'b.csv', *b.values(), np.full(45, 2.5))
    result = compare_losses.main([str(tmp_path / 'a.csv'), str(tmp_path / 'b.csv'), '--window', '25'])
    assert [(r['loss'], r['from'], r['to']) for r in result] == [
        (k, lo, hi) for k in ('d_real', 'd_fake', 'g_loss') for lo, hi in ((1, 25), (26, 45))]
    for r in result:
        x, y = a[r['loss']][r['from'] - 1:r['to']], b[r['loss']][r['from'] - 1:r['to']]
        pooled = ((statistics.pvariance(x) + statistics.pvariance(y)) / 2) ** 0.5
        assert r['a_mean'] == pytest.approx(statistics.fmean(x))
        assert r['b_std'] == pytest.approx(statistics.pstdev(y))
        assert r['z'] == pytest.approx((statistics.fmean(y) - statistics.fmean(x)) / pooled)
    shifted = [r['z'] for r in result if r['loss'] == 'g_loss']
    assert shifted[1] > 2 and abs(shifted[0]) < 1
    assert 'median s/iteration: 1.00 vs 2.50' in capsys.readouterr().out
