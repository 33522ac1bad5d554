"""The streaming-prosody benchmark runs on a short recording and prints a well-formed table."""

import subprocess
import sys
from pathlib import Path

sys.path.insert(0, str(Path(__file__).resolve().parents[1]))

import bench_streaming_prosody


def test_streaming_benchmark_prints_one_row_per_setting(tmp_path, capsys):
    wav = tmp_path / 'a.wav'
    subprocess.run(['espeak-ng', '-w', str(wav), 'A short test sentence.'], check=True)
    rows = bench_streaming_prosody.main([str(wav), '--lookahead', '0.05', '0.2'])
    table = capsys.readouterr().out.strip().splitlines()
    assert len(table) == 4 and table[0].startswith('| recording')
    assert len(rows) == 2 and all(0 <= r['voicing'] <= 1 and r['rtf'] > 0 for r in rows)
