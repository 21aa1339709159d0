"""Inference-speed variants of SUNet's cost volume (same maths as :mod:`rsfix.ops.correlation`).

Written for channels-last bfloat16 on CPUs with AMX, where matrix products are ~10x faster
than element-wise loops: the 81 shifted products of the reference become 9 batched matrix
products (one per vertical displacement), and the reverse-direction cost volume is read off
the forward one instead of being computed again.
"""
from __future__ import annotations

import torch
import torch.nn.functional as F

from rsfix.model.blocks import LEAKY_SLOPE


def cost_volume_banded(f1: torch.Tensor, f2: torch.Tensor, max_displacement: int = 4) -> torch.Tensor:
    """Same values as :func:`rsfix.ops.cost_volume` (up to rounding), as banded matrix products.

    For each vertical displacement dy, row y of ``f1`` ([W, C]) times row y + dy of the
    zero-padded ``f2`` ([W + 2d, C]) transposed gives all products of the row,
    ``G[x, x'] = f1[y, x] . f2p[y + dy, x']``; displacement dx sits on the diagonal
    x' = x + d + dx, which an ``as_strided`` view (row stride W + 2d + 1) reads without a copy.
    The wasted off-band products are cheap next to the memory traffic they replace.

    Args:
        f1, f2: [B, C, H, W], one shape, any memory format (channels_last avoids a copy).
        max_displacement: d.

    Returns:
        [B, (2d+1)^2, H, W] in ``f1.dtype``, channels_last memory format.
    """
    if f1.shape != f2.shape or f1.dim() != 4:
        raise ValueError(f"cost_volume needs two [B, C, H, W] tensors of one shape, got {tuple(f1.shape)} and {tuple(f2.shape)}")
    d = max_displacement
    k = 2 * d + 1
    b, c, h, w = f1.shape
    # Made NHWC-contiguous once here; otherwise every one of the 9 products copies them.
    a = f1.permute(0, 2, 3, 1).contiguous()  # [B, H, W, C]
    p = F.pad(f2, (d, d, d, d)).permute(0, 2, 3, 1).contiguous()  # [B, H + 2d, W + 2d, C]
    out = torch.empty((b, h, w, k, k), dtype=f1.dtype, device=f1.device)
    for dy in range(k):
        g = torch.matmul(a, p[:, dy : dy + h].transpose(-1, -2))  # [B, H, W, W + 2d]
        s = g.stride()
        out[:, :, :, dy] = g.as_strided((b, h, w, k), (s[0], s[1], s[2] + 1, s[3]), g.storage_offset())
    out = out.reshape(b, h, w, k * k).mul_(1.0 / c)  # mean over channels
    return out.permute(0, 3, 1, 2)


def reverse_cost_volume(cost: torch.Tensor, max_displacement: int = 4) -> torch.Tensor:
    """cost_volume(f2, f1) from cost = cost_volume(f1, f2), exactly (no arithmetic).

    ``rev[y, x, (dy, dx)] = f2[y, x] . f1[y + dy, x + dx] = cost[y + dy, x + dx, (-dy, -dx)]``,
    zero where (y + dy, x + dx) leaves the image. On the zero-padded, channel-flipped volume
    that is one strided view: moving dy by one moves the row by one and the flipped channel
    by 2d+1, so its stride is row stride + (2d+1); likewise dx: column stride + 1.

    Args:
        cost: [B, (2d+1)^2, H, W] (any memory format); any element-wise function that
            keeps 0 at 0 (e.g. LeakyReLU) may already be applied.

    Returns:
        [B, (2d+1)^2, H, W] channels_last.
    """
    d = max_displacement
    k = 2 * d + 1
    b, n, h, w = cost.shape
    if n != k * k:
        raise ValueError(f"cost volume has {n} channels, expected {k * k} for max_displacement {d}")
    flipped = F.pad(cost.permute(0, 2, 3, 1).flip(-1), (0, 0, d, d, d, d)).contiguous()  # [B, H+2d, W+2d, k*k]
    sb, sh, sw, _ = flipped.stride()
    rev = flipped.as_strided((b, h, w, k, k), (sb, sh, sw, sh + k, sw + 1)).reshape(b, h, w, k * k)
    return rev.permute(0, 3, 1, 2)


def cost_pair_fast(a: torch.Tensor, c: torch.Tensor, max_displacement: int) -> tuple[torch.Tensor, torch.Tensor]:
    """(LeakyReLU(cost_volume(a, c)), LeakyReLU(cost_volume(c, a))) with one banded product.

    Same contract as :func:`rsfix.model.sunet.cost_pair_reference`.
    """
    fwd = F.leaky_relu(cost_volume_banded(a, c, max_displacement), LEAKY_SLOPE)
    return fwd, reverse_cost_volume(fwd, max_displacement)
