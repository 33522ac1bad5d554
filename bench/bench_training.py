"""Seconds per iteration of Algorithm 2: one sequence at a time (the authors' train.py loop) vs
batched with padding and masks (cospeech_ros_training.model.train), fp32 and bf16 autocast.

Prints a table, the achieved GFLOP/s (analytic LSTM/FC FLOP count) and the top operators of a
profiled batched iteration. Data: random sequences with the paper's shapes (6 features, 33 pose
values; lengths around 340 frames = 17 s at 20 fps), since only the shapes matter for speed.

    python bench/bench_training.py                      # paper sizes
    python bench/bench_training.py --iterations 1 --batch 4 --frames 40 --json out.json
    python bench/bench_training.py --recipe --dataset out/model/data.npz   # make model's time here
    python bench/bench_training.py --allocator --dataset out/model/data.npz --iterations 4

--recipe times --iterations iterations of each phase of make model's recipe (scripts/make_model.sh's
defaults) on one thread, as make model trains, in fp32 and, on a CPU with bf16 units, the warm
start's two phases in bf16 too, and adds them up into make model's wall time on this machine
(each run alone: two side by side, as make model runs them, share the memory system). An
iteration's time follows its batch's length (takes are batched by length), so one iteration
is a noisy sample: give 5 or more.
"""

from __future__ import annotations

import argparse
import json
import os
import time
from pathlib import Path

import numpy as np
import torch
import torch.nn.functional as F
from cospeech_ros_training.data.dataset import Dataset
from cospeech_ros_training.model.train import TrainConfig, Trainer, native_bf16


def lstm_flops_per_frame(hidden=128, inputs=(128, 256)) -> float:
    """Multiply-adds x 2 of a 2-layer bi-LSTM per frame (4 gates, both directions)."""
    return sum(2 * 2 * 4 * hidden * (i + hidden) for i in inputs)


def iteration_flops(frames_per_batch: float, unroll: int) -> float:
    """FLOPs of one Algorithm 2 iteration (backward ~ 2x forward)."""
    net = lstm_flops_per_frame() + 2 * (6 * 64 + 10 * 64 + 256 * 33)
    d_step = net * 1 + 3 * net * 2      # G forward (no grad) + D forward/backward on real+fake
    g_step = 3 * net + 3 * net          # G and D forward/backward
    return frames_per_batch * ((1 + unroll) * d_step + g_step)


def random_dataset(takes: int, frames: int, seed: int = 0) -> Dataset:
    rng = np.random.default_rng(seed)
    lengths = rng.integers(int(frames * 0.6), int(frames * 1.4) + 1, size=takes)
    feats = [rng.normal(size=(n, 6)) for n in lengths]
    poses = [rng.normal(size=(n, 33)) for n in lengths]
    return Dataset([str(i) for i in range(takes)], ['train'] * takes, feats, poses, {})


def authors_iteration(trainer: Trainer) -> None:
    """The authors' train.py iteration: every sequence alone through G and D, losses summed.

    As in their code, the batch and fake motions are drawn once and reused by the unrolled D
    steps; the D restore is done properly (their state_dict alias made it a no-op).
    """
    cfg, G, D = trainer.config, trainer.G, trainer.D
    b = trainer.batcher
    idx = trainer.rng.integers(0, len(b.speech), size=cfg.batch_size)
    xs = [b.speech[i].unsqueeze(1) for i in idx]
    ys = [b.poses[i].unsqueeze(1) for i in idx]

    def noise(x):
        z = torch.as_tensor(trainer.rng.standard_normal((1, 1, cfg.noise_size)), dtype=torch.float32)
        return z.expand(x.shape[0], 1, cfg.noise_size)

    with torch.no_grad():
        fakes = [G(x, noise(x)) for x in xs]

    def d_update():
        trainer.opt_d.zero_grad()
        loss = 0
        for x, y, fake in zip(xs, ys, fakes):
            real = D(y, x)
            fk = D(fake, x)
            loss = loss + F.binary_cross_entropy(real, torch.ones_like(real)) \
                + F.binary_cross_entropy(fk, torch.zeros_like(fk))
        (loss / cfg.batch_size).backward()
        trainer.opt_d.step()

    d_update()
    backup = {k: v.clone() for k, v in D.state_dict().items()}
    for _ in range(cfg.unroll_steps):
        d_update()
    trainer.opt_g.zero_grad()
    loss = 0
    for x in xs:
        score = D(G(x, noise(x)), x)
        loss = loss + F.binary_cross_entropy(score, torch.ones_like(score))
    (loss / cfg.batch_size).backward()
    trainer.opt_g.step()
    D.load_state_dict(backup)


def time_it(step, iterations: int) -> float:
    step()                                   # warm-up (allocations, oneDNN primitives)
    start = time.perf_counter()
    for _ in range(iterations):
        step()
    return (time.perf_counter() - start) / iterations


def gemm_peak(dtype=torch.float32, n=2048, repeats=5) -> float:
    a = torch.randn(n, n, dtype=dtype)
    b = torch.randn(n, n, dtype=dtype)
    a @ b
    start = time.perf_counter()
    for _ in range(repeats):
        a @ b
    return 2 * n**3 * repeats / (time.perf_counter() - start) / 1e9


def profile_top(trainer: Trainer, rows: int = 8) -> str:
    from torch.profiler import ProfilerActivity, profile

    with profile(activities=[ProfilerActivity.CPU]) as prof:
        trainer.step()
    return prof.key_averages().table(sort_by='self_cpu_time_total', row_limit=rows)


# scripts/make_model.sh's defaults: iterations of each phase (one plain CGAN seed)
RECIPE_ITERATIONS = {'l1': 800, 'variety': 300, 'cgan': 250, 'unrolled': 150, 'deterministic': 2000}
PHASES = {   # name -> the TrainConfig settings that make a step one of that phase
    'l1': dict(variant='cgan', pretrain_iterations=10**6, l1_warm_start_iterations=10**6),
    'variety': dict(variant='cgan', pretrain_iterations=10**6),
    'cgan': dict(variant='cgan'),
    'unrolled': dict(variant='unrolled'),
}


def recipe_times(dataset: Dataset, iterations: int) -> dict:
    """Seconds per iteration of each phase (one thread, as make model trains; the warm start's
    in bf16 too), and make model's wall time from them: the shared warm start beside the
    baseline, then the unrolled run beside the plain CGAN."""
    gan = dict(variety_samples=6, variety_weight=10.0, noise_chunk_frames=40, lr_g=3e-4,
               ema_decay=0.99, iterations=10**6)
    threads = torch.get_num_threads()

    def seconds(bf16=False, **settings):
        trainer = Trainer(dataset, TrainConfig(bf16=bf16, **settings), '/tmp/cospeech-bench',
                          progress=False)
        return time_it(trainer.step, iterations)

    torch.set_num_threads(1)
    fp32 = {name: seconds(**gan, **phase) for name, phase in PHASES.items()}
    # emulated bf16 (no AVX512-BF16 or AMX) is about 10x slower: minutes per row, and no use
    bf16 = ({name: seconds(bf16=True, **gan, **PHASES[name]) for name in ('l1', 'variety')}
            if native_bf16(torch.device('cpu')) else {})
    fp32['deterministic'] = seconds(variant='deterministic', iterations=10**6)
    torch.set_num_threads(threads)
    n = RECIPE_ITERATIONS
    runs = {'warm_start': n['l1'] * fp32['l1'] + n['variety'] * fp32['variety'],
            'deterministic': n['deterministic'] * fp32['deterministic'],
            'cgan_adversarial': n['cgan'] * fp32['cgan'],
            'unrolled_adversarial': n['unrolled'] * fp32['unrolled']}
    wall = max(runs['warm_start'] + runs['unrolled_adversarial'],
               max(runs['warm_start'], runs['deterministic']) + runs['cgan_adversarial'])
    return {'seconds_per_iteration_fp32': fp32, 'seconds_per_iteration_bf16': bf16,
            'iterations': n, 'run_seconds_fp32': runs, 'make_model_hours_fp32': wall / 3600}


def print_recipe(r: dict) -> None:
    print(f'{"phase (make model)":<22}{"iterations":>11}{"fp32 s/it":>11}{"bf16 s/it":>11}')
    for name, s in r['seconds_per_iteration_fp32'].items():
        b = r['seconds_per_iteration_bf16'].get(name)
        print(f'{name:<22}{r["iterations"][name]:>11}{s:>11.2f}'
              + (f'{b:>11.2f}' if b is not None else f'{"-":>11}'))
    runs = {name: f'{t / 60:.0f} min' for name, t in r['run_seconds_fp32'].items()}
    print(f'fp32, one thread: the warm start {runs["warm_start"]} beside the baseline '
          f'{runs["deterministic"]}, then the unrolled run\'s adversarial phase '
          f'{runs["unrolled_adversarial"]} beside the plain CGAN\'s {runs["cgan_adversarial"]}; '
          f'make model in fp32 on this machine: about {r["make_model_hours_fp32"]:.1f} h')


def allocator_times(dataset_args: list[str], iterations: int) -> dict:
    """The six-draw warm-start iteration on one thread with glibc's default allocator settings
    and with keep_freed_memory (what every CPU Trainer calls): wall, user and system seconds and
    minor page faults per iteration. Each in its own process, since mallopt cannot be undone."""
    import subprocess
    import sys

    out = {}
    for mode in ('default', 'keep_freed_memory'):
        run = subprocess.run([sys.executable, __file__, '--allocator-child', mode,
                              '--iterations', str(iterations), *dataset_args],
                             capture_output=True, text=True, check=True,
                             env={**os.environ, 'OMP_NUM_THREADS': '1'})
        out[mode] = json.loads(run.stdout.splitlines()[-1])
    return out


def allocator_child(dataset: Dataset, mode: str, iterations: int) -> dict:
    import resource

    from cospeech_ros_training.model import train

    if mode == 'default':
        train.keep_freed_memory = lambda: False
    torch.set_num_threads(1)
    config = TrainConfig(variant='cgan', variety_samples=6, variety_weight=10.0,
                         noise_chunk_frames=40, pretrain_iterations=10**6, iterations=10**6)
    trainer = Trainer(dataset, config, '/tmp/cospeech-bench', progress=False)
    trainer.step()                           # warm-up
    before, start = resource.getrusage(resource.RUSAGE_SELF), time.perf_counter()
    for _ in range(iterations):
        trainer.step()
    wall, after = time.perf_counter() - start, resource.getrusage(resource.RUSAGE_SELF)
    return {'wall_s': wall / iterations, 'user_s': (after.ru_utime - before.ru_utime) / iterations,
            'system_s': (after.ru_stime - before.ru_stime) / iterations,
            'minor_faults': (after.ru_minflt - before.ru_minflt) / iterations}


def print_allocator(r: dict) -> None:
    print(f'{"six-draw warm start, 1 thread":<30}{"wall s":>8}{"user s":>8}{"system s":>10}'
          f'{"page faults":>13}')
    for mode, t in r.items():
        print(f'{mode:<30}{t["wall_s"]:>8.2f}{t["user_s"]:>8.2f}{t["system_s"]:>10.2f}'
              f'{t["minor_faults"]:>13.0f}')


def given_dataset(args) -> Dataset:
    """--dataset, else random sequences of --takes and --frames."""
    return Dataset.load(args.dataset) if args.dataset else random_dataset(args.takes, args.frames)


def main(argv=None) -> dict:
    p = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    p.add_argument('--iterations', type=int, default=2)
    p.add_argument('--batch', type=int, default=32)
    p.add_argument('--frames', type=int, default=340, help='mean sequence length')
    p.add_argument('--unroll', type=int, default=10)
    p.add_argument('--takes', type=int, default=200)
    p.add_argument('--device', default='cpu')
    p.add_argument('--no-profile', action='store_true')
    p.add_argument('--gemm-size', type=int, default=2048,
                   help='side of the square matmuls that measure the CPU\'s peak (an emulated '
                        'bf16 one takes minutes at 2048)')
    p.add_argument('--json', help='also write the results here')
    p.add_argument('--recipe', action='store_true', help="time make model's phases instead")
    p.add_argument('--dataset', help='with --recipe or --allocator: a prepared dataset (make '
                                     'model\'s) instead of random sequences of the paper\'s shapes')
    p.add_argument('--allocator', action='store_true',
                   help='time a warm-start iteration with glibc\'s default allocator settings '
                        'and with keep_freed_memory instead')
    p.add_argument('--allocator-child', choices=('default', 'keep_freed_memory'),
                   help=argparse.SUPPRESS)
    args = p.parse_args(argv)
    torch.set_num_threads(torch.get_num_threads())
    if args.allocator or args.allocator_child:
        dataset_args = (['--dataset', args.dataset] if args.dataset else
                        ['--takes', str(args.takes), '--frames', str(args.frames)])
        if args.allocator_child:
            print(json.dumps(allocator_child(given_dataset(args), args.allocator_child,
                                             args.iterations)))
            return {}
        results = allocator_times(dataset_args, args.iterations)
        print_allocator(results)
        if args.json:
            Path(args.json).write_text(json.dumps(results, indent=2))
        return results
    if args.recipe:
        results = recipe_times(given_dataset(args), args.iterations)
        print_recipe(results)
        if args.json:
            Path(args.json).write_text(json.dumps(results, indent=2))
        return results
    dataset = random_dataset(args.takes, args.frames)
    results = {'device': args.device, 'threads': torch.get_num_threads(), 'batch': args.batch,
               'mean_frames': args.frames, 'unroll_steps': args.unroll, 'seconds_per_iteration': {}}

    def trainer(bf16=False):
        cfg = TrainConfig(batch_size=args.batch, unroll_steps=args.unroll, device=args.device,
                          bf16=bf16, iterations=10**6)
        return Trainer(dataset, cfg, '/tmp/cospeech-bench', progress=False)

    t_authors = trainer()
    results['seconds_per_iteration']['one_sequence_at_a_time'] = time_it(
        lambda: authors_iteration(t_authors), args.iterations)
    results['seconds_per_iteration']['batched_fp32'] = time_it(trainer().step, args.iterations)
    results['seconds_per_iteration']['batched_bf16'] = time_it(trainer(bf16=True).step, args.iterations)
    flops = iteration_flops(args.batch * args.frames, args.unroll)
    results['tflop_per_iteration'] = flops / 1e12
    results['gflops'] = {k: flops / v / 1e9 for k, v in results['seconds_per_iteration'].items()}
    if args.device == 'cpu':
        results['gemm_peak_gflops'] = {'fp32': gemm_peak(torch.float32, args.gemm_size),
                                       'bf16': gemm_peak(torch.bfloat16, args.gemm_size)}
    base = results['seconds_per_iteration']['one_sequence_at_a_time']
    results['speedup'] = {k: base / v for k, v in results['seconds_per_iteration'].items()}
    print(f'Algorithm 2, batch {args.batch}, ~{args.frames} frames, {args.unroll} unroll steps, '
          f'{results["threads"]} threads, {args.device}: {flops / 1e12:.2f} TFLOP per iteration')
    print(f'{"mode":<26}{"s/iteration":>12}{"speed-up":>10}{"GFLOP/s":>10}')
    for k, v in results['seconds_per_iteration'].items():
        print(f'{k:<26}{v:>12.2f}{results["speedup"][k]:>9.2f}x{results["gflops"][k]:>10.0f}')
    if 'gemm_peak_gflops' in results:
        peak = results['gemm_peak_gflops']
        print(f'GEMM peak on this CPU: fp32 {peak["fp32"]:.0f} GFLOP/s, bf16 {peak["bf16"]:.0f} GFLOP/s')
    if not args.no_profile:
        table = profile_top(trainer())
        results['profile'] = table
        print('where the time goes (one batched fp32 iteration):')
        print(table)
    if args.json:
        with open(args.json, 'w') as f:
            json.dump(results, f, indent=2)
    return results


if __name__ == '__main__':
    main()
