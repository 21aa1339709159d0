"""Train the hybrid refinement network on simulator pairs (CPU-sized: minutes, not days).

Recipe: render N pairs with ``rsfix.data.synth`` (textures='train', seeds below 2**31 so
they never meet ``rsfix eval --synth-val``'s), run the flow method on each once and keep its
products in memory (cached on disk under the run folder), then train on random crops with
Adam and an L1 loss against the GS target. Checkpoints (``last.pt``: model, optimiser, step,
elapsed time) make a run resumable. ``scripts/train_hybrid.py`` is the command line (its
``--help`` lists the knobs); it also holds the release rule that decides what ships.
"""

from __future__ import annotations

import json
import math
import sys
import time
from dataclasses import asdict, dataclass
from pathlib import Path
from typing import Any

import numpy as np
import torch

from rsfix.methods.hybrid.model import HybridInputs, HybridNet, refine


@dataclass
class HybridTrainConfig:
    """Knobs of a training run (see the module docstring)."""

    run_dir: str = "runs/hybrid"
    samples: int = 400
    width: int = 320
    height: int = 240
    motion: str = "mixed"
    seed: int = 0
    steps: int = 3000
    minutes: float = 25.0  # wall-clock cap on the optimisation loop
    batch: int = 6
    crop_w: int = 160
    crop_h: int = 128
    lr: float = 1e-3
    loss: str = "psnr"  # "psnr" (-mean per-crop PSNR, what evaluation averages), "mse" or "l1"
    init: str = ""  # a last.pt whose model weights start this run (fine-tuning; fresh optimiser)
    bf16: bool = True
    threads: int = 1
    ckpt_every: int = 200
    log_every: int = 50


def _u8(x: np.ndarray) -> np.ndarray:
    return (np.clip(x, 0.0, 1.0) * 255.0 + 0.5).astype(np.uint8)


def build_cache(
    n: int, width: int, height: int, motion: str, seed: int, textures: str = "train", seed_base: int | None = None
) -> dict[str, torch.Tensor]:
    """Render ``n`` pairs and run the flow method on each.

    Returns stacked tensors (N first): ``frames`` [N, 2, 3, H, W] fp16 RGB of the uint8 RS
    frames, ``coords`` [N, 2, 2, H, W] fp32, ``warped`` [N, 2, 3, H, W] fp16, ``weights``
    [N, 2, H, W] fp32, ``fused`` [N, 3, H, W] fp32, ``holes`` [N, 1, H, W] uint8, ``gt``
    [N, 3, H, W] fp16 GS target (first scanline of frame 1), ``mask`` [N, 1, H, W] bool and
    ``kind`` [N] (1 = vibration). Simulator seed of pair i: ``sample_seed(seed, i)`` unless
    ``seed_base`` is given (then ``seed_base + i``).
    """
    from rsfix.data.synth import SynthConfig, render_pair, sample_seed
    from rsfix.methods.flow.flows import dis_for
    from rsfix.methods.hybrid.corrector import flow_parts

    cfg = SynthConfig(width=width, height=height, motion=motion, textures=textures)
    from rsfix.methods.hybrid.corrector import LEGACY as fcfg  # what the shipped networks were trained on

    dis = dis_for(fcfg)
    keys = ("frames", "coords", "warped", "weights", "fused", "holes", "gt", "mask", "kind")
    out: dict[str, list[torch.Tensor]] = {k: [] for k in keys}
    chw = lambda a: torch.from_numpy(np.ascontiguousarray(a)).permute(2, 0, 1)  # noqa: E731
    for i in range(n):
        s = sample_seed(seed, i) if seed_base is None else seed_base + i
        d = render_pair(s, cfg)
        prev, cur = _u8(d["rs"][0]), _u8(d["rs"][1])
        p = flow_parts(prev, cur, fcfg, dis)
        out["frames"].append(torch.stack([chw(prev), chw(cur)]).half() / 255.0)
        out["coords"].append(torch.stack([chw(c) for c in p.coords]))
        out["warped"].append(torch.stack([chw(x) for x in p.warped]).half())
        out["weights"].append(torch.from_numpy(np.stack(p.weights)))
        out["fused"].append(chw(p.image))
        out["holes"].append(torch.from_numpy(p.holes.astype(np.uint8))[None])
        out["gt"].append(chw(d["gs_f"]).half())
        out["mask"].append(torch.from_numpy(d["mask"])[None])
        out["kind"].append(torch.tensor(int(d["meta"]["motion_kind"] == "vibration")))
    return {k: torch.stack(v) for k, v in out.items()}


def crop_batch(
    cache: dict[str, torch.Tensor], idx: torch.Tensor, ys: torch.Tensor, xs: torch.Tensor, ch: int, cw: int
) -> tuple[HybridInputs, torch.Tensor]:
    """HybridInputs of crops (ch x cw at rows ys, columns xs of the target) of cached pairs ``idx``,
    and their [B, 3, ch, cw] targets.

    The RS frames stay whole: the backward coordinates of a crop point anywhere in them.
    """

    def cut(t: torch.Tensor) -> torch.Tensor:
        return torch.stack(
            [t[i, ..., y : y + ch, x : x + cw] for i, y, x in zip(idx.tolist(), ys.tolist(), xs.tolist())]
        )

    h = cache["fused"].shape[-2]
    rows = torch.stack(
        [torch.arange(y, y + ch, dtype=torch.float32).div(h).view(1, ch, 1).expand(1, ch, cw) for y in ys.tolist()]
    )
    inp = HybridInputs(
        frames=cache["frames"][idx].float(),
        coords=cut(cache["coords"]),
        warped=cut(cache["warped"]).float(),
        weights=cut(cache["weights"]),
        fused=cut(cache["fused"]),
        holes=cut(cache["holes"]).float(),
        rows=rows,
    )
    return inp, cut(cache["gt"]).float()


def loss_fn(pred: torch.Tensor, gt: torch.Tensor, kind: str = "mse") -> torch.Tensor:
    """Training loss of [B, 3, H, W] images: ``psnr`` (minus the mean per-crop PSNR, dB),
    ``mse`` (pooled squared error) or ``l1``.

    L1's optimum is the per-pixel median, which for a misaligned edge is the flow method's own
    (unchanged) value: with L1 the network stayed at the flow method's loss for 500 steps.
    Pooled MSE learned, but by trading small errors on easy pairs for gains on hard ones,
    which lowers the mean PSNR the evaluation reports (docs/hybrid.md).
    """
    if kind == "psnr":
        # Minus the mean PSNR of the crops: unlike the pooled MSE, it does not trade a small loss
        # on an easy (42 dB) crop for a gain on a hard one.
        mse = (pred - gt).square().mean(dim=(1, 2, 3))
        return 10.0 * torch.log10(mse + 1e-8).mean()
    if kind == "mse":
        return (pred - gt).square().mean()
    if kind == "l1":
        return (pred - gt).abs().mean()
    raise ValueError(f"unknown loss {kind!r}; choose mse or l1")


def _load_or_build_cache(cfg: HybridTrainConfig, log: Any) -> dict[str, torch.Tensor]:
    path = Path(cfg.run_dir) / f"cache-{cfg.samples}-{cfg.width}x{cfg.height}-{cfg.motion}-s{cfg.seed}.pt"
    if path.is_file():
        log(f"cache: loading {path}")
        return torch.load(path, weights_only=True)
    t0 = time.time()
    cache = build_cache(cfg.samples, cfg.width, cfg.height, cfg.motion, cfg.seed)
    log(f"cache: {cfg.samples} pairs in {time.time() - t0:.0f} s ({int(cache['kind'].sum())} vibration)")
    tmp = path.with_name(path.name + ".part")
    torch.save(cache, tmp)
    tmp.replace(path)
    return cache


def train(cfg: HybridTrainConfig) -> dict[str, Any]:
    """Run (or resume) training; returns a summary dict (steps, wall time, last loss)."""
    torch.set_num_threads(cfg.threads)
    run = Path(cfg.run_dir)
    run.mkdir(parents=True, exist_ok=True)
    logf = (run / "log.txt").open("a")

    def log(msg: str) -> None:
        print(msg, file=sys.stderr, flush=True)
        logf.write(msg + "\n")
        logf.flush()

    cache = _load_or_build_cache(cfg, log)
    n, h, w = cache["fused"].shape[0], cache["fused"].shape[-2], cache["fused"].shape[-1]
    net = HybridNet()
    opt = torch.optim.Adam(net.parameters(), lr=cfg.lr)
    step, elapsed = 0, 0.0
    ckpt = run / "last.pt"
    if cfg.init and not ckpt.is_file():
        net.load_state_dict(torch.load(cfg.init, weights_only=True)["model"])
        log(f"initialised from {cfg.init}")
    if ckpt.is_file():
        state = torch.load(ckpt, weights_only=True)
        net.load_state_dict(state["model"])
        opt.load_state_dict(state["opt"])
        step, elapsed = int(state["step"]), float(state["elapsed"])
        log(f"resumed at step {step} ({elapsed / 60:.1f} min trained)")
    gen = torch.Generator().manual_seed(cfg.seed * 1000003 + step)
    t_start = time.time() - elapsed
    losses: list[float] = []
    bases: list[float] = []

    def save() -> None:
        tmp = run / "last.pt.part"
        torch.save(
            {
                "model": net.state_dict(),
                "opt": opt.state_dict(),
                "step": step,
                "elapsed": time.time() - t_start,
                "config": asdict(cfg),
            },
            tmp,
        )
        tmp.replace(ckpt)

    net.train()
    while step < cfg.steps and (time.time() - t_start) < cfg.minutes * 60:
        # Cosine decay over the planned steps (the time cap may stop earlier).
        for g in opt.param_groups:
            g["lr"] = cfg.lr * 0.5 * (1 + math.cos(math.pi * min(step / cfg.steps, 1.0)))
        idx = torch.randint(0, n, (cfg.batch,), generator=gen)
        ys = torch.randint(0, h - cfg.crop_h + 1, (cfg.batch,), generator=gen)
        xs = torch.randint(0, w - cfg.crop_w + 1, (cfg.batch,), generator=gen)
        inp, gt = crop_batch(cache, idx, ys, xs, cfg.crop_h, cfg.crop_w)
        out = refine(net, inp, cfg.bf16)
        loss = loss_fn(out, gt, cfg.loss)
        opt.zero_grad(set_to_none=True)
        loss.backward()
        opt.step()
        step += 1
        losses.append(loss.item())
        bases.append(float(loss_fn(inp.fused, gt, cfg.loss)))
        if step % cfg.log_every == 0:
            k = cfg.log_every
            log(
                f"step {step} {cfg.loss} {np.mean(losses[-k:]):.6f} (flow method on the same crops "
                f"{np.mean(bases[-k:]):.6f}) "
                f"{(time.time() - t_start) / 60:.1f} min"
            )
        if step % cfg.ckpt_every == 0:
            save()
    save()
    summary = {
        "steps": step,
        "wall_min": (time.time() - t_start) / 60,
        "last_loss": float(np.mean(losses[-50:])) if losses else None,
        "samples": n,
    }
    log(json.dumps(summary))
    logf.close()
    return summary
