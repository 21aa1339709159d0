#!/usr/bin/env bash
# The SUNet training recipe of the shipped model (weights/README.md, docs/training.md 6):
# simulated pairs only (textures="train": Big Buck Bunny frames + procedural; never skimage
# photographs), 160x128 renders of mixed motion at gamma 1, full-height x 128 crops, hflip,
# each render used twice; the paper's loss (no VGG19 file here, so no L_p) plus flow
# supervision; batch 4, Adam 3e-4 after 50 warm-up steps, flow heads at 10x lr, clip 5, bf16.
# Resumable: rerunning continues from $OUT/state.pt up to $STEPS.
#
#   scripts/train_sunet.sh                          # continue the shipped model's run (runs/cmp-flow-long)
#   OUT=runs/x STEPS=700 FLOW_LOSS=0 scripts/train_sunet.sh     # another run of the same recipe
#   BACKGROUND=1 scripts/train_sunet.sh             # detach (nohup), log in $OUT/stdout.log
#
# One torch thread by default: on this shared 2-core machine two OpenMP threads spin-wait
# against other processes (3.5 s vs 20-36 s per batch-4 step at 112x160, docs/training.md).
set -euo pipefail
cd "$(dirname "$0")/.."
OUT=${OUT:-runs/cmp-flow-long}
STEPS=${STEPS:-6000}
FLOW_LOSS=${FLOW_LOSS:-10}
THREADS=${THREADS:-1}
mkdir -p "$OUT"
cmd=(env OMP_NUM_THREADS="$THREADS" PYTHONPATH=. nice -n 5 .venv/bin/python -m rsfix train --out "$OUT" --resume
  --synth --synth-width 160 --synth-height 128 --motion mixed --gamma 1.0 --crop-width 128 --hflip --synth-reuse 2
  --steps "$STEPS" --batch-size 4 --lr 3e-4 --warmup 50 --schedule constant --clip 5 --flow-head-lr-mult 10
  --flow-loss "$FLOW_LOSS" --precision auto --threads "$THREADS" --save-every 100 --log-every 1 --seed 0 -q)
if [[ -n "${BACKGROUND:-}" ]]; then
  nohup "${cmd[@]}" >> "$OUT/stdout.log" 2>&1 &
  echo "training in the background: pid $! (log: $OUT/log.jsonl, $OUT/stdout.log)"
else
  "${cmd[@]}" >> "$OUT/stdout.log" 2>&1
fi
