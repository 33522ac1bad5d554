#!/usr/bin/env bash
# make eval: the paper's evaluation of the three models of `make model` -> docs/evaluation.md.
# The GANs are evaluated as selected on dev (their snapshot and chunk length).
set -euo pipefail
cd "$(dirname "$0")/.."
OUT=${OUT:-out/model}
DOCS=${DOCS:-docs}      # where evaluation.md, its figures, table3.csv and evaluation.json go
for bundle in deterministic/model cgan/selected unrolled/selected; do
  [[ -f "$OUT/runs/$bundle.safetensors" ]] || { echo "[eval] $OUT/runs/$bundle.safetensors is missing: run make model first" >&2; exit 1; }
done
cospeech-evaluate "$OUT/data.npz" -o "$DOCS" --corpus "$OUT/corpus" \
  --deterministic "$OUT/runs/deterministic/model.safetensors" \
  --cgan "$OUT/runs/cgan/selected.safetensors" \
  --unrolled "$OUT/runs/unrolled/selected.safetensors" --method-file docs/evaluation-method.md
