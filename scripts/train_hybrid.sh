#!/usr/bin/env bash
# Train the hybrid refinement network (docs/hybrid.md) on one CPU core, then score it on the
# held-out simulator pairs and write its weights. Resumable: rerunning a stage continues from
# its run folder's last.pt. Stage 1: pooled MSE, 2500 steps (~18 min); stage 2: fine-tune with
# minus the per-crop PSNR, 1200 steps (~9 min), sharing stage 1's cache of flow-method products.
set -euo pipefail
cd "$(dirname "$0")/.."
PY=${PY:-.venv/bin/python}
export OMP_NUM_THREADS=${OMP_NUM_THREADS:-1} PYTHONPATH=${PYTHONPATH:-.}
COMMON=(--samples 400 --width 320 --height 240 --motion mixed --batch 6 --crop-w 160 --crop-h 128 --bf16 true --threads 1)
"$PY" scripts/train_hybrid.py --run-dir runs/hybrid "${COMMON[@]}" --steps 2500 --minutes 21 --lr 5e-4 --loss mse
mkdir -p runs/hybrid-ft
ln -sf ../hybrid/cache-400-320x240-mixed-s0.pt runs/hybrid-ft/
"$PY" scripts/train_hybrid.py --run-dir runs/hybrid-ft "${COMMON[@]}" --steps 1200 --minutes 9 --lr 2e-4 --loss psnr \
  --init runs/hybrid/last.pt
"$PY" scripts/train_hybrid.py export --run-dir runs/hybrid-ft --val-pairs 20
