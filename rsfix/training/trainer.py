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

import dataclasses
import json
import math
import os
import random
import signal
import sys
import threading
import time
from collections.abc import Callable, Iterator, Sequence
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import numpy as np
import torch
import torch.nn as nn
from torch.utils.data import DataLoader, Dataset, Sampler

from rsfix.model import SUNet
from rsfix.model.checkpoint import read_weights, save_safetensors
from rsfix.training.distributed import (
    DistInfo, any_rank, barrier, dist_from_env, init_process_group, mean_across_ranks, pick_device, shutdown,
)
from rsfix.training.losses import VGG19_WEIGHTS_ENV, LossWeights, load_vgg19_conv33, sunet_loss

MULTIPLE = 16
WEIGHTS_NAME = "last.safetensors"
STATE_NAME = "state.pt"
LOG_NAME = "log.jsonl"

Sample = dict[str, Any]


@dataclass
class TrainConfig:
    """Everything a training run depends on (stored in state.pt to check a resume)."""

    out: str = "runs/train"
    data: list[str] = field(default_factory=list)  # dataset roots (Carla-RS, Fastec-RS, synth folders)
    synth: bool = False  # render training pairs on the fly instead
    synth_width: int = 320
    synth_height: int = 240
    motion: str = "mixed"
    gamma: float = 1.0
    steps: int = 1000  # total optimisation steps of the run (the schedule's length)
    batch_size: int = 4
    crop_width: int = 256
    hflip: bool = False  # random left-right mirroring (keeps scanline timing)
    synth_reuse: int = 1  # use each rendered pair in this many consecutive steps
    lr: float = 1e-4
    warmup: int = 0
    schedule: str = "constant"  # constant | cosine | step
    min_lr_ratio: float = 0.05  # cosine floor, as a fraction of lr
    step_every: int = 0  # 'step' schedule: halve the lr every this many steps
    clip: float = 0.0  # max gradient norm; 0 = off
    flow_head_lr_mult: float = 1.0  # lr factor of the flow heads and their upsampling convs
    flow_loss: float = 0.0  # weight of the flow supervision at the start
    flow_loss_hold: int = 0  # steps at full weight before the linear anneal
    flow_loss_steps: int = 0  # step at which the flow weight reaches 0
    flow_only_steps: int = 0  # first steps train the flows alone (image terms off)
    curriculum: bool = False
    curriculum_steps: int = 0  # steps until the full render size / motion range (0: steps // 2)
    curriculum_start: float = 0.5  # starting fraction of render size and rotation range
    precision: str = "auto"  # auto | fp32 | bf16 | fp16
    device: str = "auto"
    workers: int = 0
    threads: int = 0  # torch intra-op threads; 0 = torch's default
    seed: int = 0
    save_every: int = 100
    log_every: int = 1
    vgg19: str = ""  # local torchvision vgg19 state_dict; "" = $RSFIX_VGG19 or no L_p
    init: str = ""  # weights to start from (official .pth or rsfix .safetensors)
    resume: bool = False
    export: str = ""  # write fp16 weights here at the end
    progress: bool = True

    def data_description(self) -> str:
        """Human-readable training data, stored in the weights' metadata."""
        if self.synth:
            return f"rsfix synth {self.synth_width}x{self.synth_height} motion={self.motion} gamma={self.gamma} textures=train"
        return ", ".join(Path(d).name for d in self.data)

    def check(self) -> None:
        """Raise ValueError with one line for inconsistent options."""
        if not self.synth and not self.data:
            raise ValueError("no training data: pass --data DIR (repeatable) or --synth")
        if self.synth and self.data:
            raise ValueError("use either --data or --synth, not both")
        for d in self.data:
            if not Path(d).is_dir():
                raise ValueError(f"{d}: no such data folder")
        if self.batch_size < 1 or self.steps < 0 or self.crop_width < MULTIPLE:
            raise ValueError(f"need --batch-size >= 1, --steps >= 0 and --crop-width >= {MULTIPLE}")
        if self.schedule not in ("constant", "cosine", "step"):
            raise ValueError(f"unknown schedule {self.schedule!r} (constant, cosine, step)")
        if self.schedule == "step" and self.step_every < 1:
            raise ValueError("the step schedule needs --step-every N")
        if self.precision not in ("auto", "fp32", "bf16", "fp16"):
            raise ValueError(f"unknown precision {self.precision!r} (auto, fp32, bf16, fp16)")
        if self.flow_loss > 0 and self.flow_loss_steps < 0:
            raise ValueError("--flow-loss-steps must be >= 0")
        if self.flow_only_steps > 0 and self.flow_loss <= 0:
            raise ValueError("--flow-only-steps needs --flow-loss W > 0")
        if self.synth and (self.synth_width % MULTIPLE or self.synth_height % MULTIPLE):
            raise ValueError(f"--synth-width/--synth-height must be multiples of {MULTIPLE}")


# ----------------------------------------------------------------------------- schedules

def lr_at(step: int, cfg: TrainConfig) -> float:
    """Learning rate of optimisation step ``step`` (0-based): linear warm-up, then the schedule."""
    if cfg.warmup > 0 and step < cfg.warmup:
        return cfg.lr * (step + 1) / cfg.warmup
    if cfg.schedule == "cosine":
        span = max(cfg.steps - cfg.warmup, 1)
        t = min(max(step - cfg.warmup, 0) / span, 1.0)
        floor = cfg.min_lr_ratio
        return cfg.lr * (floor + (1 - floor) * 0.5 * (1 + math.cos(math.pi * t)))
    if cfg.schedule == "step":
        return cfg.lr * 0.5 ** (max(step - cfg.warmup, 0) // cfg.step_every)
    return cfg.lr


def flow_weight_at(step: int, cfg: TrainConfig) -> float:
    """Flow-supervision weight: ``flow_loss`` until ``flow_loss_hold``, then linear to 0 at ``flow_loss_steps``."""
    if cfg.flow_loss <= 0:
        return 0.0
    if cfg.flow_loss_steps <= 0:
        return cfg.flow_loss  # never annealed
    if step < cfg.flow_loss_hold:
        return cfg.flow_loss
    span = max(cfg.flow_loss_steps - cfg.flow_loss_hold, 1)
    return cfg.flow_loss * max(0.0, 1.0 - (step - cfg.flow_loss_hold) / span)


def loss_weights_at(step: int, cfg: TrainConfig) -> LossWeights:
    """The loss weights of ``step``: the paper's plus the flow term; during the first
    ``flow_only_steps`` only flow EPE and smoothness (image terms off), because early image
    losses drive SUNet into its identity solution (near-zero flows, flow heads in the
    LeakyReLU's negative range) before the flows have learned anything."""
    flow = flow_weight_at(step, cfg)
    if step < cfg.flow_only_steps:
        return LossWeights(recon=0.0, full_res=0.0, perceptual=0.0, consistency=0.0, flow=flow)
    return LossWeights(flow=flow)


def curriculum_progress(step: int, cfg: TrainConfig) -> float:
    """0 -> 1: how far the curriculum is at ``step`` (1 when the curriculum is off)."""
    if not cfg.curriculum:
        return 1.0
    span = cfg.curriculum_steps if cfg.curriculum_steps > 0 else max(cfg.steps // 2, 1)
    return min(step / span, 1.0)


# ----------------------------------------------------------------------------- data

def _generator(*keys: int) -> torch.Generator:
    """A torch Generator seeded from integer keys (e.g. seed, sample index)."""
    g = torch.Generator()
    g.manual_seed(hash(tuple(keys)) & 0x7FFF_FFFF_FFFF_FFFF)  # hash of an int tuple is stable
    return g


def random_crop(sample: Sample, width: int, gen: torch.Generator) -> Sample:
    """Crop every [..., H, W] tensor of a sample to full height x ``width`` (random offset).

    The full height is kept: a row's position in the frame is its exposure time. Height is cut
    at the bottom to a multiple of 16 and the width to ``min(width, W)`` rounded down to one.
    """
    h, w = sample["gs"].shape[-2:]
    cw = min(width, w) // MULTIPLE * MULTIPLE
    ch = h // MULTIPLE * MULTIPLE
    if cw < MULTIPLE or ch < MULTIPLE:
        raise ValueError(f"sample of {w}x{h} is smaller than {MULTIPLE}x{MULTIPLE}")
    x0 = int(torch.randint(0, w - cw + 1, (1,), generator=gen))
    out: Sample = {}
    for k, v in sample.items():
        if isinstance(v, torch.Tensor) and v.dim() >= 3 and tuple(v.shape[-2:]) == (h, w):
            out[k] = v[..., :ch, x0:x0 + cw].contiguous()
        else:
            out[k] = v
    return out


def hflip(sample: Sample) -> Sample:
    """Mirror a sample left-right (rows, hence scanline times, are unchanged); flow x is negated."""
    out = {k: (v.flip(-1) if isinstance(v, torch.Tensor) and v.dim() >= 3 else v) for k, v in sample.items()}
    if "flow" in out:
        out["flow"] = out["flow"] * torch.tensor([-1.0, 1.0]).view(2, 1, 1)
    return out


def _plain(sample: Sample) -> Sample:
    """Keep tensors only (meta dicts of varying content do not collate); bool -> float."""
    return {k: (v.float() if v.dtype == torch.bool else v) for k, v in sample.items() if isinstance(v, torch.Tensor)}


class FolderSource:
    """Samples from map-style datasets: epoch-wise permutation, random full-height crops."""

    def __init__(self, datasets: Sequence[Dataset], crop_width: int, seed: int, hflip: bool = False) -> None:
        self.datasets = list(datasets)
        self.sizes = [len(d) for d in self.datasets]  # type: ignore[arg-type]
        self.total = sum(self.sizes)
        if self.total == 0:
            raise ValueError("the training data holds no samples")
        self.crop_width, self.seed, self.hflip = crop_width, seed, hflip

    def item(self, k: int) -> Sample:
        for d, n in zip(self.datasets, self.sizes):
            if k < n:
                return d[k]
            k -= n
        raise IndexError(k)

    def __call__(self, index: int, step: int) -> Sample:
        epoch, pos = divmod(index, self.total)
        perm = torch.randperm(self.total, generator=_generator(self.seed, epoch))
        gen = _generator(self.seed, index, 1)
        sample = random_crop(self.item(int(perm[pos])), self.crop_width, gen)
        if self.hflip and bool(torch.randint(0, 2, (1,), generator=gen)):
            sample = hflip(sample)
        return _plain(sample)


def render_sample(seed: int, synth_cfg: Any) -> Sample:
    """One simulator pair (target: first scanline of frame 2, with GT flows) as a contract sample."""
    from rsfix.data.datasets import pair_to_sample
    from rsfix.data.synth import render_pair

    return pair_to_sample(render_pair(seed, synth_cfg), "first")


class SynthSource:
    """Pairs rendered on the fly (textures='train'); the curriculum scales size and motion ranges.

    Rendering a 320x240 pair costs about as much CPU as a training step on it, so each
    rendered pair can be used ``synth_reuse`` times in consecutive steps (each use with its
    own crop offset and, with ``hflip``, its own mirror). Sample j of step s uses pair
    ``(s // R) * B + j`` of the rank's stream, so a batch still holds B different pairs.
    """

    def __init__(self, cfg: TrainConfig, info: DistInfo = DistInfo()) -> None:
        self.cfg, self.info = cfg, info
        self._cache: dict[tuple[int, int, int], Sample] = {}

    def synth_config(self, step: int) -> Any:
        """The SynthConfig of ``step``: with the curriculum, render size and the motion bounds
        (rotation, translation, jitter amplitude) grow linearly from ``curriculum_start`` of
        their full values (sizes stay multiples of 16)."""
        from rsfix.data.synth import SynthConfig

        c = self.cfg
        base = SynthConfig(width=c.synth_width, height=c.synth_height, gamma=c.gamma, motion=c.motion, textures="train")
        p = curriculum_progress(step, c)
        if p >= 1.0:
            return base
        f = c.curriculum_start + (1.0 - c.curriculum_start) * p
        size = lambda n: max(MULTIPLE * 2, int(round(n * f / MULTIPLE)) * MULTIPLE)  # noqa: E731
        lo, hi = base.jitter_amp_deg
        return dataclasses.replace(
            base, width=size(c.synth_width), height=size(c.synth_height), max_rotation_deg=base.max_rotation_deg * f,
            max_translation=base.max_translation * f, jitter_amp_deg=(min(lo, hi * f), hi * f),
        )

    def pair(self, index: int) -> tuple[int, int]:
        """Global sample index -> (pair id in the global stream, first step that uses it)."""
        b, r = self.cfg.batch_size, max(self.cfg.synth_reuse, 1)
        w, rank = self.info.world_size, self.info.rank
        local_step = index // b // w  # index = (step * W + rank) * B + j
        j = index % b
        block = local_step // r
        return (block * w + rank) * b + j, block * r

    def __call__(self, index: int, step: int) -> Sample:
        pair_id, first_step = self.pair(index)
        cfg = self.synth_config(first_step)
        key = (pair_id, cfg.width, cfg.height)
        if key not in self._cache:
            if len(self._cache) >= 4 * self.cfg.batch_size:
                self._cache.clear()
            self._cache[key] = render_sample(hash((self.cfg.seed, pair_id, 2)) & 0x7FFF_FFFF, cfg)
        gen = _generator(self.cfg.seed, index, 1)
        sample = random_crop(self._cache[key], self.cfg.crop_width, gen)
        if self.cfg.hflip and bool(torch.randint(0, 2, (1,), generator=gen)):
            sample = hflip(sample)
        return _plain(sample)


class IndexedSamples(Dataset):
    """Position p of this rank's stream -> that sample (a pure function, so workers and resumes agree)."""

    def __init__(self, source: Callable[[int, int], Sample], batch_size: int, info: DistInfo) -> None:
        self.source, self.batch_size, self.info = source, batch_size, info

    def __len__(self) -> int:
        return sys.maxsize

    def __getitem__(self, p: int) -> Sample:
        step, j = divmod(p, self.batch_size)
        index = (step * self.info.world_size + self.info.rank) * self.batch_size + j
        return self.source(index, step)


class CountFrom(Sampler[int]):
    """Positions start, start + 1, ... (endless)."""

    def __init__(self, start: int) -> None:
        self.start = start

    def __iter__(self) -> Iterator[int]:
        p = self.start
        while True:
            yield p
            p += 1


def open_dataset(root: str) -> Dataset:
    """Carla-RS, Fastec-RS or an rsfix synth folder, by layout (rsfix.data.datasets.open_dataset)."""
    from rsfix.data.datasets import open_dataset as open_by_layout

    if not Path(root).is_dir():
        raise ValueError(f"{root}: no such data folder")
    try:
        return open_by_layout(root)
    except FileNotFoundError as e:
        raise ValueError(str(e)) from None


def make_source(cfg: TrainConfig, info: DistInfo, datasets: Sequence[Dataset] | None = None) -> Callable[[int, int], Sample]:
    """The sample function of the configured data (``datasets`` overrides ``cfg.data``)."""
    if datasets is not None:
        return FolderSource(datasets, cfg.crop_width, cfg.seed, cfg.hflip)
    if cfg.synth:
        return SynthSource(cfg, info)
    return FolderSource([open_dataset(d) for d in cfg.data], cfg.crop_width, cfg.seed, cfg.hflip)


def make_loader(cfg: TrainConfig, info: DistInfo, start_step: int,
                datasets: Sequence[Dataset] | None = None) -> Iterator[Sample]:
    """Endless iterator over this rank's batches, starting at ``start_step``."""
    data = IndexedSamples(make_source(cfg, info, datasets), cfg.batch_size, info)
    loader = DataLoader(
        data, batch_size=cfg.batch_size, sampler=CountFrom(start_step * cfg.batch_size),
        num_workers=cfg.workers, persistent_workers=cfg.workers > 0,
    )
    return iter(loader)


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


# ----------------------------------------------------------------------------- checkpoints

def _atomic_torch_save(obj: Any, path: Path) -> None:
    tmp = path.with_name(path.name + ".part")
    torch.save(obj, tmp)
    os.replace(tmp, path)


def rng_state() -> dict[str, Any]:
    """RNG states of python, numpy and torch as tensors / plain types (weights_only-loadable)."""
    kind, keys, pos, has_gauss, cached = np.random.get_state()
    state: dict[str, Any] = {
        "python": random.getstate(),
        "numpy": (kind, torch.from_numpy(keys.astype(np.int64)), int(pos), int(has_gauss), float(cached)),
        "torch": torch.get_rng_state(),
    }
    if torch.cuda.is_available():
        state["cuda"] = torch.cuda.get_rng_state_all()
    return state


def set_rng_state(state: dict[str, Any]) -> None:
    """Inverse of :func:`rng_state`."""
    py = state["python"]
    random.setstate((py[0], tuple(py[1]), py[2]))
    kind, keys, pos, has_gauss, cached = state["numpy"]
    np.random.set_state((kind, keys.numpy().astype(np.uint32), pos, has_gauss, cached))
    torch.set_rng_state(state["torch"])
    if "cuda" in state and torch.cuda.is_available():
        torch.cuda.set_rng_state_all(state["cuda"])


def weights_metadata(cfg: TrainConfig, step: int, samples: int) -> dict[str, str]:
    """Metadata stored with every weights file written by the trainer."""
    return {"training_data": cfg.data_description(), "readout": str(cfg.gamma), "target": "first",
            "steps": str(step), "samples": str(samples)}


def save_checkpoint(out: Path, model: nn.Module, optimizer: torch.optim.Optimizer, scaler: Any,
                    cfg: TrainConfig, step: int, samples: int, seconds: float = 0.0) -> None:
    """Write ``last.safetensors`` (fp32 weights) then ``state.pt``, each atomically."""
    out.mkdir(parents=True, exist_ok=True)
    save_safetensors(model.state_dict(), out / WEIGHTS_NAME, **weights_metadata(cfg, step, samples))
    state = {
        "step": step, "samples": samples, "optimizer": optimizer.state_dict(),
        "scaler": scaler.state_dict() if scaler is not None else {}, "rng": rng_state(),
        "config": dataclasses.asdict(cfg), "data_position": step * cfg.batch_size, "seconds": seconds,
    }
    _atomic_torch_save(state, out / STATE_NAME)


def load_checkpoint(out: Path, model: nn.Module, optimizer: torch.optim.Optimizer, scaler: Any) -> tuple[int, int, float]:
    """Restore weights, optimizer, scaler and RNG states from ``out``; returns (step, samples, seconds)."""
    sd, info = read_weights(out / WEIGHTS_NAME)
    state = torch.load(out / STATE_NAME, map_location="cpu", weights_only=True)
    if info.metadata.get("steps") != str(state["step"]):
        raise ValueError(f"{out}: {WEIGHTS_NAME} (step {info.metadata.get('steps')}) and {STATE_NAME} "
                         f"(step {state['step']}) do not match; the run was cut while saving")
    model.load_state_dict(sd, strict=True)
    optimizer.load_state_dict(state["optimizer"])
    if scaler is not None and state.get("scaler"):
        scaler.load_state_dict(state["scaler"])
    set_rng_state(state["rng"])
    return int(state["step"]), int(state["samples"]), float(state.get("seconds", 0.0))


def export_fp16(model: nn.Module, path: str | Path, cfg: TrainConfig, step: int, samples: int) -> None:
    """Write the weights as an fp16 rsfix safetensors file (the shipped format, ~21.6 MB)."""
    Path(path).parent.mkdir(parents=True, exist_ok=True)
    save_safetensors(model.state_dict(), path, dtype=torch.float16, **weights_metadata(cfg, step, samples))


def _trim_log(path: Path, step: int) -> None:
    """Drop log lines beyond ``step`` (they belong to work lost after the last checkpoint)."""
    if not path.exists():
        return
    keep = [ln for ln in path.read_text().splitlines() if ln.strip() and json.loads(ln)["step"] <= step]
    path.write_text("".join(ln + "\n" for ln in keep))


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


def train_step(model: nn.Module, batch: Sample, weights: LossWeights, perceptual: nn.Module | None,
               amp: torch.dtype | None, device: torch.device) -> dict[str, torch.Tensor]:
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


def _train(cfg: TrainConfig, info: DistInfo, device: torch.device, datasets: Sequence[Dataset] | None) -> dict[str, Any]:
    out = Path(cfg.out)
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
    scaler = torch.amp.GradScaler(device.type) if amp == torch.float16 else None

    step, samples, elapsed = 0, 0, 0.0
    if cfg.resume and (out / STATE_NAME).exists():
        step, samples, elapsed = load_checkpoint(out, model, optimizer, scaler)
        if info.is_main:
            print(f"resuming {out} at step {step} ({samples} samples)", file=sys.stderr)
            _trim_log(out / LOG_NAME, step)
    elif (out / STATE_NAME).exists():
        raise ValueError(f"{out} already holds a run; pass --resume to continue it or choose another --out")

    ddp = model
    if info.enabled:
        ddp = nn.parallel.DistributedDataParallel(model, device_ids=[device.index] if device.type == "cuda" else None)
    batches = make_loader(cfg, info, step, datasets)
    perceptual = _perceptual(cfg, device, info)
    stop = _StopFlag()
    # Ctrl-C / SIGTERM end the loop after the current step, which then saves a checkpoint.
    in_main_thread = threading.current_thread() is threading.main_thread()
    old_handlers = {s: signal.signal(s, stop) for s in (signal.SIGTERM, signal.SIGINT)} if in_main_thread else {}

    bar = None
    if info.is_main and cfg.progress:
        from tqdm import tqdm

        bar = tqdm(total=cfg.steps, initial=step, desc="train", unit="step", file=sys.stderr, dynamic_ncols=True)
    if info.is_main:
        out.mkdir(parents=True, exist_ok=True)
    log = (out / LOG_NAME).open("a") if info.is_main else None
    t_last, n_last = time.perf_counter(), 0
    t_start = time.perf_counter() - elapsed
    try:
        while step < cfg.steps and not any_rank(stop.stop, info, device):
            batch = _to(next(batches), device)
            lr = lr_at(step, cfg)
            for g in optimizer.param_groups:
                g["lr"] = lr * g["lr_mult"]
            weights = loss_weights_at(step, cfg)
            losses = train_step(ddp, batch, weights, perceptual, amp, device)
            optimizer.zero_grad(set_to_none=True)
            total = losses["total"]
            if not torch.isfinite(total):
                raise FloatingPointError(f"loss is {total.item()} at step {step}; lower --lr or use --clip")
            if scaler is not None:
                scaler.scale(total).backward()
                scaler.unscale_(optimizer)
            else:
                total.backward()
            if cfg.clip > 0:
                nn.utils.clip_grad_norm_(model.parameters(), cfg.clip)
            if scaler is not None:
                scaler.step(optimizer)
                scaler.update()
            else:
                optimizer.step()
            step += 1
            samples += cfg.batch_size * info.world_size
            n_last += cfg.batch_size * info.world_size

            if step % cfg.log_every == 0 or step == cfg.steps:
                vals = mean_across_ranks({k: float(v.detach()) for k, v in losses.items()}, info, device)
                now = time.perf_counter()
                rate = n_last / max(now - t_last, 1e-9)
                t_last, n_last = now, 0
                if log is not None:
                    rec = {"step": step, "samples": samples, **{k: round(v, 6) for k, v in vals.items()},
                           "flow_weight": weights.flow, "lr": lr, "seconds": round(now - t_start, 2),
                           "samples_per_s": round(rate, 3), "height": int(batch["gs"].shape[-2]),
                           "width": int(batch["gs"].shape[-1])}
                    log.write(json.dumps(rec) + "\n")
                    log.flush()
                if bar is not None:
                    bar.set_postfix(loss=f"{vals['total']:.4f}", sps=f"{rate:.2f}", refresh=False)
            if bar is not None:
                bar.update(1)
            if step % cfg.save_every == 0 and info.is_main:
                save_checkpoint(out, model, optimizer, scaler, cfg, step, samples, time.perf_counter() - t_start)
        if info.is_main:
            save_checkpoint(out, model, optimizer, scaler, cfg, step, samples, time.perf_counter() - t_start)
            if cfg.export:
                export_fp16(model, cfg.export, cfg, step, samples)
        barrier(info)
    finally:
        if bar is not None:
            bar.close()
        if log is not None:
            log.close()
        for s, h in old_handlers.items():
            signal.signal(s, h)
    return {"step": step, "samples": samples, "out": str(out), "stopped": step < cfg.steps, "model": model}
