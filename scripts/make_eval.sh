#!/usr/bin/env bash
# make eval: the paper's evaluation of the three models of `make model` -> docs/evaluation.md.
set -euo pipefail
cd "$(dirname "$0")/.."
OUT=${OUT:-out/model}
for run in deterministic cgan unrolled; do
  [[ -f "$OUT/runs/$run/model.safetensors" ]] || { echo "[eval] $OUT/runs/$run is missing: run make model first" >&2; exit 1; }
done
cospeech-evaluate "$OUT/data.npz" -o docs --corpus "$OUT/corpus" \
  --deterministic "$OUT/runs/deterministic/model.safetensors" \
  --cgan "$OUT/runs/cgan/model.safetensors" \
  --unrolled "$OUT/runs/unrolled/model.safetensors" --notes-file docs/evaluation-notes.md
