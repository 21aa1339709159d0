#!/usr/bin/env bash
# Paper loss vs paper loss + flow supervision at one budget (docs/training.md, section 4):
# two 700-step runs (2,800 samples) that differ only in --flow-loss, then their curves side
# by side. 160x128 renders, full-height x 128 crops, mixed motion, batch 4, Adam 3e-4 after
# 50 warm-up steps, flow heads at 10x lr, clip 5, bf16, one thread. Resumable (--resume).
set -euo pipefail
cd "$(dirname "$0")/.."
run() {  # $1 = run folder, $2 = flow-loss weight
  mkdir -p "$1"
  OMP_NUM_THREADS=1 PYTHONPATH=. nice -n 5 .venv/bin/python -m rsfix train --out "$1" --resume \
    --synth --synth-width 160 --synth-height 128 --motion mixed --gamma 1.0 --crop-width 128 --hflip --synth-reuse 2 \
    --steps 700 --batch-size 4 --lr 3e-4 --warmup 50 --schedule constant --clip 5 --flow-head-lr-mult 10 \
    --flow-loss "$2" --precision auto --threads 1 --save-every 100 --log-every 1 --seed 0 -q >> "$1/stdout.log" 2>&1
}
run runs/cmp-paper 0
run runs/cmp-flow 10
.venv/bin/python scripts/plot_log.py runs/cmp-paper/log.jsonl docs/img/training_compare.png --vs runs/cmp-flow/log.jsonl --smooth 40
