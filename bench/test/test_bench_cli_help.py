"""bench/cli_help.py times every tool's --help and prints well-formed output (no timing asserts)."""

import json
import subprocess
import sys
from pathlib import Path

sys.path.insert(0, str(Path(__file__).resolve().parents[1]))

import cli_help

BENCH = Path(cli_help.__file__).parent


def test_it_times_every_tool():
    assert len(cli_help.tools()) == 12, cli_help.tools()
    result = subprocess.run([sys.executable, str(BENCH / 'cli_help.py'), '--runs', '1', '--json'],
                            capture_output=True, text=True, timeout=300)
    assert result.returncode == 0, result.stderr
    medians = json.loads(result.stdout.splitlines()[-1])
    assert sorted(medians) == cli_help.tools()
    assert all(t > 0 for t in medians.values()), medians
    for tool, seconds in medians.items():
        assert f'{tool:<32} {seconds:9.3f}' in result.stdout
