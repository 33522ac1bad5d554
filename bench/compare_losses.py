"""Compare two training runs' loss curves window by window (e.g. fp32 against bf16 autocast).

    cospeech-train data.npz -o runs/fp32 --variant cgan --iterations 150
    cospeech-train data.npz -o runs/bf16 --variant cgan --iterations 150 --bf16
    python bench/compare_losses.py runs/fp32/losses.csv runs/bf16/losses.csv --window 25

Prints, per window of iterations and loss, mean ± std of each run and the difference of the
means in units of their pooled std (|z| < 1: within the iteration-to-iteration noise), and the
median seconds per iteration of each.
"""

from __future__ import annotations

import argparse

import numpy as np


def load(path: str) -> dict[str, np.ndarray]:
    table = np.genfromtxt(path, delimiter=',', names=True)
    return {name: np.atleast_1d(table[name]) for name in table.dtype.names}


def compare(a: dict, b: dict, window: int) -> list[dict]:
    rows = []
    n = min(len(a['iteration']), len(b['iteration']))
    for key in ('d_real', 'd_fake', 'g_loss'):
        if key not in a or key not in b:
            continue
        for lo in range(0, n, window):
            hi = min(lo + window, n)           # both runs over the same iterations
            x, y = a[key][lo:hi], b[key][lo:hi]
            pooled = np.sqrt((x.var() + y.var()) / 2) or 1e-12
            rows.append({'loss': key, 'from': lo + 1, 'to': hi,
                         'a_mean': float(x.mean()), 'a_std': float(x.std()),
                         'b_mean': float(y.mean()), 'b_std': float(y.std()),
                         'z': float((y.mean() - x.mean()) / pooled)})
    return rows


def main(argv=None) -> list[dict]:
    p = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    p.add_argument('a')
    p.add_argument('b')
    p.add_argument('--window', type=int, default=25)
    args = p.parse_args(argv)
    a, b = load(args.a), load(args.b)
    rows = compare(a, b, args.window)
    print(f'| loss | iterations | {args.a} | {args.b} | z |')
    print('| --- | --- | --- | --- | --- |')
    for r in rows:
        print(f'| {r["loss"]} | {r["from"]}-{r["to"]} | {r["a_mean"]:.3f} ± {r["a_std"]:.3f} | '
              f'{r["b_mean"]:.3f} ± {r["b_std"]:.3f} | {r["z"]:+.2f} |')
    print(f'median s/iteration: {np.median(a["seconds"]):.2f} vs {np.median(b["seconds"]):.2f}')
    return rows


if __name__ == '__main__':
    main()
