#!/usr/bin/env bash
# Paper loss vs paper loss + flow supervision at one budget (docs/training.md, section 4):
# two 700-step runs (2,800 samples) of scripts/train_sunet.sh's recipe that differ only in
# --flow-loss (0 vs 10), then their curves side by side. Resumable.
set -euo pipefail
cd "$(dirname "$0")/.."
OUT=runs/cmp-paper STEPS=700 FLOW_LOSS=0 scripts/train_sunet.sh
OUT=runs/cmp-flow STEPS=700 FLOW_LOSS=10 scripts/train_sunet.sh
.venv/bin/python scripts/plot_log.py runs/cmp-paper/log.jsonl docs/img/training_compare.png --vs runs/cmp-flow/log.jsonl --smooth 40
