"""Train the hybrid network, score it, and decide whether its weights ship (docs/hybrid.md).

    PYTHONPATH=. .venv/bin/python scripts/train_hybrid.py --run-dir runs/hybrid --steps 2500 ...   # train
    PYTHONPATH=. .venv/bin/python scripts/train_hybrid.py export --run-dir runs/hybrid --val-pairs 20

The training loop is :func:`rsfix.training.hybrid.train`; this script adds the validation on
``rsfix eval --synth-val``'s held-out pairs and the release rule (:func:`beats_flow`): weights
are copied to ``weights/`` with ``auto_method=hybrid`` only when they beat the flow method.
"""

from __future__ import annotations

import argparse
import json
import sys
import time
from dataclasses import asdict
from pathlib import Path
from typing import Any

import torch

from rsfix.evaluation.evaluate import (
    CorrectorMethod,
    IdentityMethod,
    build_method,
    evaluate,
    summarize,
    synth_val_samples,
)
from rsfix.methods.hybrid.corrector import MODEL_NAME, HybridCorrector
from rsfix.methods.hybrid.model import HybridNet
from rsfix.model.checkpoint import save_safetensors
from rsfix.training.hybrid import HybridTrainConfig, train


def validate(
    net: HybridNet, n: int = 20, width: int = 320, height: int = 240, motions: tuple[str, ...] = ("smooth", "vibration")
) -> dict[str, dict[str, dict[str, float]]]:
    """Mean metrics of identity, flow and hybrid on ``n`` held-out pairs per motion.

    The pairs are ``rsfix eval --synth-val``'s (textures='val', seeds from 2**31), scored by
    :func:`rsfix.evaluation.evaluate.score_pair` on the uint8-quantised RS frames the video
    pipeline would see. Returns {motion: {method: {psnr, psnr_masked, ssim, ssim_paper, pairs}}}.
    """
    methods = [IdentityMethod(), build_method("flow"), CorrectorMethod(HybridCorrector(net))]
    return {m: summarize(evaluate(synth_val_samples(n, width, height, m), methods)) for m in motions}


def beats_flow(val: dict[str, dict[str, dict[str, float]]], margin_db: float = 1.0) -> bool:
    """The shipping rule: hybrid PSNR (unmasked and masked) >= flow on smooth, >= flow + margin on vibration."""
    ok = True
    for key in ("psnr", "psnr_masked"):
        if "smooth" in val:
            ok &= val["smooth"]["hybrid"][key] >= val["smooth"]["flow"][key]
        if "vibration" in val:
            ok &= val["vibration"]["hybrid"][key] >= val["vibration"]["flow"][key] + margin_db
    return bool(ok)


def export(
    run_dir: str = "runs/hybrid", val_pairs: int = 20, ship: str = "weights/rsfix-hybrid.safetensors"
) -> dict[str, Any]:
    """Score ``run_dir/last.pt`` (its fp16-rounded weights, which are what ships) and write them.

    Always writes ``run_dir/rsfix-hybrid.safetensors``; also ``ship`` (with
    ``auto_method=hybrid``) only when :func:`beats_flow` holds, else metadata says
    ``auto_method=flow`` and nothing is shipped. Returns the metadata written.
    """
    state = torch.load(Path(run_dir) / "last.pt", weights_only=True)
    fp16 = {k: v.half().float() for k, v in state["model"].items()}
    net = HybridNet()
    net.load_state_dict(fp16)
    t0 = time.time()
    val = validate(net, val_pairs)
    win = beats_flow(val)
    cfg = state.get("config", {})
    meta = {
        "model": MODEL_NAME,
        "widths": ",".join(str(c) for c in (24, 32, 48, 64)),
        "training_data": f"rsfix.data.synth render_pair, textures=train, motion={cfg.get('motion')}, "
        f"{cfg.get('width')}x{cfg.get('height')}, seeds sample_seed({cfg.get('seed')}, i)",
        "samples": str(cfg.get("samples")),
        "steps": str(state["step"]),
        "loss": str(cfg.get("loss")),
        "init": str(cfg.get("init") or "none"),
        "batch": str(cfg.get("batch")),
        "crop": f"{cfg.get('crop_w')}x{cfg.get('crop_h')}",
        "train_wall_min": f"{state['elapsed'] / 60:.1f}",
        "val": json.dumps(
            {m: {k: {q: round(x, 4) for q, x in r.items()} for k, r in v.items()} for m, v in val.items()}
        ),
        "val_protocol": (
            f"rsfix eval --synth-val {val_pairs} at 320x240, textures=val, seeds 2**31+i, motions smooth and vibration"
        ),
        "readout": "1.0",
        "target": "first",
        "auto_method": "hybrid" if win else "flow",
    }
    out = Path(run_dir) / "rsfix-hybrid.safetensors"
    save_safetensors(state["model"], out, dtype=torch.float16, **meta)
    if win:
        Path(ship).parent.mkdir(parents=True, exist_ok=True)
        save_safetensors(state["model"], ship, dtype=torch.float16, **meta)
    print(
        json.dumps(
            {
                "val": val,
                "beats_flow": win,
                "wrote": [str(out)] + ([ship] if win else []),
                "val_s": round(time.time() - t0, 1),
            },
            indent=1,
        )
    )
    return meta


def main(argv: list[str] | None = None) -> None:
    """``scripts/train_hybrid.py [--knob value ...]`` trains; ``... export [--run-dir D] [--val-pairs N]``
    scores and writes weights."""
    argv = sys.argv[1:] if argv is None else argv
    if argv[:1] == ["export"]:
        ap = argparse.ArgumentParser(prog="scripts/train_hybrid.py export")
        ap.add_argument("--run-dir", default="runs/hybrid")
        ap.add_argument("--val-pairs", type=int, default=20)
        ap.add_argument("--ship", default="weights/rsfix-hybrid.safetensors")
        ap.add_argument("--threads", type=int, default=1)
        a = ap.parse_args(argv[1:])
        torch.set_num_threads(a.threads)
        export(a.run_dir, a.val_pairs, a.ship)
        return
    ap = argparse.ArgumentParser(prog="scripts/train_hybrid.py", description=__doc__.splitlines()[0])
    for f, v in asdict(HybridTrainConfig()).items():
        if isinstance(v, bool):
            ap.add_argument(f"--{f.replace('_', '-')}", type=lambda s: s.lower() in ("1", "true", "yes"), default=v)
        else:
            ap.add_argument(f"--{f.replace('_', '-')}", type=type(v), default=v)
    cfg = HybridTrainConfig(**vars(ap.parse_args(argv)))
    train(cfg)


if __name__ == "__main__":
    main()
