"""What a SUNet training run depends on (:class:`TrainConfig`) and its schedules: learning rate,
flow-supervision weight, loss weights and curriculum progress, each a pure function of the step."""

from __future__ import annotations

import math
from dataclasses import dataclass, field
from pathlib import Path

from rsfix.training.losses import LossWeights

MULTIPLE = 16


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
            size = f"{self.synth_width}x{self.synth_height}"
            return f"rsfix synth {size} motion={self.motion} gamma={self.gamma} textures=train"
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
