"""SUNet: Symmetric Undistortion Network (Fan, Dai, He, ICCV 2021), re-implemented.

Data flow for two RS frames (stream 1 = earlier frame, stream 2 = later frame)::

    encoder (shared) -> F_t at 1/2, 1/4, 1/8, 1/16
    1/16: cost(F1, F2) -> flow_1, cost(F2, F1) -> flow_2    (raw features)
    1/8 : cost(W1, W2) -> flow_1, cost(W2, W1) -> flow_2    (features splatted to GS time)
    1/4 : likewise; each level's flow is upsampled x2 and splats that stream's next features
    decoders at 1/8, 1/4, 1/2 fuse the splatted features of both streams into GS images
    final: bilinear x2 of the fused 1/2 image + conv3x3
"""

from __future__ import annotations

from collections.abc import Callable
from dataclasses import dataclass

import torch
import torch.nn as nn
import torch.nn.functional as F

from rsfix.model.blocks import LEAKY_SLOPE, conv, init_weights
from rsfix.model.decoder import GSDecoder
from rsfix.model.encoder import PYRAMID_CHANNELS, FeaturePyramid
from rsfix.model.flow_estimator import DENSE_FILTERS, FlowEstimator
from rsfix.ops import cost_volume, forward_splat

ARCH_VERSION = "sunet-1"
FLOW_SCALES = (16, 8, 4)  # where flows and cost volumes are estimated (1/16, 1/8, 1/4)
MULTIPLE = 16  # input height and width must be multiples of this


def cost_pair_reference(a: torch.Tensor, c: torch.Tensor, max_displacement: int) -> tuple[torch.Tensor, torch.Tensor]:
    """(LeakyReLU(cost_volume(a, c)), LeakyReLU(cost_volume(c, a))): [B, C, h, w] x 2 -> [B, 81, h, w] x 2."""
    return (
        F.leaky_relu(cost_volume(a, c, max_displacement), LEAKY_SLOPE),
        F.leaky_relu(cost_volume(c, a, max_displacement), LEAKY_SLOPE),
    )


@dataclass(frozen=True)
class SUNetOps:
    """The parameter-free operations of the forward pass, swappable for faster equivalents.

    ``cost_pair(a, c, d)`` returns both streams' activated cost volumes (see
    :func:`cost_pair_reference`); ``splat(values, flow)`` is :func:`rsfix.ops.forward_splat`'s
    contract. The defaults are the float32 references; :mod:`rsfix.methods.sunet.runner` passes
    inference-speed versions.
    """

    cost_pair: Callable[[torch.Tensor, torch.Tensor, int], tuple[torch.Tensor, torch.Tensor]] = cost_pair_reference
    splat: Callable[[torch.Tensor, torch.Tensor], tuple[torch.Tensor, torch.Tensor]] = forward_splat


REFERENCE_OPS = SUNetOps()


@dataclass
class SUNetOutput:
    """All outputs of one forward pass. Images are RGB, about [0, 1], not clamped.

    Attributes:
        image: [B, 3, H, W] the global-shutter prediction at the first scanline of frame 2.
        images: at scales (1/2, 1/4, 1/8), (fused, stream 1, stream 2), each [B, 3, h, w].
        flows: at scales (1/2, 1/4, 1/8), (stream 1, stream 2) undistortion flows [B, 2, h, w]
            in pixels of that scale (channel 0 = x, 1 = y), mapping each RS pixel to GS time.
        masks: likewise [B, 1, h, w], 1 where the forward warp covered the pixel.
    """

    image: torch.Tensor
    images: list[tuple[torch.Tensor, torch.Tensor, torch.Tensor]]
    flows: list[tuple[torch.Tensor, torch.Tensor]]
    masks: list[tuple[torch.Tensor, torch.Tensor]]

    def official_order(self) -> dict[str, torch.Tensor]:
        """The official forward pass's output lists as ``image_0..9``, ``flow_0..5``, ``mask_0..5``."""
        out = {}
        for i, im in enumerate([t for level in self.images for t in level] + [self.image]):
            out[f"image_{i}"] = im
        for i, fl in enumerate(t for level in self.flows for t in level):
            out[f"flow_{i}"] = fl
        for i, m in enumerate(t for level in self.masks for t in level):
            out[f"mask_{i}"] = m
        return out


class SUNet(nn.Module):
    """SUNet with the authors' layer sizes; 10,800,698 parameters (those that affect outputs).

    Forward input: two RGB frames [B, 3, H, W], float in [0, 1], no normalisation,
    H and W multiples of 16 (pad with :class:`rsfix.ops.InputPadder`). Top-to-bottom scan.
    """

    def __init__(self, max_displacement: int = 4) -> None:
        super().__init__()
        self.max_displacement = max_displacement
        n_cost = (2 * max_displacement + 1) ** 2
        self.encoder = FeaturePyramid()
        feat = dict(zip((2, 4, 8, 16), PYRAMID_CHANNELS[1:]))
        # flow[level][stream]: each stream has its own estimator at each level.
        self.flow = nn.ModuleList(
            nn.ModuleList(FlowEstimator(n_cost + feat[s] + (0 if s == 16 else 2), DENSE_FILTERS[s]) for _ in range(2))
            for s in FLOW_SCALES
        )
        self.decoders = nn.ModuleList(GSDecoder(feat[s], first=(s == 8), last=(s == 2)) for s in (8, 4, 2))
        self.refine = conv(3, 3)
        init_weights(self)

    def forward(self, rs1: torch.Tensor, rs2: torch.Tensor, ops: SUNetOps = REFERENCE_OPS) -> SUNetOutput:
        """rs1, rs2: [B, 3, H, W] RGB in [0, 1]; ``ops`` swaps in faster cost volume / splat code."""
        if rs1.shape != rs2.shape or rs1.dim() != 4 or rs1.shape[1] != 3:
            raise ValueError(
                f"SUNet needs two RGB batches [B, 3, H, W] of one shape, got {tuple(rs1.shape)} and {tuple(rs2.shape)}"
            )
        h, w = rs1.shape[-2:]
        if h % MULTIPLE or w % MULTIPLE:
            raise ValueError(
                f"SUNet needs H and W to be multiples of {MULTIPLE}, got {w}x{h}; pad with rsfix.ops.InputPadder"
            )

        b = rs1.shape[0]
        # Both frames go through the shared encoder as one batch.
        feats = [f.split(b) for f in self.encode(torch.cat([rs1, rs2], 0))]
        return self.decode([p[0] for p in feats], [p[1] for p in feats], ops)

    def encode(self, frames: torch.Tensor) -> list[torch.Tensor]:
        """The shared feature pyramid of RGB frames [N, 3, H, W] (H, W multiples of 16):
        [N, 32, H/2, W/2], [N, 64, H/4, W/4], [N, 96, H/8, W/8], [N, 128, H/16, W/16].

        A frame's features do not depend on the other frame of its pair, so a video
        pipeline can encode each frame once and reuse it in both pairs it belongs to.
        """
        return self.encoder(frames)

    def decode(self, f1: list[torch.Tensor], f2: list[torch.Tensor], ops: SUNetOps = REFERENCE_OPS) -> SUNetOutput:
        """Everything after the encoder: ``f1``, ``f2`` are :meth:`encode`'s pyramids of the
        earlier and the later frame of each pair (one batch size)."""
        flows, masks, warped = [], [], []
        a, c = f1[3], f2[3]  # 1/16: raw features are correlated
        prev: tuple[torch.Tensor | None, torch.Tensor | None] = (None, None)
        for li, (est1, est2) in enumerate(self.flow):
            lvl = 3 - li  # index into the pyramid: 1/16, 1/8, 1/4
            cost1, cost2 = ops.cost_pair(a, c, self.max_displacement)
            up1 = est1(cost1, f1[lvl], prev[0])
            up2 = est2(cost2, f2[lvl], prev[1])
            w1, m1 = ops.splat(f1[lvl - 1], up1)
            w2, m2 = ops.splat(f2[lvl - 1], up2)
            flows.append((up1, up2))
            masks.append((m1, m2))
            warped.append((w1, w2))
            a, c = w1, w2  # finer levels correlate the warped features (context-aware)
            prev = (up1, up2)

        images, carry = [], None
        for dec, (w1, w2) in zip(self.decoders, warped):  # 1/8, 1/4, 1/2
            out = dec(w1, w2, carry)
            images.append((out.fused, out.stream1, out.stream2))
            carry = out.carry

        up = F.interpolate(images[-1][0], scale_factor=2.0, mode="bilinear", align_corners=False)
        image = self.refine(up)
        return SUNetOutput(image=image, images=images[::-1], flows=flows[::-1], masks=masks[::-1])
