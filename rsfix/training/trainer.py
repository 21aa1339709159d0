"""Train SUNet: data sources, schedule, mixed precision, resumable checkpoints, DDP.

Determinism: every training sample is a pure function of (seed, global sample index) — the
folder order of an epoch, the crop offset and, for the simulator, the scene seed and the
curriculum's render size. The data-stream position is therefore just the number of steps
done, and ``--resume`` continues exactly where the run stopped (bit-for-bit in fp32 on one
device: the optimizer, RNG states and step are restored from ``state.pt``).

Global sample index of sample j in the batch of rank r at step s (world size W, batch B):
``(s * W + r) * B + j``; ranks never share samples.
"""

from __future__ import annotations

import json
import os
import random
import signal
import sys
import threading
import time
from collections.abc import Sequence
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import numpy as np
import torch
import torch.nn as nn
from torch.utils.data import Dataset

from rsfix.model import SUNet
from rsfix.model.checkpoint import read_weights
from rsfix.training.checkpoints import LOG_NAME, STATE_NAME, export_fp16, load_checkpoint, save_checkpoint, trim_log
from rsfix.training.config import TrainConfig, loss_weights_at, lr_at
from rsfix.training.distributed import (
    DistInfo,
    any_rank,
    barrier,
    dist_from_env,
    init_process_group,
    mean_across_ranks,
    pick_device,
    shutdown,
)
from rsfix.training.losses import VGG19_WEIGHTS_ENV, LossWeights, load_vgg19_conv33, sunet_loss
from rsfix.training.sources import Sample, make_loader

# ----------------------------------------------------------------------------- precision


def autocast_dtype(precision: str, device: torch.device) -> torch.dtype | None:
    """Autocast dtype for ``precision`` on ``device`` (None = fp32). 'auto': bf16 on CPU (AMX)
    and on CUDA GPUs that support it, fp32 elsewhere."""
    if precision == "fp32":
        return None
    if precision == "bf16":
        return torch.bfloat16
    if precision == "fp16":
        return torch.float16
    if device.type == "cpu":
        return torch.bfloat16
    if device.type == "cuda" and torch.cuda.is_bf16_supported():
        return torch.bfloat16
    return None


# ----------------------------------------------------------------------------- the loop


def _perceptual(cfg: TrainConfig, device: torch.device, info: DistInfo) -> nn.Module | None:
    path = cfg.vgg19 or os.environ.get(VGG19_WEIGHTS_ENV, "")
    if not path:
        if info.is_main:
            print("no VGG19 weights: training without the perceptual loss", file=sys.stderr)
        return None
    if not Path(path).is_file():
        raise ValueError(f"{path}: no such VGG19 weights file")
    return load_vgg19_conv33(path).to(device)


def is_flow_head(name: str) -> bool:
    """Parameters that turn features into pixel flows: each estimator's head and its upsampling."""
    return name.startswith("flow.") and (".head." in name or ".upsample." in name)


def param_groups(model: nn.Module, flow_head_lr_mult: float) -> list[dict[str, Any]]:
    """Adam groups: everything at the base lr, the flow heads at ``flow_head_lr_mult`` times it.

    Why: SUNet emits absolute flows in pixels with no output scaling (PWC-Net divides by
    20), so with Adam's ~lr-sized steps the flow magnitude grows only slowly; a 10x faster
    head reached 0.2 px EPE in 40 steps where 1x was still at 0.9 px (32x64 test batch).
    """
    heads = [p for n, p in model.named_parameters() if is_flow_head(n)]
    rest = [p for n, p in model.named_parameters() if not is_flow_head(n)]
    return [{"params": rest, "lr_mult": 1.0}, {"params": heads, "lr_mult": flow_head_lr_mult}]


def _to(batch: Sample, device: torch.device) -> Sample:
    return {k: v.to(device, non_blocking=True) for k, v in batch.items()}


def train_step(
    model: nn.Module,
    batch: Sample,
    weights: LossWeights,
    perceptual: nn.Module | None,
    amp: torch.dtype | None,
    device: torch.device,
) -> dict[str, torch.Tensor]:
    """Forward pass and losses of one batch (autocast for the network; losses in fp32)."""
    rs = batch["rs"]
    with torch.autocast(device.type, dtype=amp or torch.float32, enabled=amp is not None):
        out = model(rs[:, 0], rs[:, 1])
    return sunet_loss(out, batch["gs"], weights, perceptual, batch.get("flow"), batch.get("flow_valid"))


class _StopFlag:
    """Set by SIGTERM/SIGINT so the loop can save a checkpoint before leaving."""

    def __init__(self) -> None:
        self.stop = False

    def __call__(self, signum: int, frame: Any) -> None:
        self.stop = True


def train(cfg: TrainConfig, datasets: Sequence[Dataset] | None = None) -> dict[str, Any]:
    """Run (or continue) training as configured; returns {'step', 'samples', 'out', 'stopped', 'model'}.

    ``datasets`` (map-style, rsfix sample contract) replaces ``cfg.data`` / ``cfg.synth``,
    e.g. for in-memory data. Works as a single process or under torchrun (one process per
    device; only rank 0 writes). Raises ValueError with a one-line reason for bad input.
    """
    if datasets is None:
        cfg.check()
    info = dist_from_env()
    device = pick_device(cfg.device, info)
    init_process_group(info, device)
    try:
        return _train(cfg, info, device, datasets)
    finally:
        shutdown()


@dataclass
class _Run:
    """The mutable state of one training run."""

    model: nn.Module
    optimizer: torch.optim.Optimizer
    amp: torch.dtype | None
    scaler: Any
    step: int = 0
    samples: int = 0
    elapsed: float = 0.0


def _setup(cfg: TrainConfig, info: DistInfo, device: torch.device, out: Path) -> _Run:
    """Seed everything, build the model (from ``cfg.init`` if set) and optimizer, resume if asked."""
    if cfg.threads > 0:
        torch.set_num_threads(cfg.threads)
    torch.manual_seed(cfg.seed)
    random.seed(cfg.seed)
    np.random.seed(cfg.seed % 2**32)
    model = SUNet()
    if cfg.init:
        sd, _ = read_weights(cfg.init)
        model.load_state_dict({k: v.float() for k, v in sd.items()}, strict=True)
    model.to(device)
    optimizer = torch.optim.Adam(param_groups(model, cfg.flow_head_lr_mult), lr=cfg.lr)
    amp = autocast_dtype(cfg.precision, device)
    run = _Run(model, optimizer, amp, torch.amp.GradScaler(device.type) if amp == torch.float16 else None)
    if cfg.resume and (out / STATE_NAME).exists():
        run.step, run.samples, run.elapsed = load_checkpoint(out, model, optimizer, run.scaler)
        if info.is_main:
            print(f"resuming {out} at step {run.step} ({run.samples} samples)", file=sys.stderr)
            trim_log(out / LOG_NAME, run.step)
    elif (out / STATE_NAME).exists():
        raise ValueError(f"{out} already holds a run; pass --resume to continue it or choose another --out")
    return run


def _optimise(
    run: _Run,
    ddp: nn.Module,
    batch: Sample,
    weights: LossWeights,
    perceptual: nn.Module | None,
    cfg: TrainConfig,
    device: torch.device,
) -> dict[str, torch.Tensor]:
    """One optimisation step at ``run.step``'s learning rate; returns its losses."""
    lr = lr_at(run.step, cfg)
    for g in run.optimizer.param_groups:
        g["lr"] = lr * g["lr_mult"]
    losses = train_step(ddp, batch, weights, perceptual, run.amp, device)
    run.optimizer.zero_grad(set_to_none=True)
    total = losses["total"]
    if not torch.isfinite(total):
        raise FloatingPointError(f"loss is {total.item()} at step {run.step}; lower --lr or use --clip")
    if run.scaler is not None:
        run.scaler.scale(total).backward()
        run.scaler.unscale_(run.optimizer)
    else:
        total.backward()
    if cfg.clip > 0:
        nn.utils.clip_grad_norm_(run.model.parameters(), cfg.clip)
    if run.scaler is not None:
        run.scaler.step(run.optimizer)
        run.scaler.update()
    else:
        run.optimizer.step()
    return losses


def _log_record(
    run: _Run,
    vals: dict[str, float],
    weights: LossWeights,
    cfg: TrainConfig,
    batch: Sample,
    seconds: float,
    rate: float,
) -> dict[str, Any]:
    """One line of ``log.jsonl``."""
    return {
        "step": run.step,
        "samples": run.samples,
        **{k: round(v, 6) for k, v in vals.items()},
        "flow_weight": weights.flow,
        "lr": lr_at(run.step - 1, cfg),
        "seconds": round(seconds, 2),
        "samples_per_s": round(rate, 3),
        "height": int(batch["gs"].shape[-2]),
        "width": int(batch["gs"].shape[-1]),
    }


def _train(
    cfg: TrainConfig, info: DistInfo, device: torch.device, datasets: Sequence[Dataset] | None
) -> dict[str, Any]:
    out = Path(cfg.out)
    run = _setup(cfg, info, device, out)
    model = run.model
    ddp = model
    if info.enabled:
        ddp = nn.parallel.DistributedDataParallel(model, device_ids=[device.index] if device.type == "cuda" else None)
    batches = make_loader(cfg, info, run.step, datasets)
    perceptual = _perceptual(cfg, device, info)
    stop = _StopFlag()
    # Ctrl-C / SIGTERM end the loop after the current step, which then saves a checkpoint.
    in_main_thread = threading.current_thread() is threading.main_thread()
    old_handlers = {s: signal.signal(s, stop) for s in (signal.SIGTERM, signal.SIGINT)} if in_main_thread else {}

    bar = None
    if info.is_main and cfg.progress:
        from tqdm import tqdm

        bar = tqdm(total=cfg.steps, initial=run.step, desc="train", unit="step", file=sys.stderr, dynamic_ncols=True)
    if info.is_main:
        out.mkdir(parents=True, exist_ok=True)
    log = (out / LOG_NAME).open("a") if info.is_main else None
    t_last, n_last = time.perf_counter(), 0
    t_start = time.perf_counter() - run.elapsed
    per_step = cfg.batch_size * info.world_size
    try:
        while run.step < cfg.steps and not any_rank(stop.stop, info, device):
            batch = _to(next(batches), device)
            weights = loss_weights_at(run.step, cfg)
            losses = _optimise(run, ddp, batch, weights, perceptual, cfg, device)
            run.step += 1
            run.samples += per_step
            n_last += per_step
            if run.step % cfg.log_every == 0 or run.step == cfg.steps:
                vals = mean_across_ranks({k: float(v.detach()) for k, v in losses.items()}, info, device)
                now = time.perf_counter()
                rate = n_last / max(now - t_last, 1e-9)
                t_last, n_last = now, 0
                if log is not None:
                    log.write(json.dumps(_log_record(run, vals, weights, cfg, batch, now - t_start, rate)) + "\n")
                    log.flush()
                if bar is not None:
                    bar.set_postfix(loss=f"{vals['total']:.4f}", sps=f"{rate:.2f}", refresh=False)
            if bar is not None:
                bar.update(1)
            if run.step % cfg.save_every == 0 and info.is_main:
                save_checkpoint(
                    out, model, run.optimizer, run.scaler, cfg, run.step, run.samples, time.perf_counter() - t_start
                )
        if info.is_main:
            save_checkpoint(
                out, model, run.optimizer, run.scaler, cfg, run.step, run.samples, time.perf_counter() - t_start
            )
            if cfg.export:
                export_fp16(model, cfg.export, cfg, run.step, run.samples)
        barrier(info)
    finally:
        if bar is not None:
            bar.close()
        if log is not None:
            log.close()
        for s, h in old_handlers.items():
            signal.signal(s, h)
    return {"step": run.step, "samples": run.samples, "out": str(out), "stopped": run.step < cfg.steps, "model": model}
