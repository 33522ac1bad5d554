#!/usr/bin/env bash
# make bench: every benchmark of docs/performance.md, JSON in out/bench/, then the Markdown.
# Real-time parts dominate: 6 runs (4 lookahead settings, both hops at 1, one CPU hog beside the
# nodes) x LATENCY_MINUTES (default 10) of speech, and the runs under load (about 6 minutes: 0, 1
# and 2 busy processes per core; they start and stop their own).
# Keep the machine otherwise idle: the figures are timings.
set -euo pipefail
cd "$(dirname "$0")/.."
OUT=${OUT:-out/bench}
LATENCY_MINUTES=${LATENCY_MINUTES:-10}
TRAINING_ITERATIONS=${TRAINING_ITERATIONS:-2}
mkdir -p "$OUT" docs/figures
start=$(date +%s)
python bench/bench_offline.py --json "$OUT/offline.json"
python bench/bench_footprint.py --json "$OUT/footprint.json"
python bench/bench_lookahead_quality.py --json "$OUT/lookahead_quality.json" \
  --plot docs/figures/lookahead_quality.png
python bench/bench_training.py --iterations "$TRAINING_ITERATIONS" --no-profile --json "$OUT/training.json"
python bench/bench_latency.py --minutes "$LATENCY_MINUTES" --json "$OUT/latency.json"
python bench/bench_latency.py --minutes "$LATENCY_MINUTES" --lookahead-frames 6 --hop-frames 1 \
  --json "$OUT/latency_hop1.json"
python bench/bench_latency.py --minutes "$LATENCY_MINUTES" --lookahead-frames 6 --load 1 \
  --json "$OUT/latency_load.json"
python bench/bench_speech_sync.py --json "$OUT/speech_sync.json"
python bench/bench_under_load.py --json "$OUT/under_load.json"
printf '{"date": "%s", "seconds": %d}\n' "$(date -u +%Y-%m-%dT%H:%MZ)" $(( $(date +%s) - start )) > "$OUT/meta.json"
python bench/report.py "$OUT" -o docs/performance.md --notes docs/performance-notes.md \
  --figure figures/lookahead_quality.png --command "LATENCY_MINUTES=$LATENCY_MINUTES make bench"
