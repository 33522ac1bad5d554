"""The ROS tests, run again and again while other processes keep the cores busy.

The ROS tests wait on conditions with deadlines, not fixed sleeps; this shows they hold on a
loaded machine (what a robot's computer running vision, speech recognition and navigation
beside the nodes looks like). Not a test itself: it takes minutes and its figures are printed
and written with --json.

    scripts/env.sh python bench/ros_tests_under_load.py                  # 5 runs, one busy core
    scripts/env.sh python bench/ros_tests_under_load.py --runs 3 --per-core 2   # a busy robot
    scripts/env.sh python bench/ros_tests_under_load.py --runs 2 --busy 0 --json out/ros_load.json
"""

from __future__ import annotations

import argparse
import json
import multiprocessing
import os
import re
import subprocess
import sys
import time
from pathlib import Path

REPO = Path(__file__).resolve().parents[1]


def spin() -> None:
    while True:
        pass


def main(argv=None) -> int:
    p = argparse.ArgumentParser(description=__doc__.split('\n\n')[0], epilog=__doc__.split('\n\n', 1)[1],
                                formatter_class=argparse.RawDescriptionHelpFormatter)
    p.add_argument('--runs', type=int, default=5)
    p.add_argument('--busy', type=int, default=1, help='processes that each keep a core busy')
    p.add_argument('--per-core', type=int, help='instead of --busy: this many such processes per core')
    p.add_argument('--json', help='also write the results here')
    p.add_argument('pytest_args', nargs='*', help='extra pytest arguments (e.g. -k faults)')
    args = p.parse_args(argv)
    if args.per_core is not None:
        args.busy = args.per_core * os.cpu_count()
    burners = [multiprocessing.Process(target=spin, daemon=True) for _ in range(args.busy)]
    for b in burners:
        b.start()
    runs = []
    try:
        for k in range(args.runs):
            started = time.monotonic()
            command = [sys.executable, '-m', 'pytest', '--ros-only', '-q', '-rf', '-p', 'no:cacheprovider',
                       'cospeech_ros/test', 'cospeech_ros_sim/test', *args.pytest_args]
            # wide enough that pytest's summary keeps each failure's message whole
            result = subprocess.run(command, cwd=REPO, capture_output=True, text=True,
                                    env=dict(os.environ, COLUMNS='400'))
            summary = (result.stdout.strip().splitlines() or [''])[-1]
            counts = {kind: int(n) for n, kind in re.findall(r'(\d+) (passed|failed|error|skipped)', summary)}
            runs.append({'run': k + 1, 'returncode': result.returncode,
                         'seconds': round(time.monotonic() - started, 1), **counts,
                         'failures': re.findall(r'^FAILED (.+)$', result.stdout, re.M)})
            print(f'run {k + 1}/{args.runs}: {summary} (exit {result.returncode})', flush=True)
            for failure in runs[-1]['failures']:
                print(f'  failed: {failure}', flush=True)
    finally:
        for b in burners:
            b.terminate()
    report = {'busy_cores': args.busy, 'cpus': os.cpu_count(), 'runs': runs,
              'all_passed': all(r['returncode'] == 0 for r in runs)}
    print(f'{sum(r["returncode"] == 0 for r in runs)}/{len(runs)} runs passed with {args.busy} busy '
          f'core(s) of {os.cpu_count()}')
    if args.json:
        Path(args.json).parent.mkdir(parents=True, exist_ok=True)
        Path(args.json).write_text(json.dumps(report, indent=1) + '\n')
    return 0 if report['all_passed'] else 1


if __name__ == '__main__':
    sys.exit(main())
