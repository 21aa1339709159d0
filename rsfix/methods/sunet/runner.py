"""Fast SUNet inference: device and precision choice, and a runner for frames of any size.

On CPUs with AMX the fast path runs the network in bfloat16 on channels-last tensors
(convolutions ~7x faster than float32), with ReLU and residual adds fused into the
convolutions (:mod:`rsfix.model.fused`), the banded cost volume and the tiled forward splat
of :mod:`rsfix.ops.fast`. See docs/performance.md for the measured effect of each choice.
"""

from __future__ import annotations

import copy
from dataclasses import dataclass
from functools import partial
from pathlib import Path

import torch
import torch.nn.functional as F

from rsfix.model.blocks import LEAKY_SLOPE
from rsfix.model.fused import fuse_for_inference, fusion_available
from rsfix.model.subpixel import subpixel_for_inference
from rsfix.model.sunet import REFERENCE_OPS, SUNet, SUNetOps, SUNetOutput
from rsfix.ops import InputPadder
from rsfix.ops.fast import cost_pair_fast, forward_splat_tiled

PRECISIONS = {"fp32": torch.float32, "bf16": torch.bfloat16, "fp16": torch.float16}


def fast_ops(dtype: torch.dtype) -> SUNetOps:
    """The optimised path's operations for a network running in ``dtype``: banded cost volume,
    tiled forward splat with its tile products in bfloat16 when the network is (AMX), else float32."""
    matmul = torch.bfloat16 if dtype == torch.bfloat16 else torch.float32
    return SUNetOps(
        cost_pair=partial(cost_pair_fast, negative_slope=LEAKY_SLOPE),
        splat=partial(forward_splat_tiled, matmul_dtype=matmul),
    )


@dataclass(frozen=True)
class InferenceConfig:
    """How :class:`SUNetRunner` executes the network.

    Attributes:
        device: where the network runs (see :func:`rsfix.methods.device.select_device`).
        precision: "fp32", "bf16" or "fp16" (see :func:`select_precision`).
        channels_last: keep activations NHWC (what oneDNN/AMX and tensor cores prefer).
        compile: wrap the network in ``torch.compile`` (slow first call; see docs).
    """

    device: torch.device
    precision: str
    channels_last: bool = True
    compile: bool = False


def cpu_has_amx_bf16(cpuinfo: Path = Path("/proc/cpuinfo")) -> bool:
    """True when PyTorch's CPU kernels use AVX-512 and the CPU reports ``amx_bf16``.

    Without AMX, bfloat16 convolutions are no faster than float32 on CPU (and lose precision).
    """
    if torch.backends.cpu.get_cpu_capability() not in ("AVX512", "AMX"):
        return False
    try:
        flags = cpuinfo.read_text()
    except OSError:
        return False
    return "amx_bf16" in flags


def select_precision(name: str, device: torch.device) -> str:
    """ "auto" or an explicit "fp32" / "bf16" / "fp16" -> the precision to run at on ``device``.

    auto: on CUDA bf16 where supported, else fp16; fp16 on MPS; bf16 on CPUs with AMX;
    fp32 elsewhere. Raises ValueError for an unknown name or fp16 on CPU (no fast kernels).
    """
    name = name.strip().lower()
    if name == "auto":
        if device.type == "cuda":
            return "bf16" if torch.cuda.is_bf16_supported() else "fp16"
        if device.type == "mps":
            return "fp16"
        return "bf16" if cpu_has_amx_bf16() else "fp32"
    if name not in PRECISIONS:
        raise ValueError(f"unknown precision {name!r}: use auto, {', '.join(PRECISIONS)}")
    if name == "fp16" and device.type == "cpu":
        raise ValueError("precision fp16 is not supported on CPU (no fast kernels); use bf16 or fp32")
    return name


class SUNetRunner:
    """Run SUNet on RGB pairs of any size with the chosen device and precision.

    The float32 runner with ``channels_last=False`` calls the given model unchanged (the
    reference); any other configuration works on a converted copy, so ``model`` is never
    modified.
    """

    def __init__(self, model: SUNet, cfg: InferenceConfig) -> None:
        if cfg.precision not in PRECISIONS:
            raise ValueError(f"unknown precision {cfg.precision!r}: use {', '.join(PRECISIONS)}")
        self.cfg = cfg
        self.dtype = PRECISIONS[cfg.precision]
        self.reference = cfg.precision == "fp32" and not cfg.channels_last
        self.memory_format = torch.channels_last if cfg.channels_last else torch.contiguous_format
        param = next(model.parameters())
        if self.reference and param.device == cfg.device and param.dtype == torch.float32:
            net = model
        else:
            net = copy.deepcopy(model).to(device=cfg.device, dtype=self.dtype, memory_format=self.memory_format)
        self.net = net.eval()
        # ReLU / residual add inside the convolutions (oneDNN post-ops) on the converted copy.
        self.fused = self.subpixel = 0
        if not self.reference and cfg.channels_last and fusion_available(self.dtype, cfg.device):
            self.fused = fuse_for_inference(self.net)
        if not self.reference and cfg.device.type == "cpu":  # exact; measured on CPU only
            self.subpixel = subpixel_for_inference(self.net)
        self.ops: SUNetOps = REFERENCE_OPS if self.reference else fast_ops(self.dtype)
        self._compiled = torch.compile(self.net) if cfg.compile else None

    @torch.inference_mode()
    def __call__(self, rs1: torch.Tensor, rs2: torch.Tensor) -> tuple[torch.Tensor, torch.Tensor, torch.Tensor]:
        """rs1, rs2: [B, 3, H, W] float RGB in [0, 1], any H and W (padded to a multiple of 16
        with :class:`InputPadder`, cropped back).

        Returns, on ``cfg.device``, float32 and contiguous:
            image [B, 3, H, W] clamped to [0, 1];
            flow1, flow2 [B, 2, H, W]: each stream's undistortion flow in full-resolution
            pixels (channel 0 = x), the 1/2-scale flow upsampled x2 bilinearly and doubled.
        """
        if rs1.shape != rs2.shape or rs1.dim() != 4 or rs1.shape[1] != 3:
            raise ValueError(
                (
                    f"SUNetRunner needs two RGB batches [B, 3, H, W] of one shape, got {tuple(rs1.shape)} and "
                    f"{tuple(rs2.shape)}"
                )
            )
        if self._compiled is not None:  # the compiled module is the whole forward pass
            padder = InputPadder(rs1.shape[-2], rs1.shape[-1])
            out = self._compiled(self._prepare(rs1, padder), self._prepare(rs2, padder), ops=self.ops)
            return self._finish(out, padder)
        b = rs1.shape[0]
        feats = self.encode(torch.cat([rs1, rs2], 0))
        return self.from_features([f[:b] for f in feats], [f[b:] for f in feats], rs1.shape[-2], rs1.shape[-1])

    def _prepare(self, x: torch.Tensor, padder: InputPadder) -> torch.Tensor:
        return padder.pad(x.to(device=self.cfg.device, dtype=self.dtype)).contiguous(memory_format=self.memory_format)

    @torch.inference_mode()
    def encode(self, frames: torch.Tensor) -> list[torch.Tensor]:
        """Feature pyramid (:meth:`SUNet.encode`) of RGB frames [N, 3, H, W] in [0, 1], any size.

        Encode each video frame once and pass its features to :meth:`from_features` for
        both pairs it is part of: the encoder is about a fifth of a pair's time.
        """
        if frames.dim() != 4 or frames.shape[1] != 3:
            raise ValueError(f"SUNetRunner.encode needs RGB frames [N, 3, H, W], got {tuple(frames.shape)}")
        return self.net.encode(self._prepare(frames, InputPadder(frames.shape[-2], frames.shape[-1])))

    @torch.inference_mode()
    def from_features(
        self, f1: list[torch.Tensor], f2: list[torch.Tensor], height: int, width: int
    ) -> tuple[torch.Tensor, torch.Tensor, torch.Tensor]:
        """The pair outputs (see ``__call__``) from :meth:`encode`'s features of the earlier
        (``f1``) and later (``f2``) frames, B pairs each, of frames ``height`` x ``width``."""
        padder = InputPadder(height, width)
        return self._finish(self.net.decode(f1, f2, ops=self.ops), padder)

    def _finish(self, out: SUNetOutput, padder: InputPadder) -> tuple[torch.Tensor, torch.Tensor, torch.Tensor]:
        image = padder.unpad(out.image.float()).clamp(0.0, 1.0).contiguous()
        # contiguous before interpolating: bilinear on a 2-channel channels_last tensor is slow.
        flows = tuple(
            padder.unpad(
                2.0 * F.interpolate(f.float().contiguous(), scale_factor=2.0, mode="bilinear", align_corners=False)
            ).contiguous()
            for f in out.flows[0]
        )
        return image, flows[0], flows[1]
