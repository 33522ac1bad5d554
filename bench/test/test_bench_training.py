"""The training benchmark runs on a tiny input and prints well-formed output (no timing asserts)."""

import json
import sys
from pathlib import Path

sys.path.insert(0, str(Path(__file__).resolve().parents[1]))

import bench_training
import pytest


def test_training_benchmark_runs_and_reports(tmp_path, capsys):
    out = tmp_path / 'bench.json'
    returned = bench_training.main(['--iterations', '1', '--batch', '3', '--frames', '20',
                                   '--unroll', '1', '--takes', '6', '--no-profile',
                                   '--gemm-size', '128', '--json', str(out)])
    printed = capsys.readouterr().out
    assert 'one_sequence_at_a_time' in printed and 'batched_bf16' in printed
    saved = json.loads(out.read_text())
    assert set(saved['seconds_per_iteration']) == {'one_sequence_at_a_time', 'batched_fp32',
                                                   'batched_bf16'}
    seconds = saved['seconds_per_iteration']
    assert returned['seconds_per_iteration'] == seconds
    assert all(v > 0 for v in seconds.values())
    assert set(saved['gemm_peak_gflops']) == {'fp32', 'bf16'}
    assert f"fp32 {saved['gemm_peak_gflops']['fp32']:.0f} GFLOP/s" in printed
    # the figures are the ones the timings give, and the printed table shows them
    base = seconds['one_sequence_at_a_time']
    flops = bench_training.iteration_flops(3 * 20, 1)
    for mode, t in seconds.items():
        assert saved['speedup'][mode] == pytest.approx(base / t)
        assert saved['gflops'][mode] == pytest.approx(flops / t / 1e9)
        row = next(line.split() for line in printed.splitlines() if line.startswith(mode + ' '))
        assert row[1:] == [f'{t:.2f}', f'{base / t:.2f}x', f'{flops / t / 1e9:.0f}']


def test_flop_count_matches_the_paper_scale():
    # batch 32 x 340 frames with 10 unrolling steps is about 1.2 TFLOP per iteration
    flops = bench_training.iteration_flops(32 * 340, 10)
    assert 1.0e12 < flops < 1.4e12


def test_the_recipe_mode_adds_make_models_phases_up(tmp_path, capsys):
    out = tmp_path / 'recipe.json'
    returned = bench_training.main(['--recipe', '--iterations', '1', '--takes', '6', '--frames',
                                   '20', '--json', str(out)])
    printed = capsys.readouterr().out
    saved = json.loads(out.read_text())
    assert saved == json.loads(json.dumps(returned))
    s, n = saved['seconds_per_iteration_fp32'], saved['iterations']
    assert set(s) == {'l1', 'variety', 'cgan', 'unrolled', 'deterministic'} and min(s.values()) > 0
    native = bench_training.native_bf16(bench_training.torch.device('cpu'))
    assert set(saved['seconds_per_iteration_bf16']) == ({'l1', 'variety'} if native else set())
    warm = n['l1'] * s['l1'] + n['variety'] * s['variety']
    wall = max(warm + n['unrolled'] * s['unrolled'],
               max(warm, n['deterministic'] * s['deterministic']) + n['cgan'] * s['cgan'])
    assert saved['make_model_hours_fp32'] == pytest.approx(wall / 3600)
    assert f'about {wall / 3600:.1f} h' in printed
    # make model's own settings (scripts/make_model.sh's defaults)
    script = (Path(__file__).resolve().parents[2] / 'scripts' / 'make_model.sh').read_text()
    assert 'DET_ITERATIONS=${DET_ITERATIONS:-2000}' in script and 'L1_WARM=${L1_WARM:-800}' in script
    assert 'PRETRAIN=${PRETRAIN:-300}' in script and '$((550 + L1_WARM))' in script
    assert 'CGAN_SEEDS=${CGAN_SEEDS:-$SEED}' in script
    assert '$((450 + L1_WARM))' in script and n == {'l1': 800, 'variety': 300, 'cgan': 250,
                                                    'unrolled': 150, 'deterministic': 2000}


def test_the_allocator_mode_compares_glibcs_default_with_kept_memory(tmp_path, capsys):
    out = tmp_path / 'allocator.json'
    returned = bench_training.main(['--allocator', '--iterations', '1', '--takes', '6',
                                    '--frames', '20', '--json', str(out)])
    printed = capsys.readouterr().out
    saved = json.loads(out.read_text())
    assert saved == returned and set(saved) == {'default', 'keep_freed_memory'}
    for mode, t in saved.items():
        assert t['wall_s'] > 0 and t['user_s'] > 0 and t['system_s'] >= 0
        row = next(line.split() for line in printed.splitlines() if line.startswith(mode + ' '))
        assert row[1:] == [f'{t["wall_s"]:.2f}', f'{t["user_s"]:.2f}', f'{t["system_s"]:.2f}',
                           f'{t["minor_faults"]:.0f}']
    # (that keep_freed_memory saves the page faults is test_pipeline.py's test; here the
    # buffers are too small for glibc to map them fresh anyway)
