#!/usr/bin/env bash
# make model: rebuild the shipped default model from scratch, on CPU, seeded.
#   synthetic corpus -> dataset -> the three models (deterministic baseline, plain CGAN, unrolled
#   CGAN = the proposed model) -> each GAN's snapshot and Algorithm 1 chunk length chosen on the
#   dev split (cospeech-select) -> the package's default: the proposed model if it beats the
#   baseline on dev, else the plain CGAN if it does, else the baseline.
# Both GANs share one warm start (G alone, the same computation for either) and branch from
# its checkpoint; it trains beside the baseline, then the unrolled run beside the plain CGAN,
# one thread each. CGAN_SEEDS="0 1 2" adds plain-CGAN seeds (each with its own warm start) that
# compete as one pool on dev. Each training resumes from its checkpoint, so an interrupted
# `make model` continues. Its time depends on the CPU: 2 h 16 min measured (time make model,
# from a fresh clone, with the test suite running beside its first 48 minutes) on a 2-core
# AVX2-only EPYC in fp32 (docs/notes.md); `bench/bench_training.py --recipe` adds it up on yours.
set -euo pipefail
cd "$(dirname "$0")/.."
OUT=${OUT:-out/model}
SEED=${SEED:-0}
# Another training seed on the same benchmark (the seed-to-seed spread, docs/notes.md):
# CORPUS_SEED=0 SEED=1 OUT=out/seed1 MODELS=out/seed1/models make model, then
# OUT=out/seed1 DOCS=out/seed1/eval make eval; the shipped bundles and docs/ stay as they are.
CORPUS_SEED=${CORPUS_SEED:-$SEED}
# The benchmark's size: UTTERANCES sentences, DEV_FRACTION and TEST_FRACTION of them in the dev
# and test splits (hashed by take name: at the same fractions a larger corpus keeps the smaller
# one's takes in their splits). A larger corpus leaves G less to learn take by take
# (docs/notes.md, "Beat strokes"); the dev selection's and make eval's time grow with their
# splits' frames squared (the KDE), so keep those splits near the default corpus's
# (UTTERANCES=850 DEV_FRACTION=0.01 TEST_FRACTION=0.02: 9 dev and 21 test takes).
UTTERANCES=${UTTERANCES:-170}
DEV_FRACTION=${DEV_FRACTION:-0.05}
TEST_FRACTION=${TEST_FRACTION:-0.1}
MODELS=${MODELS:-cospeech_ros/cospeech_ros/models}
DET_ITERATIONS=${DET_ITERATIONS:-2000}
L1_WARM=${L1_WARM:-800}
CGAN_ITERATIONS=${CGAN_ITERATIONS:-$((550 + L1_WARM))}
UNROLLED_ITERATIONS=${UNROLLED_ITERATIONS:-$((450 + L1_WARM))}
CGAN_SEEDS=${CGAN_SEEDS:-$SEED}
# What the GANs add to the paper's objective (each a flag of cospeech-train; docs/notes.md
# says what each did): a warm start of G alone on the variety loss, the variety loss (6 draws,
# weight 10, the closest per phrase of the speech), G's learning rate 3e-4, an EMA of G's
# weights (decay 0.99) and a snapshot every 50 iterations for the selection on dev. Both GANs'
# warm starts begin with L1_WARM iterations of one draw per take (the L1 objective), so that
# their draws follow the speech before the noise spreads them. PRETRAIN=0 L1_WARM=0 VARIETY=0
# NOISE_CHUNK_FRAMES=0 NOISE_PAUSE_FRAMES=0 LR_G=1e-4 EMA=0 trains the paper's objective.
PRETRAIN=${PRETRAIN:-300}
VARIETY=${VARIETY:-6}
VARIETY_WEIGHT=${VARIETY_WEIGHT:-10}
# The GANs' training noise: one vector (and one closest-of-6 draw) per phrase, a phrase starting
# where the speech turns voiced after NOISE_PAUSE_FRAMES unvoiced frames; the dev selection adds
# the phrase-aligned schedules (cospeech-select --phrase-pauses). NOISE_CHUNK_FRAMES=N also cuts
# a phrase every N frames; NOISE_PAUSE_FRAMES=0 NOISE_CHUNK_FRAMES=40 trains Algorithm 1's fixed
# 40-frame chunks (the earlier recipe; docs/notes.md compares them).
NOISE_CHUNK_FRAMES=${NOISE_CHUNK_FRAMES:-0}
NOISE_PAUSE_FRAMES=${NOISE_PAUSE_FRAMES:-5}
LR_G=${LR_G:-3e-4}
# G's learning rate in the L1_WARM one-draw iterations (0 = LR_G).
L1_LR_G=${L1_LR_G:-0}
EMA=${EMA:-0.99}
SNAPSHOT_EVERY=${SNAPSHOT_EVERY:-50}
# bfloat16 autocast where the CPU (or GPU) has bf16 units: 1.8x faster than fp32 on an AMX CPU,
# about 10x slower where it is emulated (an AVX2-only CPU; docs/pipeline.md); BF16=1 or 0 forces
# it. A run resumes only with the precision it started with.
BF16=${BF16:-auto}
if [[ "$BF16" == auto ]]; then
  BF16=$(python -c "from cospeech_ros_training.model.train import native_bf16, resolve_device
print(int(native_bf16(resolve_device('auto'))))")
fi
GAN_FLAGS=(--variety-samples "$VARIETY" --variety-weight "$VARIETY_WEIGHT"
           --noise-chunk-frames "$NOISE_CHUNK_FRAMES" --noise-pause-frames "$NOISE_PAUSE_FRAMES"
           --lr-g "$LR_G"
           --pretrain-iterations $((PRETRAIN + L1_WARM)) --l1-warm-start "$L1_WARM"
           --l1-lr-g "$L1_LR_G"
           --ema-decay "$EMA" --snapshot-every "$SNAPSHOT_EVERY" --resume
           --keep-checkpoint "$L1_WARM" --keep-checkpoint $((PRETRAIN + L1_WARM)))
if [[ "$BF16" == 1 ]]; then GAN_FLAGS+=(--bf16); fi
echo "[model] bfloat16 autocast: $([[ "$BF16" == 1 ]] && echo yes || echo "no (fp32)")"
mkdir -p "$OUT"
if [[ ! -f "$OUT/corpus/truth/meta.json" ]]; then
  cospeech-synth-corpus "$OUT/corpus" --seed "$CORPUS_SEED" --utterances "$UTTERANCES"
fi
[[ -f "$OUT/data.npz" ]] || cospeech-prepare "$OUT/corpus" -o "$OUT/data.npz" \
  --dev-fraction "$DEV_FRACTION" --test-fraction "$TEST_FRACTION"
# One thread per training, two at a time: on a 2-core machine that is how docs/evaluation.md's
# runs were made (another thread count can change the float rounding, so the same count
# reproduces them). The runs in the background write their progress to their logs.
THREADS=$(( $(nproc) / 2 > 1 ? $(nproc) / 2 : 1 ))
train() { OMP_NUM_THREADS=$THREADS cospeech-train "$OUT/data.npz" "$@"; }
mkdir -p "$OUT/runs/cgan"
trap 'kill $(jobs -p) 2>/dev/null' EXIT          # an interrupted make model stops its trainings
echo "[model] baseline in the background: tail -f $OUT/runs/deterministic.log"
train -o "$OUT/runs/deterministic" --variant deterministic --iterations "$DET_ITERATIONS" \
  --seed "$SEED" --resume > "$OUT/runs/deterministic.log" 2>&1 &
baseline=$!
WARM="$OUT/runs/warm_start"
echo "[model] the GANs' warm start (G alone, shared by both)"
train -o "$WARM" --variant unrolled --iterations $((PRETRAIN + L1_WARM)) --seed "$SEED" \
  "${GAN_FLAGS[@]}"
echo "[model] unrolled CGAN in the background: tail -f $OUT/runs/unrolled.log"
train -o "$OUT/runs/unrolled" --variant unrolled --iterations "$UNROLLED_ITERATIONS" \
  --seed "$SEED" "${GAN_FLAGS[@]}" --branch-from "$WARM/checkpoint.pt" \
  > "$OUT/runs/unrolled.log" 2>&1 &
unrolled=$!
wait "$baseline" || { echo "[model] the baseline failed: see $OUT/runs/deterministic.log" >&2; exit 1; }
CGAN_RUNS=()
for seed in $CGAN_SEEDS; do
  CGAN_RUNS+=("$OUT/runs/cgan/seed$seed")
  echo "[model] plain CGAN, seed $seed"
  branch=(); [[ "$seed" == "$SEED" ]] && branch=(--branch-from "$WARM/checkpoint.pt")
  train -o "$OUT/runs/cgan/seed$seed" --variant cgan --iterations "$CGAN_ITERATIONS" \
    --seed "$seed" "${GAN_FLAGS[@]}" "${branch[@]}"
done
wait "$unrolled" || { echo "[model] the unrolled run failed: see $OUT/runs/unrolled.log" >&2; exit 1; }
trap - EXIT
# Each GAN's snapshot and chunk length, chosen on dev (never test); the evidence is printed and
# kept in $OUT/runs/<run>/selection.json.
BASELINE="$OUT/runs/deterministic/model.safetensors"
SELECT=(--dataset "$OUT/data.npz" --corpus "$OUT/corpus" --baseline "$BASELINE")
if [[ "$NOISE_PAUSE_FRAMES" != 0 ]]; then SELECT+=(--phrase-pauses "$NOISE_PAUSE_FRAMES"); fi
echo "[model] plain CGAN: the seed, snapshot and F chosen on the dev split"
cospeech-select "${CGAN_RUNS[@]}" "${SELECT[@]}" -o "$OUT/runs/cgan/selected.safetensors"
echo "[model] unrolled: the snapshot and F chosen on the dev split"
cospeech-select "$OUT/runs/unrolled" "${SELECT[@]}" -o "$OUT/runs/unrolled/selected.safetensors"
# The default: the proposed model when it beats the baseline on dev at every common bandwidth,
# else the plain CGAN (Algorithm 1 with its F) when it does, else the baseline
# (DEFAULT=auto, the default); DEFAULT=deterministic, cgan or unrolled forces one.
DEFAULT=${DEFAULT:-auto}
if [[ "$DEFAULT" == auto ]]; then
  DEFAULT=deterministic
  for run in cgan unrolled; do
    beats=$(python -c "import json,sys; print(json.load(open(sys.argv[1]))['beats_baseline'])" \
            "$OUT/runs/$run/selection.json")
    [[ "$beats" == True ]] && DEFAULT=$run
  done
  echo "[model] beats the baseline on dev and ships: $DEFAULT"
fi
SHIPPED="$OUT/runs/$DEFAULT/$([[ "$DEFAULT" == deterministic ]] && echo model || echo selected).safetensors"
mkdir -p "$MODELS"
cp "$SHIPPED" "$MODELS/default.safetensors"
cp "$BASELINE" "$MODELS/baseline.safetensors"     # model:=baseline
echo "[model] $MODELS/default.safetensors <- $SHIPPED, baseline.safetensors <- $BASELINE (rebuild: make setup)"
