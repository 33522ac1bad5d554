"""How long each command-line tool takes to answer `--help`: the installed console scripts,
each run `--runs` times in a fresh process, median and slowest.

    scripts/env.sh python bench/cli_help.py
    scripts/env.sh python bench/cli_help.py --runs 3 --json      # last line: {tool: median s}
"""

from __future__ import annotations

import argparse
import json
import re
import shutil
import statistics
import subprocess
import sys
import time
from pathlib import Path

REPO = Path(__file__).resolve().parents[1]
PACKAGES = ('cospeech_ros', 'cospeech_ros_sim', 'cospeech_ros_training')


def tools() -> list[str]:
    """The cospeech-* console scripts of every package's setup.py."""
    return sorted(tool for name in PACKAGES
                  for tool in re.findall(r"'(cospeech-[a-z-]+) = ", (REPO / name / 'setup.py').read_text()))


def help_seconds(tool: str, runs: int) -> list[float]:
    path = shutil.which(tool)
    if path is None:
        sys.exit(f'error: {tool} is not on PATH: build the workspace (make setup) and run this '
                 f'through scripts/env.sh')
    times = []
    for _ in range(runs):
        start = time.perf_counter()
        subprocess.run([path, '--help'], check=True, capture_output=True)
        times.append(time.perf_counter() - start)
    return times


def main(argv=None) -> dict[str, float]:
    p = argparse.ArgumentParser(description=__doc__.split('\n\n')[0])
    p.add_argument('--runs', type=int, default=5, help='runs per tool (default: 5)')
    p.add_argument('--json', action='store_true', help='end with a JSON line {tool: median s}')
    args = p.parse_args(argv)
    medians = {}
    print(f'{"tool":<32} {"median s":>9} {"max s":>7}  (--help, {args.runs} runs each)')
    for tool in tools():
        times = help_seconds(tool, args.runs)
        medians[tool] = statistics.median(times)
        print(f'{tool:<32} {medians[tool]:9.3f} {max(times):7.3f}')
    print(f'slowest median: {max(medians.values()):.3f} s ({max(medians, key=medians.get)})')
    if args.json:
        print(json.dumps(medians))
    return medians


if __name__ == '__main__':
    main()
