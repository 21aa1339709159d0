"""Export a training run's weights as rsfix's shipped model (fp16 safetensors + model-card metadata).

Usage:
    python scripts/export_model.py runs/cmp-flow-long/last.safetensors weights/rsfix-sunet-synth.safetensors \
        --auto-method flow --note "..." [--eval-json smooth.json vibration.json]

``--auto-method`` records what ``rsfix correct --method auto`` should run when this file is
the shipped model: ``sunet`` only when the model measured better than the flow method on
rsfix's validation set (weights/README.md), else ``flow``. The training metadata of the
source file (data, steps, samples) is kept; ``--eval-json`` files (``rsfix eval --json``
output) are stored as one compact summary string.
"""

from __future__ import annotations

import argparse
import json
from pathlib import Path

import torch

from rsfix.model.checkpoint import read_weights, save_safetensors


def summary(paths: list[Path]) -> str:
    """'set: method psnr dB / ssim, ...; ...' from ``rsfix eval --json`` outputs."""
    parts = []
    for p in paths:
        data = json.loads(p.read_text())
        scores = ", ".join(f"{m} {r['psnr']:.2f} dB / {r['ssim']:.3f}" for m, r in data["methods"].items())
        parts.append(f"{data['data']}: {scores}")
    return "; ".join(parts)


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("src", type=Path)
    ap.add_argument("dst", type=Path)
    ap.add_argument("--auto-method", choices=["sunet", "flow"], required=True)
    ap.add_argument("--note", default="", help="one line for the metadata (e.g. the measured gap)")
    ap.add_argument("--eval-json", type=Path, nargs="*", default=[])
    args = ap.parse_args()
    sd, info = read_weights(args.src)
    meta = dict(info.metadata)
    meta.update({"model": "sunet", "auto_method": args.auto_method, "source_run": str(args.src)})
    if args.note:
        meta["note"] = args.note
    if args.eval_json:
        meta["validation"] = summary(args.eval_json)
    args.dst.parent.mkdir(parents=True, exist_ok=True)
    save_safetensors(sd, args.dst, dtype=torch.float16, **meta)
    print(f"wrote {args.dst} ({args.dst.stat().st_size / 1e6:.1f} MB): {meta}")


if __name__ == "__main__":
    main()
