#!/usr/bin/env bash
# A paper-loss-only run (runs/ship/, resumable: rerun this script). NOT the shipped model:
# after 3,812 samples it scored 23.27 / 22.86 dB, below the flow-supervised run that was
# shipped (docs/training.md, section 6; weights/README.md).
#
# The paper's objective only (10 L_r + 5 L_c + 0.1 L_s; no VGG19 file here, so no L_p), on
# simulated pairs (textures="train": Big Buck Bunny frames + procedural; never skimage
# photographs), 320x240 renders of mixed motion at gamma 1, full-height x 128 crops, batch 4,
# Adam 3e-4 after a 50-step warm-up.
# One torch thread: the machine is shared (see scripts/train_default.sh).
set -euo pipefail
cd "$(dirname "$0")/.."
OUT=${OUT:-runs/ship}
mkdir -p "$OUT"
OMP_NUM_THREADS=1 PYTHONPATH=. nohup nice -n 5 .venv/bin/python -m rsfix train \
  --out "$OUT" --resume \
  --synth --synth-width 320 --synth-height 240 --motion mixed --gamma 1.0 \
  --crop-width 128 --hflip --synth-reuse 2 \
  --steps 20000 --batch-size 4 --lr 3e-4 --warmup 50 --schedule constant --clip 5 \
  --precision auto --threads 1 --save-every 50 --log-every 1 --seed 1 -q \
  >> "$OUT/stdout.log" 2>&1 &
echo "training in the background: pid $! (log: $OUT/log.jsonl, $OUT/stdout.log)"
