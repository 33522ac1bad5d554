#!/usr/bin/env bash
# make demo: the main job on the bundled default, with what exists today (see README "Status").
# Speech -> 20 fps prosody offline and streamed in 20 ms chunks (what prosody_node will run),
# their agreement, a plot; and gestures + a preview video when a model bundle is available
# (MODEL=path/to/model.safetensors, or the default once one is shipped).
set -euo pipefail
cd "$(dirname "$0")/.."
OUT=${OUT:-out/demo}
mkdir -p "$OUT"
TEXT="Hello! I am a robot. When I speak, my arms should move with the rhythm of my voice, \
a little higher when my pitch goes up, and bigger when I speak louder."
echo "[demo] synthesising speech with espeak-ng -> $OUT/utterance.wav"
espeak-ng -v en-us -s 150 -w "$OUT/utterance.wav" "$TEXT"
echo "[demo] prosody, offline (the authors' definition)"
cospeech-features "$OUT/utterance.wav" -o "$OUT/prosody_offline.csv" --raw
echo "[demo] prosody, streamed in 20 ms chunks and compared with offline"
cospeech-features "$OUT/utterance.wav" -o "$OUT/prosody_streaming.csv" --raw --streaming \
  --chunk-ms 20 --plot "$OUT/prosody.png"
model_args=()
[[ -n "${MODEL:-}" ]] && model_args=(--model "$MODEL")
if python -c 'import sys; from cospeech_ros.model.generate import load_model; load_model(sys.argv[1] or None)' \
    "${MODEL:-}" 2>/dev/null; then
  echo "[demo] gestures from the model, 3 samples (Algorithm 1 noise, F = 40), with a preview video"
  cospeech-generate "$OUT/utterance.wav" -o "$OUT/gestures.npy" --samples 3 \
    --preview "$OUT/gestures.mp4" "${model_args[@]}"
else
  echo "[demo] no gesture model available: this build ships none yet (the default model is"
  echo "       trained by 'make model', issue #4). Train one on your corpus (docs/pipeline.md)"
  echo "       and rerun with: make demo MODEL=runs/unrolled/model.safetensors"
fi
echo "[demo] done: look at $OUT/ (prosody.png$( [[ -f $OUT/gestures.mp4 ]] && echo ', gestures.mp4'))"
