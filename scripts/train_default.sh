#!/usr/bin/env bash
# The background run that produces rsfix's default SUNet weights (runs/default/).
# Rerun this script to continue the run after a stop: --resume picks up state.pt.
#
# Simulated pairs only (textures="train"; no skimage photographs), 320x240 renders,
# full-height x 256 crops, flow supervision (weight 10) for 3,000 steps and annealed to 0 by
# step 6,000 (the remaining 2,000 steps train with the paper's objective only), curriculum:
# renders and motion ranges grow from half size to full over the first 3,000 steps.
# The first 1,500 steps train the flows alone: with image losses from the start SUNet fell
# into its identity solution (flows ~0, flow heads in the LeakyReLU's negative range).
# Flow heads at 10x lr: SUNet's unscaled pixel flows otherwise grow very slowly.
# One torch thread: on this shared 2-core machine two OpenMP threads spin-wait against the
# other processes (measured 3.5 s vs 20-36 s per batch-4 step at 112x160).
set -euo pipefail
cd "$(dirname "$0")/.."
OUT=${OUT:-runs/default}
mkdir -p "$OUT"
OMP_NUM_THREADS=1 PYTHONPATH=. nohup nice -n 5 .venv/bin/python -m rsfix train \
  --out "$OUT" --resume \
  --synth --synth-width 320 --synth-height 240 --motion mixed --gamma 1.0 \
  --crop-width 256 --hflip --synth-reuse 2 \
  --curriculum --curriculum-steps 3000 --curriculum-start 0.5 \
  --steps 8000 --batch-size 4 --lr 3e-4 --warmup 200 --schedule cosine --clip 5 --flow-head-lr-mult 10 \
  --flow-loss 10 --flow-only-steps 1500 --flow-loss-hold 3000 --flow-loss-steps 6000 \
  --precision auto --threads 1 --save-every 100 --log-every 1 --seed 0 \
  --export "$OUT/sunet-synth-fp16.safetensors" \
  >> "$OUT/stdout.log" 2>&1 &
echo "training in the background: pid $! (log: $OUT/log.jsonl, $OUT/stdout.log)"
