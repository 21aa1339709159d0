"""Inference-only UpConv as a sub-pixel convolution: the same output without the x2 upsampling.

:class:`rsfix.model.blocks.UpConv` is ``conv3x3(bilinear_x2(x))``. Both steps are linear,
so every output pixel of phase (a, b) (row 2i + a, column 2j + b) is a fixed 3x3
combination of the low-resolution neighbourhood of x[i, j]: one 3x3 convolution with
4 x 3 output channels on replicate-padded x, then ``pixel_shuffle``. That skips the
upsampled C-channel tensor (4x the memory traffic) and runs the convolution at a quarter of
the pixels with 4x the output channels (3 output channels use AMX tiles badly). Measured on
this project's AMX CPU (bf16, 1 thread), for the 1/4 -> 1/2 up-convolution of 70 channels:
7.1 ms interpolation + 4.8 ms convolution against 1.9 ms (docs/performance.md).

Exact except at the outermost output ring, where the original convolution sees its zero
padding but the composite kernel sees the (replicate) interpolation continued outside:
that ring is recomputed from two-pixel strips of x the original way.
"""

from __future__ import annotations

import torch
import torch.nn as nn
import torch.nn.functional as F

from rsfix.model.blocks import UpConv


def _phase_matrix() -> torch.Tensor:
    """M[a, k, d]: weight of low-res offset d - 1 in the upsampled pixel 2i + a + (k - 1).

    Bilinear x2 with align_corners=False: U[2i] = 0.25 x[i-1] + 0.75 x[i],
    U[2i+1] = 0.75 x[i] + 0.25 x[i+1] (replicate at the borders).
    """
    taps = {0: {-1: 0.25, 0: 0.75}, 1: {0: 0.75, 1: 0.25}}  # phase r -> {offset: weight}
    m = torch.zeros(2, 3, 3, dtype=torch.float64)
    for a in (0, 1):
        for k in (-1, 0, 1):
            q, r = divmod(a + k, 2)  # upsampled index 2i + a + k = 2(i + q) + r
            for d, wt in taps[r].items():
                m[a, k + 1, q + d + 1] += wt
    return m


def phase_weights(conv: nn.Conv2d) -> tuple[torch.Tensor, torch.Tensor]:
    """The sub-pixel kernel [4 * O, C, 3, 3] (channel o * 4 + 2a + b, pixel_shuffle's order)
    and bias [4 * O] equivalent to ``conv`` (3x3, padding 1) after bilinear x2."""
    m = _phase_matrix()
    w = conv.weight.detach().to(torch.float64)
    o, c = w.shape[:2]
    # W'[o, a, b, c, p, q] = sum_{ky, kx} w[o, c, ky, kx] M[a, ky, p] M[b, kx, q]
    wp = torch.einsum("ocyx,ayp,bxq->oabcpq", w, m, m).reshape(o * 4, c, 3, 3)
    bias = conv.bias.detach().to(torch.float64).repeat_interleave(4)
    return wp, bias


class SubpixelUpConv(UpConv):
    """:class:`UpConv` computed as a sub-pixel convolution (same parameters and state_dict)."""

    phase_weight: torch.Tensor
    phase_bias: torch.Tensor

    def prepare(self) -> None:
        """Precompute the sub-pixel kernel in the convolution's dtype and memory format."""
        wp, bias = phase_weights(self.conv)
        ref = self.conv.weight
        self.phase_weight = wp.to(dtype=ref.dtype, device=ref.device).contiguous(memory_format=torch.channels_last)
        self.phase_bias = bias.to(dtype=ref.dtype, device=ref.device)

    def _reference(self, x: torch.Tensor) -> torch.Tensor:
        return self.conv(F.interpolate(x, scale_factor=2.0, mode="bilinear", align_corners=False))

    def forward(self, x: torch.Tensor) -> torch.Tensor:
        h, w = x.shape[-2:]
        if h < 2 or w < 2:
            return self._reference(x)
        padded = F.pad(x, (1, 1, 1, 1), mode="replicate")
        y = F.pixel_shuffle(F.conv2d(padded, self.phase_weight, self.phase_bias), 2)  # [B, O, 2h, 2w]
        # The outermost ring: the original convolution's zero padding, from 2-pixel strips.
        y[..., :1, :] = self._reference(x[..., :2, :])[..., :1, :]
        y[..., -1:, :] = self._reference(x[..., -2:, :])[..., -1:, :]
        y[..., :, :1] = self._reference(x[..., :, :2])[..., :, :1]
        y[..., :, -1:] = self._reference(x[..., :, -2:])[..., :, -1:]
        return y


def subpixel_for_inference(net: nn.Module) -> int:
    """Switch ``net``'s UpConv blocks (in place) to :class:`SubpixelUpConv`; returns how many.

    For an inference copy already converted to its device, dtype and memory format.
    """
    count = 0
    for m in net.modules():
        if type(m) is UpConv:
            m.__class__ = SubpixelUpConv
            m.prepare()  # type: ignore[attr-defined]
            count += 1
    return count
