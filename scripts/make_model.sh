#!/usr/bin/env bash
# make model: rebuild the shipped default model from scratch, on CPU, seeded.
#   synthetic corpus -> dataset -> three trainings (deterministic baseline, plain CGAN, unrolled
#   CGAN = the proposed model) -> the package's default (the baseline for now; see the end).
# Each training resumes from its checkpoint, so an interrupted `make model` continues.
# The settings (scaled from Table 1: about 15 min for the baseline, then 2 h for the two GANs
# side by side on 2 CPU cores; CGAN_ITERATIONS=600 UNROLLED_ITERATIONS=300 fit an hour but
# have not learned the modes yet) are explained in docs/evaluation.md.
set -euo pipefail
cd "$(dirname "$0")/.."
OUT=${OUT:-out/model}
SEED=${SEED:-0}
DET_ITERATIONS=${DET_ITERATIONS:-2000}
CGAN_ITERATIONS=${CGAN_ITERATIONS:-1600}
UNROLLED_ITERATIONS=${UNROLLED_ITERATIONS:-700}
# Both GANs add the variety loss (draws per take, its weight), with training noise re-drawn
# every 40 frames and G's learning rate at 3e-4: the paper's objective (VARIETY=0
# NOISE_CHUNK_FRAMES=0 LR_G=1e-4) collapses at these lengths (docs/evaluation.md).
VARIETY=${VARIETY:-6}
VARIETY_WEIGHT=${VARIETY_WEIGHT:-10}
NOISE_CHUNK_FRAMES=${NOISE_CHUNK_FRAMES:-40}
LR_G=${LR_G:-3e-4}
GAN_FLAGS=(--bf16 --variety-samples "$VARIETY" --variety-weight "$VARIETY_WEIGHT"
           --noise-chunk-frames "$NOISE_CHUNK_FRAMES" --lr-g "$LR_G" --resume)
mkdir -p "$OUT"
if [[ ! -f "$OUT/corpus/truth/meta.json" ]]; then
  cospeech-synth-corpus "$OUT/corpus" --seed "$SEED"
fi
[[ -f "$OUT/data.npz" ]] || cospeech-prepare "$OUT/corpus" -o "$OUT/data.npz"
cospeech-train "$OUT/data.npz" -o "$OUT/runs/deterministic" --variant deterministic \
  --iterations "$DET_ITERATIONS" --seed "$SEED" --resume
# The two GANs train side by side, each on half the cores: on this 2-core machine that is one
# thread each, how docs/evaluation.md's runs were made (another thread count can change the float
# rounding, so the same count reproduces them). The plain CGAN's progress goes to its log.
THREADS=$(( $(nproc) / 2 > 1 ? $(nproc) / 2 : 1 ))
echo "[model] plain CGAN in the background: tail -f $OUT/runs/cgan.log"
OMP_NUM_THREADS=$THREADS cospeech-train "$OUT/data.npz" -o "$OUT/runs/cgan" --variant cgan \
  --iterations "$CGAN_ITERATIONS" --seed "$SEED" "${GAN_FLAGS[@]}" > "$OUT/runs/cgan.log" 2>&1 &
cgan=$!
trap 'kill "$cgan" 2>/dev/null' EXIT
OMP_NUM_THREADS=$THREADS cospeech-train "$OUT/data.npz" -o "$OUT/runs/unrolled" \
  --variant unrolled --iterations "$UNROLLED_ITERATIONS" --seed "$SEED" "${GAN_FLAGS[@]}"
wait "$cgan" || { echo "[model] the plain CGAN failed: see $OUT/runs/cgan.log" >&2; exit 1; }
trap - EXIT
# The shipped default is the deterministic baseline for now: at these iteration counts it is the
# best at a common KDE bandwidth and the only model that follows f0 (docs/evaluation.md).
# DEFAULT=unrolled ships the proposed model instead.
DEFAULT=${DEFAULT:-deterministic}
cp "$OUT/runs/$DEFAULT/model.safetensors" cospeech_ros/cospeech_ros/models/default.safetensors
echo "[model] cospeech_ros/cospeech_ros/models/default.safetensors <- $OUT/runs/$DEFAULT (rebuild: make setup)"
