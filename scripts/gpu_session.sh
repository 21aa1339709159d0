#!/usr/bin/env bash
# The prepared command for a session that is lent a GPU (the `device` tool's `run`), sized to
# fit one call of < 10 minutes inside the 15-minute budget (issues 6 and 7):
#
#   1. the inference benchmark at 640x480: float32 reference (that machine's CPU), optimised
#      CPU path, GPU at batch 1 and at the auto batch, PSNR of each against the reference;
#   2. a SUNet training burst on the GPU with the shipped model's recipe (scripts/train_sunet.sh)
#      started from weights/rsfix-sunet-synth.safetensors, larger batch, data rendered by CPU
#      workers; stopped by SIGTERM after $TRAIN_MIN minutes (the trainer saves and exports);
#   3. validation of the burst's weights and the flow method on 10 held-out pairs per motion.
#
# Results go to $OUT (what the device tool brings back, at most 8 files): bench.txt (device
# line first) and bench.json,
# train.log.jsonl, val-*.json and the burst's fp16 weights split into < 16 MiB parts
# (join with `cat burst-fp16.part-* > burst-fp16.safetensors`). The device image has torch,
# OpenCV, imageio, typer, rich, tqdm, safetensors and scikit-image but no imageio-ffmpeg, so
# no video I/O is run there.
#
#   run(command="bash scripts/gpu_session.sh", timeout_s=590)
#   SMOKE=1 OUT=/tmp/gs bash scripts/gpu_session.sh     # check the commands here, on CPU, in ~2 min
set -uo pipefail
cd "$(dirname "$0")/.."
OUT=${OUT:-/tmp/gpu-session}
PY=${PY:-python3}
mkdir -p "$OUT"
export PYTHONPATH=. PYTHONUNBUFFERED=1
if [[ -n "${SMOKE:-}" ]]; then
  DEVICE=cpu SIZES=64x48 ROUNDS=1 TRAIN_MIN=0.5 BATCH=2 WORKERS=0 VAL=2 W=64 H=48 STEPS=3
else
  DEVICE=cuda SIZES=640x480 ROUNDS=3 TRAIN_MIN=${TRAIN_MIN:-3.5} BATCH=16 WORKERS=12 VAL=10 W=320 H=240 STEPS=100000
fi
"$PY" -c "import torch; print(torch.__version__, torch.cuda.get_device_name(0) if torch.cuda.is_available() else 'no CUDA')" | tee "$OUT/bench.txt"

echo "== 1. inference benchmark"
timeout 200 "$PY" benchmarks/inference.py --sizes "$SIZES" --rounds "$ROUNDS" --json "$OUT/bench.json" 2>&1 | tee -a "$OUT/bench.txt"

echo "== 2. training burst ($TRAIN_MIN min)"
RUN=/tmp/gpu-burst
rm -rf "$RUN"
timeout -s TERM "${TRAIN_MIN}m" "$PY" -m rsfix train --out "$RUN" --init weights/rsfix-sunet-synth.safetensors \
  --synth --synth-width 160 --synth-height 128 --motion mixed --gamma 1.0 --crop-width 128 --hflip --synth-reuse 2 \
  --steps "$STEPS" --batch-size "$BATCH" --workers "$WORKERS" --lr 3e-4 --warmup 50 --schedule constant --clip 5 \
  --flow-head-lr-mult 10 --flow-loss 10 --precision auto --device "$DEVICE" --save-every 500 --log-every 10 --seed 3 \
  --export "$RUN/burst-fp16.safetensors" -q 2>&1 | tail -5
cp "$RUN/log.jsonl" "$OUT/train.log.jsonl"
split -b 15M "$RUN/burst-fp16.safetensors" "$OUT/burst-fp16.part-"

echo "== 3. validation"
for motion in smooth vibration; do
  timeout 120 "$PY" -m rsfix eval --method sunet -w "$RUN/burst-fp16.safetensors" --method flow --device "$DEVICE" \
    --synth-val "$VAL" --synth-width "$W" --synth-height "$H" --motion "$motion" --json -q > "$OUT/val-$motion.json"
  echo "$motion: $(cat "$OUT/val-$motion.json")"
done
